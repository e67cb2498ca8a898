"""rfpt calibrate: guard bounds from healthy runs; the shipped scenarios' calibrated guards raise
no false alarm on 100 other healthy seeds and flag every highest-severity fault."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest

from rfpt.calibrate import (
    CALIBRATION_SEEDS_START,
    DEFORMATION_MARGIN,
    JUMP_MARGIN,
    calibrate,
    write_calibration,
)
from rfpt.cli import main
from rfpt.controllers import Guards, RFPTConfig
from rfpt.experiments import load_scenario, shipped_scenarios
from rfpt.experiments._scenario import SCENARIO_DIR
from rfpt.faults._table import SEVERITIES, fault_table
from rfpt.sim._batch import run_spec, simulate_batch
from rfpt.sim._loop import M_N_FAULTS

RFPT_SHIPPED = [n for n in shipped_scenarios()
                if isinstance(load_scenario(n).controller, RFPTConfig)
                and load_scenario(n).n_joints == 1]
"""The shipped one-axis RFPT scenarios (they carry calibrated guards; the robot scenarios ship
without, calibrate and faults on them: tests/test_tools_robots.py)."""
FALSE_ALARM_SEEDS = list(range(1000, 1100))
"""100 healthy seeds, none of them a calibration seed."""


def test_calibrate_writes_commented_guards_and_json(tmp_path):
    sc = dataclasses.replace(load_scenario("vdp_double_compartment_noisy"), duration=2.0)
    cal = calibrate(sc, 3)
    assert cal.seeds == [CALIBRATION_SEEDS_START + i for i in range(3)]
    g = cal.guards
    e = {k: max(v) for k, v in cal.extremes.items()}
    assert g.max_jump >= JUMP_MARGIN * e["jump"] and g.max_jump < 1.01 * JUMP_MARGIN * e["jump"]
    assert g.max_deformation >= DEFORMATION_MARGIN * e["deviation"]
    assert g.growth_floor < g.max_deformation and g.rearm_cycles > 0
    text = (SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text()
    out = write_calibration(cal, text, tmp_path, "x.toml")
    doc = tomllib.loads(out["scenario"].read_text())
    assert doc["controller"]["guards"]["max_jump"] == g.max_jump
    written = out["scenario"].read_text()
    guard_lines = written[written.index("[controller.guards]"):].splitlines()[1:9]
    assert all("#" in line for line in guard_lines)  # each bound says how it was derived
    assert load_scenario(out["scenario"]).controller.guards == g
    # recalibrating a calibrated file replaces its table (one table, same text)
    again = write_calibration(cal, written, tmp_path / "again", "x.toml")["scenario"]
    assert again.read_text() == written and written.count("[controller.guards]") == 1
    js = json.loads(out["calibration"].read_text())
    assert js["variant"] == "double_compartment" and len(js["healthy_extremes"]["jump"][
        "per_seed"]) == 3 and "max_jump" in js["rules"]
    # the calibrated guards never trip on the calibration runs: bit-identical to unguarded
    guarded = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=g))
    a = simulate_batch([run_spec(guarded, s) for s in cal.seeds]).metrics_array
    b = simulate_batch([run_spec(sc, s) for s in cal.seeds]).metrics_array
    np.testing.assert_array_equal(a, b)


def test_calibrate_input_is_checked(tmp_path):
    with pytest.raises(ValueError, match="controller.kind must be 'rfpt'"):
        calibrate(load_scenario("vdp_ctc_noisy"), 2)
    with pytest.raises(ValueError, match="--seeds"):
        calibrate(load_scenario("vdp_exact_delay"), 0)
    assert main(["calibrate", "vdp_ctc_noisy", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("name", RFPT_SHIPPED)
def test_shipped_scenario_has_calibrated_guards(name):
    g = load_scenario(name).controller.guards
    assert all(math.isfinite(getattr(g, f)) for f in ("max_jump", "max_deformation",
                                                       "growth_floor", "max_error", "u_limit"))
    assert g.rearm_cycles > 0
    assert "rfpt calibrate" in (SCENARIO_DIR / f"{name}.toml").read_text()


@pytest.mark.parametrize("name", RFPT_SHIPPED)
def test_no_false_alarm_over_100_healthy_seeds(name):
    """Calibrated on seeds 1..20; checked on 100 others: no fault code in any cycle, and the
    same runs without guards give bit-identical metrics (a guard that never trips changes
    nothing)."""
    sc = load_scenario(name)
    res = simulate_batch([run_spec(sc, s) for s in FALSE_ALARM_SEEDS])
    faults = res.metrics_array[:, M_N_FAULTS]
    assert np.all(faults == 0), (name, np.flatnonzero(faults))
    off = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=Guards()))
    ref = simulate_batch([run_spec(off, s) for s in FALSE_ALARM_SEEDS[:10]])
    np.testing.assert_array_equal(res.metrics_array[:10], ref.metrics_array)


@pytest.mark.parametrize("name", ["vdp_double_compartment_noisy",
                                  "motor_double_compartment_spring_jitter"])
def test_every_highest_severity_fault_is_flagged(name):
    sc = load_scenario(name)
    rows, _ = fault_table(sc, variants=(sc.controller.variant,))
    top = {k: max(v[0]) for k, v in SEVERITIES.items()}
    worst = [r for r in rows if r["severity"] == top[r["fault"]]]
    assert worst
    for r in worst:
        assert r["output_finite"], r
        assert r["fault_flagged"], r
    limit = sc.actuator.pwm_max if sc.actuator.pwm_max > 0 else sc.actuator.u_max
    assert all(r["max_abs_output"] <= limit for r in rows)
    for r in rows:
        assert r["fault_flagged"] or r["why_not_flagged"]
