"""``waypoints``: jerk-limited, time-optimal motion through waypoints by ruckig, as an exact
piecewise polynomial.

ruckig (community version) plans one motion from a state (position, velocity, acceleration) to a
target state under per-joint velocity, acceleration and jerk limits, time-optimal and
synchronized over the joints (every joint arrives together).  It has no intermediate waypoints,
so a trajectory through ``N`` waypoints is ``N - 1`` ruckig calls, segment ``i`` from waypoint
``i`` to ``i + 1``, each starting from where the previous one ended, acceleration 0 at every
waypoint.  The velocity at the intermediate waypoints (first and last: 0):

``mode = "stop"``
    0: the robot stops at every waypoint;
``mode = "pass"``
    per joint, the smaller in magnitude of the mean velocities ``Δq / T`` of the two adjacent
    segments of the ``stop`` solution when both have the same sign, else 0 (the joint stops
    where it turns back) -- within the velocity limit, since a mean velocity is.

With ``times``, waypoint ``i`` is reached at ``times[i]`` or, where the limits do not allow
it, as early as they do (ruckig's ``minimum_duration`` per segment); the motion starts at
``times[0]`` (before it the first waypoint is held).  Without, it starts at 0 and every segment
is as short as the limits allow.

Within a ruckig phase the jerk ``j`` is constant, so every joint is a cubic
``p + v τ + a τ²/2 + j τ³/6`` from the phase's start state: the piecewise polynomial takes the
phases of all joints as breakpoints and each joint's state there (ruckig's own integration,
``ruckig/utils.hpp`` ``integrate``), so it equals ruckig's ``at_time`` to rounding.  Continuity:
position, velocity and acceleration continuous (C2), the jerk piecewise constant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import ConfigError, choice
from ._base import PiecewisePolynomial, increasing_times, per_joint, point_rows

MODES = ("stop", "pass")


def _integrate(t: float, p: float, v: float, a: float, j: float) -> tuple[float, float, float]:
    """ruckig's state after ``t`` [s] of constant jerk ``j`` (ruckig/utils.hpp)."""
    return (p + t * (v + t * (a / 2 + t * j / 6)), v + t * (a + t * j / 2), a + t * j)


def _dof_phases(profile: Any) -> list[tuple[float, float, float, float, float]]:
    """``(start, p, v, a, j)`` of every phase of one joint's ruckig profile, in segment time:
    the brake pre-phases, the seven jerk phases, then constant acceleration (ruckig's
    ``state_to_integrate_from``)."""
    out = []
    brake = profile.brake
    t0 = 0.0
    if brake.duration > 0.0:
        out.append((0.0, brake.p[0], brake.v[0], brake.a[0], brake.j[0]))
        if brake.t[1] > 0.0:
            out.append((brake.t[0], brake.p[1], brake.v[1], brake.a[1], brake.j[1]))
        t0 = brake.duration
    t_sum = 0.0
    for i, ti in enumerate(profile.t):
        if ti > 0.0:
            out.append((t0 + t_sum, profile.p[i], profile.v[i], profile.a[i], profile.j[i]))
        t_sum += ti
    out.append((t0 + t_sum, profile.p[-1], profile.v[-1], profile.a[-1], 0.0))
    return out


def ruckig_pieces(trajectory: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(breakpoints, coefficients)`` (segment time from 0; coefficients ``(4, m, n)``) of one
    ruckig trajectory, exact: cubic pieces between the phase boundaries of all joints."""
    duration = trajectory.duration
    phases = [_dof_phases(prof) for prof in trajectory.profiles[0]]
    starts = np.unique([ph[0] for dof in phases for ph in dof if ph[0] < duration] + [0.0])
    c = np.empty((4, starts.size, len(phases)))
    for j, dof in enumerate(phases):
        dof_starts = np.array([ph[0] for ph in dof])
        index = np.searchsorted(dof_starts, starts, side="right") - 1
        for i, (b, k) in enumerate(zip(starts, index, strict=True)):
            s, p, v, a, jerk = dof[max(int(k), 0)]
            p, v, a = _integrate(b - s, p, v, a, jerk)
            c[:, i, j] = (jerk / 6.0, a / 2.0, v, p)
    return np.append(starts, duration), c


def pass_velocities(points: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """The ``pass`` rule (module docstring): velocity per waypoint and joint from the
    ``stop`` solution's segment durations."""
    dq = np.diff(points, axis=0)
    mean = np.divide(dq, durations[:, None], out=np.zeros_like(dq),
                     where=durations[:, None] > 0.0)
    left, right = mean[:-1], mean[1:]
    same = np.sign(left) * np.sign(right) > 0.0
    v = np.zeros_like(points)
    v[1:-1] = np.where(same, np.sign(left) * np.minimum(np.abs(left), np.abs(right)), 0.0)
    return v


class Waypoints(PiecewisePolynomial):
    """Jerk-limited, time-optimal motion through ``waypoints`` by ruckig (module docstring of
    ``rfpt.trajectories._ruckig``; docs/trajectories.md).

    Parameters
    ----------
    waypoints : (N, n_joints) array_like
        Joint positions [rad or m], N >= 2; the motion starts at rest at the first.
    max_velocity, max_acceleration, max_jerk : float or (n_joints,) array_like
        Per-joint limits (> 0, SI).
    mode : {"stop", "pass"}
        Stop at every waypoint, or pass the intermediate ones (the stated velocity rule).
    times : (N,) array_like, optional
        Earliest arrival time at each waypoint [s], strictly increasing from >= 0.
    field : str
        Dotted name of this trajectory in error messages.

    Attributes
    ----------
    segments : list of (float, ruckig.Trajectory)
        Start time [s] and ruckig's trajectory of each segment.
    arrival_times : ndarray (N,)
        When each waypoint is reached [s].
    waypoint_velocities : ndarray (N, n_joints)
        The velocity at each waypoint (0 with ``mode = "stop"``).
    """

    kind = "waypoints"

    def __init__(self, waypoints: Any, max_velocity: Any, max_acceleration: Any, max_jerk: Any,
                 *, mode: str = "stop", times: Any = None, field: str = "trajectory") -> None:
        import ruckig

        pts = point_rows(f"{field}.waypoints", waypoints, min_rows=2, what="waypoints")
        n = pts.shape[1]
        limits = [per_joint(f"{field}.{name}", value, n, gt=0.0) for name, value
                  in (("max_velocity", max_velocity), ("max_acceleration", max_acceleration),
                      ("max_jerk", max_jerk))]
        choice(f"{field}.mode", mode, MODES)
        at = None if times is None else increasing_times(f"{field}.times", times, len(pts))
        self.mode = mode
        self.max_velocity, self.max_acceleration, self.max_jerk = limits
        velocities = np.zeros_like(pts)
        segments = self._plan(ruckig, pts, velocities, limits, at, field)
        if mode == "pass":
            velocities = pass_velocities(pts, np.array([s[1].duration for s in segments]))
            segments = self._plan(ruckig, pts, velocities, limits, at, field)
        self.segments = segments
        self.waypoint_velocities = velocities
        self.arrival_times = np.array([segments[0][0]] + [t + tr.duration for t, tr in segments])
        xs, cs = [], []
        for start, tr in segments:
            if tr.duration > 0.0:
                x, c = ruckig_pieces(tr)
                xs.append(start + x[:-1])
                cs.append(c)
        if not xs:
            raise ConfigError(f"{field}.waypoints", "waypoints that move (or times that "
                              "take time)", pts.tolist())
        x = np.concatenate(xs + [self.arrival_times[-1:]])
        keep = np.diff(x) > 0.0  # a phase ending within rounding of its segment's end
        super().__init__(np.append(x[:-1][keep], x[-1]), np.concatenate(cs, axis=1)[:, keep],
                         field=field)

    @staticmethod
    def _plan(ruckig: Any, pts: np.ndarray, velocities: np.ndarray, limits: list[np.ndarray],
              at: np.ndarray | None, field: str) -> list[tuple[float, Any]]:
        n = pts.shape[1]
        planner = ruckig.Ruckig(n)
        t = 0.0 if at is None else float(at[0])
        out = []
        for i in range(len(pts) - 1):
            inp = ruckig.InputParameter(n)
            inp.current_position = pts[i].tolist()
            inp.current_velocity = velocities[i].tolist()
            inp.current_acceleration = [0.0] * n
            inp.target_position = pts[i + 1].tolist()
            inp.target_velocity = velocities[i + 1].tolist()
            inp.target_acceleration = [0.0] * n
            inp.max_velocity, inp.max_acceleration, inp.max_jerk = (lim.tolist()
                                                                    for lim in limits)
            if at is not None and at[i + 1] - t > 0.0:
                inp.minimum_duration = float(at[i + 1] - t)
            traj = ruckig.Trajectory(n)
            try:
                result = planner.calculate(inp, traj)
            except Exception as exc:  # noqa: BLE001 -- ruckig's own refusal, as one line
                result = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0]}"
            if result not in (ruckig.Result.Working, ruckig.Result.Finished):
                raise ConfigError(f"{field}.waypoints[{i + 1}]", "reachable from waypoint "
                                  f"{i} under the limits (ruckig: {result})", pts[i + 1].tolist())
            out.append((t, traj))
            t += traj.duration
        return out
