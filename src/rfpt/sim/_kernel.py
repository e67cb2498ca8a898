"""The compiled sampled-data closed loop and the batch kernel around it.

Every ``dt`` the controller samples the plant, computes its output, and the output is held
(zero-order hold) while the plant is advanced over the period (``n_sub`` classical RK4
sub-steps for a plant given by its right-hand side).  The sensor adds seeded Gaussian noise
and, optionally, quantizes (an encoder).  The actuator saturates, or, as the PWM drive of
eq. 34, turns the command into a signed whole duty.  The ``timing`` array switches on
digital-controller effects (jitter, latencies, missed cycles; see :mod:`rfpt.sim._timing`); all
zero is the ideal fixed-cycle loop.  A fault schedule (:mod:`rfpt.sim._faults`) injects sensor,
actuator and timing faults; an empty one is the healthy loop, bit for bit.  The loop calls the
very step functions of the per-step API.

This file is also a template: the plant reaches the loop through the two functions of the line
marked ``rfpt:plant-hook`` (``plant_derivative`` and ``plant_advance``).  For the built-in
plants they come from :mod:`rfpt.plants._dispatch`; for a user's plant
:mod:`rfpt.plants._user` writes a copy of this file with that one line replaced by the plant's
own two functions, so that the very same loop is compiled (and cached) for that plant.  Imports
here are therefore absolute.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from rfpt.controllers import CONTROLLER_RFPT, N_DIAG
from rfpt.controllers._common import D_FAULT
from rfpt.controllers._dispatch import controller_applied, controller_step  # rfpt:controller-hook
from rfpt.controllers._rfpt import P_ANTI_WINDUP, P_SPACING
from rfpt.plants._dispatch import plant_advance, plant_derivative  # rfpt:plant-hook
from rfpt.sim._faults import apply_faults
from rfpt.sim._loop import (
    L_DDQ,
    L_DDQN,
    L_DQ,
    L_DQN,
    L_Q,
    L_QN,
    L_T,
    L_U,
    L_UA,
    L_Y,
    M_DIVERGED,
    M_DIVERGED_AT,
    M_FIRST_FAULT_AT,
    M_FIRST_FAULT_CODE,
    M_INPUT_TOTAL_VARIATION,
    M_MAX_ERROR,
    M_MISSED_CYCLES,
    M_N_FAULTS,
    M_SS_MAX_ERROR,
    M_STEPS,
    M_SUM_SQ_ERROR,
    M_SUM_SQ_INPUT,
    N_LOG_BASE,
    applied_command,
    init_metrics,
    measure,
    saturate,
)
from rfpt.sim._timing import (
    FREE_RUNNING_MIN_PERIOD,
    JITTER_NONE,
    MODEL_TIMER,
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
from rfpt.sim._trajectory import nominal


@njit(cache=True, error_model="numpy")
def integrate_held(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, u: float, t0: float,
                   length: float, h_max: float, work: np.ndarray) -> None:
    """Integrate the plant over ``[t0, t0 + length]`` with ``u`` held: equal RK4 sub-steps no
    longer than ``h_max`` (``length = n h_max`` gives exactly ``n`` steps of ``h_max``)."""
    if length <= 0.0:
        return
    m = max(int(math.ceil(length / h_max - 1e-9)), 1)
    plant_advance(plant_kind, plant_p, x, u, t0, length / m, m, work)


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
    work = np.empty((5, n))  # scratch of the plant's integrator (unused by built-in plants)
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
    # saturation-aware deformation: the controller is told the applied input each cycle
    anti_windup = ctrl_kind == CONTROLLER_RFPT and ctrl_p[P_ANTI_WINDUP] != 0.0
    # measured dt with RFPT: each sample's own spacing, eq. 32 on unequal spacing
    timestamps = measured_dt and ctrl_kind == CONTROLLER_RFPT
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
            cq, cdq, cddq = qn, dqn, ddqn  # the nominal the controller believes is now
            if measured_dt:
                if timestamps:
                    p_ctrl[P_SPACING] = t - t_exec  # this sample's spacing
                else:
                    p_ctrl[dt_index] = (t - t_exec3) / 3.0  # mean period over eq. 32b's stencil
            else:
                t_ctrl = k * dt
                if t_ctrl != t:  # the controller believes it runs at its tick
                    cq, cdq, cddq = nominal(traj_p, t_ctrl)
            # one call site: the controller step is inlined once (compile time, docs/benchmarks.md)
            u = controller_step(ctrl_kind, p_ctrl, ctrl_s, y, dq_sample, ddq_sample, cq, cdq,
                                cddq)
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
            plant_advance(plant_kind, plant_p, x, u_applied, t, h, n_sub, work)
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
                integrate_held(plant_kind, plant_p, x, u_applied, t + pos, apply_at - pos, h, work)
                pos = apply_at
                u_applied = u_out
                apply_at = -1.0
            elif sample_at >= 0.0:
                integrate_held(plant_kind, plant_p, x, u_applied, t + pos, sample_at - pos, h, work)
                pos = sample_at
                plant_derivative(plant_kind, plant_p, x, u_applied, t + pos, dx)
                s_q = x[0]
                s_dq = x[1]
                s_ddq = dx[1]
                sample_at = -1.0
        integrate_held(plant_kind, plant_p, x, u_applied, t + pos, length - pos, h, work)
        t = t_next
        eps = eps_next
    metrics[M_STEPS] = steps
    metrics[M_MAX_ERROR] = max_e
    metrics[M_SS_MAX_ERROR] = ss_max_e
    metrics[M_SUM_SQ_ERROR] = sum_sq_e
    metrics[M_SUM_SQ_INPUT] = sum_sq_u
    metrics[M_INPUT_TOTAL_VARIATION] = tv_u


@njit(parallel=True, cache=True, error_model="numpy")
def batch_closed_loop(plant_kind: int, plant_p: np.ndarray, x0: np.ndarray, ctrl_kind: int,
                      ctrl_p: np.ndarray, ctrl_state_size: int, traj_p: np.ndarray,
                      sensor: np.ndarray, actuator: np.ndarray, timing: np.ndarray,
                      dt: np.ndarray, n_steps: np.ndarray, n_sub: np.ndarray, seeds: np.ndarray,
                      faults: np.ndarray, error_bound: np.ndarray, log: np.ndarray,
                      log_every: int,
                      metrics: np.ndarray, final_state: np.ndarray) -> None:
    """Run ``N`` closed loops, row ``i`` of every stacked array being run ``i``.

    Parameters
    ----------
    plant_p, x0, ctrl_p, traj_p, sensor, actuator, timing : ndarray, shape (N, ...)
        Stacked packed arrays, one row per run.
    dt, n_steps, n_sub, seeds, error_bound : ndarray, shape (N,)
        Control period [s], control cycles, RK4 sub-steps, noise seed, error bound of each run.
    faults : ndarray, shape (N, E, N_FAULT_FIELDS)
        Fault schedule of each run (:func:`rfpt.sim._faults.pad_schedules`; padding rows never
        start).
    log : ndarray, shape (N, n_log, N_LOG)
        Decimated time series (``n_log = 0``: summary only).
    log_every : int
        Keep every ``log_every``-th cycle in ``log``.
    metrics : ndarray, shape (N, N_METRICS)
        Output: the metrics of each run (layout ``M_*`` of the loop).
    final_state : ndarray, shape (N, S)
        Output: the plant state at the end of each run.
    """
    n = plant_p.shape[0]
    for i in prange(n):
        x = x0[i].copy()
        state = np.zeros(ctrl_state_size)
        closed_loop(plant_kind, plant_p[i], x, ctrl_kind, ctrl_p[i], state, traj_p[i],
                    sensor[i], actuator[i], timing[i], dt[i], n_steps[i], n_sub[i], seeds[i],
                    faults[i], error_bound[i], log[i], log_every, metrics[i])
        final_state[i] = x
