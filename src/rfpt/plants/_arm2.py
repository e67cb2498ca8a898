"""The Slotine-Li two-link benchmark arm in closed form (docs/robots.md §3).

Two links in a horizontal plane (no gravity), joint angles ``q1, q2`` [rad], torques
``tau1, tau2`` [N m].  With the lumped parameters ``a1..a4`` [kg m^2] and the viscous joint
friction ``fv`` [N m s]::

    H11 = a1 + 2 a3 cos q2 + 2 a4 sin q2,  H12 = H21 = a2 + a3 cos q2 + a4 sin q2,  H22 = a2
    h   = a3 sin q2 - a4 cos q2
    tau1 = H11 ddq1 + H12 ddq2 - h dq2 dq1 - h (dq1 + dq2) dq2 + fv dq1
    tau2 = H21 ddq1 + H22 ddq2 + h dq1^2                      + fv dq2

(Slotine & Li, *Applied Nonlinear Control*, 1991, Example 9.2; docs/robots.md §3.)  The
parameter array of the compiled functions is ``[a1, a2, a3, a4, fv]`` (layout ``ARM2``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._layout import Layout
from .._trig import sincos
from .._validate import number

ARM2 = Layout(("a1", 1), ("a2", 1), ("a3", 1), ("a4", 1), ("fv", 1))
"""Parameter layout of the closed-form arm: lumped inertias [kg m^2], viscous friction."""
A1, A2, A3, A4, FV = ARM2.offsets("a1", "a2", "a3", "a4", "fv")
N_ARM2 = ARM2.size


@dataclass(frozen=True)
class Arm2Parameters:
    """Physical parameters of the benchmark arm (docs/robots.md §3; defaults: the exact arm).

    Attributes
    ----------
    m1, l1, lc1, i1 : float
        Link 1 mass [kg], length [m], centre-of-mass distance from joint 1 [m], inertia
        about its centre of mass [kg m^2].
    me, lce, ie : float
        Link 2 with its load: mass [kg], centre-of-mass distance from joint 2 [m], inertia
        about its centre of mass [kg m^2].
    delta_e : float
        Angle of link 2's centre of mass off the link axis [rad].
    fv : float
        Viscous joint friction [N m s] (both joints).
    """

    m1: float = 1.0
    l1: float = 1.0
    lc1: float = 0.5
    i1: float = 0.12
    me: float = 2.0
    lce: float = 0.6
    ie: float = 0.25
    delta_e: float = math.radians(30.0)
    fv: float = 0.5

    def __post_init__(self) -> None:
        for name in ("m1", "l1", "lc1", "i1", "me", "lce", "ie"):
            number(f"arm.{name}", getattr(self, name), gt=0.0)
        number("arm.delta_e", self.delta_e)
        number("arm.fv", self.fv, ge=0.0)

    @classmethod
    def approximate(cls) -> Arm2Parameters:
        """The controller's wrong model of docs/robots.md §3 (unknown load, no friction)."""
        return cls(m1=1.0, l1=1.0, lc1=0.5, i1=0.10, me=1.0, lce=0.5, ie=0.15, delta_e=0.0,
                   fv=0.0)

    def lumped(self) -> np.ndarray:
        """``[a1, a2, a3, a4]`` [kg m^2], docs/robots.md §3."""
        return lumped_parameters(self.m1, self.l1, self.lc1, self.i1, self.me, self.lce,
                                 self.ie, self.delta_e)

    def pack(self) -> np.ndarray:
        """``[a1, a2, a3, a4, fv]``: the array the compiled functions read (layout ``ARM2``)."""
        return np.concatenate([self.lumped(), [self.fv]])


def lumped_parameters(m1: float, l1: float, lc1: float, i1: float, me: float, lce: float,
                      ie: float, delta_e: float) -> np.ndarray:
    """Lumped parameters ``a1..a4`` of the arm (Slotine & Li Example 9.2; docs/robots.md §3).

    ``a1 = I1 + m1 lc1^2 + Ie + me lce^2 + me l1^2``, ``a2 = Ie + me lce^2``,
    ``a3 = me l1 lce cos(delta_e)``, ``a4 = me l1 lce sin(delta_e)``.
    """
    a1 = i1 + m1 * lc1 ** 2 + ie + me * lce ** 2 + me * l1 ** 2
    a2 = ie + me * lce ** 2
    a3 = me * l1 * lce * math.cos(delta_e)
    a4 = me * l1 * lce * math.sin(delta_e)
    return np.array([a1, a2, a3, a4])


@njit(cache=True, error_model="numpy", inline="always")
def arm2_mass_matrix_cs(p: np.ndarray, i0: int, c2: float, s2: float
                        ) -> tuple[float, float, float]:
    """``(H11, H12, H22)`` [kg m^2] from ``c2 = cos q2``, ``s2 = sin q2``, docs/robots.md §3."""
    h12 = p[i0 + A2] + p[i0 + A3] * c2 + p[i0 + A4] * s2
    return p[i0 + A1] + 2.0 * p[i0 + A3] * c2 + 2.0 * p[i0 + A4] * s2, h12, p[i0 + A2]


@njit(cache=True, error_model="numpy", inline="always")
def arm2_mass_matrix(p: np.ndarray, i0: int, q2: float) -> tuple[float, float, float]:
    """``(H11, H12, H22)`` of the arm's inertia matrix [kg m^2], docs/robots.md §3."""
    s2, c2 = sincos(q2)
    return arm2_mass_matrix_cs(p, i0, c2, s2)


@njit(cache=True, error_model="numpy", inline="always")
def arm2_bias_cs(p: np.ndarray, i0: int, c2: float, s2: float, dq1: float,
                 dq2: float) -> tuple[float, float]:
    """Velocity terms of the torques (Coriolis, centrifugal, viscous friction) [N m] from
    ``cos q2``, ``sin q2``, docs/robots.md §3: ``tau = H ddq + bias``."""
    h = p[i0 + A3] * s2 - p[i0 + A4] * c2
    fv = p[i0 + FV]
    return (-h * dq2 * dq1 - h * (dq1 + dq2) * dq2 + fv * dq1,
            h * dq1 * dq1 + fv * dq2)


@njit(cache=True, error_model="numpy", inline="always")
def arm2_bias(p: np.ndarray, i0: int, q2: float, dq1: float, dq2: float) -> tuple[float, float]:
    """Velocity terms of the torques [N m] (``arm2_bias_cs`` at ``q2``)."""
    s2, c2 = sincos(q2)
    return arm2_bias_cs(p, i0, c2, s2, dq1, dq2)


@njit(cache=True, error_model="numpy", inline="always")
def arm2_inverse_dynamics(p: np.ndarray, i0: int, q2: float, dq1: float, dq2: float,
                          ddq1: float, ddq2: float) -> tuple[float, float]:
    """Joint torques [N m] for the accelerations ``ddq`` [rad/s^2], docs/robots.md §3."""
    s2, c2 = sincos(q2)
    h11, h12, h22 = arm2_mass_matrix_cs(p, i0, c2, s2)
    b1, b2 = arm2_bias_cs(p, i0, c2, s2, dq1, dq2)
    return h11 * ddq1 + h12 * ddq2 + b1, h12 * ddq1 + h22 * ddq2 + b2


@njit(cache=True, error_model="numpy", inline="always")
def arm2_forward_dynamics_cs(p: np.ndarray, i0: int, c2: float, s2: float, dq1: float,
                             dq2: float, tau1: float, tau2: float) -> tuple[float, float]:
    """Joint accelerations [rad/s^2] under the torques ``tau`` [N m] from ``cos q2``,
    ``sin q2``: ``H^-1 (tau - bias)`` (docs/robots.md §3; the 2x2 system in closed form)."""
    h11, h12, h22 = arm2_mass_matrix_cs(p, i0, c2, s2)
    b1, b2 = arm2_bias_cs(p, i0, c2, s2, dq1, dq2)
    r1 = tau1 - b1
    r2 = tau2 - b2
    inv_det = 1.0 / (h11 * h22 - h12 * h12)
    return (h22 * r1 - h12 * r2) * inv_det, (h11 * r2 - h12 * r1) * inv_det


@njit(cache=True, error_model="numpy", inline="always")
def arm2_forward_dynamics(p: np.ndarray, i0: int, q2: float, dq1: float, dq2: float,
                          tau1: float, tau2: float) -> tuple[float, float]:
    """Joint accelerations [rad/s^2] under the torques ``tau`` [N m]: ``H^-1 (tau - bias)``
    (docs/robots.md §3)."""
    s2, c2 = sincos(q2)
    return arm2_forward_dynamics_cs(p, i0, c2, s2, dq1, dq2, tau1, tau2)


SHIFT_TAYLOR_LIMIT = 1.0e-3
"""Largest angle step [rad] for which ``rotate`` uses its series (the first omitted term,
``d^8 / 8!``, is below 1e-28: exact in double precision)."""


@njit(cache=True, error_model="numpy", inline="always")
def rotate(c: float, s: float, q: float, d: float) -> tuple[float, float]:
    """``(cos(q + d), sin(q + d))`` from ``c = cos q``, ``s = sin q`` by the angle-addition
    formulas; for ``|d| < SHIFT_TAYLOR_LIMIT`` ``cos d`` and ``sin d`` by their Taylor series
    (exact to rounding), else by ``sincos`` of ``q + d``."""
    if abs(d) < SHIFT_TAYLOR_LIMIT:
        d2 = d * d
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
        sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
        return c * cd - s * sd, s * cd + c * sd
    sn, cs = sincos(q + d)
    return cs, sn


@njit(cache=True, error_model="numpy")
def arm2_rk4(p: np.ndarray, x: np.ndarray, tau1: float, tau2: float, h: float,
             n_sub: int) -> None:
    """Advance the arm's state ``x = [q1, q2, dq1, dq2]`` by ``n_sub`` classical RK4 steps of
    ``h`` [s] with the torques held (zero-order hold), in place.  ``cos``/``sin`` of the stage
    angles come from the step's start angle by ``rotate`` (two trigonometric calls per
    control period; the sub-steps chain the same way)."""
    s0, c0 = sincos(x[1])
    for _ in range(n_sub):
        q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
        a1, a2 = arm2_forward_dynamics_cs(p, 0, c0, s0, w1, w2, tau1, tau2)
        k1q1, k1q2, k1w1, k1w2 = w1, w2, a1, a2
        w1b, w2b = w1 + 0.5 * h * k1w1, w2 + 0.5 * h * k1w2
        cb, sb = rotate(c0, s0, q2, 0.5 * h * k1q2)
        a1, a2 = arm2_forward_dynamics_cs(p, 0, cb, sb, w1b, w2b, tau1, tau2)
        k2q1, k2q2, k2w1, k2w2 = w1b, w2b, a1, a2
        w1c, w2c = w1 + 0.5 * h * k2w1, w2 + 0.5 * h * k2w2
        cc, sc = rotate(c0, s0, q2, 0.5 * h * k2q2)
        a1, a2 = arm2_forward_dynamics_cs(p, 0, cc, sc, w1c, w2c, tau1, tau2)
        k3q1, k3q2, k3w1, k3w2 = w1c, w2c, a1, a2
        w1d, w2d = w1 + h * k3w1, w2 + h * k3w2
        cd, sd = rotate(c0, s0, q2, h * k3q2)
        a1, a2 = arm2_forward_dynamics_cs(p, 0, cd, sd, w1d, w2d, tau1, tau2)
        k4q1, k4q2, k4w1, k4w2 = w1d, w2d, a1, a2
        x[0] = q1 + h / 6.0 * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        dq2_step = h / 6.0 * (k1q2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2)
        x[1] = q2 + dq2_step
        c0, s0 = rotate(c0, s0, q2, dq2_step)
        x[2] = w1 + h / 6.0 * (k1w1 + 2.0 * k2w1 + 2.0 * k3w1 + k4w1)
        x[3] = w2 + h / 6.0 * (k1w2 + 2.0 * k2w2 + 2.0 * k3w2 + k4w2)


class Arm2Model:
    """The closed-form arm as a robot model: inverse and forward dynamics, inertia matrix.

    Same interface as ``PinocchioModel`` (vectors of 2 joints).
    """

    n_joints = 2

    def __init__(self, params: Arm2Parameters | None = None) -> None:
        self.params = params if params is not None else Arm2Parameters()
        self.p = self.params.pack()

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Torques [N m] for accelerations ``ddq`` [rad/s^2] at ``(q, dq)``."""
        return np.array(arm2_inverse_dynamics(self.p, 0, float(q[1]), float(dq[0]),
                                              float(dq[1]), float(ddq[0]), float(ddq[1])))

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations [rad/s^2] under torques ``tau`` [N m] at ``(q, dq)``."""
        return np.array(arm2_forward_dynamics(self.p, 0, float(q[1]), float(dq[0]),
                                              float(dq[1]), float(tau[0]), float(tau[1])))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix ``H(q)`` [kg m^2]."""
        h11, h12, h22 = arm2_mass_matrix(self.p, 0, float(q[1]))
        return np.array([[h11, h12], [h12, h22]])
