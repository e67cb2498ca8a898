"""DC gear motor plant, encoder, PWM drive and the motor scenarios (paper §4.2, Table 2)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpt.controllers import Guards
from rfpt.experiments import ScenarioError, load_scenario
from rfpt.plants import (
    FIT0185,
    KG_CM,
    PLANT_DC_MOTOR,
    RPM,
    derive_motor_parameters,
    rk4_step,
    steady_state,
    torsional_stiffness,
)
from rfpt.sim import measure, saturate

QUANTUM = 2 * math.pi / 8384
ASSUMED = {"rotor_inertia": 3.0e-6, "load_inertia": 1.0e-4, "coulomb_fraction": 0.6,
           "coulomb_speed": 0.02}


@pytest.mark.parametrize("inductance", [0.0, 1.0e-3])
def test_no_load_speed_and_stall_torque_match_table_2(inductance):
    p = derive_motor_parameters(FIT0185, inductance=inductance, **ASSUMED)
    no_load = steady_state(p, 255.0)
    stall = steady_state(p, 255.0, blocked=True)
    assert no_load["speed"] == pytest.approx(83.0 * RPM, rel=0.10)
    assert no_load["current"] == pytest.approx(0.350, rel=0.10)
    assert stall["torque"] == pytest.approx(45.0 * KG_CM, rel=0.10)
    assert stall["current"] == pytest.approx(7.0, rel=0.10)
    # reversed duty runs the other way at the same speed (the model is odd in the input)
    assert steady_state(p, -255.0)["speed"] == pytest.approx(-no_load["speed"], rel=1e-6)


def test_half_duty_runs_at_about_half_speed():
    p = derive_motor_parameters(FIT0185, **ASSUMED)
    full, half = steady_state(p, 255.0)["speed"], steady_state(p, 127.5)["speed"]
    assert 0.4 * full < half < 0.5 * full  # friction takes a share at either speed


def test_spring_load_equilibrium_angle():
    """With the spring, a held duty turns the shaft to where k_spring q balances k_t V / R."""
    k_spring = torsional_stiffness(822.0, 0.02)
    assert k_spring == pytest.approx(822.0 * 0.02**2)
    # pure viscous friction: the smoothed Coulomb term would make the approach very slow
    p = derive_motor_parameters(FIT0185, spring_stiffness=k_spring,
                                **{**ASSUMED, "coulomb_fraction": 0.0})
    x = np.zeros(2)
    duty = 20.0
    for j in range(80000):
        rk4_step(PLANT_DC_MOTOR, p.pack(), x, duty, j * 2.5e-4, 2.5e-4)
    torque = p.torque_constant * (12.0 * duty / 255.0) / p.resistance
    assert x[0] == pytest.approx(torque / k_spring, rel=1e-3)
    assert abs(x[1]) < 1e-6


def test_bad_datasheet_and_assumptions_are_rejected():
    with pytest.raises(ValueError, match="rotor_inertia"):
        derive_motor_parameters(FIT0185, rotor_inertia=0.0)
    with pytest.raises(ValueError, match="coulomb_fraction"):
        derive_motor_parameters(FIT0185, rotor_inertia=1e-6, coulomb_fraction=1.5)
    bad = FIT0185._replace(no_load_current=8.0)
    with pytest.raises(ValueError, match="no_load_current"):
        derive_motor_parameters(bad, rotor_inertia=1e-6)


@settings(max_examples=300, deadline=None)
@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_encoder_output_is_a_whole_count(q):
    y = measure(np.array([0.0, QUANTUM]), q, 0.0)
    n = round(y / QUANTUM)
    assert y == n * QUANTUM
    assert y <= q < y + QUANTUM * (1 + 1e-12)


PWM_DRIVE = np.array([-math.inf, math.inf, 255.0, 1.0, 0.0])


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1.0, -1.0]),
       st.sampled_from([0.0, 5.0]))
def test_pwm_duty_is_whole_and_within_255(u, polarity, dead_band):
    act = PWM_DRIVE.copy()
    act[3] = polarity
    act[4] = dead_band
    d = saturate(act, u)
    assert abs(d) <= 255
    assert d == int(d)
    if math.isfinite(u) and abs(u) >= 1 + dead_band:
        assert math.copysign(1.0, d) == polarity * math.copysign(1.0, u)
    if abs(d) > 0:
        assert abs(d) >= dead_band


def test_plain_actuator_array_still_saturates():
    assert saturate(np.array([-2.0, 3.0]), 10.0) == 3.0
    assert saturate(np.array([-2.0, 3.0]), 0.37) == 0.37


def test_motor_scenario_tracks_with_whole_counts_and_pwm_within_limits():
    r = load_scenario("motor_double_compartment").simulate()
    counts = r.q_measured / QUANTUM
    assert np.array_equal(r.q_measured, np.round(counts) * QUANTUM)
    assert np.all(np.abs(r.u_applied) <= 255) and np.array_equal(r.u_applied,
                                                                   np.round(r.u_applied))
    m = r.metrics()
    assert not m.diverged and m.steady_state_max_error < 0.01  # a few encoder counts
    half = len(r.t) // 2
    assert np.mean(np.abs(r.u_applied[half:]) >= 255) < 0.01  # no sustained saturation
    assert np.max(np.abs(r.dq)) < 83.0 * RPM  # within the no-load speed


def test_compartments_beat_the_exact_delay_on_encoder_counts():
    ed = load_scenario("motor_exact_delay").simulate().metrics()
    dc = load_scenario("motor_double_compartment").simulate().metrics()
    assert dc.steady_state_max_error < 0.6 * ed.steady_state_max_error


def test_paper_b_c_needs_the_reversed_polarity():
    """docs/conventions.md §3.8: B_c = +1 diverges with a positive drive and works when reversed."""
    sc = load_scenario("motor_double_compartment").with_overrides({"duration": 6.0})
    good = sc.simulate().metrics()
    wrong_sc = sc.with_overrides({"controller.b_c": 1})
    wrong = dataclasses.replace(wrong_sc, controller=dataclasses.replace(
        wrong_sc.controller, guards=Guards())).simulate()  # unguarded: it runs away
    paper = sc.with_overrides({"controller.b_c": 1, "actuator.polarity": -1}).simulate()
    half = len(wrong.t) // 2
    # it runs away until |e| leaves the reference's band and the run stops as diverged
    # (docs/faults.md, "Diverged"); the cycles it ran are saturated at the false fixed point
    k = int(np.count_nonzero(np.isfinite(wrong.u_applied)))
    assert wrong.metrics().diverged and half < k < len(wrong.t)
    assert np.mean(np.abs(wrong.u_applied[half:k]) == 255) > 0.9
    assert np.nanmax(np.abs(wrong.error)) > 1.0
    assert np.all(wrong.ddq_def[half:k] < -1e5)  # the false fixed point -K_c
    assert paper.metrics().steady_state_max_error == pytest.approx(
        good.steady_state_max_error, rel=0.3)
    # with the shipped (calibrated) guards the wrong sign is flagged before the PWM limit
    guarded = wrong_sc.simulate()
    first = guarded.faults[0]
    assert first.step < 200 and np.all(np.abs(guarded.u_command[:first.step + 1]) < 255)


def test_spring_scenario_loads_the_motor():
    free = load_scenario("motor_double_compartment").with_overrides({"duration": 6.0})
    spring = load_scenario("motor_double_compartment_spring").with_overrides({"duration": 6.0})
    assert spring.plant.info["spring_stiffness"] == pytest.approx(822.0 * 0.02**2)
    rf, rs = free.simulate(), spring.simulate()
    # the deformation compensates the spring: the extra PWM grows with the angle at the rate
    # k_spring R / (k_t U_s) * 255 counts per rad
    info = spring.plant.info
    expected = info["spring_stiffness"] * info["resistance"] / info["torque_constant"] \
        / info["supply_voltage"] * 255
    h = len(rs.t) // 2
    slope = np.polyfit(rs.q[h:], rs.u_applied[h:] - rf.u_applied[h:], 1)[0]
    assert slope == pytest.approx(expected, rel=0.2)
    assert rs.metrics().steady_state_max_error < 0.01


@pytest.mark.parametrize("override, field", [
    ({"actuator.polarity": 2}, "actuator.polarity"),
    ({"actuator.pwm_max": 0}, "actuator.pwm_max"),
    ({"plant.inductance": 1e-5}, "simulation.substeps"),
    ({"plant.datasheet.stall_current": -1.0}, "plant.datasheet.stall_current"),
    ({"sensor.quantum": 1e-3}, "sensor.counts_per_revolution"),
    ({"plant.spring.lever_arm": -0.01}, "plant.spring.lever_arm"),
    ({"timing.read_latency": 2e-3}, "timing.read_latency"),
    ({"timing.jitter": "cauchy"}, "timing.jitter"),
    ({"timing.miss_probability": 1.0}, "timing.miss_probability"),
    ({"timing.bogus": 1}, "timing.bogus"),
])
def test_motor_scenario_errors_name_the_field(override, field):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("motor_double_compartment").with_overrides(override)
    msg = str(exc.value)
    assert field in msg and "\n" not in msg


def test_quasi_static_current_with_more_substeps_is_accepted():
    sc = load_scenario("motor_double_compartment").with_overrides(
        {"plant.inductance": 1e-4, "simulation.substeps": 20, "duration": 0.5})
    assert sc.plant.x0.shape == (3,)
    assert not sc.simulate().metrics().diverged
    sc0 = load_scenario("motor_double_compartment").with_overrides({"plant.inductance": 0.0})
    assert sc0.plant.x0.shape == (2,)
