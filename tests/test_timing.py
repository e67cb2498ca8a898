"""Digital-controller timing effects of the closed loop (jitter, latencies, missed cycles)."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, stats

from _step_call import step_call
from rfpt.controllers import Guards, controller_kind
from rfpt.controllers._dispatch import controller_function
from rfpt.experiments import load_scenario
from rfpt.plants import plant_derivative, rk4_step
from rfpt.sim import Timing, measure, nominal, saturate, simulate
from rfpt.sim._loop import M_MISSED_CYCLES

DT = 1.0e-3


def _run(name, timing=None, duration=2.0, seed=3, **overrides):
    sc = load_scenario(name).with_overrides({"duration": duration, **overrides})
    # the timing model under test, not the guards calibrated for the scenario's own timing
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=Guards()))
    res = simulate(sc.plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
                   actuator=sc.actuator, seed=seed, substeps=sc.substeps, timing=timing)
    return sc, res


def _reference_fixed_cycle(sc, n_steps, seed):
    """The ideal fixed-cycle loop written out in Python from the same compiled primitives."""
    kind, size = controller_kind(sc.controller)
    p, s = sc.controller.pack(), np.zeros(size)
    x = np.array(sc.plant.x0, dtype=float)
    n = x.size
    dx = np.empty(n)
    sensor, act, traj = sc.sensor.pack(), sc.actuator.pack(), sc.trajectory.pack()
    rng = np.random.RandomState(seed)  # numba's np.random is the same MT19937 stream  # noqa: NPY002
    h = DT / sc.substeps
    from rfpt.plants._model import model_function

    model_fn = model_function(getattr(sc.controller, "model", None))
    controller_fn = controller_function(kind, p)
    u_applied, qs, us, u = 0.0, [], [], np.zeros(1)

    def one(v):
        return np.array([v], dtype=float)

    for k in range(n_steps):
        t = k * DT
        plant_derivative(sc.plant.kind, sc.plant.params, x, u_applied, t, dx)
        y = measure(sensor, x[0], rng.standard_normal())
        qn, dqn, ddqn = nominal(traj, t)
        step_call(kind, p, s, one(y), one(x[1]), one(dx[1]), one(qn), one(dqn), one(ddqn), u,
                  model_fn, controller_fn)
        u_applied = saturate(act, u[0])
        qs.append(x[0])
        us.append(u_applied)
        for j in range(sc.substeps):
            rk4_step(sc.plant.kind, sc.plant.params, x, u_applied, t + j * h, h)
    return np.array(qs), np.array(us)


@pytest.mark.parametrize("name, sigma", [("motor_double_compartment_spring", 0.0),
                                         ("vdp_double_compartment", 5e-4)])
def test_timing_off_is_exactly_the_fixed_cycle_loop(name, sigma):
    sc, res = _run(name, duration=0.4, **{"sensor.noise_sigma": sigma})
    q_ref, u_ref = _reference_fixed_cycle(sc, len(res.t), seed=3)
    assert np.array_equal(res.q, q_ref)
    assert np.array_equal(res.u_applied, u_ref)
    assert np.array_equal(res.t, np.arange(len(res.t)) * DT)


def test_zero_size_effects_reduce_bitwise_to_timing_off():
    _, off = _run("motor_double_compartment_spring")
    for tm in (Timing(jitter="uniform", jitter_scale=0.0),
               Timing(jitter="normal", jitter_scale=0.0, read_latency=0.0, output_latency=0.0,
                      miss_probability=0.0)):
        _, on = _run("motor_double_compartment_spring", tm)
        assert np.array_equal(on.data, off.data, equal_nan=True)
        assert np.array_equal(on.metrics_array, off.metrics_array)


def test_same_seed_same_run_other_seed_other_jitter():
    tm = Timing(jitter="uniform", jitter_scale=1e-4, miss_probability=0.01)
    _, a = _run("motor_double_compartment", tm, seed=5)
    _, b = _run("motor_double_compartment", tm, seed=5)
    _, c = _run("motor_double_compartment", tm, seed=6)
    assert np.array_equal(a.data, b.data, equal_nan=True)
    assert not np.array_equal(a.t, c.t)


@pytest.mark.parametrize("dist, scale, model", [("uniform", 2e-4, "timer"),
                                                ("normal", 1e-4, "timer"),
                                                ("uniform", 2e-4, "free_running"),
                                                ("normal", 5e-5, "free_running")])
def test_realized_instants_follow_the_configured_distribution(dist, scale, model):
    tm = Timing(jitter=dist, jitter_scale=scale, jitter_model=model)
    _, res = _run("motor_double_compartment", tm, duration=3.0, seed=11)
    k = np.arange(len(res.t))
    eps = (res.t - k * DT)[1:] if model == "timer" else np.diff(res.t) - DT
    ref = stats.uniform(-scale, 2 * scale) if dist == "uniform" else stats.norm(0, scale)
    assert stats.kstest(eps, ref.cdf).pvalue > 0.01
    # the test has power: the other distribution with the same spread is rejected
    sd = ref.std()
    other = stats.norm(0, sd) if dist == "uniform" else stats.uniform(-sd * 3**0.5,
                                                                     2 * sd * 3**0.5)
    assert stats.kstest(eps, other.cdf).pvalue < 0.01


def test_read_latency_samples_the_angle_before_the_instant():
    lat = 4e-4
    _, res = _run("vdp_double_compartment", Timing(read_latency=lat), duration=3.0,
                  **{"sensor.noise_sigma": 0.0})
    sl = slice(1000, None)
    late = res.q[sl] - lat * res.dq[sl] + 0.5 * lat**2 * res.ddq[sl]
    assert np.max(np.abs(res.q_measured[sl] - late)) < 2e-6
    assert np.max(np.abs(res.q_measured[sl] - res.q[sl])) > 1e-4


def test_output_latency_integrates_exactly_with_the_held_inputs():
    """Between t_k and t_k + latency the old duty acts, after it the new one (exact ZOH)."""
    lat = 3e-4
    sc, res = _run("motor_double_compartment", Timing(output_latency=lat), duration=1.0,
                   **{"plant.inductance": 0.0})
    p = sc.plant.params

    def rhs(u):
        def f(t, x):
            dx = np.empty(2)
            plant_derivative(sc.plant.kind, p, x, u, t, dx)
            return dx
        return f

    for k in (300, 500, 800):
        x = np.array([res.q[k], res.dq[k]])
        for u, span in ((res.u_applied[k - 1], lat), (res.u_applied[k], DT - lat)):
            x = integrate.solve_ivp(rhs(u), (0, span), x, rtol=1e-11, atol=1e-13).y[:, -1]
        assert x[0] == pytest.approx(res.q[k + 1], abs=1e-9)
        assert x[1] == pytest.approx(res.dq[k + 1], abs=1e-7)


def test_missed_cycles_hold_the_output_at_the_configured_rate():
    p_miss = 0.05
    _, res = _run("vdp_double_compartment", Timing(miss_probability=p_miss), duration=4.0)
    n = len(res.t)
    missed = int(res.metrics_array[M_MISSED_CYCLES])
    assert abs(missed - p_miss * n) < 4 * math.sqrt(n * p_miss * (1 - p_miss))
    # a continuous controller output repeats exactly only in a skipped cycle
    assert int(np.sum(np.diff(res.u_applied) == 0.0)) == missed


def test_measured_dt_uses_a_private_copy_and_changes_the_run():
    sc = load_scenario("motor_double_compartment").with_overrides({"duration": 1.0})
    params_before = sc.controller.pack()
    tm = Timing(jitter="uniform", jitter_scale=1e-4, jitter_model="free_running",
                controller_dt="measured")
    a = simulate(sc.plant, sc.controller, sc.trajectory, 1.0, sensor=sc.sensor,
                 actuator=sc.actuator, timing=tm)
    b = simulate(sc.plant, sc.controller, sc.trajectory, 1.0, sensor=sc.sensor,
                 actuator=sc.actuator, timing=Timing(jitter="uniform", jitter_scale=1e-4,
                                                     jitter_model="free_running"))
    assert np.array_equal(sc.controller.pack(), params_before)
    assert np.array_equal(a.t, b.t)  # same instants, the controller differs
    assert not np.array_equal(a.u_applied, b.u_applied)


def test_timing_validation():
    with pytest.raises(ValueError, match="timing.jitter"):
        Timing(jitter="cauchy")
    with pytest.raises(ValueError, match="timing.miss_probability"):
        Timing(miss_probability=1.0)
    with pytest.raises(ValueError, match="timing.read_latency"):
        Timing(read_latency=-1e-4)
    sc = load_scenario("motor_double_compartment")
    with pytest.raises(ValueError, match="timing.output_latency"):
        simulate(sc.plant, sc.controller, sc.trajectory, 0.1, actuator=sc.actuator,
                 timing=Timing(output_latency=DT))
    assert Timing().effects() == {} and not Timing().active
    assert Timing(read_latency=1e-4).effects() == {"read_latency": 1e-4}
