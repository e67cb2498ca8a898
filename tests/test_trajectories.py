"""Trajectories for 1..n joints (rfpt.trajectories): the compiled evaluator against today's
one-axis sine and robot cosine (bit for bit) and against scipy's PPoly, ruckig waypoints
reconstructed exactly and within their limits, toppra paths within velocity, acceleration and
(Pinocchio arm6) torque limits, splines and smoothed samples."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline, CubicSpline, PPoly, make_interp_spline

from rfpt.trajectories import (
    Cosine,
    JointPath,
    PiecewisePolynomial,
    PythonReference,
    Samples,
    Sine,
    Spline,
    Waypoints,
    reference_at,
    reference_scalar,
)
from rfpt.trajectories._packed import COSINE, HEADER, KIND_CODES, PPOLY, SINE

ROOT = Path(__file__).resolve().parents[1]
ARM6 = ROOT / "src" / "rfpt" / "plants" / "robots" / "arm6.urdf"
POINTS6 = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.5, -0.4, 0.8, 0.3, -0.6, 0.2],
           [1.0, 0.2, -0.3, -0.5, 0.4, 0.9], [0.2, 0.6, 0.1, 0.2, 0.0, -0.3]]
V6 = np.array([1.5, 1.5, 1.8, 2.0, 2.0, 2.5])
A6 = np.array([3.0, 3.0, 4.0, 5.0, 5.0, 6.0])
J6 = np.array([20.0, 20.0, 30.0, 40.0, 40.0, 50.0])


def test_the_package_imports_nothing_above_it():
    """It sits below the controllers, plants' loops and robots: no import of them."""
    banned = ("sim", "controllers", "robots")
    for f in (ROOT / "src" / "rfpt" / "trajectories").glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                mod = ("." * node.level) + (node.module or "")
                parts = mod.lstrip(".").split(".")
                top = parts[1] if mod.startswith("rfpt.") else parts[0]
                assert not (node.level >= 2 or mod.startswith("rfpt.")) or top not in banned, \
                    f"{f.name} imports {mod}"
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[:2] in (["rfpt", b] for b in banned)
                               for a in node.names), f.name


def test_the_documented_packed_layout_is_the_declared_one():
    doc = (ROOT / "docs" / "trajectories.md").read_text()
    assert HEADER.fields == ["kind", "n_joints"] and PPOLY.start == HEADER.end == 2
    codes = ", ".join(f"{c} `{k}`" for k, c in KIND_CODES.items())
    row = codes.replace("`ppoly`", "`ppoly` (`waypoints`, `path`, `spline`, `samples`)")
    assert f"| 0 | `kind` | {row} |" in doc
    assert f"`sine`, `smooth_sine`: {HEADER.end} + {SINE.size} j" in doc
    assert ", ".join(f"`{f}`" for f in SINE.fields) in doc
    assert f"`cosine`: {HEADER.end} + {COSINE.size} j" in doc
    assert f"`ppoly`: {PPOLY.end} … {PPOLY.end} + m | breakpoints" in doc
    assert f"`ppoly`: {PPOLY.end + 1} + m + (i n + j) k" in doc


@pytest.mark.parametrize("kind", ["sine", "smooth_sine"])
def test_one_joint_sine_is_bit_identical_to_the_siso_nominal(kind):
    from rfpt import Trajectory
    from rfpt.sim._trajectory import nominal

    old = Trajectory(kind=kind, amplitude=1.3, omega=7.0, phase=0.3, offset=0.1, ramp_time=0.7)
    new = Sine(1.3, 7.0, 0.3, 0.1, smooth=kind == "smooth_sine", ramp_time=0.7)
    t = np.concatenate([np.linspace(-1.0, 25.0, 20001), np.arange(5000) * 1e-3])
    expected = np.array([nominal(old.pack(), x) for x in t])
    q, dq, ddq = new.sample(t)
    assert np.array_equal(np.stack([q[:, 0], dq[:, 0], ddq[:, 0]], axis=1), expected)
    p = new.pack()
    assert np.array_equal(np.array([reference_scalar(p, x) for x in t]), expected)
    assert p.size == HEADER.size + SINE.size


def test_n_joint_sine_is_the_one_joint_sine_per_joint():
    multi = Sine([1.0, 0.5], [3.0, 4.0], [0.0, 0.2], [0.1, -0.1], smooth=True, ramp_time=[1, 2])
    t = np.linspace(0.0, 3.0, 301)
    got = multi.sample(t)
    for j, (a, w, ph, off, rt) in enumerate([(1.0, 3.0, 0.0, 0.1, 1), (0.5, 4.0, 0.2, -0.1, 2)]):
        one = Sine(a, w, ph, off, smooth=True, ramp_time=rt).sample(t)
        for g, o in zip(got, one, strict=True):
            assert np.array_equal(g[:, j], o[:, 0])


def test_cosine_is_bit_identical_to_the_robot_cosine():
    """Bit for bit where numpy's vectorized sin/cos are the C library's (CPUs without AVX-512;
    with it numpy has its own SIMD sin/cos, which may differ in the last bit)."""
    from rfpt.robots import CosineTrajectory

    t = np.arange(20000) * 1e-3
    for args in (((0.3, 0.5, -0.2), 0.7, (0.1, 0.0, 0.2)), ((math.radians(30.0),
                                                            math.radians(45.0)), 1.0, None)):
        wt = 2.0 * math.pi * args[1] * t
        libm = np.array_equal(np.cos(wt), [math.cos(x) for x in wt]) and np.array_equal(
            np.sin(wt), [math.sin(x) for x in wt])
        old = CosineTrajectory(*args).sample(t)
        new = Cosine(list(args[0]), args[1], None if args[2] is None else list(args[2]))
        for a, b in zip(old, new.sample(t), strict=True):
            assert np.array_equal(a, b) if libm else np.allclose(a, b, rtol=1e-15, atol=1e-15)


@pytest.fixture(scope="module")
def random_ppolys():
    rng = np.random.default_rng(7)
    out = []
    for k, n in ((1, 1), (2, 3), (4, 2), (6, 1), (7, 6)):
        x = np.concatenate([[0.3], 0.3 + np.cumsum(rng.uniform(0.01, 0.5, 40))])
        out.append(PPoly(rng.normal(size=(k, x.size - 1, n)), x))
    return out


def test_the_evaluator_equals_scipys_ppoly(random_ppolys):
    rng = np.random.default_rng(3)
    for pp in random_ppolys:
        traj = PiecewisePolynomial(pp.x, pp.c)
        t = np.sort(rng.uniform(pp.x[0], pp.x[-1], 5000))
        t = np.concatenate([t, pp.x[:-1]])  # every breakpoint: the piece starting there
        q, dq, ddq = traj.sample(t)
        for d, got in enumerate((q, dq, ddq)):
            want = pp(t, d)
            scale = max(1.0, float(np.max(np.abs(want))))
            assert np.max(np.abs(got - want)) <= 1e-12 * scale, (pp.c.shape, d)
        one = PiecewisePolynomial(pp.x, pp.c[:, :, :1])
        assert np.array_equal(np.array([reference_scalar(one.pack(), x) for x in t[:200]]),
                              np.stack([a[:200, 0] for a in one.sample(t[:200])], axis=1))


def test_beyond_the_ends_the_positions_are_held_at_rest(random_ppolys):
    pp = random_ppolys[2]
    traj = PiecewisePolynomial(pp.x, pp.c)
    q, dq, ddq = traj.sample([pp.x[0] - 1.0, pp.x[-1], pp.x[-1] + 5.0])
    assert np.array_equal(q[0], pp.c[-1, 0])
    assert np.allclose(q[1:], pp(pp.x[-1]), rtol=1e-12, atol=1e-12)
    assert not dq.any() and not ddq.any()
    assert traj.duration == pp.x[-1]
    p = traj.pack()
    m, k = pp.c.shape[1], pp.c.shape[0]
    assert p.size == PPOLY.end + m + 1 + m * 2 * k
    qv, dv, av = np.empty(2), np.empty(2), np.empty(2)
    reference_at(p, np.nan, qv, dv, av)
    assert np.isnan(qv).all()


@pytest.fixture(scope="module")
def waypoints6():
    return {mode: Waypoints(POINTS6, V6, A6, J6, mode=mode) for mode in ("stop", "pass")}


def test_ruckig_waypoints_are_reconstructed_exactly(waypoints6):
    for traj in waypoints6.values():
        worst = 0.0
        for start, rk in traj.segments:
            for t in np.linspace(0.0, rk.duration, 1501):
                want = np.array(rk.at_time(t)[:3])
                got = np.stack([a[0] for a in traj.sample(start + t)])
                worst = max(worst, float(np.max(np.abs(got - want))))
        assert worst < 1e-9, worst
        assert traj.order == 4 and traj.continuity == 2 and traj.ends_at_rest


def test_ruckig_waypoints_keep_their_limits_and_pass_the_waypoints(waypoints6):
    for traj in waypoints6.values():
        t = np.linspace(0.0, traj.duration, 40001)
        q, dq, ddq = traj.sample(t)
        assert np.all(np.abs(dq) <= V6 * (1 + 1e-9))
        assert np.all(np.abs(ddq) <= A6 * (1 + 1e-9))
        assert np.all(np.abs(6.0 * traj.coefficients[0]) <= J6 * (1 + 1e-9))
        at = traj.sample(traj.arrival_times)
        assert np.allclose(at[0], POINTS6, atol=1e-12)
        assert np.allclose(at[1], traj.waypoint_velocities, atol=1e-9)
        # time-optimal: some joint reaches a limit on every segment
        assert np.max(np.abs(dq) / V6) > 0.99 or np.max(np.abs(ddq) / A6) > 0.99
    stop, passing = waypoints6["stop"], waypoints6["pass"]
    assert not stop.waypoint_velocities.any()
    assert np.count_nonzero(passing.waypoint_velocities[1:-1]) >= 2


def test_pass_through_is_faster_where_no_joint_turns_back():
    pts = [[0.0, 0.0], [0.6, 0.3], [1.2, 0.9], [2.0, 1.0]]
    stop = Waypoints(pts, 1.0, 2.0, 10.0)
    passing = Waypoints(pts, 1.0, 2.0, 10.0, mode="pass")
    assert passing.duration < 0.9 * stop.duration
    assert np.all(passing.waypoint_velocities[1:-1] > 0.0)


def test_waypoint_times_are_met_where_the_limits_allow():
    traj = Waypoints([[0.0], [0.1], [2.0], [2.1]], 1.0, 2.0, 10.0, times=[0.5, 2.0, 2.5, 10.0])
    # waypoint 1 in time; waypoint 2 (1.9 rad in 0.5 s) as early as the limits allow; then 10 s
    assert traj.sample(0.2)[0][0, 0] == 0.0  # held before times[0]
    assert traj.arrival_times[1] == pytest.approx(2.0, abs=1e-9)
    assert traj.arrival_times[2] > 2.5 + 1.0
    assert traj.arrival_times[3] == pytest.approx(10.0, abs=1e-9)


@pytest.fixture(scope="module")
def arm6():
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(ARM6))
    data = model.createData()
    return lambda q, v, a: pin.rnea(model, data, np.asarray(q), np.asarray(v), np.asarray(a))


@pytest.fixture(scope="module")
def paths6(arm6):
    pytest.importorskip("toppra")
    torque = np.array([20.0, 16.5, 6.6, 5.0, 5.0, 2.0])
    return {"free": JointPath(POINTS6, 1.5, 3.0),
            "torque": JointPath(POINTS6, 1.5, 3.0, max_torque=torque, inverse_dynamics=arm6),
            "torque_limit": torque}


def test_toppra_paths_keep_velocity_acceleration_and_torque_limits(paths6, arm6):
    torque = paths6["torque_limit"]
    for name in ("free", "torque"):
        traj = paths6[name]
        t = np.linspace(0.0, traj.duration, 20001)
        q, dq, ddq = traj.sample(t)
        assert np.max(np.abs(dq)) <= 1.5 * (1 + 1e-6)
        assert np.max(np.abs(ddq)) <= 3.0 * (1 + 1e-6)
        assert np.max(np.abs(dq)) > 1.5 * 0.99  # time-optimal: a limit is reached
        tau = np.array([arm6(a, b, c) for a, b, c in zip(q[::4], dq[::4], ddq[::4],
                                                         strict=True)])
        ratio = np.max(np.abs(tau) / torque, axis=0)
        if name == "torque":
            assert np.all(ratio <= 1 + 1e-6)
            assert ratio.max() > 0.99  # the torque limit acts
        else:
            assert ratio.max() > 1.05  # without it the same path asks for more
        assert traj.continuity == 1  # bang-bang acceleration
        assert np.allclose(q[0], POINTS6[0]) and np.allclose(q[-1], POINTS6[-1])
    assert paths6["torque"].duration > paths6["free"].duration


def test_a_toml_path_with_max_torque_uses_the_controllers_robot_model():
    """``[trajectory] kind = "path"`` with ``max_torque`` in a scenario file: toppra's torque
    constraint with the controller's (perturbed Pinocchio) model, the path the same as the
    Python API's with that model; without a robot model, one line naming the field."""
    import tomllib

    pytest.importorskip("toppra")
    pytest.importorskip("pinocchio")
    from rfpt.experiments import scenario_from_dict
    from rfpt.experiments._scenario import SCENARIO_DIR, ScenarioError

    doc = tomllib.loads((SCENARIO_DIR / "arm6_mujoco_pinocchio.toml").read_text())
    doc["trajectory"] = {"kind": "path", "waypoints": POINTS6, "max_velocity": 1.5,
                         "max_acceleration": 3.0}
    free = scenario_from_dict(doc, SCENARIO_DIR)
    model = free.dynamics[1]
    t = np.linspace(0.0, free.trajectory.duration, 1001)
    q, dq, ddq = free.trajectory.sample(t)
    need = np.abs([model.inverse_dynamics(*x) for x in zip(q, dq, ddq, strict=True)]).max(0)
    hold = np.abs([model.inverse_dynamics(x, 0 * x, 0 * x) for x in q]).max(0)  # gravity
    torque = 3.0 * need  # shoulder and elbow below what the free path needs, the rest free
    torque[1:3] = hold[1:3] + 0.5 * (need[1:3] - hold[1:3])
    torque = [float(v) for v in torque]
    doc["trajectory"]["max_torque"] = torque
    sc = scenario_from_dict(doc, SCENARIO_DIR)
    traj = sc.trajectory
    assert isinstance(traj, JointPath) and np.array_equal(traj.max_torque, torque)
    t = np.linspace(0.0, traj.duration, 1001)
    q, dq, ddq = traj.sample(t)
    tau = np.array([model.inverse_dynamics(*x) for x in zip(q, dq, ddq, strict=True)])
    ratio = np.max(np.abs(tau) / torque, axis=0)
    assert np.all(ratio <= 1 + 1e-6) and ratio.max() > 0.99  # the model's torque limit acts
    same = JointPath(POINTS6, 1.5, 3.0, max_torque=torque,
                     inverse_dynamics=model.inverse_dynamics)
    assert traj.duration == same.duration > free.trajectory.duration
    doc["controller"] = {"kind": "pid", "dt": 0.001, "kp": 100.0, "kd": 10.0}
    with pytest.raises(ScenarioError, match=r"^trajectory\.max_torque: toppra's torque limit "
                       r"needs a robot model \(\[controller\.model\]"):
        scenario_from_dict(doc, SCENARIO_DIR)


def test_the_path_equals_toppras_constant_acceleration_output(paths6):
    import toppra
    from toppra.parametrizer import ParametrizeConstAccel

    pts = np.array(POINTS6)
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    ss = ss / ss[-1]
    ss[-1] = 1.0
    traj = paths6["torque"]
    ref = ParametrizeConstAccel(toppra.SplineInterpolator(ss, pts), traj.grid,
                                traj.path_velocity)
    t = np.linspace(0.0, ref.duration, 3001)[:-1]
    for d, got in enumerate(traj.sample(t)):
        assert np.max(np.abs(got - ref(t, d))) < 1e-9


@pytest.mark.parametrize("make", [
    lambda t, y: CubicSpline(t, y, bc_type="clamped"),
    lambda t, y: make_interp_spline(t, y, k=5),
    lambda t, y: CubicSpline(t, y[:, 0]),
    lambda t, y: PPoly.from_spline(make_interp_spline(t, y[:, 1], k=3)),
])
def test_scipy_splines_are_packed_as_they_are(make):
    t = np.linspace(0.0, 2.0, 11)
    spl = make(t, np.c_[np.sin(t), np.cos(3 * t)])
    traj = Spline(spl)
    tt = np.linspace(0.0, 2.0, 2001)[:-1]
    for d, got in enumerate(traj.sample(tt)):
        want = spl(tt, d).reshape(tt.size, -1) if not isinstance(spl, BSpline) else \
            spl.derivative(d)(tt).reshape(tt.size, -1) if d else spl(tt).reshape(tt.size, -1)
        assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, float(np.max(np.abs(want))))
    assert traj.continuity == 2


def test_splines_from_points_state_their_continuity_and_boundary():
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    q = [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.0, 1.0], [0.2, 0.1], [0.0, 0.0]]
    lin = Spline.from_points(t, q, degree=1)
    cub = Spline.from_points(t, q)
    qui = Spline.from_points(t, q, degree=5)
    assert (lin.continuity, cub.continuity, qui.continuity) == (0, 2, 2)
    assert qui.ends_at_rest and not cub.ends_at_rest  # rest: velocity (and for 5 acceleration)
    assert np.allclose(cub.sample([0.0, 5.0 - 1e-12])[1], 0.0, atol=1e-9)
    assert np.allclose(cub.sample(t)[0], q, atol=1e-12)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("samples")
    rng = np.random.default_rng(11)
    t = 12.0 + np.arange(3000) * 1e-3
    q = np.c_[np.sin(2.0 * (t - 12.0)), 0.5 * np.cos(3.0 * (t - 12.0))]
    noisy = q + 1e-4 * rng.standard_normal(q.shape)
    np.savetxt(d / "ref.csv", np.c_[t, noisy], delimiter=",", header="time,q1,q2", comments="")
    np.savez(d / "ref.npz", t=t, q=noisy)
    return d, t, q, noisy


def test_samples_are_smoothed_by_the_stated_rule(recorded):
    d, t, q, noisy = recorded
    traj = Samples(t, noisy, cutoff=5.0)
    assert traj.duration == pytest.approx(2.999) and traj.continuity == 2
    inner = slice(300, -300)
    s = t - t[0]
    got_q, got_dq, got_ddq = traj.sample(s)
    assert np.max(np.abs(got_dq[inner, 0] - 2.0 * np.cos(2.0 * s[inner]))) < 5e-3
    assert np.max(np.abs(got_ddq[inner, 0] + 4.0 * np.sin(2.0 * s[inner]))) < 0.1
    assert np.allclose(got_ddq[[0, -1]], 0.0, atol=1e-9)  # natural ends
    for f in (d / "ref.csv", d / "ref.npz"):
        other = Samples.from_file(f, cutoff=5.0)
        assert np.max(np.abs(other.sample(s)[0] - got_q)) < 1e-8


def test_the_cutoff_sets_the_gain_to_one_half():
    t = np.arange(4000) * 1e-3
    for f, gain in ((5.0, 0.5), (1.25, 1.0 / (1.0 + (1.25 / 5.0) ** 4))):
        traj = Samples(t, np.sin(2.0 * np.pi * f * t), cutoff=5.0)
        mid = (t > 1.0) & (t < 3.0)
        assert np.max(np.abs(traj.sample(t[mid])[0])) == pytest.approx(gain, rel=2e-3)


def test_a_python_callable_is_sampled_in_python_and_not_compiled():
    def f(t):
        return (np.array([t, 2.0 * t]), np.array([1.0, 2.0]), np.zeros(2))

    traj = PythonReference(f)
    q, dq, ddq = traj.sample([0.0, 0.5, 1.0])
    assert q.shape == (3, 2) and np.array_equal(q[:, 1], [0.0, 1.0, 2.0])
    vec = PythonReference(lambda t: (np.c_[t, 2 * t], np.ones((len(t), 2)),
                                     np.zeros((len(t), 2))), n_joints=2, vectorized=True)
    assert np.array_equal(vec.sample([0.0, 0.5, 1.0])[0], q)
    out = np.empty((3, 2))
    reference_at(traj.pack(), 0.5, out[0], out[1], out[2])
    assert np.isnan(out).all()


def test_torque_limits_the_robot_cannot_hold_are_one_line(arm6):
    pytest.importorskip("toppra")
    from rfpt._validate import ConfigError

    with pytest.raises(ConfigError, match=r"^trajectory\.max_torque must be limits under which "
                                          r"toppra can traverse the path from rest to rest "
                                          r"\(Error: Instance is not controllable\), got "
                                          r"\[20\.0, 13\.0, 6\.0, 5\.0, 5\.0, 2\.0\]$"):
        JointPath(POINTS6, 1.5, 3.0, max_torque=[20.0, 13.0, 6.0, 5.0, 5.0, 2.0],
                  inverse_dynamics=arm6)  # gravity alone needs 15.9 / 6.3 N m on joints 1 / 2
