"""The RK4 step rule of a rigid-body table plant: the sub-steps that keep classical RK4 stable
on the stiffest friction mode, ``max eig(H^-1 D)``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import ConfigError, finite_array, number
from ._rigid_body_model import RigidBodyModel
from ._rigid_body_table import RigidBodyTable

__all__ = ["RK4_REAL_AXIS_BOUND", "RK4_STIFFNESS_MARGIN", "Rk4Stiffness", "damping_rate",
           "rk4_stiffness", "rk4_substeps_for_rate"]

RK4_REAL_AXIS_BOUND = 2.785
"""Classical RK4 is stable on the negative real axis for ``h * lambda <= 2.785`` (the real root
of ``|1 + z + z^2/2 + z^3/6 + z^4/24| = 1``, -2.7853)."""
RK4_STIFFNESS_MARGIN = 0.8
"""Share of ``RK4_REAL_AXIS_BOUND`` the sub-step rule keeps ``h * max eig(H^-1 D)`` under."""


def _damping_matrix(table: RigidBodyTable) -> np.ndarray:
    """``D``: viscous friction plus the Coulomb friction's largest slope
    ``coulomb / coulomb_velocity`` (joints with ``coulomb_velocity > 0``), diagonal."""
    d = table.damping.copy()
    v = table.coulomb_velocity
    smooth = v > 0.0
    d[smooth] += table.coulomb[smooth] / v[smooth]
    return np.diag(d)


def damping_rate(table: RigidBodyTable, q: Any) -> float:
    """``max eig(H(q)^-1 D)`` [1/s]: the fastest decay rate the joint friction gives the
    velocities at ``q`` (``D`` of ``_damping_matrix``; a generalized symmetric eigenproblem,
    real and >= 0)."""
    return _damping_rate(RigidBodyModel(table), _damping_matrix(table), q)


def _damping_rate(model: RigidBodyModel, damping: np.ndarray, q: Any) -> float:
    """``damping_rate`` of the table's model and damping matrix (built once for many ``q``)."""
    import scipy.linalg

    h = model.mass_matrix(finite_array("q", q, shape=(model.n_joints,)))
    return float(np.max(scipy.linalg.eigh(damping, h, eigvals_only=True)))


def rk4_substeps_for_rate(rate: float, dt: float,
                          margin: float = RK4_STIFFNESS_MARGIN) -> int:
    """Fewest RK4 sub-steps per control period ``dt`` [s] with ``h * rate <= margin *
    RK4_REAL_AXIS_BOUND``, ``h = dt / n_sub``."""
    number("dt", dt, gt=0.0, unit="s")
    number("margin", margin, gt=0.0, le=1.0)
    number("rate", rate, ge=0.0, unit="1/s")
    return max(1, math.ceil(dt * rate / (margin * RK4_REAL_AXIS_BOUND)))


@dataclass(frozen=True)
class Rk4Stiffness:
    """The stiffness of a table's joint friction against RK4 sub-steps (``rk4_stiffness``).

    Attributes
    ----------
    rate : float
        ``max eig(H^-1 D)`` [1/s] over the configurations.
    q : ndarray
        The configuration of the largest rate.
    dt : float
        Control period [s].
    n_sub : int
        Sub-steps per control period the rule chooses.
    h_rate : float
        ``(dt / n_sub) * rate`` with that choice (<= ``margin * RK4_REAL_AXIS_BOUND``).
    margin : float
        The rule's share of the bound.
    """

    rate: float
    q: np.ndarray
    dt: float
    n_sub: int
    h_rate: float
    margin: float

    def h_rate_at(self, n_sub: int) -> float:
        """``(dt / n_sub) * rate`` for another sub-step count."""
        return self.dt / n_sub * self.rate

    def stable_at(self, n_sub: int) -> bool:
        """Whether ``n_sub`` sub-steps keep ``h * rate`` within ``RK4_REAL_AXIS_BOUND``."""
        return self.h_rate_at(n_sub) <= RK4_REAL_AXIS_BOUND

    def summary(self) -> str:
        """One line: rate, chosen sub-steps, ``h * rate`` against the bound."""
        return (f"h * max eig(H^-1 D) = {self.h_rate:.3g} at {self.n_sub} RK4 sub-steps per "
                f"{self.dt:g} s (max eig {self.rate:.4g} 1/s; RK4's bound "
                f"{RK4_REAL_AXIS_BOUND}, kept under {self.margin:g} of it)")


def rk4_stiffness(table: RigidBodyTable, dt: float, q: Any = None, *, n_random: int = 8,
                  seed: int = 0, margin: float = RK4_STIFFNESS_MARGIN) -> Rk4Stiffness:
    """The RK4 sub-steps per control period that keep the joint friction stable.

    With the torque held over a control period, the velocities of a robot with viscous
    friction ``D`` decay at the rates ``eig(H(q)^-1 D)``; explicit RK4 with step ``h`` is stable
    on them while ``h * rate <= RK4_REAL_AXIS_BOUND`` (2.785).  The rule takes the largest
    rate over the configurations and the fewest sub-steps that keep ``h * rate`` under
    ``margin`` times the bound.  The rest of the dynamics (gravity, Coriolis) is far slower on
    robot arms at millisecond periods and is not part of the rule.

    Parameters
    ----------
    table : RigidBodyTable
        The plant's table.
    dt : float
        Control period [s].
    q : array, optional
        Configurations to check, (n,) or (k, n) (e.g. along the reference); by default the
        zero configuration and ``n_random`` random ones (each coordinate uniform in +-pi,
        ``seed``).
    margin : float
        Share of the bound, ``RK4_STIFFNESS_MARGIN`` by default.

    Returns
    -------
    Rk4Stiffness
    """
    n = table.n_joints
    if q is None:
        rng = np.random.default_rng(seed)
        qs = np.vstack([np.zeros((1, n)), rng.uniform(-np.pi, np.pi, (n_random, n))])
    else:
        qs = np.atleast_2d(finite_array("q", q))
        if qs.ndim != 2 or qs.shape[1] != n:
            raise ConfigError("q", f"configurations of {n} joints, shape (k, {n})",
                              qs.shape)
    model, damping = RigidBodyModel(table), _damping_matrix(table)
    rates = [_damping_rate(model, damping, row) for row in qs]
    k = int(np.argmax(rates))
    rate = float(rates[k])
    n_sub = rk4_substeps_for_rate(rate, dt, margin)
    return Rk4Stiffness(rate, qs[k].copy(), float(dt), n_sub, float(dt) / n_sub * rate,
                        float(margin))
