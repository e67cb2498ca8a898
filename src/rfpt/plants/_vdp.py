"""The van der Pol oscillator of the paper's simulation (eq. 31, Table 1).

``q'' = (-k q + b1 (a^2 - q^2) q' - b2 q' + Q) / m`` with ``q`` [m] the spring expansion and
``Q`` [N] the control force.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit


class VanDerPolParams(NamedTuple):
    """Parameters of eq. 31 (SI)."""

    k: float
    """Linear spring stiffness [N/m]."""
    a: float
    """Limit separating damped and excited operation [m]."""
    b1: float
    """Damping/excitation coefficient [N s/m^3]."""
    b2: float
    """Damping coefficient [N s/m]."""
    m: float
    """Mass [kg]."""


PAPER_EXACT = VanDerPolParams(k=150.0, a=1.2, b1=1.5, b2=2.5, m=1.5)
"""Table 1, exact values: the simulated plant."""
PAPER_APPROXIMATE = VanDerPolParams(k=100.0, a=1.0, b1=1.0, b2=2.0, m=1.0)
"""Table 1, approximate values: the controller's model."""


@njit(cache=True, error_model="numpy", inline="always")
def van_der_pol_acceleration(k: float, a: float, b1: float, b2: float, m: float, q: float,
                             dq: float, force: float) -> float:
    """Acceleration [m/s^2] of the van der Pol oscillator under ``force`` [N], eq. 31."""
    return (-k * q + b1 * (a * a - q * q) * dq - b2 * dq + force) / m


@njit(cache=True, error_model="numpy")
def van_der_pol_inverse(k: float, a: float, b1: float, b2: float, m: float, ddq: float,
                        dq: float, q: float) -> float:
    """Force [N] that eq. 31 needs for acceleration ``ddq``: the inverse model Psi (eq. 1, 3b)."""
    return m * ddq + k * q - b1 * (a * a - q * q) * dq + b2 * dq
