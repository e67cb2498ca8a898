"""The steps of one cycle of the compiled closed loop (``rfpt.sim._kernel``; most are inlined
into its cycles) and the rows of its per-joint work arrays: the samples, the actuators and the
divergence check, the next instant, the metrics on the fly and the log row.

``control_cycle_with`` is the controller's cycle itself, from the reference to the log row: the
one loop's cycles (``rfpt.sim._kernel._cycles``, through ``control_cycle``) and the MuJoCo
batch's (``rfpt.sim._mujoco_cycles``) both inline it, so a batch's run is the one loop's run by
construction."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rfpt.controllers._common import N_DIAG
from rfpt.controllers._dispatch import (
    controller_applied,
    controller_step,
    diagnostics_offset,
)
from rfpt.sim._faults import apply_faults
from rfpt.sim._loop import (
    JOINT_LOG_SIZE,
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
    N_JOINT_METRICS,
    N_LOG_BASE,
    N_METRICS,
    applied_command_at,
    measure_at,
    saturate_at,
)
from rfpt.sim._noise import standard_normal
from rfpt.sim._timing import (
    FREE_RUNNING_MIN_PERIOD,
    JITTER_NONE,
    draw_jitter,
)
from rfpt.trajectories import reference_at

# rows of the loop's per-joint work arrays: ``vin`` holds the vectors handed to the controller,
# the trajectory, the faults and the plant (each row passed whole: rows are built once per run,
# so no array view is made per cycle), ``v`` the element-wise ones; ``V_NOISE``: the cycle's
# sensor noise drawn beforehand (a batch's runs; the one loop draws its own in the cycle)
(V_Y, V_DQS, V_DDQS, V_QN, V_DQN, V_DDQN, V_CQ, V_CDQ, V_CDDQ, V_U, V_YLAST, V_UAPP, V_FVAL,
 V_APPLIED, V_NOISE, N_VIN) = range(16)
(V_USAT, V_UOUT, V_SQ, V_SDQ, V_SDDQ, V_UPREV, V_MAXE, V_SSMAXE, V_SSQE, V_SSQU, V_TVU,
 N_V) = range(12)


@njit(cache=True, error_model="numpy", inline="always")
def _take_sample(v: np.ndarray, x: np.ndarray, dx: np.ndarray, outputs: np.ndarray) -> None:
    """The true position, velocity and acceleration outputs the next sample reads (read
    latency: taken before the cycle's instant)."""
    for j in range(outputs.shape[0]):
        v[V_SQ, j] = x[outputs[j, 0]]
        v[V_SDQ, j] = x[outputs[j, 1]]
        v[V_SDDQ, j] = dx[outputs[j, 1]]


@njit(cache=True, error_model="numpy", inline="always")
def _sample_joint(sensor: np.ndarray, j: int, v: np.ndarray, vin: np.ndarray, x: np.ndarray,
                  dx: np.ndarray, outputs: np.ndarray, delayed: bool,
                  draw: bool) -> tuple[float, float, float]:
    """Joint ``j``'s sample: its position output plus seeded noise (one standard normal per
    joint and cycle, in joint order; ``draw``: from numba's generator now (inlined,
    ``rfpt.sim._noise``), else the one drawn beforehand, ``vin[V_NOISE, j]``), quantized;
    the true velocity and acceleration (read by controllers with measured derivatives);
    ``delayed``: the values taken before the instant (read latency)."""
    noise = standard_normal() if draw else vin[V_NOISE, j]
    if delayed:
        return measure_at(sensor, j, v[V_SQ, j], noise), v[V_SDQ, j], v[V_SDDQ, j]
    return (measure_at(sensor, j, x[outputs[j, 0]], noise), x[outputs[j, 1]],
            dx[outputs[j, 1]])


@njit(cache=True, error_model="numpy", inline="always")
def _out_of_bounds(qn: float, x: np.ndarray, outputs: np.ndarray, j: int, u_out: float,
                   error_bound: float) -> bool:
    """Joint ``j``'s error beyond the bound, or a non-finite error, velocity or output."""
    e = abs(qn - x[outputs[j, 0]])
    return not (math.isfinite(e) and math.isfinite(x[outputs[j, 1]])
                and math.isfinite(u_out)) or e > error_bound


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(qn: np.ndarray, v: np.ndarray, x: np.ndarray, outputs: np.ndarray, k: int,
                ss_start: int, diverged: bool) -> None:
    """The per-joint metrics of the cycle (errors at the true instants)."""
    for j in range(outputs.shape[0]):
        e = abs(qn[j] - x[outputs[j, 0]])
        if diverged:
            v[V_MAXE, j] = max(v[V_MAXE, j], e) if math.isfinite(e) else np.inf
            continue
        v[V_MAXE, j] = max(v[V_MAXE, j], e)
        if k >= ss_start:
            v[V_SSMAXE, j] = max(v[V_SSMAXE, j], e)
        v[V_SSQE, j] += e * e
        v[V_SSQU, j] += v[V_UOUT, j] * v[V_UOUT, j]
        if k > 0:
            v[V_TVU, j] += abs(v[V_UOUT, j] - v[V_UPREV, j])


@njit(cache=True, error_model="numpy")
def _log(log: np.ndarray, r: int, vin: np.ndarray, v: np.ndarray, x: np.ndarray,
         dx: np.ndarray, outputs: np.ndarray, t: float, ctrl_kind: int,
         ctrl_s: np.ndarray) -> None:
    """Log row ``r``: ``t``, then each joint's columns and controller diagnostics."""
    log[r, L_T] = t
    for j in range(outputs.shape[0]):
        o = j * JOINT_LOG_SIZE
        log[r, o + L_Q] = x[outputs[j, 0]]
        log[r, o + L_DQ] = x[outputs[j, 1]]
        log[r, o + L_DDQ] = dx[outputs[j, 1]]
        log[r, o + L_Y] = vin[V_Y, j]
        log[r, o + L_QN] = vin[V_QN, j]
        log[r, o + L_DQN] = vin[V_DQN, j]
        log[r, o + L_DDQN] = vin[V_DDQN, j]
        log[r, o + L_U] = vin[V_U, j]
        log[r, o + L_UA] = v[V_UOUT, j]
        d = diagnostics_offset(ctrl_kind, j)
        for i in range(N_DIAG):
            log[r, o + N_LOG_BASE + i] = ctrl_s[d + i]


@njit(cache=True, error_model="numpy", inline="always")
def _worst(metrics: np.ndarray, v: np.ndarray, n: int, row: int, at: int, i: int) -> None:
    worst = v[row, 0]
    for j in range(n):
        metrics[N_METRICS + j * N_JOINT_METRICS + i] = v[row, j]
        if v[row, j] > worst:
            worst = v[row, j]
    metrics[at] = worst


@njit(cache=True, error_model="numpy")
def _store_metrics(metrics: np.ndarray, v: np.ndarray, n: int, steps: int) -> None:
    """The accumulators into the metrics array: every joint's, and the worst joint's in the
    first five entries (one axis: the axis)."""
    metrics[M_STEPS] = steps
    _worst(metrics, v, n, V_MAXE, M_MAX_ERROR, 0)
    _worst(metrics, v, n, V_SSMAXE, M_SS_MAX_ERROR, 1)
    _worst(metrics, v, n, V_SSQE, M_SUM_SQ_ERROR, 2)
    _worst(metrics, v, n, V_SSQU, M_SUM_SQ_INPUT, 3)
    _worst(metrics, v, n, V_TVU, M_INPUT_TOTAL_VARIATION, 4)


@njit(cache=True, error_model="numpy", inline="always")
def _sample_all(sensor: np.ndarray, v: np.ndarray, vin: np.ndarray, x: np.ndarray,
                dx: np.ndarray, outputs: np.ndarray, delayed: bool, draw: bool) -> None:
    """One cycle's inputs per joint: the previous output, the samples, and the nominal the
    controller believes is now (the reference at ``t``; replaced for a controller at its
    tick)."""
    for j in range(outputs.shape[0]):
        v[V_UPREV, j] = v[V_UOUT, j]
        vin[V_Y, j], vin[V_DQS, j], vin[V_DDQS, j] = _sample_joint(sensor, j, v, vin, x, dx,
                                                                   outputs, delayed, draw)
        vin[V_CQ, j] = vin[V_QN, j]
        vin[V_CDQ, j] = vin[V_DQN, j]
        vin[V_CDDQ, j] = vin[V_DDQN, j]


@njit(cache=True, error_model="numpy", inline="always")
def _actuate(actuator: np.ndarray, v: np.ndarray, vin: np.ndarray, forced: np.ndarray,
             x: np.ndarray, outputs: np.ndarray, missed: bool, anti_windup: bool,
             error_bound: float) -> bool:
    """The actuators per joint (saturation, a forced output, the applied command for
    anti-windup) and the divergence check; whether a joint left ``error_bound``."""
    diverged = False
    for j in range(outputs.shape[0]):
        if not missed:
            vin[V_YLAST, j] = vin[V_Y, j]
            v[V_USAT, j] = saturate_at(actuator, j, vin[V_U, j])
        v[V_UOUT, j] = vin[V_FVAL, j] if forced[j] else v[V_USAT, j]
        if anti_windup and not missed:
            vin[V_APPLIED, j] = applied_command_at(actuator, j, vin[V_U, j], forced[j],
                                                   vin[V_FVAL, j])
        if _out_of_bounds(vin[V_QN, j], x, outputs, j, v[V_UOUT, j], error_bound):
            diverged = True
    return diverged


@njit(cache=True, error_model="numpy", inline="always")
def _count_fault(metrics: np.ndarray, t: float, fault: int) -> None:
    """A cycle's controller fault into the metrics (the first one's instant and code)."""
    if metrics[M_N_FAULTS] == 0.0:
        metrics[M_FIRST_FAULT_AT] = t
        metrics[M_FIRST_FAULT_CODE] = fault
    metrics[M_N_FAULTS] += 1.0


@njit(cache=True, error_model="numpy", inline="always")
def _next_instant(jitter_kind: int, timer_model: bool, jitter_scale: float,
                  offset_limit: float, dt: float, k: int, t: float, eps: float,
                  rng: np.ndarray) -> tuple[float, float, float]:
    """The next cycle's instant: ``(offset from its tick, length of this cycle, instant)``;
    a timer's jittered tick (offset bounded) or a free-running period."""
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
    return eps_next, length, t_next


@njit(cache=True, error_model="numpy", inline="always")
def _any_forced(forced: np.ndarray) -> bool:
    """Whether a fault forces some joint's output this cycle."""
    forced_any = False
    for j in range(forced.shape[0]):
        forced_any = forced_any or forced[j]
    return forced_any


@njit(cache=True, error_model="numpy", inline="always")
def control_cycle_with(step, k: int, t: float, t_ctrl: float, ctrl_kind: int,
                       p_ctrl: np.ndarray, ctrl_s: np.ndarray, traj_p: np.ndarray,
                       sensor: np.ndarray, actuator: np.ndarray, faults: np.ndarray,
                       error_bound: float, outputs: np.ndarray, x: np.ndarray,
                       dx: np.ndarray, v: np.ndarray, vin: np.ndarray, forced: np.ndarray,
                       cursor: np.ndarray, metrics: np.ndarray, log: np.ndarray,
                       log_at: tuple[int, int], log_every: int, ss_start: int,
                       delayed: bool, draw: bool, missed_random: bool, anti_windup: bool,
                       model_fn, controller_fn) -> tuple[bool, bool, int, int]:
    """Cycle ``k`` of one run at its instant ``t``, up to the plant: the reference, the
    samples (``_sample_all``), the faults, the controller's step (skipped in a missed cycle),
    the actuators and the divergence check, the metrics on the fly and the log row.

    ``t_ctrl``: the instant the controller believes it runs at (its tick; ``t`` with a
    measured dt), ``missed_random``: a random missed cycle of the timing model (an overrun
    fault misses the cycle as well, from cycle 1 on), ``anti_windup``: the controller is told
    the applied input.  ``dx`` is the plant's state derivative at ``t`` when the controller
    measures derivatives or the cycle is logged; ``log_at``: ``(log_row, log_countdown)``, the
    next log row and the cycles until it (every ``log_every``-th cycle is logged while rows
    are left; one argument: a call of more than 30 arguments is made through ``*args`` in
    Python 3.11+, which numba cannot inline).
    The held output is ``v[V_UOUT]``; ``model_fn``, ``controller_fn``: the loop's model and
    controller arguments; ``step``: the controller's step, ``controller_step`` (inlined: the
    one loop, ``control_cycle``) or its compiled first-class function
    (``rfpt.controllers._dispatch.controller_step_function``: the MuJoCo batch, which then
    does not compile the controller again).  Returns ``(missed, diverged, log_row,
    log_countdown)``; a diverged run stops here (``M_DIVERGED``, its instant)."""
    log_row, log_countdown = log_at
    reference_at(traj_p, t, vin[V_QN], vin[V_DQN], vin[V_DDQN])
    _sample_all(sensor, v, vin, x, dx, outputs, delayed, draw)
    overrun = False
    if faults.shape[0] > 0:
        overrun = apply_faults(faults, cursor, k, vin[V_Y], vin[V_YLAST], forced, vin[V_FVAL])
    missed = missed_random or (overrun and k > 0)
    fault = 0
    if missed:
        metrics[M_MISSED_CYCLES] += 1.0
    else:
        if t_ctrl != t:  # the controller believes it runs at its tick (a second call site of
            # the reference: one call site in a loop over the two instants cost the fixed
            # cycle 2-6 % of its run time, docs/benchmarks.md "Cold compile, continued")
            reference_at(traj_p, t_ctrl, vin[V_CQ], vin[V_CDQ], vin[V_CDDQ])
        # one call site: the controller step is inlined once into each loop (compile time,
        # docs/benchmarks.md)
        fault = step(ctrl_kind, p_ctrl, ctrl_s, vin[V_Y], vin[V_DQS], vin[V_DDQS], vin[V_CQ],
                     vin[V_CDQ], vin[V_CDDQ], vin[V_U], model_fn, controller_fn)
    diverged = _actuate(actuator, v, vin, forced, x, outputs, missed, anti_windup,
                        error_bound)
    if anti_windup and not missed:
        controller_applied(ctrl_kind, p_ctrl, ctrl_s, vin[V_APPLIED], model_fn,
                           controller_fn)
    _accumulate(vin[V_QN], v, x, outputs, k, ss_start, diverged)
    if diverged:
        metrics[M_DIVERGED] = 1.0
        metrics[M_DIVERGED_AT] = t
    else:
        if not missed and fault != 0:
            _count_fault(metrics, t, fault)
        if log_countdown == 0 and log_row < log.shape[0]:
            _log(log, log_row, vin, v, x, dx, outputs, t, ctrl_kind, ctrl_s)
            log_row += 1
        log_countdown = log_every - 1 if log_countdown == 0 else log_countdown - 1
    return missed, diverged, log_row, log_countdown


@njit(cache=True, error_model="numpy", inline="always")
def control_cycle(k: int, t: float, t_ctrl: float, ctrl_kind: int, p_ctrl: np.ndarray,
                  ctrl_s: np.ndarray, traj_p: np.ndarray, sensor: np.ndarray,
                  actuator: np.ndarray, faults: np.ndarray, error_bound: float,
                  outputs: np.ndarray, x: np.ndarray, dx: np.ndarray, v: np.ndarray,
                  vin: np.ndarray, forced: np.ndarray, cursor: np.ndarray,
                  metrics: np.ndarray, log: np.ndarray, log_row: int, log_countdown: int,
                  log_every: int, ss_start: int, delayed: bool, draw: bool,
                  missed_random: bool, anti_windup: bool, model_fn,
                  controller_fn) -> tuple[bool, bool, int, int]:
    """``control_cycle_with`` the controller's step ``controller_step`` inlined (the one loop,
    ``rfpt.sim._kernel._cycles``)."""
    return control_cycle_with(controller_step, k, t, t_ctrl, ctrl_kind, p_ctrl, ctrl_s, traj_p,
                              sensor, actuator, faults, error_bound, outputs, x, dx, v, vin,
                              forced, cursor, metrics, log, (log_row, log_countdown),
                              log_every, ss_start, delayed, draw, missed_random, anti_windup,
                              model_fn, controller_fn)
