"""The ``[trajectory]`` reader (rfpt.trajectories.trajectory_from_table) and the limits check:
every kind from a table, bad input as one line naming the field and the value, a reference
beyond a joint limit as one line naming joint, time and limit."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rfpt._validate import FieldError
from rfpt.trajectories import (
    Cosine,
    Sine,
    TrajectoryLimitError,
    Waypoints,
    check_limits,
    trajectory_from_table,
)

ROOT = Path(__file__).resolve().parents[1]
W = {"kind": "waypoints", "waypoints": [[0.0, 0.0], [1.0, 0.5], [0.2, 0.3]],
     "max_velocity": 1.0, "max_acceleration": 2.0, "max_jerk": 10.0}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    t = np.arange(200) * 0.01
    np.savetxt(d / "ok.csv", np.c_[t, np.sin(t), np.cos(t)], delimiter=",",
               header="t,q1,q2", comments="")
    np.savetxt(d / "one.csv", t[:, None], delimiter=",", header="t", comments="")
    np.savetxt(d / "noheader.csv", np.c_[t, t], delimiter=",")
    np.savez(d / "ok.npz", t=t, q=np.sin(t))
    back = t.copy()
    back[6] = back[5]
    np.savetxt(d / "back.csv", np.c_[back, t], delimiter=",", header="t,q", comments="")
    np.savez(d / "nan.npz", t=t, q=np.where(t > 0.5, np.nan, t))
    (d / "ref.py").write_text("import numpy as np\n\ndef ref(t):\n"
                              "    return np.array([t]), np.array([1.0]), np.array([0.0])\n")
    return d


def test_every_kind_reads_from_a_table(files):
    read = {
        "sine": {"kind": "sine", "amplitude": 1.5, "omega": 10.0},
        "smooth_sine": {"kind": "smooth_sine", "amplitude": [1.0, 2.0], "omega": 3.0,
                        "ramp_time": 0.5},
        "cosine": {"kind": "cosine", "amplitude": [30.0, 45.0], "frequency": 1.0},
        "waypoints": W | {"mode": "pass", "times": [0.0, 1.0, 5.0]},
        "spline": {"kind": "spline", "times": [0, 1, 2, 3], "positions": [[0], [1], [0], [1]]},
        "samples": {"kind": "samples", "file": "ok.csv", "columns": ["q2"], "lam": 1e-6},
        "python": {"kind": "python", "function": "ref.py:ref", "duration": 2.0},
    }
    joints = {"sine": 1, "smooth_sine": 2, "cosine": 2, "waypoints": 2, "spline": 1,
              "samples": 1, "python": 1}
    for kind, table in read.items():
        traj = trajectory_from_table(table, base_dir=files)
        assert traj.kind == kind and traj.n_joints == joints[kind]
        q, dq, ddq = traj.sample(np.linspace(0.0, 1.0, 5))
        assert q.shape == (5, joints[kind]) and np.isfinite(q).all()
    s = trajectory_from_table(read["samples"], base_dir=files)
    assert abs(s.sample([0.5])[0][0, 0] - math.cos(0.5)) < 1e-3  # the chosen column


def test_the_cosine_table_reads_like_todays_robot_scenarios():
    """Same keys and units (degrees, Hz) as the shipped robot scenarios: the samples of the
    closed form q_N = offset + A (1 - cos 2 pi f t) in radians, through the scenario reader
    and through trajectory_from_table alike."""
    from rfpt.experiments import SCENARIO_DIR, load_scenario
    from rfpt.robots import CosineTrajectory

    path = SCENARIO_DIR / "arm6_mujoco_pinocchio.toml"
    table = tomllib.loads(path.read_text())["trajectory"]
    t = np.arange(3000) * 1e-3
    closed = CosineTrajectory(tuple(np.deg2rad(table["amplitude"])), table["frequency"],
                              tuple(np.deg2rad(table["offset"]))).sample(t)
    read = load_scenario(path).trajectory.sample(t)
    direct = trajectory_from_table(table, n_joints=6).sample(t)
    for a, b, c in zip(closed, read, direct, strict=True):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
        assert np.array_equal(b, c)


def test_the_sine_table_reads_like_todays_siso_scenarios():
    from rfpt.experiments import load_scenario
    from rfpt.sim._trajectory import nominal

    sc = load_scenario("vdp_gentle_start")
    old = sc.trajectory
    table = {"kind": old.kind, "amplitude": old.amplitude, "omega": old.omega,
             "phase": old.phase, "offset": old.offset, "ramp_time": old.ramp_time}
    t = np.linspace(0.0, 3.0, 3001)
    q, dq, ddq = trajectory_from_table(table).sample(t)
    assert np.array_equal(np.stack([q[:, 0], dq[:, 0], ddq[:, 0]], axis=1),
                          np.array([nominal(old.pack(), x) for x in t]))


BAD = [
    (W | {"waypoints": [[0.0, 0.0], [1.0, 0.5], [0.2, math.nan]]},
     "trajectory.waypoints[2][1]: must be a finite number, got nan"),
    (W | {"waypoints": [[0.0, 0.0], [1.0]]},
     "trajectory.waypoints[1]: must be a list of 2 numbers (one per joint, as "
     "trajectory.waypoints[0]), got [1.0]"),
    (W | {"waypoints": [[0.0, 0.0]]},
     "trajectory.waypoints: must be a list of at least 2 waypoints (each a list of numbers, "
     "one per joint), got [[0.0, 0.0]]"),
    (W | {"times": [0.0, 2.0, 2.0]},
     "trajectory.times[2]: must be a finite number > 2 [s], got 2.0"),
    (W | {"max_velocity": [1.0, 0.0]},
     "trajectory.max_velocity[1]: must be a finite number > 0, got 0.0"),
    (W | {"max_jerk": -5.0}, "trajectory.max_jerk: must be a finite number > 0, got -5.0"),
    (W | {"max_acceleration": [1.0, 2.0, 3.0]},
     "trajectory.max_acceleration: must be a number or 2 numbers (one per joint), got "
     "[1.0, 2.0, 3.0]"),
    (W | {"mode": "fly"}, "trajectory.mode: must be one of 'pass', 'stop', got 'fly'"),
    ({"kind": "path", "waypoints": [[0.0], [1.0]], "max_velocity": 1.0,
      "max_acceleration": -1.0},
     "trajectory.max_acceleration: must be a finite number > 0, got -1.0"),
    ({"kind": "path", "waypoints": [[0.0], [1.0], [1.0]], "max_velocity": 1.0,
      "max_acceleration": 1.0},
     "trajectory.waypoints[2]: must be a point other than waypoint 1, got [1.0]"),
    ({"kind": "path", "waypoints": [[0.0], [1.0]], "max_velocity": 1.0,
      "max_acceleration": 1.0, "max_torque": 2.0},
     "trajectory.max_torque: must be given with the robot's inverse dynamics "
     "(inverse_dynamics(q, dq, ddq) -> tau), got [2.0]"),
    ({"kind": "spline", "times": [0.0, 1.0, 2.0], "positions": [[0.0], [1.0], [0.0]]},
     "trajectory.positions: must be at least 4 points (the order of a degree-3 spline), "
     "got 3"),
    ({"kind": "spline", "times": [0.0, 1.0], "positions": [[0.0], [1.0]], "degree": 5},
     "trajectory.positions: must be at least 6 points (the order of a degree-5 spline), "
     "got 2"),
    ({"kind": "spline", "times": [0.0, 1.0, 0.5, 2.0], "positions": [[0], [1], [0], [1]]},
     "trajectory.times[2]: must be a finite number > 1 [s], got 0.5"),
    ({"kind": "spline", "times": [0, 1, 2, 3], "positions": [[0], [1], [0], [1]],
      "degree": 2}, "trajectory.degree: must be one of 1, 3, 5, got 2"),
    ({"kind": "samples", "file": "missing.csv"},
     "trajectory.file: must be an existing file, got '{d}/missing.csv'"),
    ({"kind": "samples", "file": "one.csv"},
     "trajectory.file: must be a CSV file with a time column and at least one position column "
     "(1 column: t), got '{d}/one.csv'"),
    ({"kind": "samples", "file": "noheader.csv"},
     "trajectory.file: must be a CSV file whose first row names the columns (t, q1, ...), "
     "got '{d}/noheader.csv'"),
    ({"kind": "samples", "file": "ok.csv", "columns": ["q3"]},
     "trajectory.columns[0]: must be a column of ok.csv (t, q1, q2), got 'q3'"),
    ({"kind": "samples", "file": "ok.npz", "time_column": "time"},
     "trajectory.time_column: must be a column of ok.npz (q, t), got 'time'"),
    ({"kind": "samples", "file": "back.csv"},
     "trajectory.file: must be a file of finite, strictly increasing times (line 8: 0.05 after "
     "0.05), got '{d}/back.csv'"),
    ({"kind": "samples", "file": "nan.npz"},
     "trajectory.file: must be a file of finite positions (row 51, position column 0: nan), "
     "got '{d}/nan.npz'"),
    ({"kind": "samples", "file": "ok.csv", "lam": 1.0, "cutoff": 2.0},
     "trajectory.cutoff: must be left out when lam is given (one smoothing rule), got 2.0"),
    ({"kind": "samples", "file": "ok.txt"},
     "trajectory.file: must be a .csv or .npz file, got '{d}/ok.txt'"),
    ({"kind": "python", "function": "ref.py:nothing"},
     "trajectory.function: must be a name defined in '{d}/ref.py', got '{d}/ref.py:nothing'"),
    ({"kind": "sine", "amplitude": 1.0}, "trajectory.omega: missing (required for kind 'sine')"),
    ({"kind": "sine", "amplitude": 1.0, "omega": 1.0, "frequency": 2.0},
     "trajectory.frequency: unknown key for kind 'sine' (value 2.0)"),
    ({"amplitude": 1.0}, "trajectory.kind: missing (one of sine, smooth_sine, cosine, "
     "waypoints, path, spline, samples, python)"),
    ({"kind": "cosine", "amplitude": [30.0, "x"]},
     "trajectory.amplitude[1]: must be a finite number, got 'x'"),
]


@pytest.mark.parametrize("table, message", BAD, ids=[m.split(":")[0] + f"-{i}"
                                                     for i, (_, m) in enumerate(BAD)])
def test_bad_input_is_one_line_naming_the_field_and_the_value(files, table, message):
    with pytest.raises(FieldError) as err:
        trajectory_from_table(table, base_dir=files)
    text = str(err.value)
    assert text == message.format(d=files)
    assert "\n" not in text


def test_a_joint_count_other_than_the_plants_names_both():
    with pytest.raises(FieldError, match=r"^trajectory: must have 6 joints \(the plant's\), "
                                         r"got 2$"):
        trajectory_from_table(W, n_joints=6)


def test_a_reference_beyond_a_limit_names_joint_time_and_limit():
    traj = Waypoints([[0.0, 0.0], [1.0, 0.5], [2.0, 2.0]], 1.0, 2.0, 10.0)
    check_limits(traj, [-1.0, -1.0], [2.0, 2.0], 1.0)  # inside: no error
    check_limits(traj, -math.inf, math.inf, math.inf)
    with pytest.raises(TrajectoryLimitError) as err:
        check_limits(traj, -1.0, [2.5, 1.9], 10.0, joint_names=["shoulder", "elbow"])
    e = err.value
    assert (e.joint, e.limit, e.bound) == (1, "upper", 1.9)
    assert str(e) == (f"trajectory: joint 'elbow' (index 1) reaches position {e.value:.6g} at "
                      f"t = {e.time:.6g} s, above its upper limit 1.9")
    q = traj.sample([e.time])[0][0, 1]
    assert q > 1.9 and traj.sample([e.time - 2e-3])[0][0, 1] <= 1.9 + 1e-9  # the first time
    with pytest.raises(TrajectoryLimitError, match=r"^trajectory: joint index 0 reaches "
                                                   r"velocity 0\.8\d* at t = 0\.\d+ s, beyond "
                                                   r"its velocity limit 0\.8$"):
        check_limits(traj, -10.0, 10.0, [0.8, 5.0])
    with pytest.raises(TrajectoryLimitError, match="below its lower limit -0.5"):
        check_limits(Sine(1.0, 2.0), -0.5, 1.0, 5.0, duration=3.0)
    with pytest.raises(FieldError, match=r"^duration: must be given for a trajectory without "
                                         r"end \(cosine\), got None$"):
        check_limits(Cosine([0.1]), -1.0, 1.0, 1.0)
    with pytest.raises(FieldError, match=r"^upper\[0\]: must be a number >= lower\[0\]"):
        check_limits(traj, [1.0, 0.0], [0.0, 1.0], 1.0)
