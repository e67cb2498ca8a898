"""The rigid-body table (rfpt.plants._rigid_body): RNEA, CRBA and forward dynamics against
Pinocchio on real arms, the friction terms against their definition, perturbations and their
errors, and the RK4 sub-step rule on the xArm7 (docs/robots.md, "The rigid-body table")."""

from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from rfpt._validate import ConfigError  # noqa: E402
from rfpt.plants._rigid_body import (  # noqa: E402
    JOINT_CONTINUOUS,
    RigidBodyModel,
    RigidBodyTable,
    coulomb_shape,
    forward_dynamics_batch,
    mass_matrix_batch,
    pinocchio_configuration,
    rnea_batch,
    table_from_pinocchio,
    work_size,
)
from rfpt.plants._rk4_stiffness import (  # noqa: E402
    RK4_REAL_AXIS_BOUND,
    rk4_stiffness,
    rk4_substeps_for_rate,
)
from rfpt.plants._urdf import example_robot_data_path, load_urdf  # noqa: E402
from rfpt.robots import (  # noqa: E402
    PinocchioModel,
    asset_path,
)

PINOCCHIO_RTOL = 1e-12
"""Table vs Pinocchio, relative to the largest entry of Pinocchio's vector (measured ~1e-14)."""
N_STATES = 1000
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", PANDA_FINGERS),
    "arm6": (None, ()),
}


def _urdf(name):
    rel, lock = ROBOTS[name]
    return (asset_path("arm6.urdf") if rel is None else example_robot_data_path(rel)), lock


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request):
    """(Pinocchio model with a random armature, its table without friction)."""
    path, lock = _urdf(request.param)
    model = load_urdf(path, lock=lock).pinocchio_model()
    model.armature[:] = np.random.default_rng(7).uniform(0.0, 0.2, model.nv)
    return request.param, model, table_from_pinocchio(model).without_friction()


def _states(n, k, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-math.pi, math.pi, (k, n)), rng.uniform(-3.0, 3.0, (k, n)),
            rng.uniform(-10.0, 10.0, (k, n)))


def _rel(a, b):
    """Per state: max |a - b| over the joints relative to max |b|; worst over the states."""
    return float(np.max(np.max(np.abs(a - b), axis=1) / np.max(np.abs(b), axis=1)))


def _pin(fn, model, qp, *rows):
    data = model.createData()
    return np.array([fn(model, data, qp[k], *(r[k] for r in rows)) for k in range(len(qp))])


def _check_against_pinocchio(model, table, k, seed):
    n = table.n_joints
    q, dq, ddq = _states(n, k, seed)
    qp = pinocchio_configuration(table, q)
    work = np.zeros(work_size(n))
    data = np.array(table.data)  # writable, as the loop's: one compiled signature
    tau = np.zeros((k, n))
    rnea_batch(data, q, dq, ddq, tau, work)
    assert _rel(tau, _pin(pin.rnea, model, qp, dq, ddq)) <= PINOCCHIO_RTOL
    torques = np.random.default_rng(seed + 1).uniform(-50.0, 50.0, (k, n))
    acc = np.zeros((k, n))
    forward_dynamics_batch(data, q, dq, torques, acc, work)
    assert _rel(acc, _pin(pin.aba, model, qp, dq, torques)) <= PINOCCHIO_RTOL
    hm = np.zeros((k, n, n))
    mass_matrix_batch(data, q, hm, work)
    ref = _pin(pin.crba, model, qp)
    ref = np.triu(ref) + np.transpose(np.triu(ref, 1), (0, 2, 1))
    assert _rel(hm.reshape(k, -1), ref.reshape(k, -1)) <= PINOCCHIO_RTOL


def test_rnea_aba_crba_equal_pinocchio_at_random_states(robot):
    name, model, table = robot
    assert table.n_joints == {"ur5": 6, "panda": 7, "arm6": 6}[name]
    assert np.all(table.armature > 0.0)  # Pinocchio adds the armature to RNEA and ABA too
    _check_against_pinocchio(model, table, N_STATES, seed=11)


def test_branched_tree_and_continuous_joints_equal_pinocchio():
    # the Panda with free fingers: two prismatic joints on one body (a branch), one of them
    # along an unaligned axis; the double pendulum's joints are continuous (nq = 2 in Pinocchio)
    full = load_urdf(example_robot_data_path("panda_description/urdf/panda.urdf"),
                     lock=["panda_finger_joint2"]).pinocchio_model()
    assert full.nv == 8
    both = pin.buildModelFromUrdf(str(example_robot_data_path(
        "panda_description/urdf/panda.urdf")))  # mimic not coupled: two independent fingers
    cont = load_urdf(example_robot_data_path(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf")).pinocchio_model()
    for model in (full, both, cont):
        table = table_from_pinocchio(model).without_friction()
        _check_against_pinocchio(model, table, 200, seed=5)
    assert list(table_from_pinocchio(cont).types) == [JOINT_CONTINUOUS] * 2
    assert list(table_from_pinocchio(both).parents[-2:]) == [6, 6]


def test_friction_terms_follow_their_definition():
    base = table_from_pinocchio(load_urdf(asset_path("arm6.urdf")).pinocchio_model())
    assert np.all(base.damping == 0.2)  # URDF <dynamics damping>
    n = base.n_joints
    damping = np.linspace(0.1, 0.6, n)
    coulomb = np.linspace(0.5, 1.5, n)
    v_c = np.array([0.0, 0.0, 0.01, 0.02, 0.05, 0.1])
    table = base.replace(damping=damping, coulomb=coulomb, coulomb_velocity=v_c)
    bare = RigidBodyModel(table.without_friction())
    full = RigidBodyModel(table)
    q, dq, ddq = _states(n, 300, seed=2)
    dq[:10] = 0.0  # sign(0) = 0
    dq[10:20] = 1e-3 * np.sign(dq[10:20])
    for k in range(len(q)):
        phi = np.array([coulomb_shape(v, c) for v, c in zip(dq[k], v_c, strict=True)])
        friction = damping * dq[k] + coulomb * phi
        diff = full.inverse_dynamics(q[k], dq[k], ddq[k]) - bare.inverse_dynamics(q[k], dq[k],
                                                                                   ddq[k])
        scale = np.max(np.abs(bare.inverse_dynamics(q[k], dq[k], ddq[k])))
        assert np.max(np.abs(diff - friction)) <= 1e-12 * scale
        # the forward dynamics solve the same equation, friction included
        tau = full.inverse_dynamics(q[k], dq[k], ddq[k])
        assert np.max(np.abs(full.forward_dynamics(q[k], dq[k], tau) - ddq[k])) \
            <= 1e-11 * np.max(np.abs(ddq[k]))
    # phi: a sign for v_c = 0 (0 at 0), else v / sqrt(v^2 + v_c^2): odd, below 1, 1/sqrt(2)
    # at v = v_c
    assert [coulomb_shape(v, 0.0) for v in (-2.0, 0.0, 3.0)] == [-1.0, 0.0, 1.0]
    assert coulomb_shape(0.01, 0.01) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-15)
    assert coulomb_shape(-0.3, 0.05) == -coulomb_shape(0.3, 0.05)
    assert 0.0 < coulomb_shape(1e6, 0.05) <= 1.0


def test_perturbations_match_the_urdf_perturbations_of_pinocchio_model():
    urdf = asset_path("arm6.urdf")
    perts = [
        {"link": "link3", "mass_scale": 1.3},
        {"link": "link2", "inertia_scale": 0.7},
        {"link": "link4", "com_shift": [0.01, -0.02, 0.005]},
        {"link": "link6", "payload": {"mass": 2.0, "com": [0.0, 0.0, 0.05],
                                      "inertia": [0.01, 0.01, 0.005]}},
        {"joint": "joint2", "damping": 1.5},
    ]
    ref = PinocchioModel(urdf, perts)
    got = RigidBodyModel(table_from_pinocchio(PinocchioModel(urdf).model).perturbed(perts))
    nominal = RigidBodyModel(table_from_pinocchio(PinocchioModel(urdf).model))
    q, dq, ddq = _states(6, 50, seed=4)
    worst = 0.0
    for k in range(50):
        want = ref.inverse_dynamics(q[k], dq[k], ddq[k])
        worst = max(worst, np.max(np.abs(got.inverse_dynamics(q[k], dq[k], ddq[k]) - want))
                    / np.max(np.abs(want)))
        # the perturbation moved the torques (the check can fail)
        assert np.max(np.abs(nominal.inverse_dynamics(q[k], dq[k], ddq[k]) - want)) > 1e-3
    assert worst <= PINOCCHIO_RTOL
    # a payload on a link fixed to a body (tool0 of the UR5) lands on that body
    ur5 = load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf")).table()
    heavy = ur5.perturbed([{"link": "tool0", "payload": {"mass": 1.0}}])
    assert heavy.masses[-1] == pytest.approx(ur5.masses[-1] + 1.0)
    assert np.all(heavy.masses[:-1] == ur5.masses[:-1])


@pytest.mark.parametrize("pert, message", [
    ({"link": "link3", "mass_scale": -1.0},
     "model.perturbations[0].mass_scale must be a finite number > 0, got -1.0"),
    ({"link": "gripper", "payload": {"mass": 1.0}},
     "model.perturbations[0].link must be a link moving with a joint (link1, "),
    ({"link": "link3", "inertia": [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
     "model.perturbations[0].inertia must be a change leaving the inertia of link 'link3' "
     "positive definite"),
    ({"link": "link3", "inertia": [0.1, 0.1, 0.5]},
     "model.perturbations[0].inertia must be a change leaving the inertia of link 'link3' "
     "positive definite (principal moments > 0, each <= the sum of the other two)"),
    ({"link": "link6", "payload": {"mass": 1.0, "inertia": [0.1, 0.1, 0.5]}},
     "model.perturbations[0].payload.inertia must be a physically consistent inertia"),
    ({"link": "link2", "mass_scal": 2.0},
     "model.perturbations[0].mass_scal must be one of link, joint, mass_scale"),
    ({"joint": "joint9", "damping": 1.0},
     "model.perturbations[0].joint must be a joint of the table (joint1, "),
    ({"joint": "joint1", "damping": -0.1},
     "model.perturbations[0].damping must be a finite number >= 0, got -0.1"),
])
def test_bad_perturbations_are_one_line_errors(pert, message):
    table = table_from_pinocchio(PinocchioModel(asset_path("arm6.urdf")).model)
    with pytest.raises(ConfigError) as err:
        table.perturbed([pert])
    text = str(err.value)
    assert "\n" not in text and text.startswith(message), text


def test_bad_tables_are_one_line_errors():
    table = table_from_pinocchio(PinocchioModel(asset_path("arm6.urdf")).model)
    for change, message in [
        ({"types": [0, 0, 7, 0, 0, 0]}, "table.type[2] must be one of 0 (revolute)"),
        ({"parents": [-1, 0, 1, 5, 3, 4]}, "table.parent[3] must be a joint before it"),
        ({"axes": np.tile([0.0, 0.0, 2.0], (6, 1))}, "table.axis[0] must be a unit vector"),
        ({"masses": [1.0, -2.0, 1.0, 1.0, 1.0, 1.0]}, "table.mass[1] must be a finite number"),
        ({"coulomb_velocity": -1.0}, "table.coulomb_velocity[0] must be a finite number >= 0"),
        ({"damping": [0.1, 0.1, 0.1, -0.5, 0.1, -1.0]},
         "table.damping[3] must be a finite number >= 0, got -0.5"),
        ({"rotations": np.stack([np.eye(3)] * 4 + [2.0 * np.eye(3), -np.eye(3)])},
         "table.rotation[4] must be a rotation matrix"),
        ({"rotations": np.stack([np.eye(3)] * 5 + [-np.eye(3)])},
         "table.rotation[5] must be a rotation matrix"),
        # each joint's checks in order, the joints in order: joint 1's inertia before joint
        # 3's mass; on one joint the axis before the inertia
        ({"inertias": np.stack([np.eye(3), np.diag([1.0, -1.0, 1.0])] + [np.eye(3)] * 4),
          "masses": [1.0, 1.0, 1.0, -1.0, 1.0, 1.0]},
         "table.inertia[1] must be a symmetric positive semi-definite 3 x 3 matrix"),
        ({"inertias": np.stack([np.eye(3)] * 2 + [np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0],
                                                            [0.0, 0.0, 1.0]])] * 4),
          "axes": np.array([[0.0, 0.0, 1.0]] * 5 + [[0.0, 0.0, 1.5]])},
         "table.inertia[2] must be a symmetric positive semi-definite 3 x 3 matrix"),
        ({"inertias": np.stack([np.eye(3)] * 5 + [-np.eye(3)]),
          "axes": np.array([[0.0, 0.0, 1.0]] * 5 + [[0.0, 0.0, 1.5]])},
         "table.axis[5] must be a unit vector"),
    ]:
        with pytest.raises(ConfigError) as err:
            table.replace(**change)
        assert "\n" not in str(err.value) and str(err.value).startswith(message), str(err.value)
    with pytest.raises(ConfigError, match=r"^model.urdf must be a robot of revolute, "
                       r"continuous and prismatic joints \(joint 'root_joint' is a "
                       r"JointModelFreeFlyer\)"):
        table_from_pinocchio(pin.buildModelFromUrdf(str(asset_path("arm6.urdf")),
                                                    pin.JointModelFreeFlyer()))


# ---- the RK4 sub-step rule on the xArm7 -------------------------------------------------


@pytest.fixture(scope="module")
def xarm7():
    return load_urdf(example_robot_data_path("xarm_description/urdf/xarm7.urdf")).table()


def test_xarm7_damping_needs_more_than_4_rk4_substeps(xarm7):
    stiff = rk4_stiffness(xarm7, 1e-3)
    # issue 23: joint 7's damping 2 N m s on ~1.3e-4 kg m^2 gives h max eig = 3.67 at 4
    # sub-steps per 1 ms, beyond RK4's 2.785
    assert 3.6 < stiff.h_rate_at(4) < 3.8
    assert not stiff.stable_at(4)
    assert stiff.n_sub == rk4_substeps_for_rate(stiff.rate, 1e-3) == 7
    assert stiff.h_rate <= 0.8 * RK4_REAL_AXIS_BOUND < stiff.h_rate_at(6)  # the fewest
    assert "7 RK4 sub-steps" in stiff.summary()


def _ctc_run(table: RigidBodyTable, n_sub: int, cycles: int, dt: float = 1e-3) -> np.ndarray:
    """Computed torque with the exact table model on the table plant (RK4, torque held over
    each control period): the positions of each cycle (inf from a non-finite state on)."""
    model = RigidBodyModel(table)
    n = table.n_joints
    q = np.full(n, 0.2)
    dq = np.zeros(n)
    h = dt / n_sub
    out = np.full((cycles, n), np.inf)
    for k in range(cycles):
        if not np.all(np.isfinite(q)) or np.max(np.abs(q)) > 1e3:
            break
        out[k] = q
        t = k * dt
        e = 0.2 + 0.3 * np.sin(2.0 * t) - q
        de = 0.6 * np.cos(2.0 * t) - dq
        tau = model.inverse_dynamics(q, dq, -1.2 * np.sin(2.0 * t) + 400.0 * e + 40.0 * de)

        def f(x, v, tau=tau):
            return v, model.forward_dynamics(x, v, tau)

        for _ in range(n_sub):
            k1 = f(q, dq)
            k2 = f(q + 0.5 * h * k1[0], dq + 0.5 * h * k1[1])
            k3 = f(q + 0.5 * h * k2[0], dq + 0.5 * h * k2[1])
            k4 = f(q + h * k3[0], dq + h * k3[1])
            q = q + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            dq = dq + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return out


def test_chosen_substeps_keep_a_ctc_run_stable_where_4_diverge(xarm7):
    plant = xarm7.replace(coulomb=0.0)  # damping only, as the Pinocchio plant of issue 23
    n_sub = rk4_stiffness(plant, 1e-3).n_sub
    with np.errstate(all="ignore"):
        bad = _ctc_run(plant, 4, 40)
    good = _ctc_run(plant, n_sub, 200)
    fine = _ctc_run(plant, 4 * n_sub, 200)
    # the reference stays within 0.2 +- 0.3 rad: 4 sub-steps leave it (tens of rad in 40
    # cycles), the chosen ones integrate the plant as 4 times as many do
    assert not np.max(np.abs(bad[-1])) < 10.0
    assert np.all(np.isfinite(good)) and np.max(np.abs(good)) < 0.6
    assert np.max(np.abs(good - fine)) < 1e-4
