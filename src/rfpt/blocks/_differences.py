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
