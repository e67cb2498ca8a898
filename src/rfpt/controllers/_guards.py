"""Runtime guards of the RFPT controller: plausibility of measurements, divergence detection.

RFPT has two known ways to fail (paper §2.2): the iteration runs to the false fixed point
``q_def = -K_c`` (or away from the dynamic one, e.g. with the wrong sign of ``B_c``), or it
enters the chaotic regime where ``|G'| >= 1``.  The guards watch for both through what the
controller can see, each rule one function here:

``max_jump``
    A sample farther than ``max_jump`` (position units) from the linear extrapolation of the
    last two, ``2 q_(k-1) - q_(k-2)``, is implausible (that residual is ``q'' dt^2`` plus the
    noise: no physical acceleration covers it in one period; choose ``>= a_max dt^2 +
    4 sqrt(6) sigma`` plus one encoder count, or let ``rfpt calibrate`` take it from healthy
    runs).  Unlike a bound on ``|q_k - q_(k-1)|`` it does not trip when the plant really moves
    fast (after a disturbance).  The sample is bridged like a NaN sample (linear extrapolation,
    the deformation held, at most ``MAX_SUBSTITUTED`` cycles), and flagged
    ``FAULT_IMPLAUSIBLE_MEASUREMENT``.
``max_deformation``
    ``|q_def - q_des|`` beyond it: the deformation left any plausible range (``K_c / 2`` is
    halfway to the false fixed point) -> ``FAULT_DEFORMATION_BOUND``.
``growth_floor``, ``growth_cycles``
    ``|q_def - q_des|`` above ``growth_floor`` and growing for ``growth_cycles`` consecutive
    cycles: the iteration is being repelled from its fixed point (``|G'| > 1`` persistently,
    eq. 19) -> ``FAULT_DEFORMATION_DIVERGING``.
``max_error``
    The controller's own tracking error ``|e|`` beyond it -> ``FAULT_TRACKING_ERROR``.  After a
    re-arm this guard waits until ``|e|`` is back within the bound (the fallback's own error
    would otherwise trip the re-armed deformation at once).
``u_limit``, ``max_saturated_cycles``
    ``|Q| >= u_limit`` for more than ``max_saturated_cycles`` consecutive cycles ->
    ``FAULT_SATURATED``.

Plausibility of the inputs besides the sample (always on; the jump rule only with a finite
``max_jump``), each bridged like a bad sample -- the substitute is the linear extrapolation of
the last two, the joint's deformation held, at most ``MAX_SUBSTITUTED`` consecutive cycles
(then the output is held and the controller restarts, ``FAULT_MEASUREMENT_LOST``):

``spacing`` (a timed step's measured spacing)
    Outside ``[dt / SPACING_RATIO, SPACING_RATIO dt]`` (``plausible_spacing``): the instant of
    the sample is not to be trusted (a clock glitch, a counter wrap, wrong units), so every
    joint's sample is bridged and the history records ``dt`` for it ->
    ``FAULT_IMPLAUSIBLE_SPACING``.
the nominal ``q_N``, ``dq_N``, ``ddq_N``
    Any of them not finite -> ``FAULT_NONFINITE_NOMINAL``; ``q_N`` farther than ``max_jump``
    from the extrapolation of its last two (``nominal_fault``; a reference the plant could
    not follow either) -> ``FAULT_IMPLAUSIBLE_NOMINAL``.  The joint's nominal is bridged: ``q_N``
    by the extrapolation, ``dq_N``, ``ddq_N`` by the last plausible ones (its measured sample is
    used as usual).

Reaction to a divergence fault (the last four): the controller falls back to plain computed
torque with its approximate model (``q_def = q_des``, no adaptation), a bounded law that needs
no realized acceleration, and stays there, flagging ``FAULT_ADAPTATION_OFF`` every cycle,
until ``reset`` — or, with ``rearm_cycles > 0``, for that
many cycles, after which the deformation starts again from ``q_def = q_des`` (and trips again
if the cause persists).  The cycle that trips a guard already
outputs the fallback.  Every guard is off by default (infinite bounds); a guard that never
trips changes nothing: a healthy run is bit-identical with guards on and off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._layout import Layout
from .._validate import ConfigError, integer, number
from ._common import (
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_IMPLAUSIBLE_NOMINAL,
    FAULT_IMPLAUSIBLE_SPACING,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_NOMINAL,
    SPACING_RATIO,
)

INT32_MAX = 2**31 - 1
"""Largest cycle count a guard takes (an ``int32_t`` in the firmware)."""


JOINT_BOUNDS = ("max_jump", "max_deformation", "max_error", "u_limit")
"""Guard bounds that may differ per joint (a number for all joints, or one per joint)."""


def _bound_values(name: str, value: object) -> list[float]:
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        values = list(value)
        if not values:
            raise ConfigError(f"guards.{name}", "a number or one number per joint", value)
        return [number(f"guards.{name}[{i}]", v, gt=0.0, finite=False)
                for i, v in enumerate(values)]
    return [number(f"guards.{name}", value, gt=0.0, finite=False)]  # inf: off


@dataclass(frozen=True)
class Guards:
    """Thresholds of the runtime guards (see the module docstring); ``inf`` switches one off.

    The bounds of ``JOINT_BOUNDS`` apply to every joint (a number) or joint by joint (a
    sequence of one number per joint); a divergence fault on any joint switches the whole
    controller to computed torque.

    Attributes
    ----------
    max_jump : float or sequence of float
        Largest plausible distance of a sample from the linear extrapolation of the last two
        [m or rad]; the nominal ``q_N`` is held to the same bound.
    max_deformation : float or sequence of float
        Largest plausible ``|q_def - q_des|`` [acceleration units].
    growth_floor : float
        ``max_j |q_def_j - q_des_j|`` above which sustained growth counts as divergence.
    growth_cycles : int
        Consecutive cycles of growth above ``growth_floor`` that trip the guard.
    max_error : float or sequence of float
        Largest plausible tracking error ``|q_N - q|`` as the controller sees it.
    u_limit : float or sequence of float
        Output magnitude counted as saturated (e.g. the actuator limit).
    max_saturated_cycles : int
        Consecutive saturated cycles tolerated (a cycle is saturated when any joint is).
    rearm_cycles : int
        Cycles in the fallback after which the adaptation switches itself back on (the pair's
        filters are kept current meanwhile); 0: stay in the fallback until ``reset()``.
    """

    max_jump: float | Sequence[float] = math.inf
    max_deformation: float | Sequence[float] = math.inf
    growth_floor: float = math.inf
    growth_cycles: int = 3
    max_error: float | Sequence[float] = math.inf
    u_limit: float | Sequence[float] = math.inf
    max_saturated_cycles: int = 100
    rearm_cycles: int = 0

    def __post_init__(self) -> None:
        for name in JOINT_BOUNDS:
            _bound_values(name, getattr(self, name))
        number("guards.growth_floor", self.growth_floor, gt=0.0, finite=False)
        for name in ("growth_cycles", "max_saturated_cycles"):
            integer(f"guards.{name}", getattr(self, name), ge=1, le=INT32_MAX)
        integer("guards.rearm_cycles", self.rearm_cycles, ge=0, le=INT32_MAX)

    @property
    def active(self) -> bool:
        """Whether any guard is switched on."""
        return math.isfinite(self.growth_floor) or any(
            math.isfinite(v) for name in JOINT_BOUNDS
            for v in _bound_values(name, getattr(self, name)))

    def check_joints(self, n: int) -> None:
        """Every per-joint bound gives one number or ``n`` numbers (one per joint)."""
        for name in JOINT_BOUNDS:
            values = _bound_values(name, getattr(self, name))
            if len(values) not in (1, n):
                raise ConfigError(f"guards.{name}", f"a number or {n} numbers (one per "
                                  "joint)", getattr(self, name))

    def joint_bound(self, name: str, j: int) -> float:
        """Joint ``j``'s value of the bound ``name`` (one of ``JOINT_BOUNDS``)."""
        values = _bound_values(name, getattr(self, name))
        return values[0] if len(values) == 1 else values[j]

    def pack_global(self) -> list[float]:
        """The guard entries of the controller's global parameters (layout ``GG_*``)."""
        return [float(getattr(self, name)) for name in GLOBAL_GUARDS.fields]

    def pack_joint(self, j: int, n: int) -> list[float]:
        """Joint ``j``'s guard bounds (layout ``JG_*``) of ``n`` joints."""
        self.check_joints(n)
        return [self.joint_bound(name, j) for name in JOINT_GUARDS.fields]

    def pack(self) -> list[float]:
        """All eight guards of one axis in ``GUARD_FIELDS`` order (the baselines' and the
        firmware's one-axis view)."""
        return [float(self.joint_bound(name, 0)) if name in JOINT_BOUNDS
                else float(getattr(self, name)) for name in GUARD_FIELDS.fields]


GLOBAL_GUARDS = Layout(("growth_floor", 1), ("growth_cycles", 1), ("max_saturated_cycles", 1),
                       ("rearm_cycles", 1))
"""Guards over all joints, relative to the controller's global guard offset
(``rfpt_guards_t`` of rfpt.h)."""
GG_GROWTH_FLOOR, GG_GROWTH_CYCLES, GG_MAX_SATURATED, GG_REARM_CYCLES = GLOBAL_GUARDS.offsets(
    *GLOBAL_GUARDS.fields)
JOINT_GUARDS = Layout(("max_jump", 1), ("max_deformation", 1), ("max_error", 1),
                      ("u_limit", 1))
"""A joint's guard bounds, relative to its guard offset (``rfpt_joint_guards_t``)."""
JG_MAX_JUMP, JG_MAX_DEFORMATION, JG_MAX_ERROR, JG_U_LIMIT = JOINT_GUARDS.offsets(
    *JOINT_GUARDS.fields)
GUARD_FIELDS = Layout(
    ("max_jump", 1), ("max_deformation", 1), ("growth_floor", 1), ("growth_cycles", 1),
    ("max_error", 1), ("u_limit", 1), ("max_saturated_cycles", 1), ("rearm_cycles", 1),
)
"""The eight guards of one axis in one list (``Guards.pack``; the names are the
``Guards`` attributes)."""
(G_MAX_JUMP, G_MAX_DEFORMATION, G_GROWTH_FLOOR, G_GROWTH_CYCLES, G_MAX_ERROR, G_U_LIMIT,
 G_MAX_SATURATED, G_REARM_CYCLES) = GUARD_FIELDS.offsets(*GUARD_FIELDS.fields)
N_GUARDS = GUARD_FIELDS.size
GUARD_INTEGER_FIELDS = ("growth_cycles", "max_saturated_cycles", "rearm_cycles")
"""Guards that count cycles (``int32_t`` in C)."""


@njit(cache=True, error_model="numpy", inline="always")
def implausible_jump(q: float, q_prev: float, q_prev2: float, max_jump: float) -> bool:
    """The sample is farther from the linear extrapolation ``2 q_prev - q_prev2`` of the last
    two than any physical acceleration takes it in one period."""
    return abs(q - (2.0 * q_prev - q_prev2)) > max_jump


@njit(cache=True, error_model="numpy", inline="always")
def plausible_spacing(spacing: float, dt: float) -> bool:
    """A timed step's measured spacing [s] lies in ``[dt / SPACING_RATIO, SPACING_RATIO dt]``
    (never for NaN)."""
    return dt / SPACING_RATIO <= spacing <= SPACING_RATIO * dt


@njit(cache=True, error_model="numpy", inline="always")
def nominal_fault(q_nom: float, dq_nom: float, ddq_nom: float, qn_prev: float,
                  qn_prev2: float, max_jump: float, started: bool) -> int:
    """The joint's nominal trajectory sample: ``FAULT_NONFINITE_NOMINAL`` when ``q_N``,
    ``dq_N`` or ``ddq_N`` is not finite, ``FAULT_IMPLAUSIBLE_NOMINAL`` when (once started)
    ``q_N`` jumps beyond ``max_jump`` away from the extrapolation of the last two
    (``implausible_jump``), else ``FAULT_NONE``."""
    if not (math.isfinite(q_nom) and math.isfinite(dq_nom) and math.isfinite(ddq_nom)):
        return FAULT_NONFINITE_NOMINAL
    if started and implausible_jump(q_nom, qn_prev, qn_prev2, max_jump):
        return FAULT_IMPLAUSIBLE_NOMINAL
    return FAULT_NONE


@njit(cache=True, error_model="numpy", inline="always")
def is_substitution(fault: int) -> bool:
    """A front-end fault (``rfpt.controllers._common.SUBSTITUTION_FAULTS``): a joint's sample
    or nominal bridged, which each joint's diagnostics show as its own."""
    return (fault == FAULT_NONFINITE_MEASUREMENT or fault == FAULT_IMPLAUSIBLE_MEASUREMENT
            or fault == FAULT_IMPLAUSIBLE_SPACING or fault == FAULT_NONFINITE_NOMINAL
            or fault == FAULT_IMPLAUSIBLE_NOMINAL)


@njit(cache=True, error_model="numpy", inline="always")
def deformation_out_of_bounds(q_def: float, q_des: float, max_deformation: float) -> bool:
    """``|q_def - q_des|`` beyond its plausible range."""
    return abs(q_def - q_des) > max_deformation


@njit(cache=True, error_model="numpy", inline="always")
def growth_count(deviation: float, previous: float, count: float, floor: float) -> float:
    """Consecutive cycles in which ``|q_def - q_des|`` grew while above ``floor``."""
    if deviation > floor and deviation > previous:
        return count + 1.0
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def tracking_error_trips(e: float, max_error: float, hold: float) -> bool:
    """``|e| > max_error``, unless the guard is on hold after a re-arm (``hold != 0``: the
    fallback left a large error; the guard re-arms once ``|e|`` is back within the bound)."""
    return hold == 0.0 and abs(e) > max_error


@njit(cache=True, error_model="numpy", inline="always")
def is_saturated(u: float, u_limit: float) -> bool:
    """The output counts as saturated: ``|u| >= u_limit`` (never for a NaN ``u``)."""
    return abs(u) >= u_limit


@njit(cache=True, error_model="numpy", inline="always")
def saturation_count(saturated: bool, count: float) -> float:
    """Consecutive saturated cycles (a cycle is saturated when any joint's output is,
    ``is_saturated``)."""
    return count + 1.0 if saturated else 0.0
