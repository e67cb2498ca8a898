"""Compiled dispatch over plant kinds and approximate models, and the RK4 integrator.

Plants are identified by an integer kind and carry their parameters as a float array so that a
single compiled loop (and the batch engine) serves all of them.  A plant's state vector starts
with position and velocity; further entries (e.g. a motor current) follow.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._motor import motor_rhs
from ._rk4 import rk4, stack_array
from ._vdp import van_der_pol_acceleration, van_der_pol_inverse

PLANT_VAN_DER_POL = 0
"""Kind code of the van der Pol oscillator; parameters ``[k, a, b1, b2, m]``; state ``[q, dq]``."""

PLANT_DC_MOTOR = 1
"""Kind code of the DC gear motor with a quasi-static armature current (``L = 0``);
parameters: layout ``MP_*`` of ``rfpt.plants._motor``; input: signed PWM duty; state
``[q, w]``."""
PLANT_DC_MOTOR_INDUCTIVE = 2
"""Kind code of the DC gear motor with its armature inductance; state ``[q, w, i]``."""

PLANT_ARM2 = 3
"""Kind code of the closed-form benchmark arm (docs/robots.md §3); parameters ``[a1, a2, a3,
a4, fv]`` (layout ``ARM2``); state ``[q1, q2, dq1, dq2]``; inputs: the two joint torques."""

PLANT_TABLE = 4
"""Kind code of a rigid-body table plant (docs/robots.md, "The rigid-body table"): parameters
the table's packed ``data`` (``rfpt.plants._rigid_body_layout``), state ``[q, dq]`` of
``2 n`` entries, inputs the ``n`` joint torques; forward dynamics by the table's CRBA and
Cholesky (``rfpt.plants._table_loop``)."""

PLANT_STATE_SIZE = {PLANT_VAN_DER_POL: 2, PLANT_DC_MOTOR: 2, PLANT_DC_MOTOR_INDUCTIVE: 3,
                    PLANT_ARM2: 4}
"""Length of the state vector of each plant kind (a table plant's: ``2 n``, from its table)."""

MAX_PLANT_STATE = 3
"""Largest plant state vector (position, velocity and one more, e.g. a motor current)."""

MODEL_VAN_DER_POL = 0
"""Approximate model kind: eq. 31 inverted; parameters ``[k, a, b1, b2, m]``."""
MODEL_AFFINE = 1
"""Approximate model kind: ``Q = A_m q_def + B_m`` (eq. 33); parameters ``[A_m, B_m]``."""


@njit(cache=True, error_model="numpy", inline="always")
def plant_rhs(kind: int, p: np.ndarray, x0: float, x1: float, x2: float, u: float,
              t: float) -> tuple[float, float, float]:
    """Time derivative of the plant state ``(x0, x1, x2)`` under input ``u``, in scalars.

    Plants with two states ignore ``x2`` and return 0 for its derivative.  Scalars keep the
    integrator in registers: no arrays, no reference counting on the hot path.
    """
    if kind == PLANT_VAN_DER_POL:
        return x1, van_der_pol_acceleration(p[0], p[1], p[2], p[3], p[4], x0, x1, u), 0.0
    elif kind == PLANT_DC_MOTOR:
        return motor_rhs(p, False, x0, x1, x2, u)
    elif kind == PLANT_DC_MOTOR_INDUCTIVE:
        return motor_rhs(p, True, x0, x1, x2, u)
    return np.nan, np.nan, np.nan


@njit(cache=True, error_model="numpy", inline="always")
def plant_derivative(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float,
                     dx: np.ndarray) -> None:
    """Write the time derivative of the plant state ``x`` under input ``u`` into ``dx``."""
    n = x.shape[0]
    d0, d1, d2 = plant_rhs(kind, p, x[0], x[1], x[2] if n > 2 else 0.0, u, t)
    dx[0] = d0
    dx[1] = d1
    if n > 2:
        dx[2] = d2


@njit(cache=True, error_model="numpy", inline="always")
def _stage(data: tuple, x: np.ndarray, t: float, dx: np.ndarray) -> None:
    """``rk4``'s derivative of a built-in plant, ``data = (kind, p, u)``: ``plant_rhs`` on
    the ``MAX_PLANT_STATE`` entries of ``x`` (a two-state plant's third stays 0)."""
    kind, p, u = data
    dx[0], dx[1], dx[2] = plant_rhs(kind, p, x[0], x[1], x[2], u, t)


@njit(cache=True, error_model="numpy", inline="always")
def rk4_steps(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float, h: float,
              n_steps: int) -> None:
    """``n_steps`` classical Runge-Kutta steps (``rfpt.plants._rk4``) of length ``h`` [s] from
    time ``t`` with ``u`` held; ``x`` updated in place.

    The state and the stages in stack arrays of ``MAX_PLANT_STATE`` entries, which the
    compiler keeps in registers: no allocation on the hot path.
    """
    n = x.shape[0]
    xs = stack_array(MAX_PLANT_STATE)
    xs[0] = x[0]
    xs[1] = x[1]
    xs[2] = x[2] if n > 2 else 0.0
    rk4(_stage, (kind, p, u), xs, t, h, n_steps, stack_array(MAX_PLANT_STATE),
        stack_array(MAX_PLANT_STATE), stack_array(MAX_PLANT_STATE),
        stack_array(MAX_PLANT_STATE), stack_array(MAX_PLANT_STATE))
    x[0] = xs[0]
    x[1] = xs[1]
    if n > 2:
        x[2] = xs[2]


@njit(cache=True, error_model="numpy", inline="always")
def plant_advance(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float, h: float,
                  n_steps: int, work: np.ndarray) -> None:
    """Advance a built-in plant by ``n_steps`` RK4 steps of ``h`` [s] with ``u`` held
    (``rk4_steps``); ``work`` (the scratch a user plant's integrator needs) is unused.

    With ``plant_derivative``, the plant hook of the compiled loop
    (``rfpt.sim._kernel``).
    """
    rk4_steps(kind, p, x, u, t, h, n_steps)


@njit(cache=True, error_model="numpy", inline="always")
def rk4_step(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float, h: float) -> None:
    """One classical Runge-Kutta step of length ``h`` [s] with ``u`` held (``rk4_steps``)."""
    rk4_steps(kind, p, x, u, t, h, 1)


@njit(cache=True, error_model="numpy", inline="always")
def inverse_model_at(kind: int, p: np.ndarray, i0: int, ddq: float, dq: float,
                     q: float) -> float:
    """Control input that the approximate model (Psi~, eq. 2a/3b) computes for ``ddq``;
    its parameters are ``p[i0:]``."""
    if kind == MODEL_VAN_DER_POL:
        return van_der_pol_inverse(p[i0], p[i0 + 1], p[i0 + 2], p[i0 + 3], p[i0 + 4], ddq, dq,
                                   q)
    elif kind == MODEL_AFFINE:
        return p[i0] * ddq + p[i0 + 1]
    return np.nan


@njit(cache=True, error_model="numpy", inline="always")
def model_acceleration_at(kind: int, p: np.ndarray, i0: int, u: float, dq: float,
                          q: float) -> float:
    """Acceleration the approximate model (Psi~, eq. 3b) maps the input ``u`` to: the inverse
    of ``inverse_model_at`` (eq. 31 for the van der Pol model, ``(Q - B_m) / A_m`` for the
    quasi model-free eq. 33); its parameters are ``p[i0:]``."""
    if kind == MODEL_VAN_DER_POL:
        return van_der_pol_acceleration(p[i0], p[i0 + 1], p[i0 + 2], p[i0 + 3], p[i0 + 4], q, dq,
                                        u)
    elif kind == MODEL_AFFINE:
        return (u - p[i0 + 1]) / p[i0]
    return np.nan


@njit(cache=True, error_model="numpy")
def inverse_model(kind: int, p: np.ndarray, ddq: float, dq: float, q: float) -> float:
    """Control input that the approximate model (Psi~, eq. 2a/3b) computes for ``ddq``."""
    return inverse_model_at(kind, p, 0, ddq, dq, q)
