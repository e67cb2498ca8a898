"""The RFPT deformation of the desired acceleration (eq. 15) and its convergence (eq. 17-21).

The deformation maps the previous deformed acceleration ``q_def_prev`` [m/s^2 or rad/s^2],
the realized acceleration that answered it ``q_real_prev`` and the present desired one
``q_des`` to the new deformed acceleration::

    G = (q_def_prev + K_c) [1 + B_c tanh(A_c (q_real_prev - q_des))] - K_c        (eq. 15)

``K_c`` is in acceleration units, ``A_c`` in their inverse, ``B_c = +-1``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def deformation(q_def_prev: float, q_real_prev: float, q_des: float, k_c: float, b_c: float,
                a_c: float) -> float:
    """Deformed acceleration of this cycle, eq. 15."""
    return (q_def_prev + k_c) * (1.0 + b_c * math.tanh(a_c * (q_real_prev - q_des))) - k_c


@njit(cache=True, error_model="numpy")
def deformation_mismatch(q_def_prev: float, q_def_next: float, k_c: float, b_c: float,
                         a_c: float) -> float:
    """Eq. 15 solved for the mismatch: the ``q_des - q_real_prev`` at which the deformation
    moves from ``q_def_prev`` to ``q_def_next`` in one cycle,
    ``-artanh(((q_def_next + K_c) / (q_def_prev + K_c) - 1) / B_c) / A_c``.

    Zero for ``q_def_next == q_def_prev`` (the fixed point); not finite when one cycle cannot
    make that step (``|artanh| argument >= 1``, or ``q_def_prev = -K_c``).
    """
    x = ((q_def_next + k_c) / (q_def_prev + k_c) - 1.0) / b_c
    if not abs(x) < 1.0:
        return math.nan
    return -math.atanh(x) / a_c


@njit(cache=True, error_model="numpy")
def deformation_slope(q_def_prev: float, q_real_prev: float, q_des: float, response_slope: float,
                      k_c: float, b_c: float, a_c: float) -> float:
    """Derivative ``G'`` of the iteration with respect to ``q_def_prev``, eq. 21.

    ``response_slope`` is ``F' = d q_real / d q_def`` of the response function (eq. 16).
    The iteration contracts near its fixed point where ``|G'| < 1`` (eq. 19-20).
    """
    arg = a_c * (q_real_prev - q_des)
    ch = math.cosh(arg)
    tanh_term = 1.0 + b_c * math.tanh(arg)
    return tanh_term + (q_def_prev + k_c) * b_c * a_c * response_slope / (ch * ch)




def false_fixed_point(k_c: float) -> float:
    """The "false" stationary fixed point of eq. 15, ``q_def = -K_c`` (paper §2.2)."""
    return -float(k_c)


def linear_response_fixed_point(q_des: float, slope: float, offset: float) -> float:
    """The dynamic fixed point of eq. 15 for an affine response ``F(x) = slope x + offset``.

    It is where the response equals the desired acceleration, ``F(q*) = q_des`` (paper §2.2).
    """
    if slope == 0:
        raise ValueError("response slope F' must be nonzero: the system is not controllable")
    return (q_des - offset) / slope


def contraction_factor_at_fixed_point(q_fixed: float, response_slope: float, k_c: float,
                                      b_c: float, a_c: float) -> float:
    """``G'`` at the dynamic fixed point, ``1 + B_c A_c (q* + K_c) F'`` (eq. 21 with tanh = 0)."""
    return float(1.0 + b_c * a_c * (q_fixed + k_c) * response_slope)


def iterate_deformation(response, q_des: float, q_def0: float, n: int, k_c: float, b_c: float,
                        a_c: float) -> np.ndarray:
    """Iterate eq. 15 ``n`` times on a static response function ``response(q_def)`` (eq. 17).

    Returns the sequence of deformed accelerations, starting with ``q_def0``.
    """
    out = np.empty(n + 1)
    out[0] = q_def0
    x = float(q_def0)
    for i in range(n):
        x = deformation(x, float(response(x)), q_des, k_c, b_c, a_c)
        out[i + 1] = x
    return out
