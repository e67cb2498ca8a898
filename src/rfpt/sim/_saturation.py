"""Saturation of a run: the torques a run's command saturates at (``torque_limits``) and the share
of its cycles at a limit (``saturated_share``), which ``rfpt run`` reports and warns about
(``SATURATION_WARN_SHARE``) and the setup rule (``rfpt.calibrate``) keeps low."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["SATURATION_WARN_SHARE", "applied_at_plant", "loop_actuator", "saturated_share",
           "torque_limits"]

SATURATION_WARN_SHARE = 0.01
"""``rfpt run`` warns when more than this share of a run's cycles saturate (some joint's
commanded torque at or beyond its limit)."""


def torque_limits(scenario: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lower, upper)``: the torques a run's command saturates at, per joint -- the plant's
    ``torque_limit`` (MuJoCo: +-), tightened by ``[actuator] u_min, u_max``; ``None`` when
    every bound is infinite."""
    n = scenario.n_joints
    plant = scenario.dynamics[0]
    lim = np.asarray(getattr(plant, "torque_limit", np.full(n, math.inf)), dtype=float)
    if lim.shape != (n,):
        lim = np.full(n, math.inf)
    act = scenario.actuator
    upper, lower = np.minimum(lim, act.u_max), np.maximum(-lim, act.u_min)
    if not (np.any(np.isfinite(upper)) or np.any(np.isfinite(lower))):
        return None
    return lower, upper


def saturated_share(u_command: np.ndarray, upper: Sequence[float] | np.ndarray,
                    lower: Sequence[float] | np.ndarray | None = None) -> float:
    """The share of cycles in which some joint's commanded torque is at or beyond its limit
    (``u_j >= upper_j`` or ``u_j <= lower_j``, ``lower = -upper`` by default; the rows of a
    run stopped early, NaN, not counted)."""
    u = np.asarray(u_command, dtype=float)
    u = u.reshape(u.shape[0], -1)
    ran = np.all(np.isfinite(u), axis=1)
    if not ran.any():
        return 0.0
    hi = np.broadcast_to(np.asarray(upper, dtype=float), u.shape[1:])
    lo = -hi if lower is None else np.broadcast_to(np.asarray(lower, dtype=float), u.shape[1:])
    hit = (u[ran] >= hi) | (u[ran] <= lo)
    return float(np.mean(np.any(hit, axis=1)))


def loop_actuator(actuator: Any, plant: Any) -> np.ndarray:
    """The loop's actuator array of a run: ``actuator.pack()``, or -- when the plant saturates
    the torque itself at a per-joint ``torque_limit`` (a MuJoCo plant) -- one block per joint
    with the limits tightened to ``[max(u_min, -limit_j), min(u_max, limit_j)]`` (one block
    per joint whatever the limits, so runs of one plant kind and joint count stack).  The
    loop's saturation is then the plant's: ``u_applied``, the effort metrics (RMS and total
    variation of the applied input) and the anti-windup read-back are what the plant
    receives.  Unsaturated runs are unchanged to the bit."""
    from ._loop import ACTUATOR_MAX, ACTUATOR_MIN, N_ACTUATOR
    from ._steppers import mujoco_plant_of

    one = actuator.pack()
    robot = mujoco_plant_of(plant)
    if robot is None:
        return one
    lim = np.asarray(robot.torque_limit, dtype=float)
    blocks = np.tile(one, lim.shape[0])
    for j in range(lim.shape[0]):
        o = j * N_ACTUATOR
        blocks[o + ACTUATOR_MIN] = max(one[ACTUATOR_MIN], -lim[j])
        blocks[o + ACTUATOR_MAX] = min(one[ACTUATOR_MAX], lim[j])
    return blocks


def applied_at_plant(log: np.ndarray, limit: Sequence[float] | np.ndarray) -> None:
    """The log's ``u_applied`` columns clipped, in place, at a plant's own per-joint torque
    limit ``limit`` [N m] (a MuJoCo plant saturates the held torque itself, after the loop's
    actuator): what the plant received.  ``log``: one run's rows ``(n_log, columns)`` or a
    batch's ``(runs, n_log, columns)``; NaN rows stay NaN."""
    from ._loop import L_UA, log_column

    lim = np.asarray(limit, dtype=float)
    for j in range(lim.shape[0]):
        if math.isfinite(lim[j]):
            col = log[..., log_column(L_UA, j)]
            np.clip(col, -lim[j], lim[j], out=col)
