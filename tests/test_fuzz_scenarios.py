"""Fuzzed scenario documents and per-step inputs: no traceback escapes, rejections name fields.

Each document is the shipped van der Pol scenario with random mutations: values of random
types and magnitudes, unknown keys, deleted keys and tables.  Validation must either accept it
or raise a one-line ``ScenarioError`` (a ``ValueError``) that names a field.
"""

import copy
import math
import tomllib

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rfpt
from rfpt.experiments import SCENARIO_DIR, ScenarioError, scenario_from_dict

BASE = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text())


def _paths(doc, prefix=""):
    for k, v in doc.items():
        p = f"{prefix}.{k}" if prefix else k
        yield p, v
        if isinstance(v, dict):
            yield from _paths(v, p)


PATHS = [p for p, _ in _paths(BASE)]
TABLES = [p for p, v in _paths(BASE) if isinstance(v, dict)]

values = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e300, -1e-12, 2**53 + 1]),
    st.text(max_size=8), st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


def _apply(doc, path, value, delete=False):
    node = doc
    *head, last = path.split(".")
    for h in head:
        if not isinstance(node.get(h), dict):
            return
        node = node[h]
    if delete:
        node.pop(last, None)
    else:
        node[last] = value


mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(PATHS), values),
    st.tuples(st.just("delete"), st.sampled_from(PATHS), st.none()),
    st.tuples(st.just("add"), st.sampled_from([""] + TABLES),
              st.tuples(st.text(min_size=1, max_size=6), values)),
    st.tuples(st.just("replace_table"), st.sampled_from(TABLES), values),
)


def _check(doc):
    try:
        sc = scenario_from_dict(doc)
    except ScenarioError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, msg
        assert ":" in msg, msg  # "field.path: what is wrong, got value"
        return None
    return sc


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(mutation, min_size=1, max_size=4))
def test_fuzzed_scenario_documents_never_escape(muts):
    doc = copy.deepcopy(BASE)
    for kind, path, arg in muts:
        if kind == "set":
            _apply(doc, path, arg)
        elif kind == "delete":
            _apply(doc, path, None, delete=True)
        elif kind == "add":
            key, value = arg
            target = doc if path == "" else None
            if target is None:
                node = doc
                for h in path.split("."):
                    node = node.get(h) if isinstance(node, dict) else None
                target = node
            if isinstance(target, dict):
                target[key] = value
        else:
            _apply(doc, path, arg)
    sc = _check(doc)
    if sc is not None:  # accepted documents give a usable, fully numeric configuration
        p = sc.controller.pack()
        assert not np.any(np.isnan(p))  # (guards switched off are +inf by design)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(-1e6, 1e6)), min_size=1, max_size=40))
def test_per_step_api_output_always_finite(samples):
    ctrl = rfpt.Controller(rfpt.RFPTConfig())
    for q, qn in samples:
        u = ctrl.step(q, qn, 0.0, 0.0)
        assert math.isfinite(u)
