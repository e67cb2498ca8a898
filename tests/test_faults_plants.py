"""What must show on the shipped van der Pol and motor scenarios under every injected fault.

The fault table (``rfpt.faults.fault_table``: every kind at three severities, three RFPT
variants, faults at 3 s of a 6 s run) is run once per plant.  The van der Pol scenario has no
actuator limit; the test sets [-5000, 5000] N (the fault-free run peaks near 1.7e3 N).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rfpt.controllers import Guards
from rfpt.experiments import load_scenario
from rfpt.faults import VARIANTS, fault_table
from rfpt.sim._loop import M_DIVERGED_AT

VDP_LIMIT = 5000.0  # N
FLAGGED_NOW = {"nonfinite"}
"""Kinds the controller flags today (current main).  The others look like plausible samples or
act outside the controller (docs/faults.md lists them); the lead's runtime guards will add."""


@pytest.fixture(scope="module")
def tables():
    vdp = load_scenario("vdp_double_compartment_noisy")
    motor = load_scenario("motor_double_compartment")
    return {"vdp": (fault_table(vdp, actuator_limit=VDP_LIMIT)[0], VDP_LIMIT),
            "motor": (fault_table(motor)[0], 255.0)}


@pytest.mark.parametrize("plant", ["vdp", "motor"])
def test_output_finite_and_within_the_actuator_limits_in_every_cycle(tables, plant):
    rows, limit = tables[plant]
    kinds = {r["fault"] for r in rows}
    assert kinds >= {"dropout", "stuck", "spike", "nonfinite", "actuator_stuck",
                     "actuator_saturated", "overrun"}
    assert plant == "vdp" or "encoder_counts" in kinds
    assert {r["variant"] for r in rows} == set(VARIANTS)
    for r in rows:
        assert r["output_finite"], r
        assert r["max_abs_output"] <= limit, r
        assert math.isfinite(r["max_abs_command"]), r


@pytest.mark.parametrize("plant", ["vdp", "motor"])
def test_faults_the_controller_sees_are_flagged_at_once(tables, plant):
    rows, _ = tables[plant]
    for r in rows:
        if r["fault"] in FLAGGED_NOW:
            assert r["fault_flagged"] and r["flag_delay_cycles"] == 0, r


@pytest.mark.parametrize("plant", ["vdp", "motor"])
def test_calibrated_guards_flag_every_highest_severity(tables, plant):
    rows, _ = tables[plant]
    top = {}
    for r in rows:
        top[r["fault"]] = max(top.get(r["fault"], 0.0), r["severity"])
    worst = [r for r in rows if r["variant"] == "double_compartment"
             and r["severity"] == top[r["fault"]]]
    assert len(worst) == len(top)
    for r in worst:
        assert r["fault_flagged"], r
    for r in rows:
        if r["variant"] == "double_compartment" and not r["fault_flagged"]:
            assert r["why_not_flagged"], r  # the report says why


MUST_RECOVER = {
    # (variant group, kind) -> severities that recover on both plants (seeded, measured)
    "filtered": {"dropout": (5, 20, 50), "spike": (0.01, 0.1, 1.0), "nonfinite": (1, 5, 20),
                 "actuator_stuck": (10, 50, 200), "actuator_saturated": (10, 50),
                 "overrun": (2, 10, 50), "stuck": (0.0, 0.1), "encoder_counts": (1, 10, 100)},
    "exact_delay": {"dropout": (5,), "spike": (0.01,), "nonfinite": (1, 5, 20),
                    "actuator_stuck": (10, 50, 200), "actuator_saturated": (10, 50),
                    "overrun": (2, 10), "encoder_counts": (1, 10)},
}


GUARDED = "double_compartment"
"""The variant both shipped scenarios were calibrated for: it runs with their guards, the
other variants without (guards are calibrated per variant)."""
GUARDED_NOT_RECOVERED = {
    # (plant) -> (kind, severity) the guarded motor does not recover from within the run: the
    # fallback (computed torque with the quasi model-free eq. 33) holds about 0.1 rad of error
    # and the re-armed adaptation trips again (docs/faults.md)
    "vdp": set(),
    "motor": {("stuck", 0.1), ("actuator_saturated", 10.0), ("actuator_saturated", 200.0)},
}
GUARDED_RECOVERY_S = {"vdp": 1.0, "motor": 2.0}


@pytest.mark.parametrize("plant", ["vdp", "motor"])
def test_tracking_recovers_after_the_fault(tables, plant):
    rows, _ = tables[plant]
    for r in rows:
        if r["variant"] == GUARDED:
            if (r["fault"], r["severity"]) not in GUARDED_NOT_RECOVERED[plant]:
                assert r["recovered"], r
                assert r["recovery_time_s"] < GUARDED_RECOVERY_S[plant], r
            continue
        group = "exact_delay" if r["variant"] == "exact_delay" else "filtered"
        if r["severity"] in MUST_RECOVER[group].get(r["fault"], ()):
            assert r["recovered"], r
            assert r["recovery_time_s"] < 1.0, r
    # the documented failure without guards: a long saturation drives both plants away for good
    sat = [r for r in rows if r["fault"] == "actuator_saturated" and r["severity"] == 200]
    assert sat and not any(r["recovered"] for r in sat if r["variant"] != GUARDED)
    if plant == "vdp":  # the calibrated guards (fallback, re-arm) recover from it
        assert all(r["recovered"] for r in sat if r["variant"] == GUARDED)


def test_bc_sign_error_is_detected_as_divergence_before_the_state_is_non_finite():
    """Bc = +1 on the paper's van der Pol (docs/conventions.md §3.8): the loop's error bound
    stops it."""
    sc = load_scenario("vdp_double_compartment_noisy").with_overrides(
        {"controller.b_c": 1, "duration": 5.0})
    sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=Guards()))
    for bound, latest in ((1.0e6, 2.5), (10.0, 0.1)):
        r = sc.simulate(error_bound=bound)
        m = r.metrics()
        assert m.diverged
        t_div = float(r.metrics_array[M_DIVERGED_AT])
        assert 0.0 < t_div < latest
        ran = np.isfinite(r.t)
        assert np.all(np.isfinite(r.data[ran][:, 1:4]))  # q, dq, ddq finite up to the stop
        assert r.t[ran][-1] < t_div
    # the healthy sign does not diverge
    assert not load_scenario("vdp_double_compartment_noisy").with_overrides(
        {"duration": 5.0}).simulate(error_bound=10.0).metrics().diverged
