"""Layouts and small parts of the compiled sampled-data closed loop (:mod:`rfpt.sim._kernel`).

Every ``dt`` the controller samples the plant, computes its output, and the output is held
(zero-order hold) while the plant is integrated with ``n_sub`` classical RK4 sub-steps.  The
sensor adds seeded Gaussian noise and, optionally, quantizes (an encoder).  The actuator
saturates, or, as the PWM drive of eq. 34, turns the command into a signed whole duty.  The
``timing`` array switches on digital-controller effects (jitter, latencies, missed cycles;
see :mod:`rfpt.sim._timing`); all zero is the ideal fixed-cycle loop.  A fault schedule
(:mod:`rfpt.sim._faults`) injects sensor, actuator and timing faults; an empty one is the
healthy loop, bit for bit.  The loop calls the very step functions of the per-step API.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controllers import N_DIAG
from ..plants import pwm_signed
from ._timing import N_TIMING  # noqa: F401 -- re-exported: the timing array's length

# sensor layout
SENSOR_NOISE_SIGMA = 0
SENSOR_QUANTUM = 1
N_SENSOR = 2
# actuator layout (a 2-entry array is a plain saturation)
ACTUATOR_MIN = 0
ACTUATOR_MAX = 1
ACTUATOR_PWM_MAX = 2
"""Full-scale duty of a PWM drive (eq. 34); 0: no PWM, the clipped command is applied."""
ACTUATOR_POLARITY = 3
"""+1: a positive command drives positive; -1: reversed wiring (docs/conventions.md §3.8)."""
ACTUATOR_DEAD_BAND = 4
"""Duty counts below which the bridge outputs nothing."""
N_ACTUATOR = 5

# log columns
LOG_COLUMNS = (
    "t", "q", "dq", "ddq", "q_measured", "q_nominal", "dq_nominal", "ddq_nominal",
    "u_command", "u_applied",
)
L_T, L_Q, L_DQ, L_DDQ, L_Y, L_QN, L_DQN, L_DDQN, L_U, L_UA = range(10)
N_LOG_BASE = len(LOG_COLUMNS)
N_LOG = N_LOG_BASE + N_DIAG


@njit(cache=True, error_model="numpy")
def measure(sensor: np.ndarray, q_true: float, noise: float) -> float:
    """Sampled position: true position plus ``sigma * noise``, quantized if a quantum is set.

    The encoder quantization floors the (noisy) angle to whole counts, as a counter does.
    """
    y = q_true + sensor[SENSOR_NOISE_SIGMA] * noise
    quantum = sensor[SENSOR_QUANTUM]
    if quantum > 0.0:
        y = math.floor(y / quantum) * quantum
    return y


@njit(cache=True, error_model="numpy")
def saturate(actuator: np.ndarray, u: float) -> float:
    """Input the plant receives for command ``u``: clipped to the actuator limits.

    With a PWM drive (``actuator[ACTUATOR_PWM_MAX] > 0``) the clipped command becomes the
    signed whole duty of eq. 34 (:func:`rfpt.plants.pwm_signed`, with the drive's polarity),
    zero inside the dead band.
    """
    v = min(max(u, actuator[ACTUATOR_MIN]), actuator[ACTUATOR_MAX])
    if actuator.shape[0] > ACTUATOR_PWM_MAX and actuator[ACTUATOR_PWM_MAX] > 0.0:
        duty = pwm_signed(v, actuator[ACTUATOR_PWM_MAX], actuator[ACTUATOR_POLARITY])
        if abs(duty) < actuator[ACTUATOR_DEAD_BAND]:
            return 0.0
        return duty
    return v

# metrics layout, accumulated on the fly (e = q_N - q on the true position)
M_MAX_ERROR = 0
M_SS_MAX_ERROR = 1
M_SUM_SQ_ERROR = 2
M_SUM_SQ_INPUT = 3
M_INPUT_TOTAL_VARIATION = 4
M_DIVERGED = 5
M_DIVERGED_AT = 6
M_N_FAULTS = 7
M_FIRST_FAULT_AT = 8
M_STEPS = 9
M_MISSED_CYCLES = 10
M_FIRST_FAULT_CODE = 11
"""Fault code of the first cycle with a controller fault (0: none)."""
M_RUN_ERROR = 12
"""1: the run raised an exception (set by the sweep runner; the loop leaves 0)."""
N_METRICS = 13


@njit(cache=True, error_model="numpy")
def init_metrics(m: np.ndarray) -> None:
    """Reset a metrics array before a run."""
    m[:] = 0.0
    m[M_DIVERGED_AT] = -1.0
    m[M_FIRST_FAULT_AT] = -1.0
