"""Slotine-Li for any Pinocchio robot (issue 20 item 6): the joint-torque regressor of the
rigid-body table against Pinocchio on arm6 and a UR5, and the adaptive controller from a
scenario on arm6 (MuJoCo plant) and a UR5 (Pinocchio plant): it tracks, its estimate moves,
and adaptation lowers the error against the same gains with ``gamma = 0``."""

from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from rfpt.controllers import Controller  # noqa: E402
from rfpt.controllers._common import FAULT_NONFINITE_MEASUREMENT  # noqa: E402
from rfpt.experiments import load_scenario, scenario_from_dict  # noqa: E402
from rfpt.experiments._toml import ScenarioError  # noqa: E402
from rfpt.plants._regressor import (  # noqa: E402
    BODY_PARAMETERS,
    n_parameters,
    parameter_vector,
    regressor,
    regressor_products_into,
    regressor_work_size,
)
from rfpt.plants._rigid_body import (  # noqa: E402
    RigidBodyModel,
    pinocchio_configuration,
    table_from_pinocchio,
)
from rfpt.plants._urdf import example_robot_data_path, load_urdf  # noqa: E402
from rfpt.robots import PinocchioModel, asset_path  # noqa: E402

REGRESSOR_RTOL = 1e-10
"""Table regressor vs Pinocchio, relative to the largest entry (measured ~1e-15)."""
N_STATES = 200
ARM6 = "arm6_mujoco_pinocchio"
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"


def _urdf(name):
    return asset_path("arm6.urdf") if name == "arm6" else example_robot_data_path(UR5_URDF)


@pytest.fixture(scope="module", params=["arm6", "ur5"])
def robot(request):
    model = load_urdf(_urdf(request.param)).pinocchio_model()
    return request.param, model, table_from_pinocchio(model)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def test_regressor_equals_pinocchio(robot):
    """Inertial columns = computeJointTorqueRegressor, Y pi = RNEA (+ the table's friction),
    the two-velocity form = H ddq_r + C(q, dq) dq_r + g with Pinocchio's Coriolis matrix, and
    the one-pass products = Y pi and Y^T s, over random states."""
    name, model, table = robot
    data = model.createData()
    n = table.n_joints
    pi = parameter_vector(table)
    rng = np.random.default_rng(3)
    work = np.zeros(regressor_work_size(n))
    worst = dict.fromkeys(("pinocchio", "rnea", "two_velocity", "products"), 0.0)
    for _ in range(N_STATES):
        q, dq, dq_r = (rng.uniform(-math.pi, math.pi, n), rng.uniform(-3.0, 3.0, n),
                       rng.uniform(-3.0, 3.0, n))
        ddq, ddq_r, s = rng.uniform(-10.0, 10.0, (3, n))
        qp = pinocchio_configuration(table, q)
        y = regressor(table, q, dq, dq, ddq)
        y_pin = pin.computeJointTorqueRegressor(model, data, qp, dq, ddq)
        worst["pinocchio"] = max(worst["pinocchio"], _rel(y[:, :BODY_PARAMETERS * n], y_pin))
        tau = pin.rnea(model, data, qp, dq, ddq) + table.damping * dq
        worst["rnea"] = max(worst["rnea"], _rel(y @ pi, tau))
        h = pin.crba(model, data, qp)
        h = np.triu(h) + np.triu(h, 1).T
        c = pin.computeCoriolisMatrix(model, data, qp, dq)
        g = pin.computeGeneralizedGravity(model, data, qp)
        y2 = regressor(table, q, dq, dq_r, ddq_r)
        worst["two_velocity"] = max(worst["two_velocity"], _rel(
            y2 @ pi, h @ ddq_r + c @ dq_r + g + table.damping * dq_r))
        tq, yts = np.zeros(n), np.zeros(n_parameters(n))
        regressor_products_into(np.array(table.data), pi, q, dq, dq_r, ddq_r, s,  # writable
                                tq, yts, work)
        worst["products"] = max(worst["products"], _rel(tq, y2 @ pi), _rel(yts, y2.T @ s))
    assert max(worst.values()) < REGRESSOR_RTOL, (name, worst)


ARM6_CONTROLLER = {"kind": "slotine_li", "dt": 0.001, "lambda": 16.0,
                   "velocity_filter_tau": 0.005}


def _arm6(gamma, **fields):
    base = load_scenario(ARM6)
    ctl = dict(ARM6_CONTROLLER, gamma=gamma, model=base.source["controller"]["model"], **fields)
    return base.with_overrides({"controller": ctl, "duration": 2.0})


def _ur5(gamma, **fields):
    urdf = str(example_robot_data_path(UR5_URDF))
    return scenario_from_dict({
        "name": "ur5_slotine_li", "duration": 1.5, "seed": 1,
        "plant": {"kind": "pinocchio", "urdf": urdf, "perturbations": [  # what the model lacks
            {"link": "wrist_3_link", "payload": {"mass": 1.0, "com": [0.0, 0.05, 0.0],
                                                 "inertia": [1e-3, 1e-3, 1e-3]}},
            {"link": "forearm_link", "mass_scale": 1.2}]},
        "controller": {"kind": "slotine_li", "dt": 0.001, "lambda": 16.0, "gamma": gamma,
                       "velocity_filter_tau": 0.005, **fields,
                       "model": {"kind": "pinocchio", "urdf": urdf}},
        "trajectory": {"kind": "cosine", "amplitude": [20.0, 15.0, 20.0, 20.0, 20.0, 30.0],
                       "offset": [0.0, -60.0, 60.0, -90.0, -90.0, 0.0], "frequency": 0.5},
        "sensor": {"noise_sigma": 1e-4}, "simulation": {"substeps": 4}}, None)


@pytest.mark.parametrize("build, bound", [(_arm6, 0.5), (_ur5, 0.02)], ids=["arm6", "ur5"])
def test_slotine_li_tracks_and_adaptation_lowers_the_error(build, bound):
    """Both robots track without divergence; adaptation (gamma = 30) lowers the worst joint's
    steady-state error against the same gains without it (gamma = 0).  arm6's model lacks the
    joints' viscous friction (0.2 N m s/rad on wrist inertias of ~3e-4 kg m^2): the wrist's
    error is large without adaptation (0.82 rad steady state, measured) and the damping
    columns learn it (0.16 rad); on the UR5 (payload and forearm mass wrong) 7.3 mrad -> 2.2
    mrad."""
    runs = {g: build(g).simulate() for g in (0.0, 30.0)}
    for g, r in runs.items():
        assert not r.diverged and np.all(np.isfinite(r.max_error)), g
        assert float(np.max(r.max_error)) < (1.0 if g == 0.0 else bound), (g, r.max_error)
    fixed, adaptive = (float(np.max(runs[g].steady_state_max_error)) for g in (0.0, 30.0))
    assert adaptive < 0.6 * fixed, (fixed, adaptive)


def test_slotine_li_estimate_moves_and_learns_friction():
    """The per-step controller on arm6 (a Pinocchio plant with the URDF's damping, a model
    without it): with gamma = 0 the estimate stays the model's to the bit; adapting the
    damping columns, it moves towards the plant's 0.2 N m s/rad on average."""
    plant = PinocchioModel(asset_path("arm6.urdf"))
    estimates = {}
    for gamma in (0.0, 30.0):
        cfg = _arm6(gamma, adapt=["damping"]).controller
        ctrl = Controller(cfg)
        traj = _arm6(gamma).trajectory
        qn, dqn, ddqn = traj.sample(np.arange(1000) * 1e-3)
        q, dq = qn[0].copy(), np.zeros(6)
        for k in range(1000):
            u = ctrl.step(q, qn[k], dqn[k], ddqn[k])
            for _ in range(4):  # semi-implicit Euler on the plant, h = dt / 4
                dq = dq + 2.5e-4 * plant.forward_dynamics(q, dq, u)
                q = q + 2.5e-4 * dq
        estimates[gamma] = (cfg, cfg.estimate(ctrl.state))
    cfg, fixed = estimates[0.0]
    np.testing.assert_array_equal(fixed, cfg.initial_estimate())
    cfg, est = estimates[30.0]
    names = cfg.parameter_names()
    damping = np.array([est[i] for i, nm in enumerate(names) if nm.endswith(".damping")])
    others = [i for i, nm in enumerate(names) if not nm.endswith(".damping")]
    np.testing.assert_array_equal(est[others], cfg.initial_estimate()[others])
    assert np.all(np.isfinite(damping)) and 0.05 < float(np.mean(damping)) < 0.4, damping


@pytest.mark.parametrize("fields, message", [
    ({"gamma": -1.0}, "controller.gamma: must be a finite number >= 0, got -1.0"),
    ({"lambda": [1.0, 2.0]}, "controller.lambda: must have 6 values (one per joint of the "
                             "plant), got 2"),
    ({"adapt": ["mass"]}, "controller.adapt: must be a list of groups out of inertia"),
    ({"model": {"kind": "affine", "a_m": 1.0, "b_m": 1.0}},
     "controller.model.kind: 'arm2' or 'pinocchio' for controller.kind 'slotine_li'"),
    ({"model": None}, "controller.model: controller.kind 'slotine_li' on a plant of 6 joints "
                      "needs [controller.model] kind = 'pinocchio'"),
])
def test_slotine_li_bad_input_one_line(fields, message):
    base = load_scenario(ARM6)
    ctl = dict(ARM6_CONTROLLER, gamma=1.0, model=base.source["controller"]["model"])
    for k, v in fields.items():
        if v is None:
            ctl.pop(k)
        else:
            ctl[k] = v
    with pytest.raises(ScenarioError) as err:
        base.with_overrides({"controller": ctl})
    assert str(err.value).startswith(message) and "\n" not in str(err.value), str(err.value)


def test_same_bandwidth_gains_per_joint():
    """``lambda`` and ``gamma`` per joint on a table: ``K_D = 2 lambda_j H~_jj(q0)``, body j's
    and joint j's parameters adapt at ``gamma[j]`` (0: not at all)."""
    from rfpt.controllers import SlotineLiConfig

    model = PinocchioModel(asset_path("arm6.urdf"))
    q0 = np.full(6, 0.3)
    lam = np.array([10.0, 12.0, 14.0, 16.0, 18.0, 20.0])
    rng = np.random.default_rng(0)
    ref = tuple(rng.uniform(-1.0, 1.0, (50, 6)) for _ in range(3))
    cfg = SlotineLiConfig.same_bandwidth(lam, [1.0, 0.0, 1.0, 1.0, 1.0, 1.0], model=model,
                                         q0=q0, reference=ref)
    h = RigidBodyModel(cfg.model).mass_matrix(q0)
    np.testing.assert_allclose(cfg.k_d, 2.0 * lam * np.diag(h), rtol=1e-14)
    g = np.array(cfg.gamma)
    assert np.all(g[BODY_PARAMETERS:2 * BODY_PARAMETERS] == 0.0)
    assert np.max(g[:BODY_PARAMETERS]) > 0.0  # body 1's mass does not act on a vertical axis
    assert g[6 * BODY_PARAMETERS + 3 + 1] == 0.0  # joint 2's damping


def test_slotine_li_mass_floor_and_non_finite_sample():
    """A very fast adaptation (gamma = 1e4) drives masses down: the projection holds each
    adapted mass at ``mass_floor`` times the model's; a NaN sample holds the previous torques
    and the estimate, with the fault flagged."""
    base = load_scenario(ARM6)
    ctl = dict(ARM6_CONTROLLER, gamma=1e4, mass_floor=0.5,
               model=base.source["controller"]["model"])
    sc = base.with_overrides({"controller": ctl})
    cfg, plant = sc.controller, PinocchioModel(asset_path("arm6.urdf"))
    ctrl = Controller(cfg)
    masses = np.arange(6) * BODY_PARAMETERS
    a0 = cfg.initial_estimate()[masses]
    qn, dqn, ddqn = sc.trajectory.sample(np.arange(300) * 1e-3)
    q, dq = qn[0].copy(), np.zeros(6)
    lowest = np.inf
    for k in range(300):
        u = ctrl.step(q, qn[k], dqn[k], ddqn[k])
        lowest = min(lowest, float(np.min(cfg.estimate(ctrl.state)[masses] / a0)))
        for _ in range(4):
            dq = dq + 2.5e-4 * plant.forward_dynamics(q, dq, u)
            q = q + 2.5e-4 * dq
    assert lowest == 0.5  # reached (measured) and never crossed
    assert np.max(np.abs(q - qn[-1])) < 0.05
    before = cfg.estimate(ctrl.state)
    bad = q.copy()
    bad[2] = np.nan
    held = ctrl.step(bad, qn[-1], dqn[-1], ddqn[-1])
    assert ctrl.fault is not None and ctrl.fault.code == FAULT_NONFINITE_MEASUREMENT
    np.testing.assert_array_equal(held, u)
    np.testing.assert_array_equal(cfg.estimate(ctrl.state), before)


def test_table_form_equals_the_closed_form_arm_without_adaptation():
    """In the compiled loop on the closed-form benchmark arm: the table form with the
    approximate arm's URDF model and gamma = 0 computes the closed form's torques (both are
    H~ ddq_r + C~ dq_r - K_D s with the same gains; measured 4.7e-15 rad apart over 3 s)."""
    from rfpt.controllers import SlotineLiConfig
    from rfpt.robots import simulate_arm2
    from test_robots_models import EXACT_TO_APPROXIMATE

    approx = PinocchioModel(asset_path("arm2.urdf"), EXACT_TO_APPROXIMATE)
    closed = simulate_arm2(SlotineLiConfig.same_bandwidth(16.0, 0.0), 1.0)
    table = simulate_arm2(SlotineLiConfig.same_bandwidth(16.0, 0.0, model=approx), 1.0)
    assert np.max(np.abs(closed.q)) > 0.1
    assert np.max(np.abs(closed.q - table.q)) < 1e-12
