"""Layouts and small parts of the compiled sampled-data closed loop (``rfpt.sim._kernel``).

Every ``dt`` the controller samples the plant, computes its output, and the output is held
(zero-order hold) while the plant is integrated with ``n_sub`` classical RK4 sub-steps.  The
sensor adds seeded Gaussian noise and, optionally, quantizes (an encoder).  The actuator
saturates, or, as the PWM drive of eq. 34, turns the command into a signed whole duty.  The
``timing`` array switches on digital-controller effects (jitter, latencies, missed cycles;
see ``rfpt.sim._timing``); all zero is the ideal fixed-cycle loop.  A fault schedule
(``rfpt.sim._faults``) injects sensor, actuator and timing faults; an empty one is the
healthy loop, bit for bit.  The loop calls the very step functions of the per-step API.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._layout import Layout
from ..controllers import N_DIAG
from ..plants import pwm_signed
from ._timing import N_TIMING  # noqa: F401 -- re-exported: the timing array's length

SENSOR_LAYOUT = Layout(("noise_sigma", 1), ("quantum", 1))
"""The sensor array: Gaussian noise sigma, quantum (position units; 0: none)."""
SENSOR_NOISE_SIGMA, SENSOR_QUANTUM = SENSOR_LAYOUT.offsets("noise_sigma", "quantum")
N_SENSOR = SENSOR_LAYOUT.size
ACTUATOR_LAYOUT = Layout(("min", 1), ("max", 1), ("pwm_max", 1), ("polarity", 1),
                         ("dead_band", 1))
"""The actuator array (a 2-entry array is a plain saturation): limits; the full-scale duty of
a PWM drive (eq. 34; 0: no PWM, the clipped command is applied); +1 / -1 polarity (reversed
wiring, docs/conventions.md §3.8); the dead band [duty counts] below which the bridge outputs
nothing."""
ACTUATOR_MIN, ACTUATOR_MAX, ACTUATOR_PWM_MAX, ACTUATOR_POLARITY, ACTUATOR_DEAD_BAND = \
    ACTUATOR_LAYOUT.offsets("min", "max", "pwm_max", "polarity", "dead_band")
N_ACTUATOR = ACTUATOR_LAYOUT.size

LOG_LAYOUT = Layout(
    ("t", 1), ("q", 1), ("dq", 1), ("ddq", 1), ("q_measured", 1), ("q_nominal", 1),
    ("dq_nominal", 1), ("ddq_nominal", 1), ("u_command", 1), ("u_applied", 1))
"""The loop's own log columns; the controller diagnostics (``N_DIAG``) follow them."""
LOG_COLUMNS = tuple(LOG_LAYOUT.fields)
L_T, L_Q, L_DQ, L_DDQ, L_Y, L_QN, L_DQN, L_DDQN, L_U, L_UA = LOG_LAYOUT.offsets(*LOG_COLUMNS)
N_LOG_BASE = LOG_LAYOUT.size
N_LOG = N_LOG_BASE + N_DIAG
"""Columns of a one-axis log row: ``t``, the loop's columns, the controller diagnostics."""
JOINT_LOG_SIZE = N_LOG - 1
"""Columns per joint of a log row: everything but ``t``.  Row of ``n`` joints: ``t``, then joint
0's columns, joint 1's, ...; joint ``j``'s column ``L_X`` is at ``L_X + j * JOINT_LOG_SIZE``
(one axis: the layout above)."""


def n_log(n: int) -> int:
    """Columns of a log row of ``n`` joints."""
    return 1 + n * JOINT_LOG_SIZE


def log_column(column: int, j: int) -> int:
    """Where column ``column`` (``L_*``, or ``N_LOG_BASE + i`` for diagnostic ``i``) of joint
    ``j`` is in a log row."""
    return column if column == L_T else column + j * JOINT_LOG_SIZE


@njit(cache=True, error_model="numpy")
def measure(sensor: np.ndarray, q_true: float, noise: float) -> float:
    """Sampled position: true position plus ``sigma * noise``, quantized if a quantum is set.

    The encoder quantization floors the (noisy) angle to whole counts, as a counter does.
    """
    return measure_at(sensor, 0, q_true, noise)


@njit(cache=True, error_model="numpy", inline="always")
def measure_at(sensor: np.ndarray, j: int, q_true: float, noise: float) -> float:
    """``measure`` with joint ``j``'s sensor (``sensor[j * N_SENSOR:]``; a sensor array of
    one joint serves every joint)."""
    o = j * N_SENSOR if sensor.shape[0] > N_SENSOR else 0
    y = q_true + sensor[o + SENSOR_NOISE_SIGMA] * noise
    quantum = sensor[o + SENSOR_QUANTUM]
    if quantum > 0.0:
        y = math.floor(y / quantum) * quantum
    return y


@njit(cache=True, error_model="numpy")
def saturate(actuator: np.ndarray, u: float) -> float:
    """Input the plant receives for command ``u``: clipped to the actuator limits.

    With a PWM drive (``actuator[ACTUATOR_PWM_MAX] > 0``) the clipped command becomes the
    signed whole duty of eq. 34 (``rfpt.plants.pwm_signed``, with the drive's polarity),
    zero inside the dead band.
    """
    return saturate_at(actuator, 0, u)


@njit(cache=True, error_model="numpy", inline="always")
def _actuator_offset(actuator: np.ndarray, j: int) -> int:
    """Joint ``j``'s block of an actuator array (one joint's array serves every joint)."""
    return j * N_ACTUATOR if actuator.shape[0] > N_ACTUATOR else 0


@njit(cache=True, error_model="numpy", inline="always")
def saturate_at(actuator: np.ndarray, j: int, u: float) -> float:
    """``saturate`` with joint ``j``'s actuator."""
    o = _actuator_offset(actuator, j)
    v = min(max(u, actuator[o + ACTUATOR_MIN]), actuator[o + ACTUATOR_MAX])
    if actuator.shape[0] > o + ACTUATOR_PWM_MAX and actuator[o + ACTUATOR_PWM_MAX] > 0.0:
        duty = pwm_signed(v, actuator[o + ACTUATOR_PWM_MAX], actuator[o + ACTUATOR_POLARITY])
        if abs(duty) < actuator[o + ACTUATOR_DEAD_BAND]:
            return 0.0
        return duty
    return v


@njit(cache=True, error_model="numpy", inline="always")
def applied_command(actuator: np.ndarray, u: float, forced: bool, forced_value: float) -> float:
    """The applied input in the controller's units, as an actuator read-back gives it: the
    command clipped to the limits, or the forced input of an actuator fault (a PWM drive's
    duty back through its polarity; the duty's whole-count rounding is not fed back)."""
    return applied_command_at(actuator, 0, u, forced, forced_value)


@njit(cache=True, error_model="numpy", inline="always")
def applied_command_at(actuator: np.ndarray, j: int, u: float, forced: bool,
                       forced_value: float) -> float:
    """``applied_command`` with joint ``j``'s actuator."""
    o = _actuator_offset(actuator, j)
    pwm = actuator.shape[0] > o + ACTUATOR_PWM_MAX and actuator[o + ACTUATOR_PWM_MAX] > 0.0
    if forced:
        return actuator[o + ACTUATOR_POLARITY] * forced_value if pwm else forced_value
    v = min(max(u, actuator[o + ACTUATOR_MIN]), actuator[o + ACTUATOR_MAX])
    if pwm:  # eq. 34 limits the duty to pwm_max
        v = min(max(v, -actuator[o + ACTUATOR_PWM_MAX]), actuator[o + ACTUATOR_PWM_MAX])
    return v


METRICS_LAYOUT = Layout(
    ("max_error", 1), ("ss_max_error", 1), ("sum_sq_error", 1), ("sum_sq_input", 1),
    ("input_total_variation", 1), ("diverged", 1), ("diverged_at", 1), ("n_faults", 1),
    ("first_fault_at", 1), ("steps", 1), ("missed_cycles", 1), ("first_fault_code", 1),
    ("run_error", 1))
"""The metrics array, accumulated on the fly (``e = q_N - q`` on the true position);
``first_fault_code``: the fault code of the first cycle with a controller fault (0: none);
``run_error``: 1 when the run raised an exception (set by the sweep runner; the loop leaves 0)."""
(M_MAX_ERROR, M_SS_MAX_ERROR, M_SUM_SQ_ERROR, M_SUM_SQ_INPUT, M_INPUT_TOTAL_VARIATION,
 M_DIVERGED, M_DIVERGED_AT, M_N_FAULTS, M_FIRST_FAULT_AT, M_STEPS, M_MISSED_CYCLES,
 M_FIRST_FAULT_CODE, M_RUN_ERROR) = METRICS_LAYOUT.offsets(*METRICS_LAYOUT.fields)
N_METRICS = METRICS_LAYOUT.size
"""Metrics of a run; with ``n`` joints the five per-joint accumulators (``JOINT_METRICS``) hold
the worst joint's value, and every joint's follow (``n_metrics``)."""
JOINT_METRICS = Layout(("max_error", 1), ("ss_max_error", 1), ("sum_sq_error", 1),
                       ("sum_sq_input", 1), ("input_total_variation", 1))
"""A joint's accumulators, joint ``j``'s at ``N_METRICS + j * N_JOINT_METRICS`` (the same order
as the first five metrics)."""
N_JOINT_METRICS = JOINT_METRICS.size


def n_metrics(n: int) -> int:
    """Entries of the metrics array of a run of ``n`` joints."""
    return N_METRICS + n * N_JOINT_METRICS


@njit(cache=True, error_model="numpy")
def init_metrics(m: np.ndarray) -> None:
    """Reset a metrics array before a run."""
    m[:] = 0.0
    m[M_DIVERGED_AT] = -1.0
    m[M_FIRST_FAULT_AT] = -1.0
