"""Timing-robust estimates (issue 13 item 7): eq. 32 on unequally spaced samples, Python and C."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from rfpt import Controller, RFPTConfig
from rfpt.blocks import (
    backward_acceleration,
    backward_acceleration_unequal,
    backward_velocity,
    backward_velocity_unequal,
)
from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header


def test_unequal_differences_are_exact_on_polynomials():
    rng = np.random.default_rng(0)
    for _ in range(20):
        h = 1e-3 * (1.0 + 0.45 * rng.uniform(-1, 1, 3))
        t = -np.concatenate(([0.0], np.cumsum(h)))
        c = rng.normal(size=4)
        quad = c[0] + c[1] * t + c[2] * t**2
        cub = quad + c[3] * t**3
        assert backward_velocity_unequal(*quad[:3], h[0], h[1]) == pytest.approx(c[1], abs=1e-9)
        assert backward_acceleration_unequal(*cub, *h) == pytest.approx(2 * c[2], rel=1e-6,
                                                                        abs=1e-6)


def test_equal_spacing_is_eq32():
    q = np.array([0.3, 0.29, 0.2795, 0.2689])
    dt = 1e-3
    assert backward_velocity_unequal(*q[:3], dt, dt) == pytest.approx(
        backward_velocity(*q[:3], dt), rel=1e-12)
    assert backward_acceleration_unequal(*q, dt, dt, dt) == pytest.approx(
        backward_acceleration(*q, dt), rel=1e-9)


def _jittered_samples(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3 + rng.uniform(-5e-5, 5e-5, n)
    t[0] = 0.0
    return t, 0.5 * np.sin(3.0 * t) + 2e-5 * rng.standard_normal(n)


def test_spacing_removes_the_jitter_from_the_estimates():
    """The controller's eq. 32 estimates on a jittered sine: with the spacings near exact."""
    t, q = _jittered_samples(400, 1)
    q = 0.5 * np.sin(3.0 * t)  # noise-free: only the spacing matters
    err = {}
    for timed in (False, True):
        ctrl = Controller(RFPTConfig(variant="exact_delay"))
        acc = []
        for k in range(t.size):
            spacing = (t[k] - t[k - 1]) if k else 1e-3
            ctrl.step(q[k], 0.0, spacing=spacing if timed else None)
            acc.append(ctrl.diagnostics["ddq_raw"])
        err[timed] = np.abs(np.array(acc[10:]) + 4.5 * np.sin(3.0 * t[10:])).max()
    assert err[True] < 1e-3 * err[False]  # jitter: |ddq| error ~ 4 q dt_jitter / dt^2


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_c_timed_step_is_python(tmp_path):
    cfg = RFPTConfig()
    lib = HostController(build_host_library(export_c_header(cfg, tmp_path / HEADER_NAME),
                                            "double", tmp_path))
    t, q = _jittered_samples(1500, 2)
    ctrl = Controller(cfg)
    state = lib.new_state()
    u_py, u_c = [], []
    for k in range(t.size):
        spacing = (t[k] - t[k - 1]) if k else 1e-3
        qn, dqn, ddqn = 0.5 * np.sin(3 * t[k]), 1.5 * np.cos(3 * t[k]), -4.5 * np.sin(3 * t[k])
        u_py.append(ctrl.step(q[k], qn, dqn, ddqn, spacing=spacing))
        u_c.append(lib.step_timed(state, spacing, q[k], qn, dqn, ddqn))
    np.testing.assert_array_equal(np.array(u_c), np.array(u_py))
    assert np.isnan(lib.step_timed(state, float("nan"), 0.5, 0.5, 0.0, 0.0)) is np.False_


def test_measured_timing_estimates_the_motion_better():
    """The shipped motor scenario with release jitter, latencies and skipped cycles: with
    ``controller_dt = "measured"`` the eq. 32 estimates of the loop follow the true motion
    more closely than with the nominal dt (the skipped cycles' 2 dt spacing included)."""
    from rfpt.experiments import load_scenario

    sc = load_scenario("motor_double_compartment_spring_jitter").with_overrides(
        {"duration": 4.0, "timing.miss_probability": 0.01})
    rms = {}
    for mode in ("nominal", "measured"):
        r = sc.with_overrides({"timing.controller_dt": mode}).simulate(seed=3)
        half = r.q.size // 2
        rms[mode] = (np.sqrt(np.mean((r.dq_raw - r.dq)[half:] ** 2)),
                     np.sqrt(np.mean((r.ddq_raw - r.ddq)[half:] ** 2)))
        assert np.all(np.isfinite(r.u_applied))
    assert rms["measured"][0] < 0.95 * rms["nominal"][0]
    assert rms["measured"][1] < rms["nominal"][1]
