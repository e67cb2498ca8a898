"""Compiled dispatch over plant kinds and approximate models, and the RK4 integrator.

Plants are identified by an integer kind and carry their parameters as a float array so that a
single compiled loop (and the batch engine) serves all of them.  A plant's state vector starts
with position and velocity; further entries (e.g. a motor current) follow.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._motor import motor_rhs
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
def rk4_steps(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float, h: float,
              n_steps: int) -> None:
    """``n_steps`` classical Runge-Kutta steps of length ``h`` [s] from time ``t`` with ``u``
    held; ``x`` updated in place.

    Written on scalars (states of up to ``MAX_PLANT_STATE`` entries), the state kept in
    registers between the steps: no allocation, no array views on the hot path.
    """
    n = x.shape[0]
    a0 = x[0]
    a1 = x[1]
    a2 = x[2] if n > 2 else 0.0
    hh = 0.5 * h
    for j in range(n_steps):
        tj = t + j * h
        k10, k11, k12 = plant_rhs(kind, p, a0, a1, a2, u, tj)
        k20, k21, k22 = plant_rhs(kind, p, a0 + hh * k10, a1 + hh * k11, a2 + hh * k12, u,
                                  tj + hh)
        k30, k31, k32 = plant_rhs(kind, p, a0 + hh * k20, a1 + hh * k21, a2 + hh * k22, u,
                                  tj + hh)
        k40, k41, k42 = plant_rhs(kind, p, a0 + h * k30, a1 + h * k31, a2 + h * k32, u, tj + h)
        a0 = a0 + h / 6.0 * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
        a1 = a1 + h / 6.0 * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
        a2 = a2 + h / 6.0 * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
    x[0] = a0
    x[1] = a1
    if n > 2:
        x[2] = a2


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
