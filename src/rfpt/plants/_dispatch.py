"""Compiled dispatch over plant kinds and approximate models, and the RK4 integrator.

Plants are identified by an integer kind and carry their parameters as a float array so that a
single compiled loop (and the batch engine) serves all of them.  A plant's state vector starts
with position and velocity; further entries (e.g. a motor current) follow.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._motor import motor_derivative
from ._vdp import van_der_pol_acceleration, van_der_pol_inverse

PLANT_VAN_DER_POL = 0
"""Kind code of the van der Pol oscillator; parameters ``[k, a, b1, b2, m]``; state ``[q, dq]``."""

PLANT_DC_MOTOR = 1
"""Kind code of the DC gear motor with a quasi-static armature current (``L = 0``);
parameters: layout ``MP_*`` of ``rfpt.plants._motor``; input: signed PWM duty; state
``[q, w]``."""
PLANT_DC_MOTOR_INDUCTIVE = 2
"""Kind code of the DC gear motor with its armature inductance; state ``[q, w, i]``."""

PLANT_STATE_SIZE = {PLANT_VAN_DER_POL: 2, PLANT_DC_MOTOR: 2, PLANT_DC_MOTOR_INDUCTIVE: 3}
"""Length of the state vector of each plant kind."""

MAX_PLANT_STATE = 4
"""Largest plant state vector; the integrator's work arrays have this many columns."""

MODEL_VAN_DER_POL = 0
"""Approximate model kind: eq. 31 inverted; parameters ``[k, a, b1, b2, m]``."""
MODEL_AFFINE = 1
"""Approximate model kind: ``Q = A_m q_def + B_m`` (eq. 33); parameters ``[A_m, B_m]``."""


@njit(cache=True, inline="always")  # performance: no call, fewer refcounts
def plant_derivative(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float,
                     dx: np.ndarray) -> None:
    """Write the time derivative of the plant state ``x`` under input ``u`` into ``dx``."""
    if kind == PLANT_VAN_DER_POL:
        dx[0] = x[1]
        dx[1] = van_der_pol_acceleration(p[0], p[1], p[2], p[3], p[4], x[0], x[1], u)
    elif kind == PLANT_DC_MOTOR or kind == PLANT_DC_MOTOR_INDUCTIVE:
        motor_derivative(p, x, u, dx)
    else:
        for i in range(x.shape[0]):
            dx[i] = np.nan


@njit(cache=True, inline="always")  # performance: no call, fewer refcounts
def rk4_step(kind: int, p: np.ndarray, x: np.ndarray, u: float, t: float, h: float,
             work: np.ndarray) -> None:
    """One classical Runge-Kutta step of length ``h`` [s] with ``u`` held; ``x`` in place.

    ``work`` has shape ``(5, n)`` at least (no allocation on the hot path).
    """
    n = x.shape[0]
    k1 = work[0, :n]
    k2 = work[1, :n]
    k3 = work[2, :n]
    k4 = work[3, :n]
    tmp = work[4, :n]
    plant_derivative(kind, p, x, u, t, k1)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * h * k1[i]
    plant_derivative(kind, p, tmp, u, t + 0.5 * h, k2)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * h * k2[i]
    plant_derivative(kind, p, tmp, u, t + 0.5 * h, k3)
    for i in range(n):
        tmp[i] = x[i] + h * k3[i]
    plant_derivative(kind, p, tmp, u, t + h, k4)
    for i in range(n):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def inverse_model(kind: int, p: np.ndarray, ddq: float, dq: float, q: float) -> float:
    """Control input that the approximate model (Psi~, eq. 2a/3b) computes for ``ddq``."""
    if kind == MODEL_VAN_DER_POL:
        return van_der_pol_inverse(p[0], p[1], p[2], p[3], p[4], ddq, dq, q)
    elif kind == MODEL_AFFINE:
        return p[0] * ddq + p[1]
    return np.nan
