"""What every controller shares: the diagnostic block, fault codes and measurement front-end.

Every compiled controller keeps its parameters in one float array and its state in another
(explicit state, no hidden globals), so that the same step function serves the per-step API,
the compiled simulation loop, the batch engine and, transcribed, the C port.  The first
``N_DIAG`` entries of every controller state are the diagnostics of its latest cycle, in the
order given below, so that the simulation loop can record them whatever the controller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._layout import Layout
from .._validate import ConfigError, number
from ..blocks import (
    backward_acceleration,
    backward_velocity,
    backward_velocity_unequal,
)

# --- diagnostics of the latest cycle (state[0:N_DIAG]) ------------------------------------
DIAGNOSTICS = Layout(
    ("q_used", 1),  # position the error rule used (filtered where the variant filters it)
    ("dq_raw", 1),  # velocity estimate before filtering (eq. 32a, or the measured one)
    ("dq_used", 1),  # velocity the error rule used
    ("ddq_raw", 1),  # realized-acceleration estimate before filtering (eq. 32b, or measured)
    ("ddq_real_used", 1),  # realized acceleration the deformation used (filtered or delayed)
    ("ddq_des", 1),  # desired acceleration (eq. 14)
    ("ddq_def", 1),  # deformed acceleration (eq. 15); the desired one where nothing deforms
    ("ddq_def_used", 1),  # previous deformed acceleration as the deformation saw it
    ("fault", 1),  # fault code of the cycle (FAULT_NONE when healthy)
)
"""The diagnostics block every controller state starts with (``rfpt_diag_t`` of rfpt.h has
this field order)."""
(D_Q_USED, D_DQ_RAW, D_DQ_USED, D_DDQ_RAW, D_DDQ_REAL_USED, D_DDQ_DES, D_DDQ_DEF,
 D_DDQ_DEF_USED, D_FAULT) = DIAGNOSTICS.offsets(*DIAGNOSTICS.fields)
N_DIAG = DIAGNOSTICS.end

DIAGNOSTIC_NAMES = tuple(DIAGNOSTICS.fields)

# --- the controller argument's operations ------------------------------------------------
OP_CYCLE = 0
"""The controller argument's operation (``rfpt.controllers._dispatch.CONTROLLER_FUNCTION``):
one cycle of a baseline."""
OP_MODEL_ACCELERATIONS = 1
"""The controller argument's operation: RFPT's model accelerations without a closed form in the
cycle (``rfpt.controllers._models.other_model_accelerations``)."""

# --- fault codes ---------------------------------------------------------------------------
FAULT_NONE = 0
FAULT_NONFINITE_MEASUREMENT = 1
FAULT_NONFINITE_OUTPUT = 2
FAULT_MEASUREMENT_LOST = 3
FAULT_IMPLAUSIBLE_MEASUREMENT = 4
FAULT_DEFORMATION_BOUND = 5
FAULT_DEFORMATION_DIVERGING = 6
FAULT_TRACKING_ERROR = 7
FAULT_SATURATED = 8
FAULT_ADAPTATION_OFF = 9
FAULT_INVALID_PARAMETERS = 10
"""Raised only by the C library: ``rfpt_step`` called with a parameter block its state was not
armed with by ``rfpt_init``/``rfpt_set_params`` (Python validates every config up front)."""
FAULT_IMPLAUSIBLE_SPACING = 11
"""A timed step's measured spacing outside ``[dt / SPACING_RATIO, SPACING_RATIO dt]``: every
joint's sample is bridged like a non-finite one (``rfpt.controllers._guards``)."""
SPACING_RATIO = 16.0
"""Plausible measured spacing of a timed step: ``dt / SPACING_RATIO <= spacing <=
SPACING_RATIO dt`` (a power of two: both bounds are exact in binary; ``RFPT_SPACING_RATIO`` of
rfpt.h).  The simulator's own jitter keeps every spacing at ``0.1 dt`` or more, and a spacing
this far above ``dt`` means more than ``SPACING_RATIO - 1`` missed cycles or a clock error."""
FAULT_NONFINITE_NOMINAL = 12
"""A joint's nominal ``q_N``, ``dq_N`` or ``ddq_N`` not finite: the nominal is bridged
(``rfpt.controllers._guards``)."""
FAULT_IMPLAUSIBLE_NOMINAL = 13
"""A joint's nominal ``q_N`` farther than ``guards.max_jump`` from the extrapolation of its last
two: the nominal is bridged (``rfpt.controllers._guards``)."""
DIVERGENCE_FAULTS = (FAULT_DEFORMATION_BOUND, FAULT_DEFORMATION_DIVERGING, FAULT_TRACKING_ERROR,
                     FAULT_SATURATED)
"""Faults that switch the adaptation off until ``reset()`` (see ``_guards``)."""
FAULT_REASONS = {
    FAULT_NONE: "none",
    FAULT_NONFINITE_MEASUREMENT: "non-finite measurement (NaN or inf): replaced by the linear "
                                 "extrapolation of the last two samples",
    FAULT_NONFINITE_OUTPUT: "non-finite control output computed: last valid output held",
    FAULT_MEASUREMENT_LOST: "no finite measurement for more than max_substituted cycles: last "
                            "valid output held, restart from a quiet past at the next sample",
    FAULT_IMPLAUSIBLE_MEASUREMENT: "implausible jump of the measured position away from the "
                                   "extrapolation of the last two (guards.max_jump): "
                                   "replaced by the linear extrapolation of the last two "
                                   "samples",
    FAULT_DEFORMATION_BOUND: "deformation |q_def - q_des| beyond guards.max_deformation: "
                             "adaptation off (computed torque) until reset()",
    FAULT_DEFORMATION_DIVERGING: "deformation |q_def - q_des| growing for guards.growth_cycles "
                                 "cycles above guards.growth_floor (iteration repelled, "
                                 "|G'| > 1): adaptation off until reset()",
    FAULT_TRACKING_ERROR: "tracking error beyond guards.max_error: adaptation off until "
                          "reset()",
    FAULT_SATURATED: "output saturated for more than guards.max_saturated_cycles cycles: "
                     "adaptation off until reset()",
    FAULT_ADAPTATION_OFF: "adaptation off after a divergence fault (computed torque with the "
                          "approximate model) until reset()",
    FAULT_INVALID_PARAMETERS: "C library only: parameter block not armed by rfpt_init or "
                              "rfpt_set_params (rfpt_params_check failed): last valid output "
                              "held",
    FAULT_IMPLAUSIBLE_SPACING: f"measured sample spacing outside [dt / {SPACING_RATIO:g}, "
                               f"{SPACING_RATIO:g} dt]: every "
                               "sample replaced by the linear extrapolation of the last two "
                               "samples",
    FAULT_NONFINITE_NOMINAL: "non-finite nominal trajectory (q_N, dq_N or ddq_N NaN or inf): "
                             "replaced by the linear extrapolation of the last two nominal "
                             "samples",
    FAULT_IMPLAUSIBLE_NOMINAL: "implausible jump of the nominal position away from the "
                               "extrapolation of the last two (guards.max_jump): replaced by "
                               "the linear extrapolation of the last two nominal samples",
}
MAX_SUBSTITUTED = 5
"""Consecutive non-finite samples bridged by extrapolation before the output is held (the
nominal trajectory's substitutes are counted apart, with the same limit)."""
SUBSTITUTION_FAULTS = (FAULT_NONFINITE_MEASUREMENT, FAULT_IMPLAUSIBLE_MEASUREMENT,
                       FAULT_IMPLAUSIBLE_SPACING, FAULT_NONFINITE_NOMINAL,
                       FAULT_IMPLAUSIBLE_NOMINAL)
"""A joint's front-end faults: its sample or nominal bridged by extrapolation, its deformation
held (the joint's own diagnostics show its code)."""

# --- derivative sources --------------------------------------------------------------------
DERIVATIVES_BACKWARD = 0
"""Velocity and acceleration from eq. 32 on the sampled positions (as on hardware)."""
DERIVATIVES_MEASURED = 1
"""Velocity and acceleration given to the controller (e.g. the true plant values)."""
DERIVATIVE_SOURCES = {"backward_difference": DERIVATIVES_BACKWARD,
                      "measured": DERIVATIVES_MEASURED}

HISTORY = 4
"""Position samples kept for eq. 32b."""


@njit(cache=True, error_model="numpy", inline="always")
def push_position_at(s: np.ndarray, i0: int, q: float) -> None:
    """Shift the ``HISTORY`` positions ``s[i0:i0 + HISTORY]`` (newest first), insert ``q``."""
    for i in range(HISTORY - 1, 0, -1):
        s[i0 + i] = s[i0 + i - 1]
    s[i0] = q


@njit(cache=True, error_model="numpy")
def push_position(hist: np.ndarray, q: float) -> None:
    """Shift the position history ``hist`` (``HISTORY`` entries, newest first), insert ``q``."""
    push_position_at(hist, 0, q)


@njit(cache=True, error_model="numpy", inline="always")
def estimate_derivatives_at(s: np.ndarray, i0: int, dt: float, source: int, dq_meas: float,
                            ddq_meas: float) -> tuple[float, float]:
    """Velocity and acceleration of the newest sample of the history at ``s[i0:]``: eq.
    32a/32b, or the measured pair."""
    if source == DERIVATIVES_MEASURED:
        return dq_meas, ddq_meas
    return (backward_velocity(s[i0], s[i0 + 1], s[i0 + 2], dt),
            backward_acceleration(s[i0], s[i0 + 1], s[i0 + 2], s[i0 + 3], dt))


@njit(cache=True, error_model="numpy", inline="always")
def estimate_derivatives_timed_at(s: np.ndarray, i0: int, h0: int,
                                  dt: float) -> tuple[float, float]:
    """Velocity and acceleration of the newest sample of the history at ``s[i0:]`` whose
    measured spacings ``t_0 - t_1, t_1 - t_2`` [s] are ``s[h0:h0 + 2]`` (measured instants,
    docs/conventions.md §3.11): eq. 32a on the unequally spaced samples
    (``rfpt.blocks.backward_velocity_unequal``) and eq. 32b per nominal cycle ``dt`` [s].

    Why not eq. 32b on the unequal spacing too
    (``rfpt.blocks.backward_acceleration_unequal``): its weights change from cycle to
    cycle, so a sample's error no longer cancels over the four cycles it enters (fixed weights
    sum to zero), and part of the encoder's quantization error turns into low-frequency
    acceleration error --
    the band the deformation (an iteration per cycle) and eq. 14 act on.  Measured on the
    jittered motor: 2.9x the error below 5 Hz of eq. 32b at ``dt``, and a 40 % worse loop.
    """
    return (backward_velocity_unequal(s[i0], s[i0 + 1], s[i0 + 2], s[h0], s[h0 + 1]),
            backward_acceleration(s[i0], s[i0 + 1], s[i0 + 2], s[i0 + 3], dt))


@njit(cache=True, error_model="numpy")
def estimate_derivatives(hist: np.ndarray, dt: float, source: int, dq_meas: float,
                         ddq_meas: float) -> tuple[float, float]:
    """``estimate_derivatives_at`` on a history array of its own."""
    return estimate_derivatives_at(hist, 0, dt, source, dq_meas, ddq_meas)


@njit(cache=True, error_model="numpy", inline="always")
def baseline_diagnostics(s: np.ndarray, q_used: float, dq_raw: float, dq_used: float,
                         ddq_des: float, ddq_def: float) -> None:
    """The diagnostics block of a one-axis baseline's healthy cycle (PID, ADRC, SMC): the
    signals it has, NaN for the RFPT-only ones (raw and realized acceleration, the used
    deformation), no fault."""
    s[D_Q_USED] = q_used
    s[D_DQ_RAW] = dq_raw
    s[D_DQ_USED] = dq_used
    s[D_DDQ_RAW] = np.nan
    s[D_DDQ_REAL_USED] = np.nan
    s[D_DDQ_DES] = ddq_des
    s[D_DDQ_DEF] = ddq_def
    s[D_DDQ_DEF_USED] = np.nan
    s[D_FAULT] = FAULT_NONE


def check_output_limits(u_min: object, u_max: object) -> None:
    """Validate a controller's output limits: numbers (``+-inf`` allowed), ``u_min < u_max``."""
    lo = number("u_min", u_min, finite=False)
    hi = number("u_max", u_max, finite=False)
    if not lo < hi:
        raise ConfigError("u_min", f"< u_max = {hi!r}", u_min)


@njit(cache=True, error_model="numpy")
def measurement_is_finite(source: int, q: float, dq: float, ddq: float) -> bool:
    """Whether the cycle's measurement is usable (every value it uses is finite)."""
    if not math.isfinite(q):
        return False
    if source == DERIVATIVES_MEASURED and not (math.isfinite(dq) and math.isfinite(ddq)):
        return False
    return True
