"""The compiled sampled-data closed loop.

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

from ..controllers import N_DIAG, controller_applied, controller_step
from ..controllers._common import D_FAULT
from ..controllers._dispatch import CONTROLLER_RFPT
from ..controllers._rfpt import P_ANTI_WINDUP, P_SPACING
from ..plants import plant_derivative, pwm_signed, rk4_steps
from ._faults import apply_faults
from ._timing import (
    FREE_RUNNING_MIN_PERIOD,
    JITTER_NONE,
    MODEL_TIMER,
    N_TIMING,  # noqa: F401 -- re-exported: the timing array's length, defined with its layout
    T_DT_INDEX,
    T_JITTER_KIND,
    T_JITTER_MODEL,
    T_JITTER_SCALE,
    T_MEASURED_DT,
    T_MISS_PROBABILITY,
    T_OUTPUT_LATENCY,
    T_READ_LATENCY,
    TIMER_OFFSET_LIMIT,
    draw_jitter,
    rng_seed,
    rng_uniform,
)
from ._trajectory import nominal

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


@njit(cache=True, error_model="numpy", inline="always")
def applied_command(actuator: np.ndarray, u: float, forced: bool, forced_value: float) -> float:
    """The applied input in the controller's units, as an actuator read-back gives it: the
    command clipped to the limits, or the forced input of an actuator fault (a PWM drive's
    duty back through its polarity; the duty's whole-count rounding is not fed back)."""
    pwm = actuator.shape[0] > ACTUATOR_PWM_MAX and actuator[ACTUATOR_PWM_MAX] > 0.0
    if forced:
        return actuator[ACTUATOR_POLARITY] * forced_value if pwm else forced_value
    v = min(max(u, actuator[ACTUATOR_MIN]), actuator[ACTUATOR_MAX])
    if pwm:  # eq. 34 limits the duty to pwm_max
        v = min(max(v, -actuator[ACTUATOR_PWM_MAX]), actuator[ACTUATOR_PWM_MAX])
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


@njit(cache=True, error_model="numpy")
def integrate_held(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, u: float, t0: float,
                   length: float, h_max: float) -> None:
    """Integrate the plant over ``[t0, t0 + length]`` with ``u`` held: equal RK4 sub-steps no
    longer than ``h_max`` (``length = n h_max`` gives exactly ``n`` steps of ``h_max``)."""
    if length <= 0.0:
        return
    m = max(int(math.ceil(length / h_max - 1e-9)), 1)
    rk4_steps(plant_kind, plant_p, x, u, t0, length / m, m)


@njit(cache=True, error_model="numpy")
def closed_loop(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, ctrl_kind: int,
                ctrl_p: np.ndarray, ctrl_s: np.ndarray, traj_p: np.ndarray, sensor: np.ndarray,
                actuator: np.ndarray, timing: np.ndarray, dt: float, n_steps: int, n_sub: int,
                seed: int, faults: np.ndarray, error_bound: float, log: np.ndarray, log_every: int,
                metrics: np.ndarray) -> None:
    """Run ``n_steps`` control cycles from plant state ``x`` (updated in place).

    Parameters
    ----------
    timing : ndarray, shape (N_TIMING,)
        Digital-controller timing effects, layout ``T_*`` of :mod:`rfpt.sim._timing` (zeros:
        fixed cycle, fresh sample every cycle, output applied at once).  ``ctrl_p`` is never
        written: with a measured dt the loop works on a private copy.
    faults : ndarray, shape (n_events, N_FAULT_FIELDS)
        Fault schedule sorted by start cycle (:mod:`rfpt.sim._faults`): sensor faults act on
        the sample after noise and quantization, actuator faults on the input the plant
        receives, overruns miss cycles like ``timing``'s random misses.  No rows: healthy.
    error_bound : float
        A run whose ``|e|`` exceeds it, or whose plant state turns non-finite, is marked
        diverged and stopped.
    log : ndarray, shape (n_log, N_LOG)
        Every ``log_every``-th cycle fills a row with ``LOG_COLUMNS`` then the controller
        diagnostics; a log with zero rows records nothing (summary-only runs).  ``t`` is the
        realized (true) instant of the cycle, ``u_applied`` the output of the cycle.
    metrics : ndarray, shape (N_METRICS,)
        Filled with the run's metrics (layout ``M_*``), accumulated on the fly; steady state
        is the second half, cycles ``n_steps // 2`` on; errors at the true instants.
    """
    np.random.seed(seed)  # noqa: NPY002 -- numba: per-thread legacy MT19937, seeded per run
    init_metrics(metrics)
    n = x.shape[0]
    n_log = log.shape[0]
    dx = np.empty(n)
    h = dt / n_sub
    ss_start = n_steps // 2
    has_faults = faults.shape[0] > 0
    cursor = np.zeros(2, dtype=np.int64)

    # timing effects
    jitter_kind = int(timing[T_JITTER_KIND])
    jitter_scale = timing[T_JITTER_SCALE]
    timer_model = int(timing[T_JITTER_MODEL]) == MODEL_TIMER
    measured_dt = timing[T_MEASURED_DT] != 0.0
    dt_index = int(timing[T_DT_INDEX])
    read_latency = timing[T_READ_LATENCY]
    output_latency = timing[T_OUTPUT_LATENCY]
    p_miss = timing[T_MISS_PROBABILITY]
    rng = np.empty(1, dtype=np.uint64)
    rng_seed(rng, seed)
    p_ctrl = ctrl_p.copy() if measured_dt else ctrl_p
    # measured dt with RFPT: each sample's own spacing, eq. 32 on unequal spacing
    timestamps = measured_dt and ctrl_kind == CONTROLLER_RFPT
    # saturation-aware deformation: the controller is told the applied input each cycle
    anti_windup = ctrl_kind == CONTROLLER_RFPT and ctrl_p[P_ANTI_WINDUP] != 0.0
    offset_limit = TIMER_OFFSET_LIMIT * dt

    u = 0.0  # the latest command
    u_sat = 0.0  # the latest command after the actuator (saturation, PWM)
    u_out = 0.0  # the latest output (applied from t_k + output_latency): u_sat unless forced
    y_last = 0.0  # the latest sample the controller received
    u_applied = 0.0  # the input the plant receives now
    t = 0.0  # realized instant of the cycle
    eps = 0.0  # its offset from the timer's tick
    t_exec = -dt  # instants of the three latest executed cycles (measured dt)
    t_exec2 = -2.0 * dt
    t_exec3 = -3.0 * dt
    # the sample of cycle 0 is taken at -read_latency: the plant is at rest before t = 0
    plant_derivative(plant_kind, plant_p, x, u_applied, 0.0, dx)
    s_q = x[0]
    s_dq = x[1]
    s_ddq = dx[1]
    max_e = 0.0
    ss_max_e = 0.0
    sum_sq_e = 0.0
    sum_sq_u = 0.0
    tv_u = 0.0
    steps = 0
    log_row = 0
    log_countdown = 0
    any_timing = (jitter_kind != JITTER_NONE or read_latency > 0.0 or output_latency > 0.0
                  or p_miss > 0.0)
    for k in range(n_steps):
        plant_derivative(plant_kind, plant_p, x, u_applied, t, dx)
        noise = np.random.standard_normal()  # noqa: NPY002
        if read_latency > 0.0:
            y = measure(sensor, s_q, noise)
            dq_sample = s_dq
            ddq_sample = s_ddq
        else:
            y = measure(sensor, x[0], noise)
            dq_sample = x[1]
            ddq_sample = dx[1]
        forced = False
        forced_value = 0.0
        overrun = False
        if has_faults:
            y, forced, forced_value, overrun = apply_faults(faults, cursor, k, y, y_last)
        qn, dqn, ddqn = nominal(traj_p, t)
        missed = p_miss > 0.0 and k > 0 and rng_uniform(rng) < p_miss
        if overrun and k > 0:
            missed = True
        u_prev = u_out
        if missed:
            metrics[M_MISSED_CYCLES] += 1.0
        else:
            if measured_dt:
                if timestamps:
                    p_ctrl[P_SPACING] = t - t_exec  # this sample's spacing
                else:
                    p_ctrl[dt_index] = (t - t_exec3) / 3.0  # mean period over eq. 32b's stencil
                u = controller_step(ctrl_kind, p_ctrl, ctrl_s, y, dq_sample, ddq_sample, qn,
                                    dqn, ddqn)
            else:
                t_ctrl = k * dt
                if t_ctrl == t:
                    u = controller_step(ctrl_kind, ctrl_p, ctrl_s, y, dq_sample, ddq_sample,
                                        qn, dqn, ddqn)
                else:  # the controller believes it runs at its tick
                    cq, cdq, cddq = nominal(traj_p, t_ctrl)
                    u = controller_step(ctrl_kind, ctrl_p, ctrl_s, y, dq_sample, ddq_sample,
                                        cq, cdq, cddq)
            t_exec3 = t_exec2
            t_exec2 = t_exec
            t_exec = t
            y_last = y
            u_sat = saturate(actuator, u)
        u_out = forced_value if forced else u_sat
        if anti_windup and not missed:
            controller_applied(ctrl_kind, p_ctrl, ctrl_s,
                               applied_command(actuator, u, forced, forced_value))

        # metrics on the fly (hot accumulators in locals, stored after the loop)
        e = abs(qn - x[0])
        steps = k + 1
        if not (math.isfinite(e) and math.isfinite(x[1]) and math.isfinite(u_out)) \
                or e > error_bound:
            metrics[M_DIVERGED] = 1.0
            metrics[M_DIVERGED_AT] = t
            max_e = max(max_e, e) if math.isfinite(e) else np.inf
            break
        max_e = max(max_e, e)
        if k >= ss_start:
            ss_max_e = max(ss_max_e, e)
        sum_sq_e += e * e
        sum_sq_u += u_out * u_out
        if k > 0:
            tv_u += abs(u_out - u_prev)
        if not missed and ctrl_s[D_FAULT] != 0.0:
            if metrics[M_N_FAULTS] == 0.0:
                metrics[M_FIRST_FAULT_AT] = t
                metrics[M_FIRST_FAULT_CODE] = ctrl_s[D_FAULT]
            metrics[M_N_FAULTS] += 1.0

        if log_countdown == 0 and log_row < n_log:
            row = log[log_row]
            row[L_T] = t
            row[L_Q] = x[0]
            row[L_DQ] = x[1]
            row[L_DDQ] = dx[1]
            row[L_Y] = y
            row[L_QN] = qn
            row[L_DQN] = dqn
            row[L_DDQN] = ddqn
            row[L_U] = u
            row[L_UA] = u_out
            for i in range(N_DIAG):
                row[N_LOG_BASE + i] = ctrl_s[i]
            log_row += 1
        log_countdown = log_every - 1 if log_countdown == 0 else log_countdown - 1

        if not any_timing:  # the fixed cycle: n_sub equal sub-steps, output applied at once
            u_applied = u_out
            rk4_steps(plant_kind, plant_p, x, u_applied, t, h, n_sub)
            t = (k + 1) * dt
            continue
        # the next instant
        if jitter_kind == JITTER_NONE:
            eps_next = 0.0
            length = dt
            t_next = (k + 1) * dt
        elif timer_model:
            eps_next = min(max(draw_jitter(jitter_kind, jitter_scale, rng), -offset_limit),
                           offset_limit)
            length = dt + (eps_next - eps)
            t_next = (k + 1) * dt + eps_next
        else:
            eps_next = 0.0
            length = max(dt + draw_jitter(jitter_kind, jitter_scale, rng),
                         FREE_RUNNING_MIN_PERIOD * dt)
            t_next = t + length
        # events in [t, t_next]: the new output applied, the next sample taken
        apply_at = min(output_latency, length) if not missed or forced else -1.0
        sample_at = max(length - read_latency, 0.0) if read_latency > 0.0 else -1.0
        if apply_at == 0.0:
            u_applied = u_out
            apply_at = -1.0
        pos = 0.0
        for _ in range(2):
            if apply_at >= 0.0 and (sample_at < 0.0 or apply_at <= sample_at):
                integrate_held(plant_kind, plant_p, x, u_applied, t + pos, apply_at - pos, h)
                pos = apply_at
                u_applied = u_out
                apply_at = -1.0
            elif sample_at >= 0.0:
                integrate_held(plant_kind, plant_p, x, u_applied, t + pos, sample_at - pos, h)
                pos = sample_at
                plant_derivative(plant_kind, plant_p, x, u_applied, t + pos, dx)
                s_q = x[0]
                s_dq = x[1]
                s_ddq = dx[1]
                sample_at = -1.0
        integrate_held(plant_kind, plant_p, x, u_applied, t + pos, length - pos, h)
        t = t_next
        eps = eps_next
    metrics[M_STEPS] = steps
    metrics[M_MAX_ERROR] = max_e
    metrics[M_SS_MAX_ERROR] = ss_max_e
    metrics[M_SUM_SQ_ERROR] = sum_sq_e
    metrics[M_SUM_SQ_INPUT] = sum_sq_u
    metrics[M_INPUT_TOTAL_VARIATION] = tv_u
