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


def test_spacing_removes_the_jitter_from_the_velocity():
    """The controller's eq. 32 estimates on a jittered sine: with the spacings the velocity is
    near exact; the acceleration is eq. 32b per nominal cycle either way (§3.11)."""
    t, q = _jittered_samples(400, 1)
    q = 0.5 * np.sin(3.0 * t)  # noise-free: only the spacing matters
    err, acc = {}, {}
    for timed in (False, True):
        ctrl = Controller(RFPTConfig(variant="exact_delay"))
        vel, acc[timed] = [], []
        for k in range(t.size):
            spacing = (t[k] - t[k - 1]) if k else 1e-3
            ctrl.step(q[k], 0.0, spacing=spacing if timed else None)
            vel.append(ctrl.diagnostics["dq_raw"])
            acc[timed].append(ctrl.diagnostics["ddq_raw"])
        err[timed] = np.abs(np.array(vel[10:]) - 1.5 * np.cos(3.0 * t[10:])).max()
    assert err[True] < 1e-3 * err[False]  # jitter: |dq| error ~ 2 q' dt_jitter / dt
    assert acc[True] == acc[False]


def _low_band_rms(x: np.ndarray, dt: float, f_max: float = 5.0) -> float:
    from scipy.signal import welch

    f, p = welch(x, fs=1.0 / dt, nperseg=4096)
    return float(np.sqrt(np.trapezoid(p[f < f_max], f[f < f_max])))


def test_unequal_weights_move_quantization_error_into_the_low_band():
    """Why the acceleration of a timed step stays eq. 32b per nominal cycle (§3.11): on an
    encoder-quantized sine sampled with release jitter, eq. 32b on the measured spacing is
    closer to the true acceleration sample by sample, but its error below 5 Hz (where the loop
    acts) is several times that of the fixed weights, whose sample errors cancel."""
    dt, count = 1e-3, 2 * np.pi / 8384
    rng = np.random.default_rng(4)
    n = 40000
    t = np.arange(n) * dt + rng.uniform(-5e-5, 5e-5, n)
    q = np.round(1.5 * np.sin(2.5 * t) / count) * count
    true = -1.5 * 2.5**2 * np.sin(2.5 * t)
    fixed = np.array([backward_acceleration(q[k], q[k - 1], q[k - 2], q[k - 3], dt)
                      for k in range(3, n)])
    h = np.diff(t)
    unequal = np.array([backward_acceleration_unequal(q[k], q[k - 1], q[k - 2], q[k - 3],
                                                      h[k - 1], h[k - 2], h[k - 3])
                        for k in range(3, n)])
    e_fixed, e_unequal = fixed - true[3:], unequal - true[3:]
    assert np.sqrt(np.mean(e_unequal**2)) < np.sqrt(np.mean(e_fixed**2))
    assert _low_band_rms(e_unequal, dt) > 2.0 * _low_band_rms(e_fixed, dt)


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


def test_measured_timing_estimates_the_velocity_better():
    """The shipped motor scenario with release jitter, latencies and skipped cycles: with
    ``controller_dt = "measured"`` the loop's velocity estimates follow the true motion more
    closely than with the nominal dt (the skipped cycles' 2 dt spacing included)."""
    from rfpt.experiments import load_scenario

    sc = load_scenario("motor_double_compartment_spring_jitter").with_overrides(
        {"duration": 4.0, "timing.miss_probability": 0.01})
    rms = {}
    for mode in ("nominal", "measured"):
        r = sc.with_overrides({"timing.controller_dt": mode}).simulate(seed=3)
        half = r.q.size // 2
        rms[mode] = np.sqrt(np.mean((r.dq_raw - r.dq)[half:] ** 2))
        assert np.all(np.isfinite(r.u_applied))
    assert rms["measured"] < 0.95 * rms["nominal"]


@pytest.mark.parametrize("jitter", [
    {},  # the shipped timing: uniform +-50 us release jitter, latencies, 0.1 % skipped cycles
    {"timing.jitter_model": "free_running"},  # the instants drift from k dt
    {"timing.jitter": "normal", "timing.jitter_scale": 1.0e-4},
])
def test_measured_timing_tracks_no_worse_than_nominal(jitter):
    """Issue 13: under the motor's realistic jitter, ``controller_dt = "measured"`` (eq. 32a on
    the measured spacing) tracks no worse than the nominal dt, seed by seed, with no fault."""
    from rfpt.experiments import load_scenario

    sc = load_scenario("motor_double_compartment_spring_jitter").with_overrides(jitter)
    for seed in (1, 2, 3):
        res = {mode: sc.with_overrides({"timing.controller_dt": mode}).simulate(seed=seed)
               for mode in ("nominal", "measured")}
        m = {mode: r.metrics() for mode, r in res.items()}
        assert m["measured"].max_error <= m["nominal"].max_error
        assert m["measured"].rms_error <= m["nominal"].rms_error
        assert not np.any(res["measured"].fault)


def test_a_plain_step_after_timed_steps_uses_the_nominal_dt():
    """A step without ``spacing`` is rfpt_step (eq. 32 at the nominal dt), even after timed
    steps: the last spacing is not kept (it was, while C's rfpt_step never reads one)."""
    t, q = _jittered_samples(60, 3)
    mixed = Controller(RFPTConfig())
    for k in range(40):
        mixed.step(q[k], 0.5, spacing=(t[k] - t[k - 1]) if k else 1e-3)
    mixed.reset()
    fresh = Controller(RFPTConfig())
    for k in range(40, 60):
        assert mixed.step(q[k], 0.5) == fresh.step(q[k], 0.5)
