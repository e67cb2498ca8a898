"""The n-joint RFPT controller against the SISO one (docs/robots.md §1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfpt import Controller, RFPTConfig
from rfpt.robots import JointController, JointRFPTConfig

AFFINE = {"a_m": 0.8, "b_m": 0.3}
MASS, DAMPING = 1.0, 0.7  # the 1-DOF test plant: m ddq + c dq = u


def _drive(siso: Controller, mimo: JointController, n: int = 1500, noise: float = 1e-4):
    """Both controllers on identical closed loops of a damped mass (explicit sub-steps),
    returning the per-cycle deformed accelerations and the positions of each loop."""
    rng = np.random.default_rng(7)
    dt = 1e-3
    xs = np.zeros(2)
    xm = np.zeros(2)
    out = {"siso_def": [], "mimo_def": [], "siso_q": [], "mimo_q": [], "u_siso": [],
           "u_mimo": [], "diag": []}
    for k in range(n):
        t = k * dt
        qn = 0.5 * (1 - math.cos(2 * math.pi * t))
        dqn = 0.5 * 2 * math.pi * math.sin(2 * math.pi * t)
        ddqn = 0.5 * (2 * math.pi) ** 2 * math.cos(2 * math.pi * t)
        w = noise * rng.standard_normal()
        u_s = siso.step(xs[0] + w, qn, dqn, ddqn)
        u_m = float(np.atleast_1d(mimo.step(np.array([xm[0] + w]), np.array([qn]),
                                            np.array([dqn]), np.array([ddqn])))[0])
        out["siso_def"].append(siso.diagnostics["ddq_def"])
        d = mimo.joint_diagnostics
        out["mimo_def"].append(d["ddq_def"][0])
        out["diag"].append((d["ddq_def_used"][0], d["ddq_real_used"][0], d["ddq_des"][0],
                            d["ddq_def"][0]))
        out["u_siso"].append(u_s)
        out["u_mimo"].append(u_m)
        for x, u in ((xs, u_s), (xm, u_m)):
            for _ in range(4):
                h = dt / 4
                acc = (u - DAMPING * x[1]) / MASS
                x[0] += h * x[1] + 0.5 * h * h * acc
                x[1] += h * acc
        out["siso_q"].append(xs[0])
        out["mimo_q"].append(xm[0])
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("variant", ["exact_delay", "double_compartment",
                                     "double_compartment_aligned"])
def test_componentwise_one_joint_equals_siso_bit_for_bit(variant):
    siso = Controller(RFPTConfig(variant=variant, model="affine", model_params=AFFINE))
    mimo = JointController(JointRFPTConfig(n_joints=1, variant=variant,
                                           deformation="componentwise", model="affine",
                                           model_params=AFFINE))
    r = _drive(siso, mimo)
    assert np.array_equal(r["u_siso"], r["u_mimo"])
    assert np.array_equal(r["siso_def"], r["mimo_def"])
    assert np.ptp(r["siso_def"]) > 1.0  # the deformation did work


def test_projection_one_joint_within_o_x_over_kc_of_siso():
    kc, ac = 1.0e5, 0.9e-5
    cfg = JointRFPTConfig(n_joints=1, variant="double_compartment", deformation="projection",
                          model="affine", model_params=AFFINE, k_c=kc,
                          a_c=ac)
    siso = Controller(RFPTConfig(variant="double_compartment", model="affine",
                                 model_params=AFFINE, k_c=kc, a_c=ac))
    r = _drive(siso, JointController(cfg))
    # per cycle: projection minus eq. 15 on the same pair is B_c (tanh(A|h|) - tanh(A h)) x,
    # bounded by 2 A_c |h| |x| (docs/robots.md §1)
    x_used, real, des, x_new = r["diag"][1:].T
    comp = (x_used + kc) * (1 - np.tanh(ac * (real - des))) - kc
    bound = 2 * ac * np.abs(real - des) * np.abs(x_used) + 1e-9 * (1 + np.abs(x_new))
    assert np.all(np.abs(x_new - comp) <= bound)
    assert np.any(np.abs(x_new - comp) > 1e-6)  # the forms do differ where h < 0
    # whole run: the trajectories stay within O(|x|/K_c) of each other, relative to the error
    err_siso = np.abs(r["siso_q"] - 0.5 * (1 - np.cos(2 * np.pi * 1e-3 * np.arange(1, 1501))))
    gap = np.max(np.abs(r["siso_q"] - r["mimo_q"]))
    x_max = np.max(np.abs(r["siso_def"]))
    assert gap <= 10 * x_max / kc * np.max(err_siso)


def test_two_joint_vectors_and_bad_input():
    ctrl = JointController(JointRFPTConfig())
    tau = ctrl.step(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    assert tau.shape == (2,)
    with pytest.raises(ValueError, match=r"^q must be a vector of 2 joint values"):
        ctrl.step(np.zeros(3), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError,
                       match=r"^n_joints must be 2 \(the joints of model 'arm2'\), got 3$"):
        JointRFPTConfig(n_joints=3)
    with pytest.raises(ValueError, match=r"^lambda_\[1\] must be"):
        JointRFPTConfig(lambda_=(16.0, -1.0))
    with pytest.raises(ValueError, match=r"^deformation must be one of"):
        JointRFPTConfig(deformation="matrix")


def test_nan_on_one_joint_is_bridged_then_held():
    ctrl = JointController(JointRFPTConfig(deformation="componentwise"))
    z = np.zeros(2)
    for k in range(5):
        ctrl.step(np.array([1e-3 * k, -1e-3 * k]), z, z, z)
    before = ctrl.joint_diagnostics["ddq_def"]
    tau = ctrl.step(np.array([np.nan, -5e-3]), z, z, z)
    assert np.all(np.isfinite(tau))
    assert ctrl.fault is not None and ctrl.fault[0] == 1
    d = ctrl.joint_diagnostics
    assert d["ddq_def"][0] == before[0]  # joint 0's deformation held
    assert d["fault"][1] == 0
    for _ in range(6):  # beyond MAX_SUBSTITUTED: the torques are held
        held = ctrl.step(np.array([np.nan, -5e-3]), z, z, z)
    assert ctrl.fault[0] == 3
    assert np.array_equal(held, ctrl.step(np.array([np.nan, 0.0]), z, z, z))


def test_guards_fall_back_to_computed_torque_and_bridge_jumps():
    from rfpt.controllers import Guards
    from rfpt.robots import simulate_arm2

    wrong = JointRFPTConfig(b_c=1.0)  # the wrong sign: the deformation runs away (§2)
    assert simulate_arm2(wrong, 2.0).diverged
    guarded = JointRFPTConfig(b_c=1.0, guards=Guards(max_deformation=5e4))
    r = simulate_arm2(guarded, 2.0)
    ctc = simulate_arm2(JointRFPTConfig(adaptive=False), 2.0)
    assert not r.diverged
    assert np.all(r.steady_state_max_error < 1.5 * ctc.steady_state_max_error)
    assert np.all(r.ddq_def[-1] == r.ddq_des[-1])  # computed torque after the trip
    # a jump no motion can make is bridged like a NaN sample
    ctrl = JointController(JointRFPTConfig(guards=Guards(max_jump=0.01)))
    z = np.zeros(2)
    for k in range(5):
        ctrl.step(np.array([1e-3 * k, 0.0]), z, z, z)
    ctrl.step(np.array([0.5, 0.0]), z, z, z)
    assert ctrl.fault[0] == 4 and ctrl.joint_diagnostics["fault"].tolist() == [4.0, 0.0]
    # the torque guard works with every model (also one the cycle calls in Python)
    assert JointRFPTConfig(model="external", guards=Guards(u_limit=10.0)).guards.u_limit == 10.0


@pytest.mark.parametrize("order", [1, 2, 4, 5])
def test_componentwise_equals_siso_for_every_prescription_order(order):
    siso = Controller(RFPTConfig(variant="double_compartment_aligned", order=order,
                                 lambda_=10.0, model="affine", model_params=AFFINE))
    mimo = JointController(JointRFPTConfig(n_joints=1, variant="double_compartment_aligned",
                                           order=order, lambda_=10.0,
                                           deformation="componentwise", model="affine",
                                           model_params=AFFINE))
    r = _drive(siso, mimo, n=600)
    assert np.array_equal(r["u_siso"], r["u_mimo"])
