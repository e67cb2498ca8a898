"""The identified one-axis models: their equations (the project's, reused where they exist)
and their linear-in-parameters form.

=============  ===================================================  ===========================
model          equation (u the logged command)                      parameters (regressor)
=============  ===================================================  ===========================
affine         ``u = m q'' + d q' + c tanh(q'/w_c) + o``            m, d, c, o
               (viscous and Coulomb friction as                     (q'', q', tanh(q'/w_c), 1)
               ``rfpt.plants.friction_torque``, an offset)
van_der_pol    eq. 31: ``u = m q'' + k q - b1 (a^2 - q^2) q' +      m, k, c1 = b2 - b1 a^2, b1
               b2 q'``                                              (q'', q, q', q^2 q')
dc_motor       the H-bridge motor of ``rfpt.plants`` (``L = 0``)  a = R J/(k_t g_v),
               in PWM counts: ``u = a q'' + d q' + c tanh(q'/w_c)    d, c, s, o
               + s q + o``, with ``g_v = U_s / u_max``, so ``J =    (q'', q', tanh(q'/w_c), q, 1)
               a k_t g_v / R``, ``b = d k_t g_v / R - k_t k_e / R``,
               ``T_c = c k_t g_v / R``, ``k_spring = s k_t g_v / R``,
               ``q_rest = -o / s``
=============  ===================================================  ===========================

``w_c = COULOMB_SPEED`` (the smoothing of the shipped motor scenarios).  The van der Pol's
``a`` and ``b2`` enter eq. 31 only through ``b2 - b1 a^2``: the identified scenario writes the
equivalent ``b2 = c1, a = 0`` when ``c1 >= 0``, else ``b2 = 0, a = sqrt(-c1 / b1)``.  The
motor's torque constant, back-EMF constant and resistance are not identifiable from position
and PWM (the mechanical equation scales with ``k_t``): they are the datasheet's (the
``--scenario`` given), as are the supply and the PWM full scale.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

COULOMB_SPEED = 0.02
"""Smoothing speed ``w_c`` [rad/s or m/s] of the identified Coulomb friction."""

MODEL_COLUMNS = {
    "affine": ("m", "d", "c", "o"),
    "van_der_pol": ("m", "k", "c1", "b1"),
    "dc_motor": ("a", "d", "c", "s", "o"),
}
"""Parameters of each model's linear-in-parameters form, in regressor column order."""


def regressor(kind: str, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """The regressor ``Y`` (rows: samples, columns: ``MODEL_COLUMNS[kind]``) with
    ``u = Y theta`` (module docstring)."""
    coulomb = np.tanh(dq / COULOMB_SPEED)
    one = np.ones_like(q)
    if kind == "affine":
        return np.column_stack([ddq, dq, coulomb, one])
    if kind == "van_der_pol":
        return np.column_stack([ddq, q, dq, q * q * dq])
    return np.column_stack([ddq, dq, coulomb, q, one])


@njit(cache=True, error_model="numpy")
def affine_friction_inverse(ddq: float, dq: float, q: float, p: np.ndarray) -> float:
    """``u = m q'' + d q' + c tanh(q'/w_c) + o`` with ``p = [m, d, c, o, w_c]``: the
    identified affine model's inverse (a ``rfpt.Model`` function)."""
    return p[0] * ddq + p[1] * dq + p[2] * math.tanh(dq / p[4]) + p[3]


@njit(cache=True, error_model="numpy")
def affine_friction_rhs(t: float, x: np.ndarray, u: float, p: np.ndarray,
                        dx: np.ndarray) -> None:
    """The affine model as a plant: ``q'' = (u - d q' - c tanh(q'/w_c) - o) / m``,
    ``p = [m, d, c, o, w_c]`` (a ``rfpt.Plant.from_function`` right-hand side)."""
    dx[0] = x[1]
    dx[1] = (u - p[1] * x[1] - p[2] * math.tanh(x[1] / p[4]) - p[3]) / p[0]


@njit(cache=True, error_model="numpy")
def motor_pwm_inverse(ddq: float, dq: float, q: float, p: np.ndarray) -> float:
    """The identified DC motor's inverse in PWM counts,
    ``u = a q'' + d q' + c tanh(q'/w_c) + s q + o`` with ``p = [a, d, c, s, o]`` and
    ``w_c = COULOMB_SPEED`` (a ``rfpt.Model`` function)."""
    return p[0] * ddq + p[1] * dq + p[2] * math.tanh(dq / COULOMB_SPEED) + p[3] * q + p[4]


def predict(kind: str, theta: np.ndarray, q: np.ndarray, dq: np.ndarray,
            ddq: np.ndarray) -> np.ndarray:
    """``Y theta``: the command the model needs along a motion."""
    return regressor(kind, q, dq, ddq) @ theta
