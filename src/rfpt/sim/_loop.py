"""The compiled sampled-data closed loop.

Every ``dt`` the controller samples the plant, computes its output, and the output is held
(zero-order hold) while the plant is integrated with ``n_sub`` classical RK4 sub-steps.  The
sensor adds seeded Gaussian noise and, optionally, quantizes (an encoder).  The actuator
saturates.  The loop calls the very step functions of the per-step API.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..controllers import N_DIAG, controller_step
from ..controllers._common import D_FAULT
from ..plants import MAX_PLANT_STATE, plant_derivative, rk4_step
from ._trajectory import nominal

# sensor layout
SENSOR_NOISE_SIGMA = 0
SENSOR_QUANTUM = 1
N_SENSOR = 2
# actuator layout
ACTUATOR_MIN = 0
ACTUATOR_MAX = 1
N_ACTUATOR = 2

# log columns
LOG_COLUMNS = (
    "t", "q", "dq", "ddq", "q_measured", "q_nominal", "dq_nominal", "ddq_nominal",
    "u_command", "u_applied",
)
L_T, L_Q, L_DQ, L_DDQ, L_Y, L_QN, L_DQN, L_DDQN, L_U, L_UA = range(10)
N_LOG_BASE = len(LOG_COLUMNS)
N_LOG = N_LOG_BASE + N_DIAG


@njit(cache=True)
def measure(sensor: np.ndarray, q_true: float, noise: float) -> float:
    """Sampled position: true position plus ``sigma * noise``, quantized if a quantum is set.

    The encoder quantization floors the (noisy) angle to whole counts, as a counter does.
    """
    y = q_true + sensor[SENSOR_NOISE_SIGMA] * noise
    quantum = sensor[SENSOR_QUANTUM]
    if quantum > 0.0:
        y = math.floor(y / quantum) * quantum
    return y


@njit(cache=True)
def saturate(actuator: np.ndarray, u: float) -> float:
    """Input the plant receives for command ``u``: clipped to the actuator limits."""
    return min(max(u, actuator[ACTUATOR_MIN]), actuator[ACTUATOR_MAX])


# timing layout (digital-controller effects; all zero = the ideal fixed-cycle loop)
N_TIMING = 8
"""Entries of the timing array; the meaning of each is defined with the timing effects."""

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
N_METRICS = 10


@njit(cache=True)
def init_metrics(m: np.ndarray) -> None:
    """Reset a metrics array before a run."""
    m[:] = 0.0
    m[M_DIVERGED_AT] = -1.0
    m[M_FIRST_FAULT_AT] = -1.0


@njit(cache=True)
def closed_loop(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, ctrl_kind: int,
                ctrl_p: np.ndarray, ctrl_s: np.ndarray, traj_p: np.ndarray, sensor: np.ndarray,
                actuator: np.ndarray, timing: np.ndarray, dt: float, n_steps: int, n_sub: int,
                seed: int, fault_steps: np.ndarray, fault_values: np.ndarray,
                error_bound: float, log: np.ndarray, log_every: int,
                metrics: np.ndarray) -> None:
    """Run ``n_steps`` control cycles from plant state ``x`` (updated in place).

    Parameters
    ----------
    timing : ndarray, shape (N_TIMING,)
        Digital-controller timing effects (zeros: fixed cycle, fresh sample every cycle).
    fault_steps, fault_values : ndarray
        Injected measurements: at cycle ``fault_steps[i]`` (ascending) the sampled position is
        replaced by ``fault_values[i]`` (NaN, inf, a spike, ...).
    error_bound : float
        A run whose ``|e|`` exceeds it, or whose plant state turns non-finite, is marked
        diverged and stopped.
    log : ndarray, shape (n_log, N_LOG)
        Every ``log_every``-th cycle fills a row with ``LOG_COLUMNS`` then the controller
        diagnostics; a log with zero rows records nothing (summary-only runs).
    metrics : ndarray, shape (N_METRICS,)
        Filled with the run's metrics (layout ``M_*``), accumulated on the fly; steady state
        is the second half, cycles ``n_steps // 2`` on.
    """
    np.random.seed(seed)  # noqa: NPY002 -- numba: per-thread legacy MT19937, seeded per run
    init_metrics(metrics)
    n = x.shape[0]
    n_log = log.shape[0]
    work = np.empty((5, MAX_PLANT_STATE))
    dx = np.empty(MAX_PLANT_STATE)
    h = dt / n_sub
    ss_start = n_steps // 2
    u_applied = 0.0
    next_fault = 0
    for k in range(n_steps):
        t = k * dt
        plant_derivative(plant_kind, plant_p, x, u_applied, t, dx[:n])
        noise = np.random.standard_normal()  # noqa: NPY002
        y = measure(sensor, x[0], noise)
        while next_fault < fault_steps.shape[0] and fault_steps[next_fault] < k:
            next_fault += 1
        if next_fault < fault_steps.shape[0] and fault_steps[next_fault] == k:
            y = fault_values[next_fault]
        qn, dqn, ddqn = nominal(traj_p, t)
        u = controller_step(ctrl_kind, ctrl_p, ctrl_s, y, x[1], dx[1], qn, dqn, ddqn)
        u_prev = u_applied
        u_applied = saturate(actuator, u)

        # metrics on the fly
        e = abs(qn - x[0])
        metrics[M_STEPS] = k + 1
        if not (math.isfinite(e) and math.isfinite(x[1]) and math.isfinite(u_applied)) \
                or e > error_bound:
            metrics[M_DIVERGED] = 1.0
            metrics[M_DIVERGED_AT] = t
            if math.isfinite(e):
                metrics[M_MAX_ERROR] = max(metrics[M_MAX_ERROR], e)
            else:
                metrics[M_MAX_ERROR] = np.inf
            break
        metrics[M_MAX_ERROR] = max(metrics[M_MAX_ERROR], e)
        if k >= ss_start:
            metrics[M_SS_MAX_ERROR] = max(metrics[M_SS_MAX_ERROR], e)
        metrics[M_SUM_SQ_ERROR] += e * e
        metrics[M_SUM_SQ_INPUT] += u_applied * u_applied
        if k > 0:
            metrics[M_INPUT_TOTAL_VARIATION] += abs(u_applied - u_prev)
        if ctrl_s[D_FAULT] != 0.0:
            if metrics[M_N_FAULTS] == 0.0:
                metrics[M_FIRST_FAULT_AT] = t
            metrics[M_N_FAULTS] += 1.0

        if k % log_every == 0 and k // log_every < n_log:
            row = log[k // log_every]
            row[L_T] = t
            row[L_Q] = x[0]
            row[L_DQ] = x[1]
            row[L_DDQ] = dx[1]
            row[L_Y] = y
            row[L_QN] = qn
            row[L_DQN] = dqn
            row[L_DDQN] = ddqn
            row[L_U] = u
            row[L_UA] = u_applied
            for i in range(N_DIAG):
                row[N_LOG_BASE + i] = ctrl_s[i]
        for j in range(n_sub):
            rk4_step(plant_kind, plant_p, x, u_applied, t + j * h, h, work)
