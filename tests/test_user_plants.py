"""User plants (issue 11): compiled and Python right-hand sides, steppers, FMUs, scenarios."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import rfpt
from rfpt.cli import main
from rfpt.controllers import RFPTConfig
from rfpt.experiments import load_scenario
from rfpt.plants import PLANT_COMPILED, PLANT_PYTHON, PLANT_STEPPER
from rfpt.sim import simulate
from rfpt.sim._batch import RunSpec, simulate_batch

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "user_plant"
sys.path.insert(0, str(EXAMPLE))
from build_fmu import build as build_fmu  # noqa: E402
from pendulum import PendulumSimulator, pendulum_rhs_returning  # noqa: E402

from rfpt.plants._load import load_object  # noqa: E402

# loaded exactly as pendulum_rhs.toml loads it: the scenario's function, so the runs below share
# its compiled copy of the loop instead of compiling one more (each copy: tens of seconds)
pendulum_rhs = load_object("plant.function", f"{EXAMPLE / 'pendulum.py'}:pendulum_rhs")

PENDULUM = {"m": 1.0, "l": 0.5, "b": 0.1, "g": 9.81}
VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned", "lowpass_delay")


def vdp_in_place(t, x, u, p, dx):
    """The built-in van der Pol (eq. 31) as a user writes it, in place."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    dx[0] = x[1]
    dx[1] = (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m


def vdp_returning(t, x, u, p):
    """The same, returning (SciPy's convention)."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    return np.array([x[1], (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m])


_TABLE = {"k": 150.0}


def vdp_not_numba(t, x, u, p):
    """numba cannot compile this (a global dict): it runs in Python."""
    k = _TABLE["k"]
    return [x[1], (-k * x[0] + p[2] * (p[1] ** 2 - x[0] ** 2) * x[1] - p[3] * x[1] + u) / p[4]]


@pytest.fixture(scope="module")
def vdp():
    return dataclasses.replace(load_scenario("vdp_double_compartment_noisy"), duration=1.0)


def _run(sc, plant, seed=None, **kw):
    return simulate(plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
                    actuator=sc.actuator, seed=sc.seed if seed is None else seed, **kw)


@pytest.mark.parametrize("rhs", [vdp_in_place, vdp_returning])
def test_user_vdp_rhs_gives_the_builtin_trajectory(vdp, rhs):
    plant = rfpt.Plant.from_function(rhs, x0=vdp.plant.x0, params=vdp.plant.params)
    assert plant.kind == PLANT_COMPILED and plant.n_joints == 1
    ref, got = _run(vdp, vdp.plant), _run(vdp, plant)
    assert got.data.shape == ref.data.shape
    assert np.max(np.abs(got.data - ref.data)) <= 1e-12
    assert np.max(np.abs(got.metrics_array - ref.metrics_array)) <= 1e-12


def test_a_new_process_loads_the_compiled_copy_from_the_cache(vdp):
    """A sweep process, a Dask worker or the next session loads the loop compiled for a user
    plant from numba's disk cache instead of compiling it again (tens of seconds): the one
    loop takes the user's compiled rhs as a first-class argument, and its specialization for
    that function is cached like any other signature."""
    import os
    import subprocess

    plant = rfpt.Plant.from_function(vdp_in_place, x0=vdp.plant.x0, params=vdp.plant.params)
    short = dataclasses.replace(vdp, duration=0.05)
    q = _run(short, plant).q  # compiled here, or by the test above
    code = (
        "import dataclasses, sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import numpy as np, rfpt\n"
        "from rfpt.experiments import load_scenario\n"
        "from rfpt.sim._kernel import _cycles\n"
        "from test_user_plants import _run, vdp_in_place\n"
        "sc = dataclasses.replace(load_scenario('vdp_double_compartment_noisy'), duration=0.05)\n"
        "p = rfpt.Plant.from_function(vdp_in_place, x0=sc.plant.x0, params=sc.plant.params)\n"
        "q = _run(sc, p).q\n"
        "stats = _cycles.stats\n"
        "print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))\n"
        "print(q.tobytes().hex())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ), timeout=600, check=True).stdout.split()
    hits, misses, q_hex = int(out[0]), int(out[1]), out[2]
    assert hits >= 1 and misses == 0  # loaded from the disk cache, not compiled
    assert q_hex == q.tobytes().hex()


def test_python_plant_gives_the_compiled_trajectory(vdp):
    compiled = rfpt.Plant.from_function(vdp_in_place, x0=vdp.plant.x0, params=vdp.plant.params)
    python = rfpt.Plant.from_function(vdp_in_place, x0=vdp.plant.x0, params=vdp.plant.params,
                                      compiled=False)
    assert python.kind == PLANT_PYTHON
    short = dataclasses.replace(vdp, duration=0.3)
    a, b = _run(short, compiled), _run(short, python)
    assert np.max(np.abs(a.data - b.data)) <= 1e-12
    fallback = rfpt.Plant.from_function(vdp_not_numba, x0=vdp.plant.x0, params=vdp.plant.params)
    assert fallback.kind == PLANT_PYTHON
    c = _run(short, fallback)
    assert np.max(np.abs(c.q - a.q)) <= 1e-12
    with pytest.raises(ValueError, match="numba cannot compile"):
        rfpt.Plant.from_function(vdp_not_numba, x0=[0.0, 0.0], params=vdp.plant.params,
                                 compiled=True)


def test_batch_engine_runs_user_plants_like_simulate():
    short = dataclasses.replace(load_scenario(EXAMPLE / "pendulum_rhs.toml"), duration=0.4)
    p0 = short.plant.params
    plants = [dataclasses.replace(short.plant, params=p0 * f) for f in (0.8, 1.0, 1.2)]
    specs = [RunSpec(p, short.controller, short.trajectory, short.sensor, short.actuator,
                     short.duration, seed) for seed, p in enumerate(plants)]
    res = simulate_batch(specs, log_every=1)
    for i, p in enumerate(plants):
        one = _run(short, p, seed=i)
        np.testing.assert_array_equal(res.metrics_array[i], one.metrics_array)
        np.testing.assert_array_equal(res.log[i], one.data)
    # the Python form of the same plant: one run after the other, the same dataset
    py = [dataclasses.replace(s, plant=rfpt.Plant.from_function(
        pendulum_rhs, x0=s.plant.x0, params=s.plant.params, compiled=False)) for s in specs]
    res_py = simulate_batch(py)
    np.testing.assert_allclose(res_py.metrics_array, res.metrics_array, rtol=1e-12, atol=1e-12)


def test_vector_state_plant_with_three_entries():
    """A state beyond [q, dq]: a pendulum with a first-order actuator lag (torque state)."""
    def rhs(t, x, u, p, dx):
        dx[0] = x[1]
        dx[1] = (x[2] - 0.1 * x[1] - 4.905 * math.sin(x[0])) / 0.25
        dx[2] = (u - x[2]) / p[0]
        dx[3] = x[0]  # the integral of the angle, a fourth state

    plant = rfpt.Plant.from_function(rhs, x0=[0.0, 0.0, 0.0, 0.0], params=[0.002],
                                     compiled=False)
    ctrl = RFPTConfig(model="affine", model_params={"a_m": 0.2, "b_m": 0.0})
    traj = rfpt.Trajectory(kind="sine", amplitude=0.5, omega=3.0)
    r = simulate(plant, ctrl, traj, 1.0, seed=1)
    assert not r.metrics().diverged and r.metrics().steady_state_max_error < 0.05


@pytest.mark.parametrize("bad, match", [
    (dict(rhs=lambda t, x, u: x, x0=[0.0, 0.0]), r"plant.function must be .*takes 3"),
    (dict(rhs=vdp_returning, x0=[0.0]), r"plant.x0 must be .*at least 2"),
    (dict(rhs=vdp_returning, x0=[0.0, 0.0, 0.0]), r"plant.function .*returned shape \(2,\)"),
    (dict(rhs=lambda t, x, u, p: np.array([np.nan, 0.0]), x0=[0.0, 0.0]), r"finite"),
    (dict(rhs=vdp_returning, x0=[0.0, math.inf]), r"plant.x0"),
])
def test_from_function_rejects_bad_plants_in_one_line(bad, match):
    params = [150.0, 1.2, 1.5, 2.5, 1.5]
    with pytest.raises(ValueError, match=match) as exc:
        rfpt.Plant.from_function(bad["rhs"], x0=bad["x0"], params=params)
    assert "\n" not in str(exc.value)


def _pendulum_doc(**plant):
    doc = load_scenario(EXAMPLE / "pendulum_rhs.toml").source
    doc["plant"] = {**doc["plant"], **plant}
    return doc


def _write(tmp_path, doc, name="s.toml"):
    path = tmp_path / name
    path.write_text(tomli_w.dumps(doc))
    return path


@pytest.mark.parametrize("plant, match", [
    (dict(function="no_such_module_xyz:rhs"), r"^plant.function must be an importable module"),
    (dict(function="pendulum_bad.py:rhs"), r"^plant.function .*existing file"),
    (dict(function=f"{EXAMPLE / 'pendulum.py'}:no_such"), r"^plant.function must be a name"),
    (dict(function=f"{EXAMPLE / 'pendulum.py'}:PendulumSimulator"), r"^plant.function .*takes 1"),
    (dict(x0=[0.0, 0.0, 0.0]), r"^plant.function .*all 3 derivatives .*dx\[2\] stayed unset"),
    (dict(function=f"{EXAMPLE / 'pendulum.py'}:pendulum_rhs_returning", x0=[0.0, 0.0, 0.0]),
     r"^plant.function .*returned shape \(2,\)"),
    (dict(x0=[0.0]), r"^plant.x0 must be"),
    (dict(params={"m": 0.0, "l": 0.5, "b": 0.1, "g": 9.81}), r"^plant.function .*NaN"),
])
@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_scenario_user_plant_errors_exit_2(tmp_path, capsys, plant, match):
    path = _write(tmp_path, _pendulum_doc(**plant))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = "\n".join(line for line in capsys.readouterr().err.strip().splitlines()
                    if not line.startswith("rfpt: compiling a loop for "))  # the notice
    assert err.startswith("rfpt: error: ") and "\n" not in err
    assert re.search(match, err.removeprefix("rfpt: error: ")), err


def test_pendulum_three_ways_agree(tmp_path):
    """Compiled rhs, Python class-based simulator, FMU (FMI 3 and FMI 2): one trajectory."""
    sc = load_scenario(EXAMPLE / "pendulum_rhs.toml")
    sc = dataclasses.replace(sc, duration=0.5)
    ref = _run(sc, sc.plant)
    assert sc.plant.kind == PLANT_COMPILED
    # the returning form in Python (the compiled returning form has its own copy of the loop,
    # proven bit-close by test_user_vdp_rhs_gives_the_builtin_trajectory[vdp_returning])
    ret = rfpt.Plant.from_function(pendulum_rhs_returning, x0=[0.0, 0.0], params=PENDULUM,
                                   compiled=False)
    assert ret.kind == PLANT_PYTHON
    stepper = rfpt.Plant.from_stepper(PendulumSimulator(), x0=[0.0, 0.0], params=PENDULUM)
    assert stepper.kind == PLANT_STEPPER
    plants = [ret, stepper]
    for fmi in ("3", "2"):
        fmu = build_fmu(tmp_path, fmi)
        plants.append(rfpt.Plant.from_fmu(fmu, inputs="u", outputs=["q", "dq", "ddq"],
                                          parameters={**PENDULUM, "max_step": 2.5e-4}))
    for p in plants:
        got = _run(sc, p)
        # the FMU integrates itself (RK4, its own step): agreement within that integration
        assert np.max(np.abs(got.q - ref.q)) <= 1e-9, p.name
        assert np.max(np.abs(got.u_applied - ref.u_applied)) <= 1e-6, p.name
    # a second run of the same FMU plant starts afresh (reset)
    again = _run(sc, plants[-1])
    np.testing.assert_array_equal(again.q, _run(sc, plants[-1]).q)


def test_fmu_closed_loop_every_variant(tmp_path):
    fmu = build_fmu(tmp_path, "3")
    plant = rfpt.Plant.from_fmu(fmu, inputs=["u"], outputs=["q", "dq"],
                                parameters={**PENDULUM, "max_step": 2.5e-4})
    traj = rfpt.Trajectory(kind="sine", amplitude=0.5, omega=3.0)
    for v in VARIANTS:
        ctrl = RFPTConfig(variant=v, model="affine", model_params={"a_m": 0.2, "b_m": 0.0})
        r = simulate(plant, ctrl, traj, 1.0, sensor=rfpt.Sensor(noise_sigma=1e-4), seed=3)
        m = r.metrics()
        assert not m.diverged, v
        assert m.steady_state_max_error < 0.02, (v, m)
    with pytest.raises(ValueError, match=r"^plant.outputs must be variables of the FMU"):
        rfpt.Plant.from_fmu(fmu, inputs="u", outputs=["q", "nope"])
    with pytest.raises(ValueError, match=r"^plant.path must be an existing .fmu file"):
        rfpt.Plant.from_fmu(tmp_path / "none.fmu", inputs="u", outputs=["q", "dq"])


def test_examples_run_from_the_cli(tmp_path, capsys):
    from rfpt.experiments import resolve_paths

    fmu = build_fmu(tmp_path, "3")
    for name in ("pendulum_rhs", "pendulum_class", "pendulum_fmu"):
        doc = resolve_paths(tomllib.loads((EXAMPLE / f"{name}.toml").read_text()), EXAMPLE)
        doc["duration"] = 0.5
        if name == "pendulum_fmu":
            doc["plant"]["path"] = str(fmu)
        path = _write(tmp_path, doc, f"{name}.toml")
        assert main(["run", str(path), "--out", str(tmp_path / name)]) == 0, name
    out = capsys.readouterr().out
    errors = [line.split("max error ")[1].split(",")[0] for line in out.splitlines()
              if "max error" in line]
    assert len(errors) == 3 and len(set(errors)) == 1, out  # the three ways agree


def _sweep_file(tmp_path, mode):
    axes = {"controller.variant": ["exact_delay", "double_compartment"],
            "plant.params.m": {"linspace": [0.5, 2.0], "num": 3}} if mode == "grid" else {
        "plant.params.m": {"uniform": [0.5, 2.0]}, "plant.params.b": {"loguniform": [0.05, 0.2]},
        "seed": {"integers": [0, 4294967295]}}
    sweep = {"mode": mode, "chunk_size": 2, **({"samples": 6, "seed": 11}
                                                 if mode == "monte_carlo" else {})}
    doc = {"name": f"user_{mode}", "base": str(EXAMPLE / "pendulum_rhs.toml"),
           "fixed": {"duration": 0.5}, "sweep": sweep, "axes": axes}
    return _write(tmp_path, doc, f"{mode}.toml")


@pytest.mark.parametrize("mode", ["grid", "monte_carlo"])
def test_sweep_over_a_user_plant_in_process_and_on_dask(tmp_path, mode):
    from rfpt.sweep import run_sweep

    path = _sweep_file(tmp_path, mode)
    a = run_sweep(path, tmp_path / "a", progress=False, report=False)
    b = run_sweep(path, tmp_path / "b", workers=2, progress=False, report=False)
    assert int(a.attrs["runs_done"]) == a.attrs["runs"] and not int(a["run_error"].sum())
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)
    if mode == "grid":  # the paper's filter tracks at every mass
        dc = a["steady_state_max_error"].sel({"controller.variant": "double_compartment"})
        assert float(dc.max()) < 0.05


def test_faults_and_compare_on_the_pendulum(tmp_path, capsys):
    rc = main(["faults", str(EXAMPLE / "pendulum_rhs.toml"), "--out", str(tmp_path / "f"),
               "--start", "1", "--duration", "2.6", "--kinds", "dropout", "spike",
               "--variants", "double_compartment"])
    assert rc == 0
    assert "fault runs" in capsys.readouterr().out
    assert (tmp_path / "f" / "faults.json").is_file()
    from rfpt.compare import run_comparison

    out = run_comparison(str(EXAMPLE / "pendulum_rhs.toml"), tmp_path / "c", quick=True,
                         budget=1, log=lambda *a: None)
    names = {r["controller"] for r in out["rows"]}
    assert {"pid", "ctc", "rfpt_double_compartment"} <= names
    assert (tmp_path / "c" / "report.md").read_text().startswith(
        "# Controller comparison: pendulum_rhs")


def test_convergence_analysis_on_a_user_plant():
    """F' = d ddq / d q_def along a run (eq. 16) from the user's rhs: a_m / (m l^2) = 0.8."""
    from rfpt.analysis import response_slope_along_run

    sc = dataclasses.replace(load_scenario(EXAMPLE / "pendulum_rhs.toml"), duration=0.3)
    r = _run(sc, sc.plant)
    slope = response_slope_along_run(r, sc.plant, sc.controller)
    np.testing.assert_allclose(slope, 0.2 / (1.0 * 0.5**2), rtol=1e-6)


def test_sweep_over_an_fmu_plant_in_process_and_on_dask(tmp_path):
    from rfpt.sweep import run_sweep

    fmu = build_fmu(tmp_path, "3")
    doc = tomllib.loads((EXAMPLE / "pendulum_fmu.toml").read_text())
    doc["plant"]["path"] = str(fmu)
    base = _write(tmp_path, doc, "fmu_base.toml")
    sweep = {"name": "fmu_grid", "base": str(base), "fixed": {"duration": 0.3},
             "sweep": {"mode": "grid", "chunk_size": 2},
             "axes": {"plant.params.m": [0.8, 1.2], "controller.variant": ["exact_delay",
                                                                           "double_compartment"]}}
    path = _write(tmp_path, sweep, "fmu_sweep.toml")
    a = run_sweep(path, tmp_path / "a", progress=False, report=False)
    b = run_sweep(path, tmp_path / "b", workers=2, progress=False, report=False)
    assert int(a.attrs["runs_done"]) == 4 and not int(a["run_error"].sum())
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)


@pytest.mark.parametrize("way", ["rhs", "stepper"])
def test_per_step_api_with_a_user_plant(way):
    """A hand-written loop (Controller.step + Plant.advance) = the compiled loop."""
    if way == "rhs":
        plant = rfpt.Plant.from_function(pendulum_rhs, x0=[0.0, 0.0], params=PENDULUM)
    else:
        plant = rfpt.Plant.from_stepper(PendulumSimulator(), x0=[0.0, 0.0], params=PENDULUM)
    cfg = RFPTConfig(model="affine", model_params={"a_m": 0.2, "b_m": 0.0})
    traj = rfpt.Trajectory(kind="sine", amplitude=0.5, omega=3.0)
    n, dt = 300, cfg.dt
    ctrl = rfpt.Controller(cfg)
    x = plant.reset()
    q = []
    for k in range(n):
        qn, dqn, ddqn = traj.evaluate(k * dt)
        u = ctrl.step(x[0], qn, dqn, ddqn)
        q.append(x[0])
        x = plant.advance(x, u, k * dt, dt)
    ref = simulate(plant, cfg, traj, n * dt)
    np.testing.assert_allclose(ref.q, q, rtol=0, atol=1e-12)
