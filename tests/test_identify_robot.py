"""Robot identification, the must-show: a UR5 (example-robot-data) simulated by MuJoCo with
joint friction (viscous damping) and armature, sensor noise 1e-4 rad, 1 kHz, 60 s of the
generated excitation, written as ROS 2 bags of JointState (sqlite3 and MCAP storage) and
identified by ``rfpt identify``: base parameters within 5 % where excited, held-out torque
NRMSE <= 5 %; RFPT and CTC with the identified model against a 30 %-perturbed one.
A log that leaves a joint still names the parameters it cannot identify (exit 2, nothing
written).

Fixture notes: MuJoCo cannot open the URDF's ``package://`` meshes, so the geometry is
stripped here (inertias and kinematics are untouched; the rbtable branch resolves meshes).
MuJoCo's dry friction (``frictionloss``) is a soft constraint solved with the joints coupled,
not the ``tanh`` Coulomb law of the model: with it (1.5/1.5/1.0/0.3/0.3/0.2 N m) the held-out
NRMSE was measured at 0.5-5.9 % and a transport delay of 1.2 ms appeared where there is none
(docs/logs.md); without it the fit is at 0.1-0.2 %.  So the must-show plant has viscous
friction and armature, and the Coulomb columns are identified as (near) zero.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from _logfiles import write_rosbag2  # noqa: E402
from rfpt.cli import main  # noqa: E402

ARMATURE = [0.4, 0.4, 0.3, 0.1, 0.1, 0.1]  # kg m^2
DAMPING = [2.0, 2.0, 1.5, 0.5, 0.5, 0.3]  # N m s/rad
FRICTION = [0.0] * 6  # N m (module docstring)
SIGMA = 1e-4  # rad
DURATION = 60.0
"""Length of the UR5 log [s], the must-show's.  A 20 s log was tried to save suite time: the
base parameters and the held-out NRMSE pass, but RFPT with its model then had 0.64 (not <= 1/2)
of the perturbed model's steady-state error (docs/logs.md), so the suite keeps 60 s."""


def _ur5_urdf(folder) -> str:
    import importlib.metadata as md

    from rfpt.identify._robot import _strip

    dist = md.distribution("example-robot-data")
    f = next(p for p in dist.files if str(p).endswith("ur_description/urdf/ur5_robot.urdf"))
    path = folder / "ur5.urdf"
    path.write_text(_strip(dist.locate_file(f).read_text()))
    return str(path)


def _plant(urdf):
    from rfpt.robots import MujocoPlant

    plant = MujocoPlant(urdf, dt=1e-3, n_sub=4, damping=DAMPING, frictionloss=FRICTION,
                        armature=ARMATURE)
    return plant


@pytest.fixture(scope="module")
def ur5_logs(tmp_path_factory):
    from rfpt.identify import excitation_trajectory
    from rfpt.robots import JointRFPTConfig, PinocchioModel, simulate_robot

    d = tmp_path_factory.mktemp("ur5")
    urdf = _ur5_urdf(d)
    traj, cond = excitation_trajectory(urdf, seed=0)
    ctc = JointRFPTConfig(n_joints=6, adaptive=False, model="external", lambda_=10.0,
                          variant="exact_delay")
    run = simulate_robot(ctc, _plant(urdf), model=PinocchioModel(urdf), trajectory=traj,
                         duration=DURATION, noise_sigma=SIGMA, seed=1)
    assert not run.diverged
    q = run.q + SIGMA * np.random.default_rng(2).standard_normal(run.q.shape)
    names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint"]
    t = 1.7e9 + run.t
    bags = {s: write_rosbag2(d / f"bag_{s}", t, names, q, run.tau, storage=s)
            for s in ("sqlite3", "mcap")}
    return {"urdf": urdf, "bags": bags, "cond": cond, "dir": d}


def _truth(urdf):
    from rfpt.identify import RobotRegressor

    reg = RobotRegressor(urdf)
    th = reg.prior()
    n = reg.n
    th[10 * n:11 * n], th[11 * n:12 * n], th[12 * n:13 * n] = ARMATURE, DAMPING, FRICTION
    return reg, th


@pytest.fixture(scope="module")
def identified(ur5_logs):
    out = {}
    for storage, bag in ur5_logs["bags"].items():
        o = ur5_logs["dir"] / f"id_{storage}"
        start = time.perf_counter()
        assert main(["identify", str(bag), "--model", "robot", "--urdf", ur5_logs["urdf"],
                     "--q", "/joint_states:position", "--u", "/joint_states:effort",
                     "--out", str(o)]) == 0
        out[storage] = (o, time.perf_counter() - start)
    return out


def test_base_parameters_within_5_percent_where_excited(ur5_logs, identified):
    from rfpt.identify import base_parameters

    reg, th = _truth(ur5_logs["urdf"])
    beta_true = base_parameters(reg).of(th)
    for storage, (o, seconds) in identified.items():
        doc = json.loads((o / "identification.json").read_text())
        base = doc["base_parameters"]
        est = np.array([v["value"] for v in base.values()])
        excited = np.array([v["excited"] for v in base.values()])
        rel = np.abs(est - beta_true) / np.maximum(np.abs(beta_true), 1e-300)
        print(f"{storage}: identify {seconds:.1f} s, {excited.sum()} of {len(base)} base "
              f"parameters excited, worst excited error {rel[excited].max():.2%}, "
              f"condition {doc['condition_number']:.3g}, NRMSE {doc['holdout']['nrmse']}")
        assert excited.sum() >= 15
        bad = [(n, f"{r:.2%}") for n, r, e in zip(base, rel, excited, strict=True)
               if e and not r <= 0.05]
        assert not bad, bad
        assert max(doc["holdout"]["nrmse"]) <= 0.05
        assert doc["noise"][0]["sigma"] == pytest.approx(SIGMA, rel=0.05)
        # the report lists which base parameters are excited, as identification.json does
        report = (o / "report.md").read_text()
        for name, v in base.items():
            assert f"| {name} | {v['value']:.6g} | {v['se']:.3g} | " \
                f"{'yes' if v['excited'] else 'no'} |" in report, name
        assert f"excited {int(excited.sum())} (standard error below 1 %" in report
    from rfpt.robots import load_robot_scenario

    sc = load_robot_scenario(identified["mcap"][0] / "identified.toml")
    # the identified robot scenario reads and builds (MuJoCo plant, Pinocchio model)
    assert sc.n_joints == 6 and sc.plant.n_joints == 6


def test_rfpt_and_ctc_with_the_identified_model(ur5_logs, identified):
    from rfpt.identify import IdentifiedRobotModel
    from rfpt.robots import CosineTrajectory, JointRFPTConfig, simulate_robot

    urdf = ur5_logs["urdf"]
    reg, th = _truth(urdf)
    n = reg.n
    doc = json.loads((identified["mcap"][0] / "identification.json").read_text())
    ident = IdentifiedRobotModel(reg, np.array([doc["physical_parameters"][k]
                                                for k in reg.names]))
    pert = th.copy()
    pert[:10 * n] *= 1.3  # every link 30 % heavier (inertia scaled with the mass)
    pert[10 * n:] *= 0.7  # armature and friction 30 % low
    perturbed = IdentifiedRobotModel(reg, pert)
    traj = CosineTrajectory(amplitude=tuple(np.radians([30, 25, 30, 30, 30, 30])),
                            frequency=0.5, offset=tuple(np.radians([0, -60, 60, -90, 0, 0])))
    err = {}
    for adaptive in (True, False):
        cfg = JointRFPTConfig(n_joints=6, adaptive=adaptive, model="external", lambda_=10.0,
                              variant="double_compartment_aligned", tau=1e-3, tau_acc=5e-3)
        for name, model in (("identified", ident), ("perturbed", perturbed)):
            run = simulate_robot(cfg, _plant(urdf), model=model, trajectory=traj,
                                 duration=6.0, noise_sigma=SIGMA, seed=3)
            assert not run.diverged
            err[("rfpt" if adaptive else "ctc", name)] = float(
                np.max(run.steady_state_max_error))
    print("steady-state max error [rad]:", err)
    assert err[("rfpt", "identified")] <= 0.5 * err[("rfpt", "perturbed")]
    assert err[("ctc", "identified")] <= err[("ctc", "perturbed")] / 3.0


def test_excitation_trajectory_within_limits(tmp_path, capsys):
    import pandas as pd

    from rfpt.identify import RobotRegressor
    from rfpt.robots import asset_path

    urdf = str(asset_path("arm6.urdf"))
    assert main(["identify", "--model", "robot", "--excitation", "--urdf", urdf, "--duration",
                 "10", "--out", str(tmp_path / "exc")]) == 0
    df = pd.read_csv(tmp_path / "exc" / "excitation.csv")
    reg = RobotRegressor(urdf)
    q = df[[f"q[{j}]" for j in range(reg.n)]].to_numpy()
    dq = df[[f"dq[{j}]" for j in range(reg.n)]].to_numpy()
    lo, hi = np.array(reg.model.lowerPositionLimit), np.array(reg.model.upperPositionLimit)
    assert np.all(q >= lo) and np.all(q <= hi)
    assert np.all(np.abs(dq) <= np.array(reg.model.velocityLimit) + 1e-9)
    cond = json.loads((tmp_path / "exc" / "excitation.json").read_text())["condition_number"]
    assert np.isfinite(cond) and "condition number" in capsys.readouterr().out


def test_a_joint_the_log_leaves_still_is_named_exit_2(tmp_path, capsys):
    """A rank-deficient regressor: joint 2 of the two-link arm never moves, so its armature
    and friction (and what only it excites) cannot be identified; the torques are the URDF's
    inverse dynamics (Pinocchio's RNEA) with viscous friction."""
    import pandas as pd
    import pinocchio as pin

    from rfpt.robots import asset_path

    urdf = str(asset_path("arm2.urdf"))
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    t = np.arange(4000) * 1e-3
    w = 2 * np.pi * np.array([0.7, 1.9])
    a = np.array([0.5, 0.2])
    q1 = np.sin(np.outer(t, w)) @ a
    dq1 = np.cos(np.outer(t, w)) @ (a * w)
    ddq1 = -np.sin(np.outer(t, w)) @ (a * w * w)
    q = np.column_stack([q1, np.full(t.size, 0.3)])
    dq = np.column_stack([dq1, np.zeros(t.size)])
    ddq = np.column_stack([ddq1, np.zeros(t.size)])
    tau = np.array([pin.rnea(model, data, q[k], dq[k], ddq[k]) for k in range(t.size)])
    tau += 0.5 * dq
    pd.DataFrame({"t": t, "q[0]": q[:, 0], "q[1]": q[:, 1], "tau[0]": tau[:, 0],
                  "tau[1]": tau[:, 1]}).to_csv(tmp_path / "still.csv", index=False)
    out = tmp_path / "out"
    assert main(["identify", str(tmp_path / "still.csv"), "--model", "robot", "--urdf", urdf,
                 "--q", "q", "--u", "tau", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("rfpt: error: "), err
    assert "does not excite the robot's base parameter(s) " in err
    for name in ("joint2.armature", "joint2.viscous", "joint2.coulomb"):
        assert name in err, (name, err)
    assert "joint1.viscous" not in err.split("parameter(s)")[1].split("(their")[0]
    assert not out.exists()
