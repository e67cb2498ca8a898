"""A plant's controlled outputs: which state is a position's velocity (``output_velocity``),
the state ``plant.output`` names (``output_index``), and whether the input drives each output's
acceleration (relative degree 2, ``check_relative_degree``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as check
from ..plants._user import PLANT_COMPILED, PLANT_PYTHON, rk4_advance

__all__ = ["check_relative_degree", "chosen_output", "output_index", "output_velocity"]


def output_velocity(i: int, x0: np.ndarray, rhs: Callable[[np.ndarray], np.ndarray],
                    names: tuple[str, ...] = ()) -> int:
    """The velocity of state ``i``: the state ``j != i`` with ``dx_i = x_j`` at ``x0`` and at
    three states around it (``rhs(x) -> dx``, input 0).

    Raises
    ------
    ConfigError
        Naming ``plant.output`` when no state (or more than one) is the derivative of
        state ``i``.
    """
    n = x0.shape[0]
    probes = [x0] + [x0 + s * (1.0 + np.arange(n)) for s in (0.37, -1.13, 2.71)]
    candidates = set(range(n)) - {i}
    for x in probes:
        d = rhs(x)[i]
        candidates = {j for j in candidates
                      if abs(d - x[j]) <= 1e-12 * max(abs(d), abs(x[j]), 1e-300)}
    label = names[i] if names else i
    if len(candidates) != 1:
        found = "none is" if not candidates else f"states {sorted(candidates)} all are"
        raise check.ConfigError("plant.output", f"a state whose derivative is another state "
                                f"(its velocity): {found} the derivative of state {label!r}; "
                                "give plant.outputs = [[position, velocity]]", label)
    return candidates.pop()


def output_index(output: Any, outputs: Any, names: Any, n: int,
                 n_state: int | None = None) -> int:
    """The state index ``plant.output`` names (one axis: an index, or a name of
    ``plant.states``), checked for its form: not beside ``plant.outputs``, one joint only,
    a known name, an index ``>= 0`` (below ``n_state`` when that is known).  The scenario
    reader calls it before it imports the user's module; ``Plant.from_function`` again with
    the state's length."""
    if outputs is not None:
        raise check.ConfigError("plant.output", "left out when plant.outputs is given",
                                output)
    if n != 1:
        raise check.ConfigError("plant.output", "one axis only (n_joints = 1; for n joints "
                                "give plant.outputs)", output)
    names = tuple(names or ())
    if isinstance(output, str):
        if output not in names:
            raise check.ConfigError("plant.output", f"a state index or one of plant.states "
                                    f"{list(names)}" if names else "a state index or a name "
                                    "of plant.states (none named: give plant.states)", output)
        return names.index(output)
    if n_state is None:
        return check.integer("plant.output", output, ge=0)
    return check.integer("plant.output", output, ge=0, le=n_state - 1)


def chosen_output(output: Any, outputs: Any, names: tuple[str, ...], n: int, x0: np.ndarray,
                   p: np.ndarray, rhs: Callable[[np.ndarray], np.ndarray]
                   ) -> tuple[tuple[int, int], ...]:
    """``plant.output`` (``output_index``) with its velocity state as the one ``(position,
    velocity)`` pair."""
    i = output_index(output, outputs, names, n, x0.shape[0])
    return ((i, output_velocity(i, x0, rhs, names)),)


RELATIVE_DEGREE_SAMPLES = 9
"""Instants of the reference (evenly spread over the run) at which
``check_relative_degree`` tries the input's effect on the outputs' accelerations."""
RELATIVE_DEGREE_PERIODS = 10
"""The horizon (control periods) the one-period response is compared with."""
RELATIVE_DEGREE_SHARE = 0.2
"""The least share of its largest effect over ``RELATIVE_DEGREE_PERIODS`` periods that the
input must have on an output's acceleration after one period."""


def _acceleration_response(plant: Any, x: np.ndarray, t: float, c: int, dt: float,
                           p: np.ndarray) -> np.ndarray:
    """``(RELATIVE_DEGREE_PERIODS + 1, n)``: the change of every output's acceleration
    between the inputs +1 and -1 on joint ``c``, held from state ``x`` at ``t``, at 0, 1,
    ... periods ``dt`` (RK4, 4 sub-steps a period)."""
    n = plant.n_joints
    idx = plant.output_indices
    out = np.zeros((RELATIVE_DEGREE_PERIODS + 1, n))
    for sign in (1.0, -1.0):
        u = sign if n == 1 else np.where(np.arange(n) == c, sign, 0.0)
        xs = x.copy()
        work = np.empty((5, xs.shape[0]))
        for k in range(RELATIVE_DEGREE_PERIODS + 1):
            if k:
                rk4_advance(plant.impl.derivative, xs, u, t + (k - 1) * dt, dt / 4, 4, p, work)
            dx = np.zeros(xs.shape[0])
            plant.impl.derivative(t + k * dt, xs.copy(), u, p, dx)
            out[k] += sign * dx[idx[:, 1]]
    return out


def check_relative_degree(plant: Any, trajectory: Any, duration: float,
                          dt: float = 1.0e-3) -> None:
    """The input must act on each controlled output's acceleration within a control period
    (relative degree 2, what RFPT, CTC and the other controllers assume).

    At ``RELATIVE_DEGREE_SAMPLES`` instants of the reference, from the state ``x0`` with the
    outputs' positions and velocities on the reference, the inputs ``+1`` and ``-1`` are held
    and the outputs' accelerations compared: directly (``d qdd / d u``; any change beyond
    rounding, ``|a(+1) - a(-1)| > 1e-12 (|a(+1)| + |a(-1)|)``, passes), else after one
    period ``dt`` against their largest change over ``RELATIVE_DEGREE_PERIODS`` periods,
    which must be at least ``RELATIVE_DEGREE_SHARE`` of it (an actuator lag of a few periods
    passes; a load behind a spring, whose acceleration the input reaches only through other
    states, does not).  An output no input reaches so at any instant is refused.  Plants given
    by a right-hand side only (a stepper cannot be asked; the built-in plants are known).

    Raises
    ------
    ConfigError
        Naming ``plant.output`` (one axis) or ``plant.outputs``: not relative degree 2.
    """
    if plant.kind not in (PLANT_COMPILED, PLANT_PYTHON):
        return
    idx = plant.output_indices
    n = plant.n_joints
    t = np.linspace(0.0, float(duration), RELATIVE_DEGREE_SAMPLES)
    q, dq, _ = trajectory.sample(t)
    q = np.asarray(q, dtype=float).reshape(t.shape[0], n)
    dq = np.asarray(dq, dtype=float).reshape(t.shape[0], n)
    p = np.asarray(plant.params, dtype=float)
    reached = np.zeros(n, dtype=bool)
    for k in range(t.shape[0]):
        x = np.array(plant.x0, dtype=float)
        if np.all(np.isfinite(q[k])) and np.all(np.isfinite(dq[k])):
            x[idx[:, 0]] = q[k]
            x[idx[:, 1]] = dq[k]
        for c in range(n):
            with np.errstate(all="ignore"):
                direct = np.zeros((2, n))
                for i, sign in enumerate((1.0, -1.0)):
                    u = sign if n == 1 else np.where(np.arange(n) == c, sign, 0.0)
                    dx = np.zeros(x.shape[0])
                    plant.impl.derivative(float(t[k]), x.copy(), u, p, dx)
                    direct[i] = dx[idx[:, 1]]
                diff = direct[0] - direct[1]
                now = np.isfinite(diff) & (np.abs(diff) > 1e-12 * (np.abs(direct[0])
                                                                    + np.abs(direct[1])))
                if not now.all():
                    r = np.abs(_acceleration_response(plant, x, float(t[k]), c, dt, p))
                    peak = np.max(r, axis=0)
                    now |= np.isfinite(r[1]) & (peak > 0) & \
                        (r[1] >= RELATIVE_DEGREE_SHARE * peak)
            reached |= now
        if reached.all():
            return
    names = plant.info.get("states", ())
    pos = [names[i] if names else int(i) for i in idx[~reached, 0]]
    if n == 1:
        raise check.ConfigError("plant.output", "a state whose acceleration the input drives "
                                "(relative degree 2): the input does not act on the "
                                f"acceleration of state {pos[0]!r} along the reference "
                                "(d qdd / d u = 0 and after one control period under "
                                f"{RELATIVE_DEGREE_SHARE:g} of its effect over "
                                f"{RELATIVE_DEGREE_PERIODS}; it reaches it only through other "
                                "states, relative degree > 2)", pos[0])
    raise check.ConfigError("plant.outputs", "positions whose accelerations the inputs drive "
                            "(relative degree 2): no input acts on the acceleration of "
                            f"states {pos} along the reference", pos)
