"""Second-order backward differences for velocity and acceleration (eq. 32a, 32b).

Both are exact on polynomials of degree two (32a) and three (32b) sampled every ``dt`` [s];
on noisy positions they amplify white noise of standard deviation ``sigma`` to
``sigma * sqrt(26) / (2 dt)`` and ``sigma * sqrt(46) / dt**2``.
"""

from __future__ import annotations

import math

from numba import njit

VELOCITY_NOISE_GAIN = math.sqrt(3.0**2 + 4.0**2 + 1.0**2) / 2.0
"""Standard deviation of eq. 32a per unit white position noise, times ``dt`` [dimensionless]."""
ACCELERATION_NOISE_GAIN = math.sqrt(2.0**2 + 5.0**2 + 4.0**2 + 1.0**2)
"""Standard deviation of eq. 32b per unit white position noise, times ``dt**2``."""


@njit(cache=True, error_model="numpy")
def backward_velocity(q0: float, q1: float, q2: float, dt: float) -> float:
    """Velocity from the three newest positions, eq. 32a.

    ``(3 q(t) - 4 q(t - dt) + q(t - 2 dt)) / (2 dt)``; ``q0`` is the newest sample.
    """
    return (3.0 * q0 - 4.0 * q1 + q2) / (2.0 * dt)


@njit(cache=True, error_model="numpy")
def backward_acceleration(q0: float, q1: float, q2: float, q3: float, dt: float) -> float:
    """Acceleration from the four newest positions, eq. 32b.

    ``(2 q(t) - 5 q(t - dt) + 4 q(t - 2 dt) - q(t - 3 dt)) / dt**2``; ``q0`` is the newest.
    """
    return (2.0 * q0 - 5.0 * q1 + 4.0 * q2 - q3) / (dt * dt)


@njit(cache=True, error_model="numpy")
def backward_velocity_unequal(q0: float, q1: float, q2: float, h1: float, h2: float) -> float:
    """Eq. 32a on unequally spaced samples: the derivative at the newest instant of the
    quadratic through the three newest positions.

    ``h1 = t_0 - t_1`` and ``h2 = t_1 - t_2`` [s] are the measured spacings (``q0`` at
    ``t_0``, the newest).  The weights are the Lagrange (Fornberg) finite-difference weights for
    an arbitrary grid (B. Fornberg, "Generation of finite difference formulas on arbitrarily
    spaced grids", Math. Comp. 51 (1988) 699-706):
    ``q0 (2 h1 + h2) / (h1 (h1 + h2)) - q1 (h1 + h2) / (h1 h2) + q2 h1 / (h2 (h1 + h2))``;
    with ``h1 = h2 = dt`` this is eq. 32a.
    """
    s = h1 + h2
    return (q0 * (2.0 * h1 + h2) / (h1 * s) - q1 * s / (h1 * h2) + q2 * h1 / (h2 * s))


@njit(cache=True, error_model="numpy")
def backward_acceleration_unequal(q0: float, q1: float, q2: float, q3: float, h1: float,
                                  h2: float, h3: float) -> float:
    """Eq. 32b on unequally spaced samples: the second derivative at the newest instant of the
    cubic through the four newest positions.

    ``h1, h2, h3`` [s] are the spacings ``t_0 - t_1``, ``t_1 - t_2``, ``t_2 - t_3``.  With the
    offsets ``d_j = t_j - t_0`` the weight of ``q_j`` is the second derivative at 0 of its
    Lagrange polynomial, ``-2 (sum_{m != j} d_m) / prod_{m != j} (d_j - d_m)`` (Fornberg 1988,
    as ``backward_velocity_unequal``); exact on cubics, and eq. 32b when
    ``h1 = h2 = h3 = dt``.

    The controllers do not use it in the loop: weights that change from cycle to cycle turn
    a quantized position's error into low-frequency acceleration error, and a timed RFPT step
    keeps eq. 32b per nominal cycle (docs/conventions.md §3.11).
    """
    d1 = -h1
    d2 = d1 - h2
    d3 = d2 - h3
    w0 = -2.0 * (d1 + d2 + d3) / ((-d1) * (-d2) * (-d3))
    w1 = -2.0 * (d2 + d3) / (d1 * (d1 - d2) * (d1 - d3))
    w2 = -2.0 * (d1 + d3) / (d2 * (d2 - d1) * (d2 - d3))
    w3 = -2.0 * (d1 + d2) / (d3 * (d3 - d1) * (d3 - d2))
    return w0 * q0 + w1 * q1 + w2 * q2 + w3 * q3
