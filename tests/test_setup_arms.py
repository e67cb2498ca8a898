"""The setup rule on further arms of example-robot-data (docs/robots.md §5, "The setup rule on
other arms"): the scenario benchmarks/setup_arms.py builds (MuJoCo plant from the URDF, a
perturbed Pinocchio model, ruckig waypoints, sigma = 1e-4 rad), the rule's picks, then RFPT
with them and CTC (the same model and Lambda) -- the issue's must-show: every joint's
steady-state error >= 3x smaller than CTC's, RMS torque <= 30 % of each effort limit,
saturated cycles <= 1 %; the Kinova with the rule ranking under the model error identified from
a 4 s probe run (``rfpt setup --probe``; docs/robots.md §5, "The model error from a recorded
run").  Slow (the rule and three 10 s MuJoCo runs per arm): RFPT_SLOW=1."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")
pytest.importorskip("tomli_w")

ROOT = Path(__file__).resolve().parents[1]


def _setup_arms():
    spec = importlib.util.spec_from_file_location("setup_arms",
                                                  ROOT / "benchmarks" / "setup_arms.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("RFPT_SLOW"),
                    reason="the rule and three 10 s MuJoCo runs per arm: set RFPT_SLOW=1")
@pytest.mark.parametrize("arm", ["z1"])  # the Kinova's base needs the probe: below
def test_the_setup_rule_beats_ctc_3x_within_the_limits_on_other_arms(arm, tmp_path):
    import tomli_w

    from rfpt.calibrate import TORQUE_SHARE

    sa = _setup_arms()
    path = tmp_path / f"{arm}_waypoints.toml"
    path.write_text(tomli_w.dumps(sa.arm_scenario(arm, 10.0, tmp_path)))
    r = sa.measure_arm(path)
    print(arm, "CTC / RFPT per joint", np.round(r["ratio"], 2), "RMS share",
          np.round(r["rms_share"], 3), "saturated", r["saturated_share"])
    assert not r["diverged"]
    assert np.all(np.array(r["rms_share"]) <= TORQUE_SHARE)
    assert r["saturated_share"] <= 0.01
    assert np.all(np.array(r["ratio"]) >= 3.0)


PROBE = 4.0
"""Seconds of the probe run the rule identifies the model error from."""


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("RFPT_SLOW"),
                    reason="the rule twice, a probe and three 10 s MuJoCo runs: set RFPT_SLOW=1")
@pytest.mark.parametrize("arm", ["kinova"])
def test_the_setup_rule_with_a_probe_beats_ctc_3x_within_the_limits(arm, tmp_path):
    """The Kinova's base turns about the vertical (no gravity): CTC's error there is noise, and
    3x needs tau_acc >= 20 ms, whose lag costs by the sign of the model error.  The probe
    gives the sign (the model 12-13 % heavy on every joint, 48 % on the wrist)."""
    import tomllib

    import tomli_w

    from rfpt.calibrate import TORQUE_SHARE
    from rfpt.calibrate import _setup as S
    from rfpt.experiments import scenario_from_dict

    sa = _setup_arms()
    path = tmp_path / f"{arm}_waypoints.toml"
    path.write_text(tomli_w.dumps(sa.arm_scenario(arm, 10.0, tmp_path)))
    rule, written = S.setup_scenario(path, tmp_path / "out", probe=PROBE)
    m = rule.measured
    me = rule.model_error
    assert me["source"] == "probe.csv" and written["probe"].exists()
    assert all(lo < s - 1.0 < hi for s, (lo, hi) in zip(me["inertia_scale"], me["delta_range"],
                                                        strict=True))
    assert me["inertia_scale"][0] == pytest.approx(0.874, abs=0.02)  # the base: 12-13 % heavy
    doc = tomllib.loads(written["scenario"].read_text())
    c = doc["controller"]
    doc["controller"] = {"kind": "ctc", "lambda": rule.lambda_, "order": c["order"],
                         "dt": c["dt"], "model": c["model"]}
    ctc = scenario_from_dict(doc, tmp_path).simulate()
    ratio = ctc.steady_state_max_error / np.array(m["steady_state_max_error"])
    share = np.array(m["rms"]) / np.array(rule.torque_limit)
    print(arm, "probe: CTC / RFPT per joint", np.round(ratio, 2), "RMS share",
          np.round(share, 3), "saturated", m["saturated_share"], "tau_acc", rule.tau_acc)
    assert not m["diverged"] and not ctc.diverged
    assert np.all(share <= TORQUE_SHARE)
    assert m["saturated_share"] <= 0.01
    assert np.all(ratio >= 3.0)
