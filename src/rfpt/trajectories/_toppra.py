"""``path``: a joint-space path time-parametrized under velocity, acceleration and torque
limits by toppra (TOPP-RA, reachability analysis), as an exact piecewise polynomial.

The geometric path is toppra's ``SplineInterpolator``: a not-a-knot cubic spline ``q(s)``
through the waypoints at ``s`` = cumulative joint-space distance, scaled to [0, 1] (two
waypoints: a straight line).  toppra's grid is every knot interval cut into ``gridpoints``
equal parts; it returns the path velocity ``ṡ_i`` at each grid point, from rest to rest, the
fastest that keeps the constraints at the grid points (velocity and acceleration per joint;
torque ``|inverse_dynamics(q, q̇, q̈)| <= max_torque`` when given).  Between grid points the
path acceleration is constant (toppra's ``ParametrizeConstAccel``):

    t_{i+1} = t_i + 2 Δs / (ṡ_i + ṡ_{i+1}),   s̈_i = (ṡ_{i+1}^2 - ṡ_i^2) / (2 Δs),

so ``s(t)`` is quadratic on each grid interval and ``q(s(t))`` -- the cubic of the knot
interval composed with it -- a polynomial of degree 6: the piecewise polynomial is exact.
Continuity: position and velocity continuous (C1); the acceleration ``q'(s) s̈ + q''(s) ṡ²``
jumps at grid points where ``s̈`` switches (bang-bang, within the limits).

The limits are met at the grid points only; between them the composed reference can exceed
them slightly (about 0.1 % at 50 points per knot interval).  The construction therefore checks
every grid interval at ``CHECK_POINTS`` times and, while a limit is exceeded there by the
ratio ``r > 1``, solves again with that limit divided by ``r`` (at most ``MAX_TIGHTENING``
times; ``limit_scale`` says how much each was tightened).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validate import ConfigError, integer
from ._base import PiecewisePolynomial, per_joint, point_rows

CHECK_POINTS = 9
"""Times per grid interval (ends included) at which the limits are checked."""
MAX_TIGHTENING = 8
"""Re-solutions with tightened limits before giving up."""


def _polymul_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise product of polynomials (ascending coefficients along axis 1)."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        out[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
    return out


def compose_const_accel(path_spline: Any, ss: np.ndarray, sd: np.ndarray,
                        field: str = "trajectory") -> tuple[np.ndarray, np.ndarray]:
    """``(breakpoints, coefficients (7, m, n))`` of ``q(s(t))`` for grid ``ss``, path
    velocities ``sd`` and the path's scipy ``CubicSpline`` (module docstring)."""
    ds = np.diff(ss)
    vsum = sd[:-1] + sd[1:]
    if np.any(vsum <= 0.0):
        i = int(np.argmax(vsum <= 0.0))
        raise ConfigError(f"{field}.waypoints", "a path toppra can traverse (it stops between "
                          f"grid points {i} and {i + 1}, s = {ss[i]:.6g})", "the path")
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / vsum)])
    u = 0.5 * (sd[1:] ** 2 - sd[:-1] ** 2) / ds
    knots = path_spline.x
    piece = np.clip(np.searchsorted(knots, ss[:-1], side="right") - 1, 0, knots.size - 2)
    sigma = np.stack([ss[:-1] - knots[piece], sd[:-1], 0.5 * u], axis=1)
    powers = [np.zeros((ds.size, 7)) for _ in range(4)]
    powers[0][:, 0] = 1.0
    current = np.ones((ds.size, 1))
    for k in range(1, 4):
        current = _polymul_rows(current, sigma)
        powers[k][:, :current.shape[1]] = current
    c = np.asarray(path_spline.c, dtype=float)[:, piece]  # (4, m, n), highest first
    composed = sum(powers[k][:, :, None] * c[3 - k][:, None, :] for k in range(4))
    return t, composed[:, ::-1].transpose(1, 0, 2)


class JointPath(PiecewisePolynomial):
    """A joint-space path through ``waypoints``, time-optimal under per-joint velocity,
    acceleration and (with ``inverse_dynamics``) torque limits, by toppra (module docstring of
    ``rfpt.trajectories._toppra``; docs/trajectories.md).  From rest to rest.

    Parameters
    ----------
    waypoints : (N, n_joints) array_like
        Points the path passes [rad or m], N >= 2, consecutive ones different.
    max_velocity, max_acceleration : float or (n_joints,) array_like
        Per-joint limits (> 0, SI).
    max_torque : float or (n_joints,) array_like, optional
        Per-joint torque limits [N m or N] (> 0), with ``inverse_dynamics``.
    inverse_dynamics : callable, optional
        ``inverse_dynamics(q, dq, ddq) -> tau`` of the robot (e.g. Pinocchio's
        ``lambda q, v, a: pin.rnea(model, data, q, v, a)``).
    gridpoints : int
        toppra grid intervals per knot interval of the path (>= 2).
    field : str
        Dotted name of this trajectory in error messages.

    Attributes
    ----------
    limit_scale : dict
        Factor (<= 1) each limit was tightened by to hold between toppra's grid points.
    grid, path_velocity : ndarray
        toppra's grid points ``s_i`` and path velocities ``ṡ_i`` of the final solution.
    """

    kind = "path"

    def __init__(self, waypoints: Any, max_velocity: Any, max_acceleration: Any, *,
                 max_torque: Any = None,
                 inverse_dynamics: Callable[[np.ndarray, np.ndarray, np.ndarray], Any]
                 | None = None, gridpoints: int = 50, field: str = "trajectory") -> None:
        try:
            import toppra
        except ImportError:
            raise ConfigError(f"{field}.kind", "a kind whose library is installed ('path' needs "
                              "toppra: pip install 'rfpt[trajectories]')", "path") from None

        pts = point_rows(f"{field}.waypoints", waypoints, min_rows=2, what="waypoints")
        n = pts.shape[1]
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(lengths == 0.0):
            i = int(np.argmax(lengths == 0.0)) + 1
            raise ConfigError(f"{field}.waypoints[{i}]", f"a point other than waypoint {i - 1}",
                              pts[i].tolist())
        limits = {"velocity": per_joint(f"{field}.max_velocity", max_velocity, n, gt=0.0),
                  "acceleration": per_joint(f"{field}.max_acceleration", max_acceleration, n,
                                            gt=0.0)}
        if max_torque is not None:
            limits["torque"] = per_joint(f"{field}.max_torque", max_torque, n, gt=0.0)
            if not callable(inverse_dynamics):
                raise ConfigError(f"{field}.max_torque", "given with the robot's inverse "
                                  "dynamics (inverse_dynamics(q, dq, ddq) -> tau)",
                                  limits["torque"].tolist())
        self.max_velocity = limits["velocity"]
        self.max_acceleration = limits["acceleration"]
        self.max_torque = limits.get("torque")
        self.inverse_dynamics = inverse_dynamics if max_torque is not None else None
        per = integer(f"{field}.gridpoints", gridpoints, ge=2)
        ss = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum()
        ss[-1] = 1.0
        path = toppra.SplineInterpolator(ss, pts)
        grid = np.unique(np.concatenate([np.linspace(a, b, per + 1)
                                         for a, b in zip(ss[:-1], ss[1:], strict=True)]))
        scale = dict.fromkeys(limits, 1.0)
        for _ in range(MAX_TIGHTENING + 1):
            sd = self._solve(toppra, path, grid, {k: v * scale[k] for k, v in limits.items()},
                             field)
            x, c = compose_const_accel(path.cspl, grid, sd, field)
            ratios = self._ratios(x, c, limits)
            if all(r <= 1.0 for r in ratios.values()):
                break
            for k, r in ratios.items():
                if r > 1.0:
                    scale[k] /= r
        else:
            worst = max(ratios, key=ratios.get)
            raise ConfigError(f"{field}.max_{worst}", "limits toppra's solution keeps between "
                              f"its grid points (still exceeded by {ratios[worst] - 1:.2%})",
                              limits[worst].tolist())
        self.limit_scale = scale
        self.grid = grid
        self.path_velocity = sd
        super().__init__(x, c, field=field)

    def _solve(self, toppra: Any, path: Any, grid: np.ndarray, limits: dict[str, np.ndarray],
               field: str) -> np.ndarray:
        from toppra import algorithm, constraint

        cons = [constraint.JointVelocityConstraint(np.stack([-limits["velocity"],
                                                             limits["velocity"]], axis=1)),
                constraint.JointAccelerationConstraint(np.stack([-limits["acceleration"],
                                                                 limits["acceleration"]], axis=1))]
        if "torque" in limits:
            tau = limits["torque"]
            cons.append(constraint.JointTorqueConstraint(
                lambda q, v, a: np.asarray(self.inverse_dynamics(q, v, a), dtype=float),
                np.stack([-tau, tau], axis=1), np.zeros(tau.size)))
        inst = algorithm.TOPPRA(cons, path, gridpoints=grid,
                                parametrizer="ParametrizeConstAccel")
        try:
            inst.compute_parameterization(0.0, 0.0)
        except Exception as exc:  # noqa: BLE001 -- toppra's own failure, as one line
            raise ConfigError(field, "a path toppra can parametrize (it raised "
                              f"{type(exc).__name__}: {exc})", "path") from None
        data = inst.problem_data
        if data.return_code != algorithm.ParameterizationReturnCode.Ok:
            which = "max_torque" if "torque" in limits else "waypoints"
            raise ConfigError(f"{field}.{which}", "limits under which toppra can traverse the "
                              f"path from rest to rest ({data.return_code.value})",
                              limits["torque"].tolist() if "torque" in limits else "the path")
        return np.maximum(np.asarray(data.sd_vec, dtype=float), 0.0)

    def _ratios(self, x: np.ndarray, c: np.ndarray,
                limits: dict[str, np.ndarray]) -> dict[str, float]:
        """Largest |value| / limit of each limit over ``CHECK_POINTS`` per grid interval."""
        tau = np.linspace(0.0, 1.0, CHECK_POINTS)[None, :] * np.diff(x)[:, None]  # (m, S)
        k = c.shape[0]
        vals = [np.zeros((c.shape[1], CHECK_POINTS, c.shape[2])) for _ in range(3)]
        for r in range(k):
            vals[2] = vals[2] * tau[:, :, None] + vals[1]
            vals[1] = vals[1] * tau[:, :, None] + vals[0]
            vals[0] = vals[0] * tau[:, :, None] + c[r][:, None, :]
        q, dq, ddq = vals[0], vals[1], 2.0 * vals[2]
        out = {"velocity": float(np.max(np.abs(dq) / limits["velocity"])),
               "acceleration": float(np.max(np.abs(ddq) / limits["acceleration"]))}
        if "torque" in limits:
            qs, dqs, ddqs = (a.reshape(-1, a.shape[2]) for a in (q, dq, ddq))
            torques = np.array([np.asarray(self.inverse_dynamics(a, b, d), dtype=float)
                                for a, b, d in zip(qs, dqs, ddqs, strict=True)])
            out["torque"] = float(np.max(np.abs(torques) / limits["torque"]))
        return out
