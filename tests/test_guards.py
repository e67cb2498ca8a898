"""Runtime guards of the RFPT controller: silent on healthy runs, quick on real faults."""

import dataclasses
import math

import numpy as np
import pytest

import rfpt
from rfpt.controllers import (
    DIVERGENCE_FAULTS,
    FAULT_ADAPTATION_OFF,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_MEASUREMENT_LOST,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    N_DIAG,
    Guards,
)


def with_guards(sc, guards):
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=guards))


def healthy_guards(res, margin=2.0):
    """Every guard on, each bound ``margin`` times what the healthy run shows."""
    dev = np.abs(res.ddq_def - res.ddq_des)
    return Guards(max_jump=margin * np.max(np.abs(np.diff(res.q_measured))),
                  max_deformation=margin * dev.max(), growth_floor=margin * dev.max(),
                  max_error=margin * np.max(np.abs(res.q_nominal - res.q_used)),
                  u_limit=margin * np.max(np.abs(res.u_command)), max_saturated_cycles=1)


@pytest.mark.parametrize("name", ["vdp_double_compartment_noisy", "vdp_exact_delay_noisy",
                                  "vdp_double_compartment_aligned_noisy",
                                  "motor_double_compartment"])
def test_guards_never_change_a_healthy_run(name):
    sc = rfpt.load_scenario(name)
    for seed in (1, 2):
        off = with_guards(sc, Guards()).simulate(seed=seed)
        on = with_guards(sc, healthy_guards(off)).simulate(seed=seed)
        assert on.faults == []
        np.testing.assert_array_equal(on.data, off.data)


VDP_GUARDS = Guards(max_deformation=3000.0, growth_floor=2000.0)
"""About twice what healthy noisy double-compartment runs show (|q_def - q_des| <= 1.5e3)."""


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_wrong_sign_of_bc_is_caught_before_the_actuator_limit(seed):
    """Bc = +1 on the paper's van der Pol (docs/conventions.md §3.8) repels the iteration."""
    sc = rfpt.load_scenario("vdp_double_compartment_noisy").with_overrides(
        {"controller.b_c": 1, "actuator.u_min": -3000.0, "actuator.u_max": 3000.0})
    unguarded = with_guards(sc, Guards()).simulate(seed=seed)
    # without guards the iteration runs away and pins the output at the limit
    assert unguarded.metrics().steady_state_max_error > 1.0
    assert np.mean(np.abs(unguarded.u_applied) == 3000.0) > 0.9
    res = with_guards(sc, VDP_GUARDS).simulate(seed=seed)
    first = res.faults[0]
    assert first.code in DIVERGENCE_FAULTS and first.step <= 10
    assert np.all(np.abs(res.u_command) < 3000.0)  # never reached the limit
    assert np.all(np.isfinite(res.data[:, :10]))
    assert {f.code for f in res.faults[1:]} == {FAULT_ADAPTATION_OFF}
    m = res.metrics()
    assert not m.diverged and m.steady_state_max_error < 0.05  # computed torque holds it


def test_reset_recovers_from_the_fallback():
    cfg = dataclasses.replace(rfpt.RFPTConfig(b_c=1.0), guards=VDP_GUARDS)
    ctrl = rfpt.Controller(cfg)
    sc = rfpt.load_scenario("vdp_double_compartment_noisy")
    res = rfpt.simulate(sc.plant, cfg, sc.trajectory, 0.05, sensor=sc.sensor, seed=1)
    for row in res.data[:30]:  # replay the run's inputs through the per-step API
        ctrl.step(row[4], row[5], row[6], row[7])
    assert ctrl.fault is not None and ctrl.fault.code == FAULT_ADAPTATION_OFF
    ctrl.reset()
    ctrl.step(0.0, 0.0, 15.0, 0.0)
    assert ctrl.fault is None and ctrl.diagnostics["ddq_def"] == ctrl.diagnostics["ddq_des"]
    ctrl.step(1e-3, 0.015, 15.0, -0.1)
    assert ctrl.fault is None  # adapting again: q_def follows eq. 15, not the fallback


def test_implausible_spike_is_bridged_and_flagged():
    sc = with_guards(rfpt.load_scenario("vdp_double_compartment_noisy"), Guards())
    base = sc.simulate()
    spike_step = 8000
    injected = {spike_step: float(base.q_measured[spike_step]) + 0.5}
    unguarded = sc.simulate(injected=injected)
    guarded = with_guards(sc, Guards(max_jump=0.05)).simulate(injected=injected)
    codes = {f.step: f.code for f in guarded.faults}
    assert codes == {spike_step: FAULT_IMPLAUSIBLE_MEASUREMENT}
    kick = np.max(np.abs(unguarded.u_command[spike_step:spike_step + 20]))
    calm = np.max(np.abs(guarded.u_command[spike_step:spike_step + 20]))
    assert calm < 0.2 * kick
    np.testing.assert_allclose(guarded.metrics().steady_state_max_error,
                               base.metrics().steady_state_max_error, rtol=0.05)


def test_saturation_and_tracking_error_guards():
    sc = with_guards(rfpt.load_scenario("vdp_double_compartment_noisy"), Guards())
    sat = with_guards(sc, Guards(u_limit=500.0, max_saturated_cycles=5)).simulate()
    assert sat.faults[0].code == FAULT_SATURATED  # 6 consecutive cycles with |u| >= 500 N
    assert np.all(np.abs(sat.u_command[sat.faults[0].step - 5:sat.faults[0].step]) >= 500.0)
    err = with_guards(sc, Guards(max_error=0.1)).simulate()
    assert err.faults[0].code == FAULT_TRACKING_ERROR
    assert all(f.code == FAULT_ADAPTATION_OFF for f in err.faults[1:])


@pytest.mark.parametrize("field,value", [("max_jump", 0.0), ("growth_floor", -1.0),
                                         ("max_error", math.nan), ("growth_cycles", 0),
                                         ("max_saturated_cycles", 1.5)])
def test_bad_guard_values_are_named(field, value):
    with pytest.raises(ValueError, match=f"guards.{field}"):
        Guards(**{field: value})


def test_scenario_guards_table_exports_to_c(tmp_path):
    sc = rfpt.load_scenario("vdp_double_compartment_noisy")
    g = sc.with_overrides({"controller.guards.max_deformation": 3000.0,
                           "controller.guards.max_jump": math.inf}).controller.guards
    assert g.max_deformation == 3000.0 and math.isinf(g.max_jump)
    from rfpt.export import export_c_header

    text = export_c_header(with_guards(sc, g).controller, tmp_path / "x.h").read_text()
    assert ".max_deformation = 0x1.7700000000000p+11" in text  # 3000.0, exact
    assert ".max_jump = INFINITY" in text  # a guard off


def test_rearm_switches_the_adaptation_back_on():
    """A transient fault trips the guard; with rearm_cycles the deformation comes back."""
    sc = with_guards(rfpt.load_scenario("vdp_double_compartment_noisy"), Guards())
    base = sc.simulate()
    injected = {k: float(base.q_measured[k]) + 0.3 for k in range(8000, 8003)}  # 3-cycle glitch
    g = Guards(max_deformation=3000.0, growth_floor=2000.0, rearm_cycles=200)
    res = with_guards(sc, g).simulate(injected=injected)
    trips = [f for f in res.faults if f.code in DIVERGENCE_FAULTS]
    assert trips and 8000 <= trips[0].step < 8010
    off = [f.step for f in res.faults if f.code == FAULT_ADAPTATION_OFF]
    assert len(off) == 200 and off[-1] == trips[0].step + 200  # then adapting again
    tail = slice(off[-1] + 500, None)
    assert np.all(res.fault[tail] == 0)
    assert np.max(np.abs(res.error[tail])) < 2 * base.metrics().steady_state_max_error
    latched = with_guards(sc, dataclasses.replace(g, rearm_cycles=0)).simulate(
        injected=injected)
    assert latched.fault[-1] == FAULT_ADAPTATION_OFF  # without rearm: until reset()


def test_restart_after_a_measurement_loss_seeds_the_last_velocity():
    """20 NaN samples mid-motion (more than MAX_SUBSTITUTED: the measurement is lost): the
    restart seeds the eq. 32 history with the last velocity estimate, so that eq. 32 gives that
    velocity and no acceleration on the restart cycle (a quiet past there would estimate
    q' = 0 on a plant moving at several m/s)."""
    from rfpt.sim import Faults, InjectedFault

    sc = dataclasses.replace(rfpt.load_scenario("vdp_double_compartment_noisy"), duration=4.0,
                             faults=Faults((InjectedFault("nonfinite", 3.0, 0.02),)))
    res = sc.simulate()
    lost = [f.step for f in res.faults if f.code == FAULT_MEASUREMENT_LOST]
    assert lost and lost[-1] == 3019
    assert np.all(np.isfinite(res.u_command)) and not res.metrics().diverged
    ctrl = rfpt.Controller(sc.controller)
    for row in res.data[:3020]:
        ctrl.step(row[4], row[5], row[6], row[7])
    dq_last = ctrl.diagnostics["dq_raw"]
    assert abs(dq_last) > 1.0
    q = float(res.data[3020, 4])
    ctrl.step(q, res.data[3020, 5], res.data[3020, 6], res.data[3020, 7])
    hist = ctrl.state[N_DIAG:N_DIAG + 4]
    dt = sc.controller.dt
    np.testing.assert_array_equal(hist, [q] + [q - (i + 1) * dt * dq_last for i in (0, 1, 2)])
    assert ctrl.diagnostics["dq_raw"] == pytest.approx(dq_last, rel=1e-9)  # eq. 32: no kink
    assert ctrl.diagnostics["ddq_raw"] == pytest.approx(0.0, abs=1e-6 * abs(dq_last) / dt)
