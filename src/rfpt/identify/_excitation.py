"""Excitation trajectories for robot identification: a finite Fourier series per joint
(Swevers et al.), chosen for a low condition number of the base regressor, within the joint
limits.

``q_j(t) = q0_j + sum_{l=1..L} (a_jl / (l w)) sin(l w t) - (b_jl / (l w)) cos(l w t)``
with ``w = 2 pi / period``: periodic, analytic velocity and acceleration.  The candidates are
drawn with a seeded generator (``CANDIDATES`` of them), each scaled to stay within
``LIMIT_SHARE`` of the URDF's position range (centred on ``q0``, the middle of the range, or the
given centre) and velocity limit and within ``max_acceleration``; the one with the lowest
condition number of the column-normalized base regressor on ``CHECK_SAMPLES`` instants
wins, then ``scipy.optimize.minimize`` (Nelder-Mead, ``REFINE_ITERATIONS``) lowers it
further on the same instants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CANDIDATES = 24
"""Random candidates drawn."""
CHECK_SAMPLES = 60
"""Instants over a period at which the condition number is evaluated."""
LIMIT_SHARE = 0.8
"""Share of the position range and velocity limit the motion may use."""
REFINE_ITERATIONS = 150
"""Function evaluations of the local refinement."""


@dataclass(frozen=True)
class FourierTrajectory:
    """A finite Fourier series per joint (module docstring); a robot trajectory for
    ``rfpt.robots.simulate_robot`` (``n_joints``, ``sample``)."""

    q0: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    period: float

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.q0)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, dq, ddq)``, each ``(len(t), n_joints)``."""
        t = np.asarray(t, dtype=float)[:, None, None]
        a = np.asarray(self.a)[None]
        b = np.asarray(self.b)[None]
        w = 2.0 * math.pi / self.period
        lw = w * np.arange(1, a.shape[2] + 1)[None, None, :]
        s, c = np.sin(lw * t), np.cos(lw * t)
        q = np.asarray(self.q0) + np.sum(a / lw * s - b / lw * c, axis=2)
        dq = np.sum(a * c + b * s, axis=2)
        ddq = np.sum(-a * lw * s + b * lw * c, axis=2)
        return q, dq, ddq


def _scaled(q0, a, b, period, half_range, vmax, amax):
    traj = FourierTrajectory(tuple(q0), tuple(map(tuple, a)), tuple(map(tuple, b)), period)
    t = np.linspace(0.0, period, 400, endpoint=False)
    q, dq, ddq = traj.sample(t)
    k = np.min(np.concatenate([half_range / np.maximum(np.max(np.abs(q - q0), axis=0), 1e-12),
                               vmax / np.maximum(np.max(np.abs(dq), axis=0), 1e-12),
                               amax / np.maximum(np.max(np.abs(ddq), axis=0), 1e-12)]))
    return a * min(k, 1e6), b * min(k, 1e6)


def excitation_trajectory(urdf: str, *, period: float = 10.0, harmonics: int = 5,
                          center: np.ndarray | None = None, max_acceleration: float = 8.0,
                          max_range: float = 1.5, seed: int = 0) -> tuple[FourierTrajectory,
                                                                         float]:
    """The excitation trajectory of the module docstring and its condition number.

    Parameters
    ----------
    urdf : str
        The robot (its kinematics and limits).
    period : float
        Of the series [s].
    harmonics : int
        ``L``.
    center : array, optional
        ``q0`` [rad]; default: the middle of each joint's range (0 for a range of 2 pi or
        more).
    max_acceleration : float
        Per joint [rad/s^2].
    max_range : float
        Largest excursion from ``q0`` [rad] (below ``LIMIT_SHARE`` of the range).
    seed : int
        Of the candidates.
    """
    from scipy.optimize import minimize

    from .._validate import integer, number
    from ._lsq import condition_number
    from ._robot import RobotRegressor, base_parameters

    number("excitation.period", period, gt=0.0)
    integer("excitation.harmonics", harmonics, ge=1, le=20)
    reg = RobotRegressor(urdf)
    n = reg.n
    lo = np.asarray(reg.model.lowerPositionLimit, dtype=float)
    hi = np.asarray(reg.model.upperPositionLimit, dtype=float)
    span = np.where(np.isfinite(hi - lo), hi - lo, 2.0 * math.pi)
    mid = np.where(np.isfinite(hi + lo), 0.5 * (hi + lo), 0.0)
    q0 = mid if center is None else np.asarray(center, dtype=float)
    half = np.minimum(LIMIT_SHARE * 0.5 * span - np.abs(q0 - mid), max_range)
    if np.any(half <= 0):
        raise ValueError("excitation.center: must lie inside the joint limits, got "
                         f"{list(q0)}")
    vlim = np.asarray(reg.model.velocityLimit, dtype=float)
    vmax = LIMIT_SHARE * np.where((vlim > 0) & np.isfinite(vlim), vlim, 3.0)
    amax = np.full(n, number("excitation.max_acceleration", max_acceleration, gt=0.0))
    base = base_parameters(reg, seed)
    t = np.linspace(0.0, period, CHECK_SAMPLES, endpoint=False)
    rng = np.random.default_rng(seed)

    def cond_of(a, b):
        traj = FourierTrajectory(tuple(q0), tuple(map(tuple, a)), tuple(map(tuple, b)),
                                 period)
        q, dq, ddq = traj.sample(t)
        w = reg.rows(q, dq, ddq)[:, :, base.columns].reshape(-1, base.columns.size)
        return condition_number(w)

    best = None
    for _ in range(CANDIDATES):
        a, b = _scaled(q0, rng.standard_normal((n, harmonics)),
                       rng.standard_normal((n, harmonics)), period, half, vmax, amax)
        c = cond_of(a, b)
        if best is None or c < best[0]:
            best = (c, a, b)

    def objective(x):
        a, b = _scaled(q0, x[:n * harmonics].reshape(n, harmonics),
                       x[n * harmonics:].reshape(n, harmonics), period, half, vmax, amax)
        c = cond_of(a, b)
        return math.log(c) if math.isfinite(c) else 1e3

    x0 = np.concatenate([best[1].ravel(), best[2].ravel()])
    res = minimize(objective, x0, method="Nelder-Mead",
                   options={"maxfev": REFINE_ITERATIONS, "xatol": 1e-4, "fatol": 1e-4})
    a, b = _scaled(q0, res.x[:n * harmonics].reshape(n, harmonics),
                   res.x[n * harmonics:].reshape(n, harmonics), period, half, vmax, amax)
    c = cond_of(a, b)
    if not c < best[0]:
        c, a, b = best
    return FourierTrajectory(tuple(float(x) for x in q0), tuple(map(tuple, a.tolist())),
                             tuple(map(tuple, b.tolist())), period), float(c)
