"""The compiled closed loop: per-step API equivalence, prescribed error decay, faults."""

import dataclasses
import math

import numpy as np
import pytest

import rfpt
from rfpt.controllers import FAULT_MEASUREMENT_LOST, FAULT_NONFINITE_MEASUREMENT
from rfpt.plants import plant_derivative, rk4_step
from rfpt.sim import measure, nominal, saturate
from rfpt.sim._loop import N_LOG_BASE


def stepwise(plant, cfg, traj, duration, sensor, seed, substeps=4):
    """The closed loop written with the per-step API, in Python (test oracle)."""
    ctrl = rfpt.Controller(cfg)
    dt = cfg.dt
    n = int(round(duration / dt))
    rng = np.random.RandomState(seed)  # noqa: NPY002 -- the same MT19937 stream as numba's
    x = plant.x0.copy()
    dx = np.empty(plant.x0.size)
    tp, sp = traj.pack(), sensor.pack()
    act = rfpt.Actuator().pack()
    rows = []
    u_applied = 0.0
    for k in range(n):
        t = k * dt
        plant_derivative(plant.kind, plant.params, x, u_applied, t, dx)
        y = measure(sp, x[0], rng.standard_normal())
        qn, dqn, ddqn = nominal(tp, t)
        u = ctrl.step(y, qn, dqn, ddqn, dq=x[1], ddq=dx[1])
        rows.append((t, x[0], x[1], dx[1], y, qn, dqn, ddqn, u, saturate(act, u),
                     ctrl.diagnostics["ddq_def"]))
        u_applied = saturate(act, u)
        for j in range(substeps):
            rk4_step(plant.kind, plant.params, x, u_applied, t + j * dt / substeps,
                     dt / substeps)
    return np.array(rows)


@pytest.mark.parametrize("variant", ["exact_delay", "double_compartment",
                                     "double_compartment_aligned"])
def test_compiled_loop_equals_per_step_api(variant):
    plant = rfpt.van_der_pol_plant()
    cfg = rfpt.RFPTConfig(variant=variant)
    traj = rfpt.Trajectory()
    sensor = rfpt.Sensor(noise_sigma=5e-4)
    ref = stepwise(plant, cfg, traj, 1.0, sensor, seed=7)
    res = rfpt.simulate(plant, cfg, traj, 1.0, sensor=sensor, seed=7)
    np.testing.assert_allclose(res.data[:, :N_LOG_BASE], ref[:, :N_LOG_BASE], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(res.ddq_def, ref[:, -1], rtol=1e-12, atol=1e-9)


def test_same_seed_same_run_other_seed_other_run():
    sc = rfpt.experiments.load_scenario("vdp_double_compartment_noisy")
    a, b, c = sc.simulate(seed=3), sc.simulate(seed=3), sc.simulate(seed=4)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.q_measured, c.q_measured)


def test_ctc_with_exact_model_decays_as_prescribed_eq9():
    """Exact model, true derivatives, no noise: e follows the derivative of eq. 9."""
    lam, dt = 16.0, 1e-4
    exact = rfpt.plants.PAPER_EXACT
    cfg = rfpt.CTCConfig(lambda_=lam, dt=dt, derivatives="measured",
                         model_params=exact._asdict())
    e0, de0 = 0.2, -1.0  # plant starts off the trajectory: q(0) = -e0, dq(0) = -de0 + dq_N(0)
    traj = rfpt.Trajectory(amplitude=0.5, omega=3.0)
    qn0, dqn0, _ = traj.evaluate(0.0)
    plant = rfpt.van_der_pol_plant(q0=qn0 - e0, dq0=dqn0 - de0)
    res = rfpt.simulate(plant, cfg, traj, 1.5, substeps=2)
    t = res.t
    # e_int(t) = (C0 + C1 t + C2 t^2) exp(-lam t), eq. 9 with eq. 13 for the constants
    c0 = 0.0
    c1 = e0 + lam * c0
    c2 = 0.5 * (de0 - lam**2 * c0 + 2 * lam * c1)
    e_pred = (c1 + 2 * c2 * t - lam * (c0 + c1 * t + c2 * t**2)) * np.exp(-lam * t)
    assert np.max(np.abs(res.error - e_pred)) < 0.01 * e0
    assert abs(res.error[-1]) < 1e-3 * e0


def test_nan_measurement_never_reaches_the_output():
    sc = rfpt.experiments.load_scenario("vdp_double_compartment_noisy")
    injected = {500: math.nan, 501: math.inf, 2000: -math.inf}
    injected.update({k: math.nan for k in range(3000, 3020)})  # a 20-cycle dropout
    res = sc.simulate(injected=injected)
    assert np.all(np.isfinite(res.u_command))
    faults = res.faults
    steps = [f.step for f in faults]
    assert steps == sorted(injected)
    assert faults[0].t == pytest.approx(0.5)
    codes = {f.step: f.code for f in faults}
    assert codes[500] == FAULT_NONFINITE_MEASUREMENT
    assert codes[3019] == FAULT_MEASUREMENT_LOST
    held = res.u_command[3005:3020]
    assert np.all(held == held[0])  # the output is held once the dropout is too long
    assert not res.metrics().diverged
    assert res.metrics().steady_state_max_error < 0.1


def test_per_step_api_nan_and_reset():
    ctrl = rfpt.Controller(rfpt.RFPTConfig())
    assert ctrl.step(math.nan, 0.0) == 0.0  # nothing valid yet: the safe output is 0
    assert ctrl.fault is not None and ctrl.fault.code == FAULT_MEASUREMENT_LOST
    u1 = ctrl.step(0.01, 0.0, 1.0, 0.0)
    assert ctrl.fault is None and math.isfinite(u1)
    u2 = ctrl.step(math.inf, 0.001, 1.0, 0.0)
    assert math.isfinite(u2) and ctrl.fault.code == FAULT_NONFINITE_MEASUREMENT
    ctrl.reset()
    assert ctrl.step(0.01, 0.0, 1.0, 0.0) == pytest.approx(u1)


def test_divergence_stops_the_run_and_is_flagged():
    sc = rfpt.experiments.load_scenario("vdp_double_compartment")
    bad = sc.with_overrides({"controller.b_c": 1})  # the wrong sign for this plant
    unguarded = dataclasses.replace(bad, controller=dataclasses.replace(
        bad.controller, guards=rfpt.controllers.Guards()))
    res = unguarded.simulate()
    m = res.metrics()
    assert m.diverged and math.isinf(m.max_error)
    # the shipped scenario's calibrated guards catch it: computed torque, no divergence
    guarded = bad.simulate()
    assert not guarded.metrics().diverged and guarded.faults[0].step < 20


def test_log_every_decimates_without_changing_metrics():
    sc = rfpt.experiments.load_scenario("vdp_exact_delay_noisy")
    full = rfpt.simulate(sc.plant, sc.controller, sc.trajectory, 2.0, sensor=sc.sensor, seed=2)
    dec = rfpt.simulate(sc.plant, sc.controller, sc.trajectory, 2.0, sensor=sc.sensor, seed=2,
                        log_every=10)
    assert dec.data.shape[0] == 200
    np.testing.assert_array_equal(dec.data, full.data[::10])
    assert dec.metrics() == full.metrics()


def test_result_exports(tmp_path):
    res = rfpt.experiments.load_scenario("vdp_exact_delay").simulate()
    ds = res.to_xarray()
    assert ds["q"].dims == ("t",) and ds.sizes["t"] == 20000
    res.save(tmp_path / "r.nc")
    res.save(tmp_path / "r.csv")
    import xarray as xr

    back = xr.open_dataset(tmp_path / "r.nc")
    np.testing.assert_array_equal(back["ddq_def"].values, res.ddq_def)
    assert res.to_pandas().shape[0] == 20000
    with pytest.raises(ValueError, match="csv or .nc"):
        res.save(tmp_path / "r.txt")


def test_the_loop_inlines_each_controller_call_at_one_site():
    """``controller_step`` and ``controller_applied`` are inlined into the loop's cycles
    (``_cycles``, which ``closed_loop`` calls, through the one controller cycle
    ``control_cycle_with``), and numba compiles an inlined function again at every call site.  One
    call site each keeps the loop's compilation at half its former time (docs/benchmarks.md,
    test suite time)."""
    import ast
    from pathlib import Path

    from rfpt.sim import _cycle_steps, _kernel

    def calls(module, name):
        tree = ast.parse(Path(module.__file__).read_text())
        fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
        return [n.func.id for n in ast.walk(fn)
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]

    cycles = calls(_kernel, "_cycles")
    assert cycles.count("control_cycle") == 1
    assert cycles.count("loop_plant_derivative") == 1  # the one-axis plants' derivative
    names = calls(_cycle_steps, "control_cycle_with")
    assert names.count("step") == 1  # the step passed in: controller_step, inlined
    assert names.count("controller_applied") == 1
    assert calls(_cycle_steps, "control_cycle").count("control_cycle_with") == 1


def test_a_baseline_is_not_compiled_into_the_loop():
    """The baselines (PID, ADRC, SMC, Slotine-Li) and RFPT's numerical model inverses reach the
    loop through its controller argument (``controller_function``), compiled where a run
    uses them: the dispatch the loop inlines names none of them (docs/benchmarks.md,
    "Cold compile")."""
    import ast
    from pathlib import Path

    from rfpt.controllers import _dispatch, _models

    def called(module, name):
        tree = ast.parse(Path(module.__file__).read_text())
        fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
        return {n.func.id for stmt in fn.body for n in ast.walk(stmt)
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}

    step = called(_dispatch, "controller_step")
    assert step == {"rfpt_step", "controller_fn"}
    inverse = called(_models, "model_accelerations")
    assert not inverse & {"_secant", "_newton", "evaluate_model", "arm2_forward_dynamics"}
