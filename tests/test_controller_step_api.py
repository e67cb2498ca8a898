"""The per-step API's entry points (``rfpt.Controller.step``): every input form gives the same
numbers as the compiled cycle called on arrays, and bad input is refused before a cycle runs
(docs/benchmarks.md, "The per-step API")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _step_call import step_call
from rfpt import Controller, RFPTConfig
from rfpt._validate import ConfigError
from rfpt.controllers import PIDConfig
from rfpt.robots import JointRFPTConfig

N_CYCLES = 120


def _samples(n: int) -> list[tuple[np.ndarray, ...]]:
    """(q, q_nom, dq_nom, ddq_nom) per cycle, with a NaN sample and a jump."""
    rng = np.random.default_rng(5)
    out = []
    for k in range(N_CYCLES):
        t = 1e-3 * k + np.arange(n)
        qn, dqn = 0.4 * np.sin(t), 0.4 * np.cos(t)
        q = qn + 1e-4 * rng.standard_normal(n)
        if k == 40:
            q[0] = math.nan
        out.append((q, qn, dqn, -qn))
    return out


def _reference(ctrl: Controller, samples: list, spacing: list | None = None,
               measured: tuple | None = None) -> np.ndarray:
    """The compiled cycle itself on float64 arrays from the initial state: the outputs
    ``step`` must reproduce."""
    from rfpt.controllers._rfpt_config import P_SPACING

    p, s = ctrl._params.copy(), np.zeros_like(ctrl._state)
    dq, ddq = measured or (np.full(ctrl.n, np.nan), np.full(ctrl.n, np.nan))
    u, out = np.zeros(ctrl.n), []
    for k, (q, qn, dqn, ddqn) in enumerate(samples):
        if spacing is not None:
            p[P_SPACING] = spacing[k]
        step_call(ctrl._kind, p, s, q.copy(), dq, ddq, qn.copy(), dqn.copy(), ddqn.copy(), u,
                  ctrl._model_fn, ctrl._controller_fn)
        out.append(u.copy())
    return np.array(out)


def _bits(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def one_axis() -> tuple[Controller, list, np.ndarray]:
    ctrl = Controller(RFPTConfig())
    samples = _samples(1)
    return ctrl, samples, _reference(ctrl, samples)


@pytest.mark.parametrize("form", ["float", "float64", "array", "list", "mixed"])
def test_one_axis_every_form_gives_the_compiled_cycle_bit_for_bit(one_axis, form):
    ctrl, samples, ref = one_axis
    ctrl.reset()
    conv = {"float": float, "float64": np.float64, "array": lambda x: np.array([x]),
            "list": lambda x: [x], "mixed": float}[form]
    got = []
    for k, (q, qn, dqn, ddqn) in enumerate(samples):
        args = [conv(float(v[0])) for v in (q, qn, dqn, ddqn)]
        if form == "mixed":  # a different form in each position, changing every cycle
            args[k % 4] = np.float64(args[k % 4])
            args[(k + 1) % 4] = np.array([args[(k + 1) % 4]])
        u = ctrl.step(*args)
        assert type(u) is float
        got.append(u)
    assert np.array_equal(_bits(got), _bits(ref[:, 0]))


def test_one_axis_timed_steps_and_baselines():
    spacing = [1e-3, 1.3e-3, 0.7e-3, 0.0, -1.0, math.nan] * (N_CYCLES // 6)
    ctrl = Controller(RFPTConfig(variant="exact_delay"))
    samples = _samples(1)
    ref = _reference(ctrl, samples, [h if h > 0 else math.inf for h in spacing])
    got = [ctrl.step(float(q[0]), float(qn[0]), float(dqn[0]), float(ddqn[0]), spacing=h)
           for (q, qn, dqn, ddqn), h in zip(samples, spacing, strict=True)]
    assert np.array_equal(_bits(got), _bits(ref[:, 0]))
    pid = Controller(PIDConfig())
    ref = _reference(pid, samples)
    got = [pid.step(float(q[0]), float(qn[0]), float(dqn[0]), float(ddqn[0]))
           for q, qn, dqn, ddqn in samples]
    assert np.array_equal(_bits(got), _bits(ref[:, 0]))


@pytest.fixture(scope="module")
def two_joints() -> tuple[Controller, list, np.ndarray]:
    ctrl = Controller(JointRFPTConfig())
    samples = _samples(2)
    return ctrl, samples, _reference(ctrl, samples)


def _form(form: str, v: np.ndarray):
    if form == "list":
        return list(v)
    if form == "strided":
        z = np.zeros((v.size, 3))
        z[:, 1] = v
        return z[:, 1]
    if form == "readonly":
        r = v.copy()
        r.flags.writeable = False
        return r
    if form == "big_endian":
        return v.astype(">f8")
    return v.copy()


@pytest.mark.parametrize("form", ["array", "list", "strided", "readonly", "big_endian"])
def test_n_joints_every_form_gives_the_compiled_cycle_bit_for_bit(two_joints, form):
    ctrl, samples, ref = two_joints
    ctrl.reset()
    got = []
    for q, qn, dqn, ddqn in samples:
        u = ctrl.step(_form(form, q), _form(form, qn), _form(form, dqn), _form(form, ddqn))
        assert u.shape == (2,)
        got.append(u)
    assert np.array_equal(_bits(got), _bits(ref))
    assert got[-1] is not got[-2]  # a new vector each cycle


def test_n_joints_numbers_for_the_derivatives_fill_every_joint(two_joints):
    ctrl, samples, _ = two_joints
    same = [(q, qn, np.full(2, 0.25), np.full(2, -1.5)) for q, qn, _, _ in samples]
    ref = _reference(ctrl, same)
    ctrl.reset()
    for k, (q, qn, _, _) in enumerate(samples):
        dqn = 0.25 if k % 2 else np.float64(0.25)
        u = ctrl.step(q, qn, dqn, -1.5)
        assert np.array_equal(_bits(u), _bits(ref[k]))


def test_n_joints_measured_derivatives_vectors_and_numbers():
    ctrl = Controller(JointRFPTConfig(derivatives="measured"))
    samples = _samples(2)
    dq, ddq = np.array([0.1, -0.2]), np.full(2, 0.5)
    ref = _reference(ctrl, samples, measured=(dq, ddq))
    for k, (q, qn, dqn, ddqn) in enumerate(samples):
        u = ctrl.step(q, qn, dqn, ddqn, dq=dq, ddq=0.5 if k % 2 else ddq)
        assert np.array_equal(_bits(u), _bits(ref[k]))


@pytest.mark.parametrize(("position", "value", "field", "what"), [
    (0, np.zeros(3), "q", "a vector of 2 joint values"),
    (1, np.zeros(1), "q_nominal", "a vector of 2 joint values"),
    (2, np.zeros(5), "dq_nominal", "a vector of 2 joint values"),
    (3, np.zeros((2, 1)), "ddq_nominal", "a vector of 2 joint values"),
    (0, 0.0, "q", "a vector of 2 joint values"),
    (0, None, "q", "a vector of 2 joint values"),
    (0, "ab", "q", "a vector of 2 joint values"),
    (0, np.array([1j, 0.0]), "q", "a vector of 2 joint values"),
])
def test_n_joints_bad_input_is_refused_before_a_cycle(two_joints, position, value, field,
                                                      what):
    ctrl, samples, _ = two_joints
    ctrl.reset()
    ctrl.step(*samples[0])
    before = ctrl.state
    args = list(samples[1])
    args[position] = value
    with pytest.raises(ConfigError, match=rf"^{field} must be {what}, got "):
        ctrl.step(*args)
    assert np.array_equal(_bits(ctrl.state), _bits(before))  # nothing stepped


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"q": None}, "q"), ({"q": "0.1"}, "q"), ({"q": np.zeros(2)}, "q"),
    ({"q_nominal": 1j}, "q_nominal"), ({"dq": [1.0, 2.0]}, "dq")])
def test_one_axis_bad_input_is_one_line(one_axis, kwargs, field):
    ctrl = one_axis[0]
    args = {"q": 0.0, "q_nominal": 0.0} | kwargs
    with pytest.raises(ConfigError, match=rf"^{field} must be a number, got [^\n]*$"):
        ctrl.step(**args)


@pytest.mark.parametrize("fixture", ["one_axis", "two_joints"])
def test_a_rolled_back_cycle_keeps_only_the_front_ends_writes(fixture, request):
    """A finite sample whose cycle has a non-finite result (a 1e300 spike) is rolled back: the
    state is the one before the cycle but for the front end's fields (the sample and the
    nominal taken: ``SJ_MISSED``, ``SJ_Q_IN`` to ``SJ_NOMINAL_MISSED``) and the fault codes:
    the front end's writes belong to the state the cycle rolls back to."""
    from rfpt.controllers._common import D_FAULT, FAULT_NONFINITE_OUTPUT
    from rfpt.controllers._rfpt_config import (
        G_FAULT,
        SJ_MISSED,
        SJ_NOMINAL_MISSED,
        SJ_Q_IN,
        SJ_QN_HIST,
        SJ_SIZE,
        scratch_offset,
    )

    ctrl, samples, _ = request.getfixturevalue(fixture)
    ctrl.reset()
    n = ctrl.n

    def step(q, qn, dqn, ddqn):
        values = (q, qn, dqn, ddqn) if n > 1 else (float(v[0]) for v in (q, qn, dqn, ddqn))
        return ctrl.step(*values)

    for sample in samples[:60]:
        step(*sample)
    before = ctrl.state
    q, qn, dqn, ddqn = samples[60]
    spike = q.copy()
    spike[-1] = 1e300
    step(spike, qn, dqn, ddqn)
    after = ctrl.state
    g0 = n * SJ_SIZE
    assert after[g0 + G_FAULT] == FAULT_NONFINITE_OUTPUT
    written = {g0 + G_FAULT}
    for j in range(n):
        o = j * SJ_SIZE
        written |= {o + D_FAULT, o + SJ_MISSED, *range(o + SJ_Q_IN, o + SJ_NOMINAL_MISSED + 1)}
        assert after[o + SJ_Q_IN] == spike[j]
        assert after[o + SJ_QN_HIST] == qn[j]
        assert after[o + SJ_QN_HIST + 1] == before[o + SJ_QN_HIST]
    kept = [i for i in range(scratch_offset(n)) if i not in written]
    assert np.array_equal(_bits(after[kept]), _bits(before[kept]))
