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


@njit(cache=True)
def closed_loop(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, ctrl_kind: int,
                ctrl_p: np.ndarray, ctrl_s: np.ndarray, traj_p: np.ndarray, sensor: np.ndarray,
                actuator: np.ndarray, dt: float, n_sub: int, seed: int, fault_steps: np.ndarray,
                fault_values: np.ndarray, log: np.ndarray) -> None:
    """Run ``log.shape[0]`` control cycles from plant state ``x`` (updated in place).

    Parameters
    ----------
    fault_steps, fault_values : ndarray
        Injected measurements: at cycle ``fault_steps[i]`` (ascending) the sampled position is
        replaced by ``fault_values[i]`` (NaN, inf, a spike, ...).
    log : ndarray, shape (n_steps, N_LOG)
        Filled with the columns ``LOG_COLUMNS`` followed by the controller diagnostics.
    """
    np.random.seed(seed)  # noqa: NPY002 -- numba: per-thread legacy MT19937, seeded per run
    n_steps = log.shape[0]
    n = x.shape[0]
    work = np.empty((5, MAX_PLANT_STATE))
    dx = np.empty(MAX_PLANT_STATE)
    h = dt / n_sub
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
        row = log[k]
        row[L_T] = t
        row[L_Q] = x[0]
        row[L_DQ] = x[1]
        row[L_DDQ] = dx[1]
        row[L_Y] = y
        row[L_QN] = qn
        row[L_DQN] = dqn
        row[L_DDQN] = ddqn
        row[L_U] = u
        u_applied = saturate(actuator, u)
        row[L_UA] = u_applied
        for i in range(N_DIAG):
            row[N_LOG_BASE + i] = ctrl_s[i]
        for j in range(n_sub):
            rk4_step(plant_kind, plant_p, x, u_applied, t + j * h, h, work)
