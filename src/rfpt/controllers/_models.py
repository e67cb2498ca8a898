"""The approximate model Psi~ of the RFPT cycle for one axis or n joints (eq. 2a/3b).

``model_inputs`` maps the deformed accelerations to control inputs,
``Q = Psi~(q_def, dq, q)``, for every kind of ``MODEL_*``
(``rfpt.controllers._rfpt_config``): a built-in one-axis model per joint (eq. 31 inverted,
eq. 33), the closed-form benchmark arm, a rigid-body table (its compiled RNEA,
``rfpt.plants._rnea``, on the scratch at the end of the state, through the cycle's
``model_fn`` argument: ``rfpt.plants._model.table_model_function``), a user's compiled model
through the same argument (vectors in, vectors out), a model called in Python, or none.
``model_accelerations`` is the inverse, the accelerations the model maps given inputs to
(anti-windup, bumpless start): in closed form where the model has one, else solved
numerically -- the secant method for one joint, Newton's method with a finite-difference
Jacobian for n joints (exact in one step, to rounding, for models affine in the acceleration,
as rigid bodies are); a table's is its forward dynamics (CRBA and Cholesky,
``rfpt.plants._crba``, ``model_fn`` with ``forward = 1``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..plants._arm2 import arm2_forward_dynamics, arm2_inverse_dynamics
from ..plants._dispatch import inverse_model_at, model_acceleration_at
from ..plants._model import Model
from ..plants._pymodel import key_of, python_model_call
from ._common import D_DDQ_DEF, D_DQ_USED, D_Q_USED, OP_MODEL_ACCELERATIONS
from ._rfpt_layout import (
    DL_SIZE,
    G_SIZE,
    JOINT_MODELS,
    MODEL_ARM2,
    MODEL_INVERSION_ITERATIONS,
    MODEL_INVERSION_TOLERANCE,
    MODEL_JOINTS,
    MODEL_NONE,
    MODEL_PARAMETERS,
    MODEL_PYTHON,
    MODEL_TABLE,
    MODEL_USER,
    N_SCRATCH,
    P_JOINTS,
    P_MODEL_KIND,
    P_MODEL_REF,
    P_MODEL_SIZE,
    PJ_MODEL,
    PJ_MODEL_KIND,
    PJ_SIZE,
    SJ_SIZE,
)


@njit(cache=True, error_model="numpy")
def evaluate_model(p: np.ndarray, n: int, ddq: np.ndarray, dq: np.ndarray, q: np.ndarray,
                   u: np.ndarray, model_fn) -> None:
    """``u = Psi~(ddq, dq, q)`` on contiguous vectors of ``n`` joints."""
    kind = int(p[P_MODEL_KIND])
    m0 = P_JOINTS + n * PJ_SIZE
    if kind == MODEL_JOINTS:
        for j in range(n):
            pj = P_JOINTS + j * PJ_SIZE
            u[j] = inverse_model_at(int(p[pj + PJ_MODEL_KIND]), p, pj + PJ_MODEL, ddq[j],
                                    dq[j], q[j])
    elif kind == MODEL_ARM2:
        t1, t2 = arm2_inverse_dynamics(p, m0, q[1], dq[0], dq[1], ddq[0], ddq[1])
        u[0] = t1
        u[1] = t2
    elif kind == MODEL_USER:
        model_fn(p[m0:m0 + int(p[P_MODEL_SIZE])], ddq, dq, q, u, u[:0], 0)
    elif kind == MODEL_PYTHON:
        python_model_call(int(p[P_MODEL_REF]), p[m0:m0 + int(p[P_MODEL_SIZE])], ddq, dq, q, u)
    else:  # MODEL_NONE: the deformed accelerations themselves
        for j in range(n):
            u[j] = ddq[j]


@njit(cache=True, error_model="numpy", inline="always")
def model_inputs(p: np.ndarray, s: np.ndarray, n: int, u: np.ndarray, model_fn) -> None:
    """Stage 6 of the cycle: every joint's control input from its deformed acceleration at the
    velocity and position the cycle used (eq. 3b), into ``u``."""
    kind = int(p[P_MODEL_KIND])
    if kind == MODEL_JOINTS:  # the one-axis case: straight from the state, no copies
        for j in range(n):
            o = j * SJ_SIZE
            pj = P_JOINTS + j * PJ_SIZE
            u[j] = inverse_model_at(int(p[pj + PJ_MODEL_KIND]), p, pj + PJ_MODEL,
                                    s[o + D_DDQ_DEF], s[o + D_DQ_USED], s[o + D_Q_USED])
        return
    if kind == MODEL_ARM2:
        m0 = P_JOINTS + n * PJ_SIZE
        t1, t2 = arm2_inverse_dynamics(p, m0, s[SJ_SIZE + D_Q_USED], s[D_DQ_USED],
                                       s[SJ_SIZE + D_DQ_USED], s[D_DDQ_DEF],
                                       s[SJ_SIZE + D_DDQ_DEF])
        u[0] = t1
        u[1] = t2
        return
    if kind == MODEL_NONE:
        for j in range(n):
            u[j] = s[j * SJ_SIZE + D_DDQ_DEF]
        return
    _vector_model_inputs(p, s, n, u, model_fn)


@njit(cache=True, error_model="numpy", inline="always")
def _model_work(n: int) -> int:
    """Offset of the table model's scratch in the state (``model_work_offset(n)`` of
    ``rfpt.controllers._rfpt_layout``: after the rollback copy; to the end of the state)."""
    x0 = n * (SJ_SIZE + DL_SIZE) + G_SIZE
    return 2 * x0 + (N_SCRATCH + 4) * n + n * n


@njit(cache=True, error_model="numpy", inline="always")
def _vector_model_inputs(p: np.ndarray, s: np.ndarray, n: int, u: np.ndarray,
                         model_fn) -> None:
    """``model_inputs`` of a table, a user's or a Python model, through the scratch
    vectors."""
    x0 = n * (SJ_SIZE + DL_SIZE) + G_SIZE
    for j in range(n):
        o = j * SJ_SIZE
        s[x0 + j] = s[o + D_DDQ_DEF]
        s[x0 + n + j] = s[o + D_DQ_USED]
        s[x0 + 2 * n + j] = s[o + D_Q_USED]
    kind = int(p[P_MODEL_KIND])
    if kind == MODEL_TABLE or kind == MODEL_USER:  # a table's RNEA or the user's model
        m0 = P_JOINTS + n * PJ_SIZE
        model_fn(p[m0:m0 + int(p[P_MODEL_SIZE])], s[x0:x0 + n], s[x0 + n:x0 + 2 * n],
                 s[x0 + 2 * n:x0 + 3 * n], s[x0 + 3 * n:x0 + 4 * n], s[_model_work(n):], 0)
    else:  # MODEL_PYTHON (evaluate_model's branch; the others never come here)
        m0 = P_JOINTS + n * PJ_SIZE
        python_model_call(int(p[P_MODEL_REF]), p[m0:m0 + int(p[P_MODEL_SIZE])], s[x0:x0 + n],
                          s[x0 + n:x0 + 2 * n], s[x0 + 2 * n:x0 + 3 * n],
                          s[x0 + 3 * n:x0 + 4 * n])
    for j in range(n):
        u[j] = s[x0 + 3 * n + j]


@njit(cache=True, error_model="numpy")
def _secant(p: np.ndarray, target: float, dq: np.ndarray, q: np.ndarray, x: np.ndarray,
            w: np.ndarray, model_fn) -> bool:
    """One joint: eq. 3b (``Psi~(ddq, dq, q) = u``) solved for ``ddq`` by the secant method
    from ``x[0]`` and ``x[0] + 1``; the result in ``x[0]``.

    Exact in one step (to rounding) for a model affine in ``ddq``, as eq. 31 and 33 are; a
    nonlinear one iterates until the model's input is within ``MODEL_INVERSION_TOLERANCE *
    (1 + |u|)`` of ``u``, at most ``MODEL_INVERSION_ITERATIONS`` steps; False (``x[0]``
    NaN) if it does not get there (a model flat in ``ddq``, or not monotonic near the start).
    Mirrors ``model_acceleration`` of firmware/src/rfpt.c with a ``model_fn`` hook."""
    a = w[0:1]
    out = w[1:2]
    one = a.shape[0]  # 1, not a literal: the model compiled once, as for n joints
    a[0] = x[0]
    evaluate_model(p, one, a, dq, q, out, model_fn)
    xa = a[0]
    ua = out[0]
    a[0] = xa + 1.0
    evaluate_model(p, one, a, dq, q, out, model_fn)
    xb = a[0]
    ub = out[0]
    for _ in range(MODEL_INVERSION_ITERATIONS):
        a[0] = xa + (target - ua) * (xb - xa) / (ub - ua)
        evaluate_model(p, one, a, dq, q, out, model_fn)
        if abs(out[0] - target) <= MODEL_INVERSION_TOLERANCE * (1.0 + abs(target)):
            x[0] = a[0]
            return True
        xa = xb
        ua = ub
        xb = a[0]
        ub = out[0]
    x[0] = math.nan
    return False


@njit(cache=True, error_model="numpy")
def _newton(p: np.ndarray, n: int, target: np.ndarray, dq: np.ndarray, q: np.ndarray,
            x: np.ndarray, w: np.ndarray, model_fn) -> bool:
    """n joints: eq. 3b solved for the accelerations by Newton's method from ``x`` with the
    Jacobian by unit forward differences (``J_ij = u_i(x + e_j) - u_i(x)``) and Gaussian
    elimination with partial pivoting; stopping rule as ``_secant``; the result in
    ``x``; ``w``: ``4 n + n^2`` entries of workspace."""
    u0 = w[0:n]
    u1 = w[n:2 * n]
    xt = w[2 * n:3 * n]
    r = w[3 * n:4 * n]
    jac = w[4 * n:4 * n + n * n].reshape((n, n))
    for _ in range(MODEL_INVERSION_ITERATIONS):
        evaluate_model(p, n, x, dq, q, u0, model_fn)
        done = True
        for i in range(n):
            if not abs(u0[i] - target[i]) <= MODEL_INVERSION_TOLERANCE * (1.0 + abs(target[i])):
                done = False
        if done:
            return True
        for j in range(n):
            for i in range(n):
                xt[i] = x[i]
            xt[j] = x[j] + 1.0
            evaluate_model(p, n, xt, dq, q, u1, model_fn)
            for i in range(n):
                jac[i, j] = u1[i] - u0[i]
        for i in range(n):
            r[i] = target[i] - u0[i]
        if not solve_in_place(jac, r, n):
            break
        for i in range(n):
            x[i] += r[i]
    for i in range(n):
        x[i] = math.nan
    return False


@njit(cache=True, error_model="numpy")
def solve_in_place(a: np.ndarray, b: np.ndarray, n: int) -> bool:
    """Solve ``a x = b`` (``n`` x ``n``) by Gaussian elimination with partial pivoting; ``x``
    into ``b``, ``a`` destroyed; False for a singular or non-finite ``a``."""
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[piv, k]):
                piv = i
        if not abs(a[piv, k]) > 0.0 or not math.isfinite(a[piv, k]):
            return False
        if piv != k:
            for j in range(n):
                a[k, j], a[piv, j] = a[piv, j], a[k, j]
            b[k], b[piv] = b[piv], b[k]
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            for j in range(k, n):
                a[i, j] -= f * a[k, j]
            b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, n):
            acc -= a[k, j] * b[j]
        b[k] = acc / a[k, k]
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations_vectors(s: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray,
                                                            np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """The scratch vectors of ``model_accelerations``: the result (and a numerical inverse's
    start), the velocities, the positions, the inputs, the workspace."""
    x0 = n * (SJ_SIZE + DL_SIZE) + G_SIZE
    return (s[x0:x0 + n], s[x0 + n:x0 + 2 * n], s[x0 + 2 * n:x0 + 3 * n],
            s[x0 + 3 * n:x0 + 4 * n], s[x0 + 4 * n:x0 + 8 * n + n * n])


@njit(cache=True, error_model="numpy")
def model_accelerations(p: np.ndarray, s: np.ndarray, n: int, model_fn,
                        controller_fn) -> bool:
    """The accelerations the approximate model maps given inputs to (eq. 3b inverted), on the
    scratch vectors of the state: inputs ``u`` in the fourth, the velocities and positions in
    the second and third, the start of a numerical inverse in the first, which receives the
    result.  Closed form for the built-in one-axis models and a table here; the arm's and the
    numerical ones (module docstring) through ``controller_fn``
    (``rfpt.controllers._dispatch.controller_function``: compiled only where a model needs
    them, ``other_model_accelerations``); returns False (the result NaN) when it does not
    converge."""
    x, dq, q, u, w = _accelerations_vectors(s, n)
    kind = int(p[P_MODEL_KIND])
    if kind == MODEL_JOINTS:
        ok = True
        for j in range(n):
            pj = P_JOINTS + j * PJ_SIZE
            x[j] = model_acceleration_at(int(p[pj + PJ_MODEL_KIND]), p, pj + PJ_MODEL, u[j],
                                         dq[j], q[j])
            ok = ok and math.isfinite(x[j])
        return ok
    if kind == MODEL_NONE:
        for j in range(n):
            x[j] = u[j]
        return True
    if kind == MODEL_TABLE:  # the table's forward dynamics (CRBA, Cholesky)
        m0 = P_JOINTS + n * PJ_SIZE
        model_fn(p[m0:m0 + int(p[P_MODEL_SIZE])], u, dq, q, x, s[_model_work(n):], 1)
        ok = True
        for j in range(n):
            ok = ok and math.isfinite(x[j])
        return ok
    if kind != MODEL_USER and kind != MODEL_PYTHON and kind != MODEL_ARM2:
        return False
    return controller_fn(OP_MODEL_ACCELERATIONS, p, s, x, dq, q, u, w, w, w, model_fn) != 0


@njit(cache=True, error_model="numpy")
def other_model_accelerations(p: np.ndarray, s: np.ndarray, n: int, model_fn) -> bool:
    """``model_accelerations`` of the closed-form arm (its forward dynamics) and of a user's or
    a Python model (the secant method for one joint, Newton's for n)."""
    x, dq, q, u, w = _accelerations_vectors(s, n)
    if int(p[P_MODEL_KIND]) == MODEL_ARM2:
        a1, a2 = arm2_forward_dynamics(p, P_JOINTS + 2 * PJ_SIZE, q[1], dq[0], dq[1], u[0],
                                       u[1])
        x[0] = a1
        x[1] = a2
        return math.isfinite(a1) and math.isfinite(a2)
    if n == 1:
        return _secant(p, u[0], dq, q, x, w, model_fn)
    return _newton(p, n, u, dq, q, x, w, model_fn)


ONE_AXIS_USER = 10
"""A one-axis baseline's model kind: a user's compiled model (through ``model_fn``)."""
ONE_AXIS_PYTHON = 11
"""A one-axis baseline's model kind: a model called in Python (registry key after the
parameters' size)."""


def pack_one_axis_model(p: np.ndarray, kind_at: int, size_at: int, params_at: int,
                        model: object, model_params: dict) -> None:
    """A one-axis baseline's model into its parameters: the built-in kind (``JOINT_MODELS``)
    and parameters, or a user's model (kind, size, parameters; a Python one's registry key at
    ``size_at + 1``)."""
    if isinstance(model, Model):
        p[kind_at] = ONE_AXIS_USER if model.compiled else ONE_AXIS_PYTHON
        p[size_at] = model.params.shape[0]
        p[params_at:params_at + model.params.shape[0]] = model.params
        if not model.compiled:
            p[size_at + 1] = key_of(model)
        return
    p[kind_at] = JOINT_MODELS[model]
    for i, name in enumerate(MODEL_PARAMETERS[model]):
        p[params_at + i] = model_params[name]


@njit(cache=True, error_model="numpy", inline="always")
def one_axis_input(p: np.ndarray, kind_at: int, size_at: int, params_at: int, ref_at: int,
                   ddq: float, dq: float, q: float, v: np.ndarray, model_fn) -> float:
    """A one-axis baseline's model input for the acceleration ``ddq`` (eq. 3b): a built-in
    model, or a user's (compiled through ``model_fn``, or in Python); ``v``: 4 entries of the
    caller's scratch."""
    kind = int(p[kind_at])
    if kind != ONE_AXIS_USER and kind != ONE_AXIS_PYTHON:
        return inverse_model_at(kind, p, params_at, ddq, dq, q)
    v[0] = ddq
    v[1] = dq
    v[2] = q
    mp = p[params_at:params_at + int(p[size_at])]
    if kind == ONE_AXIS_USER:
        model_fn(mp, v[0:1], v[1:2], v[2:3], v[3:4], v[4:4], 0)
    else:
        python_model_call(int(p[ref_at]), mp, v[0:1], v[1:2], v[2:3], v[3:4])
    return v[3]
