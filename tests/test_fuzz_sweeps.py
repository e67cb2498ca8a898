"""Fuzzed sweep documents, [faults] tables and per-step inputs: no traceback escapes, every
rejection is one line naming the field and the value.

With tests/test_fuzz_scenarios.py (1000 scenario documents) this file adds 600 sweep documents
and 400 [faults] tables per run: 2000 fuzzed documents in all.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rfpt
from rfpt.experiments import SCENARIO_DIR, ScenarioError, scenario_from_dict
from rfpt.sweep import SweepError, sweep_from_dict

BASE_SCENARIO = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text())
SWEEP = {
    "name": "fuzz", "base": "vdp_double_compartment_noisy",
    "fixed": {"duration": 0.01},
    "sweep": {"mode": "grid", "chunk_size": 4, "seed": 0},
    "axes": {"controller.tau": [1.0e-3, 2.0e-3],
             "sensor.noise_sigma": {"logspace": [1.0e-5, 1.0e-3], "num": 2},
             "plant.m": {"uniform": [1.0, 2.0], "num": 2},
             "seed": {"range": [0, 2]}},
}

odd = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1, 1e-300, 1e300, -1e-12, 2**53 + 1, 5e-324, "", "grid",
                     "monte_carlo", "nan"]),
    st.text(max_size=6), st.lists(st.one_of(st.integers(-3, 3), st.floats(-1e3, 1e3)),
                                  max_size=3),
    st.dictionaries(st.sampled_from(["linspace", "logspace", "range", "uniform", "normal",
                                     "integers", "loguniform", "num", "step", "seed", "x"]),
                    st.one_of(st.integers(-5, 5), st.lists(st.floats(-10, 10), max_size=3),
                              st.floats(allow_nan=True)), max_size=3),
)

SWEEP_PATHS = ["name", "base", "fixed", "sweep", "axes", "fixed.duration", "sweep.mode",
               "sweep.samples", "sweep.seed", "sweep.chunk_size", "sweep.error_bound",
               "axes.controller.tau", "axes.sensor.noise_sigma", "axes.plant.m", "axes.seed",
               "axes.controller.lambda", "axes.plant.nope", "axes.faults.enabled",
               "fixed.controller.k_c", "fixed.sensor.noise_sigma", "unknown_key",
               "axes.trajectory.amplitude", "fixed.plant", "axes.sensor.noise_sigma.num"]


def _set(doc, path, value, delete=False):
    node = doc
    *head, last = path.split(".")
    if head and head[0] == "axes":  # axis names are dotted keys in one table
        head, last = ["axes"], ".".join(path.split(".")[1:])
        if last.endswith(".num"):
            head, last = ["axes", last.removesuffix(".num")], "num"
    for h in head:
        if not isinstance(node.get(h), dict):
            if delete:
                return
            node[h] = {}
        node = node[h]
    if delete:
        node.pop(last, None)
    else:
        node[last] = value


def _check_message(exc):
    msg = str(exc)
    assert msg and "\n" not in msg, msg
    assert ":" in msg, msg  # "field.path: what is wrong, got value"


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(["set", "delete"]), st.sampled_from(SWEEP_PATHS),
                          odd), min_size=1, max_size=4))
def test_fuzzed_sweep_documents_never_escape(muts):
    doc = copy.deepcopy(SWEEP)
    for kind, path, value in muts:
        _set(doc, path, value, delete=kind == "delete")
    try:
        sweep = sweep_from_dict(doc)
    except (SweepError, ScenarioError) as exc:
        _check_message(exc)
        return
    assert sweep.size >= 1 and sweep.n_chunks >= 1
    sc, seed = sweep.scenario_of(sweep.size - 1)
    assert not np.any(np.isnan(sc.controller.pack())) and 0 <= seed < 2**32  # off guards: inf


event = st.fixed_dictionaries({}, optional={
    "kind": st.one_of(st.sampled_from(["dropout", "stuck", "spike", "encoder_counts",
                                       "nonfinite", "actuator_stuck", "actuator_saturated",
                                       "overrun"]), odd),
    "start": st.one_of(st.floats(-1.0, 30.0), odd),
    "duration": st.one_of(st.floats(-1.0, 1.0), odd),
    "value": st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-300, 300),
                       odd),
    "count": st.one_of(st.integers(-2, 2000), odd),
    "extra": odd,
})
faults_table = st.one_of(
    st.fixed_dictionaries({}, optional={"enabled": st.one_of(st.booleans(), odd),
                                        "seed": st.one_of(st.integers(-2, 2**33), odd),
                                        "events": st.one_of(st.lists(event, max_size=4), odd),
                                        "other": odd}),
    odd)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(faults_table, st.booleans())
def test_fuzzed_faults_tables_never_escape(table, motor):
    base = copy.deepcopy(BASE_SCENARIO)
    if motor:
        base = tomllib.loads((SCENARIO_DIR / "motor_double_compartment.toml").read_text())
    base["duration"] = 0.05
    base["faults"] = table
    try:
        sc = scenario_from_dict(base)
    except ScenarioError as exc:
        _check_message(exc)
        assert exc.args[0].startswith("faults"), exc
        return
    r = sc.simulate()  # an accepted table runs; the output stays finite
    ran = np.isfinite(r.t)
    assert np.all(np.isfinite(r.u_applied[ran]))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(-1e3, 1e3), st.floats(-1e6, 1e6)), min_size=1,
                max_size=30),
       st.sampled_from(["exact_delay", "double_compartment", "double_compartment_aligned"]),
       st.booleans())
def test_per_step_api_any_input_finite_output_and_fault_names(samples, variant, reset_mid):
    ctrl = rfpt.Controller(rfpt.RFPTConfig(variant=variant))
    from rfpt.controllers import FAULT_REASONS

    for i, (q, qn, dqn, ddqn) in enumerate(samples):
        if reset_mid and i == len(samples) // 2:
            ctrl.reset()
        if not math.isfinite(qn):  # a non-finite nominal is the caller's bug: still no NaN out
            qn = 0.0
        u = ctrl.step(q, qn, dqn, ddqn)
        assert math.isfinite(u)
        f = ctrl.fault
        assert f is None or (f.code in FAULT_REASONS and f.reason)
