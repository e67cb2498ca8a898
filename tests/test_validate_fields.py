"""Every reader checks its fields through rfpt._validate: random bad values for a few fields of
a scenario, a sweep and a fault event give one-line errors naming that field and the value."""

import copy
import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rfpt._validate import (
    ConfigError,
    FieldError,
    mapping,
    number,
    raising,
    sequence,
    string,
)
from rfpt.experiments import SCENARIO_DIR, ScenarioError, scenario_from_dict
from rfpt.sim._faults import FaultError, Faults, InjectedFault
from rfpt.sweep import SweepError, sweep_from_dict

BASE = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text())

not_numbers = st.one_of(st.none(), st.booleans(), st.text(max_size=6),
                        st.lists(st.integers(), max_size=2),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=1))
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
not_positive = st.one_of(not_numbers, non_finite, st.floats(max_value=0.0, allow_nan=False),
                         st.integers(max_value=0))
not_non_negative = st.one_of(not_numbers, non_finite,
                             st.floats(max_value=-1e-300, allow_nan=False),
                             st.integers(max_value=-1))
not_integer = st.one_of(not_numbers, st.floats(allow_nan=True))


def not_in(lo, hi=None):
    below = st.one_of(not_integer, st.integers(max_value=lo - 1))
    return below if hi is None else st.one_of(below, st.integers(min_value=hi + 1))


not_boolean = st.one_of(st.none(), st.integers(-2, 2), st.floats(), st.text(max_size=6))
not_string = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                       st.lists(st.text(max_size=2), max_size=2))

PER_JOINT = {"controller.tau"}
"""Fields that take one number per joint: a list of one positive number is valid here."""

SCENARIO_FIELDS = {
    "controller.tau": not_positive.filter(
        lambda v: not (isinstance(v, list) and len(v) == 1 and v[0] > 0)),
    "controller.k_c": not_positive,
    "sensor.noise_sigma": not_non_negative,
    "controller.order": not_in(1, 5),
    "seed": not_in(0, 2**32 - 1),
    "controller.guards.growth_cycles": not_in(1, 10**6),
    "controller.filter_position": not_boolean,
    "controller.variant": st.one_of(not_string, st.text(max_size=8)),
    "trajectory.kind": st.one_of(not_string, st.text(max_size=8)),
    "name": not_string,
}


def _set(doc, path, value):
    node = doc
    *head, last = path.split(".")
    for h in head:
        node = node[h]
    node[last] = value
    return doc


def _assert_names(exc, path, value):
    msg = str(exc)
    assert "\n" not in msg, msg
    if isinstance(value, list) and path in PER_JOINT and exc.path.startswith(path + "["):
        # a per-joint list of the right length: its bad entry is named
        i = int(exc.path[len(path) + 1:-1])
        path, value = exc.path, value[i]
    assert msg.startswith(path + ": "), msg
    assert exc.path == path
    shown = repr(value)
    assert (shown if len(shown) <= 80 else shown[:77]) in msg, msg


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(SCENARIO_FIELDS)).flatmap(
    lambda p: st.tuples(st.just(p), SCENARIO_FIELDS[p])))
def test_bad_scenario_field_is_named_with_its_value(case):
    path, value = case
    if path in ("controller.variant", "trajectory.kind") and value in (
            "exact_delay", "double_compartment", "double_compartment_aligned", "lowpass_delay",
            "sine", "smooth_sine"):
        return  # a valid choice
    doc = _set(copy.deepcopy(BASE), path, value)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc)
    _assert_names(err.value, path, value)


def _sweep_doc(**sweep):
    return {"base": "vdp_double_compartment_noisy", "fixed": {"duration": 0.01},
            "sweep": sweep, "axes": {"controller.tau": [1.0e-3]}}


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.tuples(st.just("chunk_size"), not_in(1)),
                 st.tuples(st.just("seed"), not_in(0)),
                 st.tuples(st.just("error_bound"),
                           st.one_of(not_numbers, st.just(math.nan),
                                     st.floats(max_value=0.0, allow_nan=False)))))
def test_bad_sweep_field_is_named_with_its_value(case):
    key, value = case
    with pytest.raises(SweepError) as err:
        sweep_from_dict(_sweep_doc(**{key: value}), validate=False)
    _assert_names(err.value, f"sweep.{key}", value)


@settings(max_examples=100, deadline=None)
@given(st.one_of(st.tuples(st.just("start"), not_non_negative),
                 st.tuples(st.just("duration"), not_positive.filter(lambda v: v is not None)),
                 st.tuples(st.just("count"), not_in(0))))
def test_bad_fault_event_field_is_named_with_its_value(case):
    key, value = case
    kw = {"start": 0.1, key: value}
    with pytest.raises(FaultError) as err:
        InjectedFault("dropout", **kw)
    _assert_names(err.value, key, value)


def test_fault_event_field_in_a_scenario_is_named_with_its_index():
    doc = copy.deepcopy(BASE)
    doc["faults"] = {"events": [{"kind": "dropout", "start": 0.1},
                                {"kind": "spike", "start": 0.2, "duration": 0.001, "count": 3,
                                 "value": 0.1}]}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(doc)
    assert str(err.value).startswith("faults.events[1].count: 3 spikes do not fit")
    assert err.value.path == "faults.events[1].count"
    with pytest.raises(FaultError, match=r"seed: must be an integer in 0\.\.4294967295, got -1"):
        Faults(seed=-1)


def test_new_checks_and_the_reader_error():
    assert string("name", "x") == "x"
    with pytest.raises(ConfigError, match="^name must be a non-empty string, got ''$"):
        string("name", "", nonempty=True)
    assert mapping("plant", {"a": 1}) == {"a": 1}
    with pytest.raises(ConfigError, match=r"^axes must be a non-empty \[axes\] table, got \{\}$"):
        mapping("axes", {}, nonempty=True, what="an [axes] table")
    with pytest.raises(ConfigError, match=r"^x must be \[start, stop\], got \[1\]$"):
        sequence("x", [1], length=2, what="[start, stop]")
    with pytest.raises(ConfigError):
        sequence("x", "ab")
    assert math.isnan(number("value", math.nan, finite=False, nan=True))
    with pytest.raises(ConfigError, match=r"^start must be a finite number >= 0 \[s\], got -1$"):
        number("start", -1, ge=0.0, unit="s")
    # a check's error re-raised as a reader's error: a colon after the path, prefix added
    with pytest.raises(FieldError) as err:
        with raising(FieldError, prefix="faults.events[2]."):
            number("start", "soon", ge=0.0)
    assert str(err.value) == "faults.events[2].start: must be a finite number >= 0, got 'soon'"
    assert (err.value.path, err.value.value) == ("faults.events[2].start", "soon")
    free = FieldError("plant.function: give either plant.function or plant.stepper, got both")
    assert free.path == "plant.function" and isinstance(free, ValueError)
    with pytest.raises(ScenarioError, match=r"^faults\.events\[0\]\.plant\.function: give"):
        with raising(ScenarioError, prefix="faults.events[0]."):
            raise free
    with pytest.raises(KeyError):  # anything else passes unchanged
        with raising(ScenarioError):
            raise KeyError("x")
