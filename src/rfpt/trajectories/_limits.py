"""Checking a reference against joint limits (position range and velocity), one line naming
the joint, the time and the limit.

Where it looks: a piecewise polynomial (``waypoints``, ``path``, ``spline``, ``samples``) at
``POINTS_PER_PIECE`` evenly spaced times in every piece (both ends included) and at every
control instant ``k dt`` up to its end; every other kind at every control instant up to
``duration``.  A value beyond a limit by more than ``TOLERANCE`` times ``max(1, |limit|)``
(rounding) is an error; the earliest one is reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._validate import FieldError, number
from ._base import PiecewisePolynomial, Reference, per_joint

POINTS_PER_PIECE = 16
TOLERANCE = 1e-9


class TrajectoryLimitError(FieldError):
    """A reference leaves a joint limit: ``joint`` (index), ``time`` [s], ``limit`` (which:
    ``"lower"``, ``"upper"``, ``"velocity"``), ``value`` and ``bound``; ``str(err)`` is the
    one-line message."""

    def __init__(self, field: str, joint: int, name: str | None, time: float, limit: str,
                 value: float, bound: float) -> None:
        who = f"joint {name!r} (index {joint})" if name else f"joint index {joint}"
        what = {"lower": f"position {value:.6g} at t = {time:.6g} s, below its lower limit "
                         f"{bound:.6g}",
                "upper": f"position {value:.6g} at t = {time:.6g} s, above its upper limit "
                         f"{bound:.6g}",
                "velocity": f"velocity {value:.6g} at t = {time:.6g} s, beyond its velocity "
                            f"limit {bound:.6g}"}[limit]
        super().__init__(f"{field}: {who} reaches {what}")
        self.joint, self.time, self.limit, self.value, self.bound = joint, time, limit, value, \
            bound


def _times(traj: Reference, duration: float | None, dt: float) -> np.ndarray:
    end = traj.duration if duration is None else number("duration", duration, gt=0.0,
                                                        unit="s")
    if not math.isfinite(end):
        raise FieldError("duration", "given for a trajectory without end "
                         f"({traj.kind})", duration)
    grid = np.arange(int(math.floor(end / dt)) + 1) * dt
    if isinstance(traj, PiecewisePolynomial):
        x = traj.breakpoints
        frac = np.linspace(0.0, 1.0, POINTS_PER_PIECE)
        inner = (x[:-1, None] + np.diff(x)[:, None] * frac[None, :]).ravel()
        grid = np.union1d(grid, inner[inner <= end])
    return grid


def check_limits(traj: Reference, lower: Any, upper: Any, velocity: Any, *,
                 duration: float | None = None, dt: float = 1e-3,
                 joint_names: Sequence[str] | None = None,
                 field: str = "trajectory") -> None:
    """Raise ``TrajectoryLimitError`` (one line: joint, time, limit) if the reference leaves
    ``lower <= q <= upper`` or ``|dq| <= velocity`` (per joint, or one number for all;
    ``inf`` for none) in ``[0, duration]`` (default: the trajectory's end); where it looks:
    module docstring of ``rfpt.trajectories._limits`` (``dt`` [s]: the control period)."""
    n = traj.n_joints
    lo = per_joint("lower", lower, n, finite=False)
    hi = per_joint("upper", upper, n, finite=False)
    vel = per_joint("velocity", velocity, n, gt=0.0, finite=False)
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        raise FieldError(f"upper[{bad[0]}]", f"a number >= lower[{bad[0]}] ({lo[bad[0]]:g})",
                         float(hi[bad[0]]))
    dt = number("dt", dt, gt=0.0, unit="s")
    t = _times(traj, duration, dt)
    q, dq, _ = traj.sample(t)
    hits = []
    for limit, value, bound in (("lower", q, lo), ("upper", q, hi), ("velocity", dq, vel)):
        tol = TOLERANCE * np.maximum(1.0, np.where(np.isfinite(bound), np.abs(bound), 1.0))
        over = (bound - value > tol) if limit == "lower" else (
            (value - bound > tol) if limit == "upper" else (np.abs(value) - bound > tol))
        over |= ~np.isfinite(value)
        rows, cols = np.nonzero(over)
        if rows.size:
            k = int(np.argmin(rows))
            hits.append((rows[k], cols[k], limit, value[rows[k], cols[k]], bound[cols[k]]))
    if hits:
        i, j, limit, value, bound = min(hits, key=lambda h: (h[0], h[1]))
        name = None if joint_names is None or j >= len(joint_names) else joint_names[j]
        raise TrajectoryLimitError(field, int(j), name, float(t[i]), limit, float(value),
                                   float(bound))
