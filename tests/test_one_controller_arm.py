"""The one controller with n = 2 on the benchmark arm: the per-joint features that were once
one-axis only (lowpass_delay, timed steps, bumpless start, anti-windup, a user model) run on
two joints (docs/robots.md §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rfpt
from rfpt.robots import Arm2Model, Arm2Parameters, JointRFPTConfig, simulate_arm2

DURATION = 2.0


@pytest.fixture(scope="module")
def ctc():
    return simulate_arm2(JointRFPTConfig(adaptive=False), DURATION)


def _reference(k: int, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = k * dt
    a = np.array([0.3, -0.2])
    return a * math.sin(2.0 * t), 2.0 * a * math.cos(2.0 * t), -4.0 * a * math.sin(2.0 * t)


def test_lowpass_delay_tracks_the_arm_better_than_ctc(ctc):
    run = simulate_arm2(JointRFPTConfig(variant="lowpass_delay"), DURATION)
    assert not run.diverged and run.q.shape == (2000, 2)
    assert np.all(run.steady_state_max_error < ctc.steady_state_max_error)


def test_a_user_model_of_the_arm_equals_the_built_in_one():
    """The approximate arm written as a user's inverse (vectors in, a vector out) gives the
    run of the built-in closed-form model to rounding."""
    approx = Arm2Model(Arm2Parameters.approximate())

    def arm_inverse(ddq, dq, q, p):
        return approx.inverse_dynamics(q, dq, ddq)

    model = rfpt.Model.from_function(arm_inverse, n_joints=2, compiled=False)
    ref = simulate_arm2(JointRFPTConfig(), 0.5)
    got = simulate_arm2(JointRFPTConfig(model=model), 0.5)
    assert not got.diverged
    np.testing.assert_allclose(got.q, ref.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.tau, ref.tau, rtol=1e-7, atol=1e-6)


def test_timed_steps_on_two_joints():
    """eq. 32 on the measured spacing, per joint: the nominal spacing is the untimed step (to
    rounding), a jittered one changes the output."""
    plain, timed, jitter = (rfpt.Controller(JointRFPTConfig()) for _ in range(3))
    rng = np.random.default_rng(4)
    differ = 0.0
    for k in range(300):
        q_n, dq_n, ddq_n = _reference(k)
        q = q_n + 1e-3 * np.array([math.sin(0.01 * k), math.cos(0.013 * k)])
        a = plain.step(q, q_n, dq_n, ddq_n)
        b = timed.step(q, q_n, dq_n, ddq_n, spacing=1e-3)
        c = jitter.step(q, q_n, dq_n, ddq_n, spacing=1e-3 * (1.0 + 0.2 * rng.uniform(-1, 1)))
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)
        assert np.all(np.isfinite(c))
        differ = max(differ, float(np.max(np.abs(c - a))))
    assert differ > 1e-3


def test_bumpless_start_on_two_joints():
    """RFPT takes over from another controller's torques mid-motion without a jump."""
    ctrl = rfpt.Controller(JointRFPTConfig())
    q_n, dq_n, ddq_n = _reference(500)
    q = q_n + np.array([2e-3, -1e-3])
    u_now = np.array([3.0, -1.5])
    assert np.array_equal(ctrl.start_from(u_now, q, dq_n, q_n, dq_n, ddq_n), u_now)
    q_n1, dq_n1, ddq_n1 = _reference(501)
    u_next = ctrl.step(q + 1e-3 * dq_n, q_n1, dq_n1, ddq_n1)
    cold = rfpt.Controller(JointRFPTConfig()).step(q + 1e-3 * dq_n, q_n1, dq_n1, ddq_n1)
    assert np.max(np.abs(u_next - u_now)) < 0.1 * np.max(np.abs(cold - u_now))


def test_anti_windup_on_two_joints():
    """With anti_windup the clipped torques the actuators applied set the next deformation's
    start; without it, applied() changes nothing."""
    out = {}
    for aw in (False, True):
        for tell in (False, True):
            ctrl = rfpt.Controller(JointRFPTConfig(anti_windup=aw))
            for k in range(50):
                q_n, dq_n, ddq_n = _reference(k)
                u = ctrl.step(q_n + 0.01, q_n, dq_n, ddq_n)
                if tell:
                    ctrl.applied(np.clip(u, -0.5, 0.5))
            out[aw, tell] = u
    assert np.array_equal(out[False, False], out[False, True])
    assert not np.allclose(out[True, False], out[True, True])
