"""URDF loading for real arms (rfpt.plants._urdf): meshes resolved for MuJoCo, joints locked by
name in Pinocchio and MuJoCo alike, continuous joints, friction in both plants, and the
one-line errors (docs/robots.md, "Real URDFs")."""

from __future__ import annotations

import shutil
import warnings

import numpy as np
import pytest

pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from rfpt._validate import ConfigError  # noqa: E402
from rfpt.plants._rigid_body import RigidBodyModel  # noqa: E402
from rfpt.plants._urdf import (  # noqa: E402
    UrdfNote,
    example_robot_data_path,
    load_urdf,
    package_folders,
)
from rfpt.robots import (  # noqa: E402
    MujocoPlant,
    asset_path,
)

UR5 = "ur_description/urdf/ur5_robot.urdf"
PANDA = "panda_description/urdf/panda.urdf"
PENDULUM = "double_pendulum_description/urdf/double_pendulum_continuous.urdf"
MUJOCO_RTOL = 1e-10
"""MuJoCo vs the table with no contacts, limits or friction loss: the same rigid-body model
(measured ~1e-14)."""


def _mujoco_matches_table(robot, n_states=30, seed=1):
    table = robot.table().replace(coulomb=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfNote)
        mj = robot.mujoco_model()
    mj.dof_frictionloss[:] = 0.0
    mj.jnt_limited[:] = 0  # the table has no position limits (a note says so)
    data = mujoco.MjData(mj)
    model = RigidBodyModel(table)
    rng = np.random.default_rng(seed)
    n = table.n_joints
    assert mj.nv == n
    worst = 0.0
    for _ in range(n_states):
        q, dq, tau = (rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n),
                      rng.uniform(-5.0, 5.0, n))
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q, dq, tau
        mujoco.mj_forward(mj, data)
        a = model.forward_dynamics(q, dq, tau)
        worst = max(worst, float(np.max(np.abs(a - data.qacc)) / np.max(np.abs(a))))
    return worst


def test_ur5_with_package_meshes_loads_in_mujoco_and_matches_the_table():
    path = example_robot_data_path(UR5)
    with pytest.raises(ValueError, match="package:/example-robot-data"):  # MuJoCo alone
        mujoco.MjModel.from_xml_path(str(path))
    robot = load_urdf(path)
    assert robot.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                 "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    assert any(n.startswith("MuJoCo enforces the position limits of shoulder_pan_joint")
               for n in robot.notes)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no friction in this URDF: nothing to warn
        mj = robot.mujoco_model()
    assert mj.nmesh > 0 and np.all(mj.geom_contype == 0)  # collision meshes, contacts off
    assert _mujoco_matches_table(robot) <= MUJOCO_RTOL


def test_panda_fingers_locked_in_both_models():
    path = example_robot_data_path(PANDA)
    with pytest.raises(ConfigError, match=r"^model.lock must be a list naming the mimic joint "
                       r"'panda_finger_joint2' \(it follows 'panda_finger_joint1'"):
        load_urdf(path)
    lock = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03, "panda_joint7": 0.5}
    robot = load_urdf(path, lock=lock)
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 7))
    assert robot.pinocchio_model().nv == 6
    assert _mujoco_matches_table(robot) <= MUJOCO_RTOL
    # the lock positions matter: the fingers at 0 give another body 7
    other = load_urdf(path, lock=["panda_finger_joint1", "panda_finger_joint2"]).table()
    assert other.n_joints == 7
    assert not np.allclose(load_urdf(path, lock={**lock, "panda_joint7": 0.0}).table().data,
                           robot.table().data)


def test_so100_gripper_joint_named_like_its_link_locks_in_both_models():
    # the SO-100's joint 'gripper' moves the link 'jaw' and shares its name with the link
    # 'gripper': Pinocchio's reduced model refuses the name unless the loader renames it
    path = example_robot_data_path("so_arm_description/urdf/so100.urdf")
    robot = load_urdf(path, lock={"gripper": 0.3})
    assert robot.joint_names == ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex",
                                 "wrist_roll")
    assert robot.pinocchio_model().nv == 5
    assert _mujoco_matches_table(robot) <= MUJOCO_RTOL
    open_jaw = load_urdf(path, lock={"gripper": 0.0}).table()
    assert not np.allclose(open_jaw.data, robot.table().data)  # the jaw's position counts


def test_continuous_joints_are_angles_in_every_model():
    robot = load_urdf(example_robot_data_path(PENDULUM))
    assert robot.pinocchio_model().nq == 4 and robot.table().n_joints == 2
    assert _mujoco_matches_table(robot) <= MUJOCO_RTOL


def test_friction_apply_or_drop_in_both_models():
    path = example_robot_data_path("xarm_description/urdf/xarm7.urdf")
    applied = load_urdf(path)
    assert np.all(applied.table().coulomb == 1.0)
    assert any("is MuJoCo's frictionloss" in n for n in applied.notes)
    with pytest.warns(UrdfNote, match="frictionloss"):
        assert np.all(applied.mujoco_model().dof_frictionloss == 1.0)
    dropped = load_urdf(path, friction="drop")
    assert np.all(dropped.table().coulomb == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfNote)
        mj = dropped.mujoco_model()
    assert np.all(mj.dof_frictionloss == 0.0)
    # damping is the same viscous friction everywhere
    assert np.array_equal(mj.dof_damping, dropped.table().damping)
    assert np.array_equal(mj.dof_damping, [10.0, 10.0, 5.0, 5.0, 5.0, 2.0, 2.0])


def _copy_robot(tmp_path, mesh_uri):
    """arm6 with one collision mesh at ``mesh_uri`` (an STL of example-robot-data)."""
    text = asset_path("arm6.urdf").read_text()
    geom = (f'<collision><geometry><mesh filename="{mesh_uri}"/></geometry></collision>'
            "</link>")
    text = text.replace("</link>", geom, 1)
    out = tmp_path / "robot" / "urdf" / "arm6_mesh.urdf"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out


def test_mesh_paths_resolve_through_every_source(tmp_path, monkeypatch):
    stl = example_robot_data_path("ur_description/meshes/ur5/collision/base.stl")
    pkg = tmp_path / "ws" / "my_robot"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package><name>my_robot</name></package>")
    shutil.copy(stl, pkg / "meshes" / "base.stl")
    other = tmp_path / "elsewhere"
    other.mkdir()
    shutil.copy(stl, other / "base.stl")
    # ROS_PACKAGE_PATH (a folder of packages), an explicit map, a relative path
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    assert package_folders()["my_robot"] == pkg
    for uri, packages in (("package://my_robot/meshes/base.stl", None),
                          ("package://mine/base.stl", {"mine": other}),
                          ("../meshes/base.stl", None)):
        path = _copy_robot(tmp_path, uri)
        if uri.startswith(".."):
            (tmp_path / "robot" / "meshes").mkdir(exist_ok=True)
            shutil.copy(stl, tmp_path / "robot" / "meshes" / "base.stl")
        robot = load_urdf(path, packages=packages)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UrdfNote)
            assert robot.mujoco_model().nmesh == 1
    # a mesh that does not resolve: one line naming the link and the URI
    path = _copy_robot(tmp_path, "package://nowhere/base.stl")
    with pytest.raises(ConfigError) as err:
        load_urdf(path)
    text = str(err.value)
    assert "\n" not in text and text.startswith("model.meshes must be resolvable mesh paths "
                                                "(link 'link1': package 'nowhere' is")
    assert text.endswith("got 'package://nowhere/base.stl'")
    # or the meshes dropped, with a note
    robot = load_urdf(path, meshes="drop")
    assert any(n.startswith("dropped 1 mesh geometries") for n in robot.notes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfNote)
        assert robot.mujoco_model().nmesh == 0


@pytest.mark.parametrize("kwargs, message", [
    ({"lock": ["panda_finger_joint1", "gripper"]}, "model.lock must be a moving joint of the "
     "URDF (panda_joint1, "),
    ({"lock": ["panda_finger_joint1", "panda_hand_joint"]}, "model.lock must be a moving joint"),
    ({"lock": {"panda_finger_joint1": 0.5, "panda_finger_joint2": 0.0}},
     "model.lock.panda_finger_joint1 must be within the joint's limits [0, 0.04], got 0.5"),
    ({"lock": "panda_finger_joint1"}, "model.lock must be a list of joint names"),
    ({"meshes": "keep"}, "model.meshes must be one of 'drop', 'resolve'"),
    ({"friction": "off"}, "model.friction must be one of 'apply', 'drop'"),
])
def test_bad_urdf_options_are_one_line_errors(kwargs, message):
    with pytest.raises(ConfigError) as err:
        load_urdf(example_robot_data_path(PANDA), **kwargs)
    assert "\n" not in str(err.value) and str(err.value).startswith(message), str(err.value)


def test_mujoco_plant_loads_a_urdf_with_package_meshes_and_locked_joints():
    path = example_robot_data_path(PANDA)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UrdfNote)
        plant = MujocoPlant(path, lock=["panda_finger_joint1", "panda_finger_joint2"])
    assert plant.n_joints == 7
    plant.reset(np.full(7, 0.1))
    plant.step(np.zeros(7))
    assert np.all(np.isfinite(plant.q))


def test_pinocchio_model_takes_continuous_joints_and_locks():
    from rfpt.robots import PinocchioModel

    pend = PinocchioModel(example_robot_data_path(PENDULUM))
    table = RigidBodyModel(load_urdf(example_robot_data_path(PENDULUM)).table())
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, dq, ddq = rng.uniform(-4.0, 4.0, (3, 2))
        want = table.inverse_dynamics(q, dq, ddq)  # viscous damping in both
        assert np.max(np.abs(pend.inverse_dynamics(q, dq, ddq) - want)) \
            <= 1e-12 * np.max(np.abs(want))
        assert np.allclose(pend.forward_dynamics(q, dq, want), ddq, rtol=1e-11, atol=1e-11)
    panda = PinocchioModel(example_robot_data_path(PANDA),
                           lock=["panda_finger_joint1", "panda_finger_joint2"])
    assert panda.n_joints == 7 and panda.joint_names[-1] == "panda_joint7"
