"""Fault injection in the simulated loop: sensor, actuator and timing faults as a schedule.

A run's faults are a list of ``InjectedFault`` events (scenario table ``[faults]``, see
``docs/faults.md``).  Before the run they are compiled into a small **schedule**, a float64
array of shape ``(n_events, N_FAULT_FIELDS)`` sorted by start cycle, one row per event::

    op, start_cycle, end_cycle, value, joint  (active in cycles start <= k < end)

The loop (``rfpt.sim._kernel.closed_loop``) keeps two cursors into it and, each cycle,
visits only the events that have started and not ended (``apply_faults``), so a run without
faults costs one comparison per cycle and no allocation.  Five operations cover every kind:

========================  ==========================================================  =========
kind                      what the loop does in the active cycles                     op
========================  ==========================================================  =========
``dropout``               the controller receives its previous sample again           HOLD
``stuck``                 the sample is ``value`` (position units)                    REPLACE
``nonfinite``             the sample is ``value`` (NaN, +inf or -inf)                 REPLACE
``spike``                 ``value`` is added to the sample (one cycle per spike)      ADD
``encoder_counts``        ``value`` whole counts (x quantum) are added, from start on  ADD
``actuator_stuck``        the plant receives ``value`` whatever the command            FORCE
``actuator_saturated``    the plant receives the actuator's limit (sign of ``value``)  FORCE
``overrun``               the cycles are missed: no sample used, old output held      MISS
========================  ==========================================================  =========

Sensor operations act on the sample after noise and quantization, in the schedule's order.
Seeded spikes (``count`` > 0) are drawn here, before the run, from
``numpy.random.default_rng(faults.seed)``: the same seed gives the same spike cycles whatever
the noise seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import _validate as check
from ._loop import saturate

# --- schedule layout ------------------------------------------------------------------------
F_OP = 0
F_START = 1
"""First active cycle."""
F_END = 2
"""First cycle no longer active (``inf``: to the end of the run)."""
F_VALUE = 3
F_JOINT = 4
"""The joint whose sensor or actuator the event acts on (0 for one axis)."""
N_FAULT_FIELDS = 5

OP_SENSOR_HOLD = 1
"""The controller receives its previous sample again."""
OP_SENSOR_REPLACE = 2
"""The sample is replaced by the event's value."""
OP_SENSOR_ADD = 3
"""The event's value is added to the sample."""
OP_ACTUATOR_FORCE = 4
"""The plant receives the event's value instead of the (saturated) command."""
OP_CYCLE_MISS = 5
"""The cycle is missed (overrun): the controller does not run, the old output stays."""

FAULT_KINDS: dict[str, int] = {
    "dropout": OP_SENSOR_HOLD,
    "stuck": OP_SENSOR_REPLACE,
    "nonfinite": OP_SENSOR_REPLACE,
    "spike": OP_SENSOR_ADD,
    "encoder_counts": OP_SENSOR_ADD,
    "actuator_stuck": OP_ACTUATOR_FORCE,
    "actuator_saturated": OP_ACTUATOR_FORCE,
    "overrun": OP_CYCLE_MISS,
}
"""Fault kind -> loop operation."""

FAULT_KIND_DOCS: dict[str, str] = {
    "dropout": "no new sample: the controller receives its previous sample again",
    "stuck": "sensor stuck at value (position units)",
    "nonfinite": "NaN / inf samples (value: nan, inf or -inf; default nan)",
    "spike": "outlier: value added to the sample for one cycle (count: seeded random cycles)",
    "encoder_counts": "missed/extra encoder counts: a persistent offset of value whole counts",
    "actuator_stuck": "actuator stuck: the plant receives value (plant input units)",
    "actuator_saturated": "actuator saturated at its limit (value: +1 upper, -1 lower)",
    "overrun": "cycle overruns: the cycles are missed, the old output held",
}

SENSOR_KINDS = ("dropout", "stuck", "nonfinite", "spike", "encoder_counts")
ACTUATOR_KINDS = ("actuator_stuck", "actuator_saturated")
TIMING_KINDS = ("overrun",)
PERSISTENT_KINDS = ("encoder_counts",)
"""Kinds whose default duration is the rest of the run (others: one cycle)."""

_HUGE = 1.0e300


class FaultError(check.FieldError):
    """A fault event field is missing, unknown, of the wrong type or out of range (a
    ``ValueError``; ``.path`` is the field, relative to the event)."""


@dataclass(frozen=True)
class InjectedFault:
    """One injected fault event.

    Attributes
    ----------
    kind : str
        One of ``FAULT_KINDS`` (see the module docstring).
    start : float
        Start time [s]; the first active cycle is the first with ``k dt >= start``.
    duration : float or None
        Length [s]; cycles ``k`` with ``start <= k dt < start + duration`` are active (at least
        one).  ``None``: one cycle, or the rest of the run for ``encoder_counts``.
    value : float
        Kind-specific (position units, plant input units, whole counts, or a sign).
    count : int
        ``spike`` only: number of one-cycle spikes at distinct seeded random cycles inside
        ``[start, start + duration)``, clipped to the run (0: one spike lasting the whole
        duration, at ``start``).
    joint : int
        The joint whose sensor or actuator fails (0: the first; one axis: 0).
    """

    kind: str
    start: float
    duration: float | None = None
    value: float = math.nan
    count: int = 0
    joint: int = 0

    def __post_init__(self) -> None:
        with check.raising(FaultError):
            check.choice("kind", self.kind, FAULT_KINDS)
            check.number("start", self.start, ge=0.0, unit="s")
            if self.duration is not None:
                check.number("duration", self.duration, gt=0.0, unit="s")
            check.integer("count", self.count, ge=0)
            check.integer("joint", self.joint, ge=0, le=63)
            v = check.number("value", self.value, finite=False, nan=True)
        if self.count and self.kind != "spike":
            raise FaultError(f"count: only for kind = 'spike', got {self.count!r}")
        if self.count and self.duration is None:
            raise FaultError(f"duration: seeded spikes (count = {self.count}) need a window "
                             f"duration, got {self.duration!r}")
        needs_value = ("stuck", "spike", "encoder_counts", "actuator_stuck")
        if self.kind in needs_value and not math.isfinite(v):
            raise FaultError(f"value: kind {self.kind!r} needs a finite value, got {v!r}")
        if self.kind == "nonfinite" and math.isfinite(v):
            raise FaultError(f"value: kind 'nonfinite' needs nan, inf or -inf, got {v!r}")
        if self.kind == "encoder_counts" and v != int(v):
            raise FaultError(f"value: encoder_counts is a whole number of counts, got {v!r}")
        if self.kind == "actuator_saturated" and not (math.isnan(v) or v in (-1.0, 1.0)):
            raise FaultError(f"value: actuator_saturated takes +1 (upper limit) or -1 (lower), "
                             f"got {v!r}")
        if abs(v) > _HUGE:
            if self.kind != "nonfinite":
                raise FaultError(f"value: magnitude must be <= {_HUGE:g}, got {v!r}")

    def cycles(self, dt: float) -> tuple[int, float]:
        """``(start cycle, end cycle)``; the end is ``inf`` for the rest of the run."""
        k0 = _cycle_at(self.start, dt)
        if self.duration is None:
            return k0, math.inf if self.kind in PERSISTENT_KINDS else float(k0 + 1)
        return k0, float(max(_cycle_at(self.start + self.duration, dt), k0 + 1))


@dataclass(frozen=True)
class Faults:
    """The fault events of a run; ``enabled = False`` switches them all off.

    ``seed`` draws the random cycles of seeded spikes (independent of the noise seed).
    """

    events: tuple[InjectedFault, ...] = ()
    seed: int = 0
    enabled: bool = True

    def __post_init__(self) -> None:
        with check.raising(FaultError):
            check.integer("seed", self.seed, ge=0, le=2**32 - 1)

    @property
    def active(self) -> bool:
        return self.enabled and bool(self.events)

    def schedule(self, dt: float, n_steps: int, quantum: float = 0.0,
                 actuator: np.ndarray | None = None) -> np.ndarray:
        """The loop's schedule array (module docstring) for a run of ``n_steps`` cycles.

        Parameters
        ----------
        dt : float
            Control period [s].
        quantum : float
            Sensor quantum (position per encoder count), for ``encoder_counts``.
        actuator : ndarray, optional
            Packed actuator (``rfpt.sim.Actuator.pack``), for the limits of
            ``actuator_saturated`` and the range of ``actuator_stuck``.
        """
        if not self.active:
            return empty_schedule()
        rows: list[tuple[float, ...]] = []
        rng = np.random.default_rng(int(self.seed))
        for i, ev in enumerate(self.events):
            with check.raising(FaultError, prefix=f"faults.events[{i}]."):
                rows.extend(_rows(ev, dt, n_steps, quantum, actuator, rng))
        return build_schedule(rows)


def _rows(ev: InjectedFault, dt: float, n_steps: int, quantum: float,
          actuator: np.ndarray | None,
          rng: np.random.Generator) -> list[tuple[float, ...]]:
    op = float(FAULT_KINDS[ev.kind])
    k0, k1 = ev.cycles(dt)
    value = ev.value
    if ev.kind == "dropout" or ev.kind == "overrun":
        value = 0.0
    elif ev.kind == "nonfinite" and math.isnan(value):
        value = math.nan
    elif ev.kind == "encoder_counts":
        if not quantum > 0.0:
            raise FaultError(f"kind: encoder_counts needs an encoder (sensor.quantum or "
                             f"sensor.counts_per_revolution > 0), got quantum {quantum!r}")
        value = ev.value * quantum
    elif ev.kind in ACTUATOR_KINDS:
        value = _actuator_value(ev, actuator)
    if ev.kind == "spike" and ev.count:
        if k0 >= n_steps:  # the window starts after the run: nothing to draw
            return []
        n_window = int(min(k1, n_steps) - k0)  # the window, clipped to the run
        if ev.count > n_window:
            raise FaultError(f"count: {ev.count} spikes do not fit in the window of "
                             f"{n_window} cycles (clipped to the run)")
        ks = np.sort(rng.choice(n_window, size=ev.count, replace=False)) + k0
        return [(op, float(k), float(k + 1), value, float(ev.joint)) for k in ks]
    return [(op, float(k0), float(k1), value, float(ev.joint))]


def _actuator_value(ev: InjectedFault, actuator: np.ndarray | None) -> float:
    act = np.array([-math.inf, math.inf]) if actuator is None else np.asarray(actuator, float)
    if ev.kind == "actuator_saturated":
        sign = -1.0 if ev.value == -1.0 else 1.0
        v = float(saturate(act, sign * _HUGE))
        if abs(v) >= _HUGE:
            raise FaultError(f"kind: actuator_saturated needs a finite actuator limit "
                             f"(actuator.u_min / u_max, or a PWM drive), got limits "
                             f"[{act[0]!r}, {act[1]!r}]")
        return v
    lo, hi = float(saturate(act, -_HUGE)), float(saturate(act, _HUGE))
    if not (min(lo, hi) <= ev.value <= max(lo, hi)):
        raise FaultError(f"value: actuator_stuck must lie within the actuator's output range "
                         f"[{min(lo, hi):g}, {max(lo, hi):g}], got {ev.value!r}")
    return float(ev.value)


def _cycle_at(t: float, dt: float) -> int:
    """First cycle ``k`` with ``k dt >= t`` (to rounding)."""
    return int(math.ceil(t / dt - 1e-9))


def empty_schedule() -> np.ndarray:
    """A schedule without events (the healthy run)."""
    return np.zeros((0, N_FAULT_FIELDS))


def build_schedule(rows: Sequence[tuple[float, ...]]) -> np.ndarray:
    """Schedule array from ``(op, start, end, value[, joint])`` rows (joint 0 when left out),
    sorted (stably) by start."""
    if not rows:
        return empty_schedule()
    a = np.array([tuple(r) + (0.0,) * (N_FAULT_FIELDS - len(r)) for r in rows],
                 dtype=float).reshape(-1, N_FAULT_FIELDS)
    order = np.argsort(a[:, F_START], kind="stable")
    return np.ascontiguousarray(a[order])


def injected_schedule(injected: Mapping[int, float] | None) -> np.ndarray:
    """Schedule replacing the sample at given cycles: ``{cycle: value}`` (the legacy form)."""
    if not injected:
        return empty_schedule()
    return build_schedule([(float(OP_SENSOR_REPLACE), float(k), float(k) + 1.0, float(v))
                           for k, v in sorted((int(k), v) for k, v in injected.items())])


def merge_schedules(*schedules: np.ndarray) -> np.ndarray:
    """One schedule holding the events of several (sorted by start, stable)."""
    parts = [s for s in schedules if s.shape[0]]
    if not parts:
        return empty_schedule()
    return build_schedule([tuple(r) for s in parts for r in s])


def pad_schedules(schedules: Sequence[np.ndarray]) -> np.ndarray:
    """Stack schedules into ``(N, E, N_FAULT_FIELDS)``, padding with events that never start."""
    e = max((s.shape[0] for s in schedules), default=0)
    out = np.zeros((len(schedules), e, N_FAULT_FIELDS))
    out[:, :, F_START] = math.inf
    out[:, :, F_END] = math.inf
    for i, s in enumerate(schedules):
        out[i, :s.shape[0]] = s
    return out


# --- the loop's side -----------------------------------------------------------------------
@njit(cache=True, error_model="numpy", inline="always")
def apply_faults(schedule: np.ndarray, cursor: np.ndarray, k: int, y: np.ndarray,
                 y_last: np.ndarray, forced: np.ndarray, forced_value: np.ndarray) -> bool:
    """Apply the faults active in cycle ``k`` to the samples ``y`` (one per joint, in place)
    and the actuators (``forced[j]``, ``forced_value[j]``: cleared, then set by actuator
    faults); returns whether the cycle is missed (an overrun).

    ``cursor`` (int64, 2 entries, zeros before the run) holds the number of events started and
    the first event not yet ended; both only move forward.  ``y`` are the samples after noise
    and quantization, ``y_last`` the samples the controller last received.
    """
    n = schedule.shape[0]
    while cursor[0] < n and schedule[cursor[0], F_START] <= k:
        cursor[0] += 1
    while cursor[1] < cursor[0] and schedule[cursor[1], F_END] <= k:
        cursor[1] += 1
    for j in range(forced.shape[0]):
        forced[j] = False
        forced_value[j] = 0.0
    missed = False
    for i in range(cursor[1], cursor[0]):
        if schedule[i, F_END] <= k:
            continue
        op = int(schedule[i, F_OP])
        v = schedule[i, F_VALUE]
        j = int(schedule[i, F_JOINT])
        if j >= y.shape[0]:
            continue
        if op == OP_SENSOR_HOLD:
            if k > 0:
                y[j] = y_last[j]
        elif op == OP_SENSOR_REPLACE:
            y[j] = v
        elif op == OP_SENSOR_ADD:
            y[j] = y[j] + v
        elif op == OP_ACTUATOR_FORCE:
            forced[j] = True
            forced_value[j] = v
        elif op == OP_CYCLE_MISS:
            missed = True
    return missed


__all__ = ["ACTUATOR_KINDS", "FAULT_KINDS", "FAULT_KIND_DOCS", "FaultError", "Faults",
           "InjectedFault", "N_FAULT_FIELDS", "SENSOR_KINDS", "TIMING_KINDS", "apply_faults",
           "build_schedule", "empty_schedule", "injected_schedule", "merge_schedules",
           "pad_schedules"]
