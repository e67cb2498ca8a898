"""The one compiled sampled-data closed loop, for every plant and controller of 1..n joints,
and the batch kernel around it.

Every ``dt`` the controller samples the plant (each joint's position output, with seeded
Gaussian noise and optionally quantized, as an encoder), computes its outputs, and the outputs
are held (zero-order hold) while the plant is advanced over the period (``n_sub`` classical
RK4 sub-steps for a plant given by its right-hand side).  Each actuator saturates, or, as the
PWM drive of eq. 34, turns the command into a signed whole duty.  The ``timing`` array switches
on digital-controller effects (jitter, latencies, missed cycles; see ``rfpt.sim._timing``);
all zero is the ideal fixed-cycle loop.  A fault schedule (``rfpt.sim._faults``) injects
sensor, actuator and timing faults; an empty one is the healthy loop, bit for bit.  The loop
calls the very step functions of the per-step API.

One compiled code serves every plant (docs/architecture.md, "One loop"): built-in plants are
integer kinds, a user's compiled plant and model arrive as first-class function arguments,
Python plants are called through C callbacks (``rfpt.plants._pyplant``) and Python models in
object mode (``rfpt.plants._pymodel``), both by their registry keys
(``rfpt.plants._loop_plants``).  The loop is compiled once and cached on disk.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from rfpt.controllers._dispatch import CONTROLLER_RFPT, controller_function
from rfpt.controllers._rfpt_layout import P_ANTI_WINDUP, P_DERIVATIVES, P_SPACING
from rfpt.plants._loop_plants import (
    loop_plant_advance,
    loop_plant_derivative,
    loop_plant_in_python,
    loop_plant_work_rows,
)
from rfpt.plants._pyplant import python_plant_advance_derivative
from rfpt.sim._cycle_steps import (
    N_V,
    N_VIN,
    V_UAPP,
    V_UOUT,
    _any_forced,
    _next_instant,
    _store_metrics,
    _take_sample,
    control_cycle,
)
from rfpt.sim._loop import init_metrics
from rfpt.sim._timing import (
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
    rng_seed,
    rng_uniform,
)


@njit(cache=True, error_model="numpy", inline="always")  # one call site: _events
def integrate_held(plant_kind: int, plant_p: np.ndarray, plant_ref: int, x: np.ndarray,
                   u: np.ndarray, t0: float, length: float, h_max: float, work: np.ndarray,
                   advance_fn) -> None:
    """Integrate the plant over ``[t0, t0 + length]`` with ``u`` held: equal RK4 sub-steps no
    longer than ``h_max`` (``length = n h_max`` gives exactly ``n`` steps of ``h_max``)."""
    if length <= 0.0:
        return
    m = max(int(math.ceil(length / h_max - 1e-9)), 1)
    loop_plant_advance(plant_kind, plant_p, plant_ref, x, u, t0, length / m, m, work,
                       advance_fn)


@njit(cache=True, error_model="numpy", inline="always")  # compile time: into the batch kernel
def closed_loop(plant_kind: int, plant_p: np.ndarray, plant_ref: int, x: np.ndarray,
                outputs: np.ndarray, ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
                traj_p: np.ndarray, sensor: np.ndarray, actuator: np.ndarray,
                timing: np.ndarray, dt: float, n_steps: int, n_sub: int, seed: int,
                faults: np.ndarray, error_bound: float, log: np.ndarray, log_every: int,
                metrics: np.ndarray, advance_fn, derivative_fn, model_fn,
                controller_fn) -> None:
    """Run ``n_steps`` control cycles from plant state ``x`` (updated in place).

    Parameters
    ----------
    plant_ref : int
        A Python plant's registry key (``rfpt.plants._pyplant``); 0 otherwise.
    outputs : ndarray of int64, shape (n, 2)
        The state indices of each joint's position and velocity (``n`` joints; one axis
        ``[[0, 1]]``).
    timing : ndarray, shape (N_TIMING,)
        Digital-controller timing effects, layout ``T_*`` of ``rfpt.sim._timing`` (zeros:
        fixed cycle, fresh sample every cycle, output applied at once).  ``ctrl_p`` is never
        written: with a measured dt the loop works on a private copy.
    faults : ndarray, shape (n_events, N_FAULT_FIELDS)
        Fault schedule sorted by start cycle (``rfpt.sim._faults``): sensor faults act on
        the sample after noise and quantization, actuator faults on the input the plant
        receives, overruns miss cycles like ``timing``'s random misses.  No rows: healthy.
    error_bound : float
        A run whose ``|e|`` on some joint exceeds it, or whose plant state turns non-finite,
        is marked diverged and stopped.
    log : ndarray, shape (n_log, 1 + n * JOINT_LOG_SIZE)
        Every ``log_every``-th cycle fills a row (``rfpt.sim._loop.log_column``); a log with
        zero rows records nothing (summary-only runs).  ``t`` is the realized (true) instant of
        the cycle, ``u_applied`` the output of the cycle.
    metrics : ndarray, shape (n_metrics(n),)
        Filled with the run's metrics (layout ``M_*``, then every joint's), accumulated on the
        fly; steady state is the second half, cycles ``n_steps // 2`` on; errors at the true
        instants.
    advance_fn, derivative_fn, model_fn : first-class functions
        A user's compiled plant and model (``rfpt.plants._loop_plants.plant_functions``,
        ``rfpt.plants._model.model_function``); placeholders otherwise.
    controller_fn : first-class function
        The controller argument (``rfpt.controllers._dispatch.controller_function``): a
        baseline's cycle, RFPT's model accelerations where a model needs them, or a
        placeholder.
    """
    scratch = work_arrays(plant_kind, x.shape[0], outputs.shape[0], ctrl_p, timing)
    _cycles(plant_kind, plant_p, plant_ref, x, outputs, ctrl_kind, ctrl_p, ctrl_s, traj_p,
            sensor, actuator, timing, dt, n_steps, n_sub, seed, faults, error_bound, log,
            log_every, metrics, advance_fn, derivative_fn, model_fn, controller_fn, scratch)


@njit(cache=True, error_model="numpy")
def work_arrays(plant_kind: int, n_state: int, n: int, ctrl_p: np.ndarray,
                timing: np.ndarray) -> tuple:
    """The work arrays of one run of the loop (``_cycles``'s ``scratch``) for a plant of
    ``n_state`` states and ``n`` joints: the state derivative, the plant's work rows
    (``loop_plant_work_rows``), the per-joint rows ``vin`` and ``v``, the forced outputs, the
    fault cursors, the timing generator's state, and the parameters the controller runs on
    (``ctrl_p`` itself, or with a measured dt a private copy the loop writes its periods
    into)."""
    return (np.empty(n_state), np.empty((loop_plant_work_rows(plant_kind, n_state), n_state)),
            np.zeros((N_VIN, n)), np.zeros((N_V, n)), np.zeros(n, dtype=np.bool_),
            np.zeros(2, dtype=np.int64), np.empty(1, dtype=np.uint64),
            ctrl_p.copy() if timing[T_MEASURED_DT] != 0.0 else ctrl_p)


def run_cycles(plant_kind: int, plant_p: np.ndarray, plant_ref: int, x: np.ndarray,
               outputs: np.ndarray, ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
               traj_p: np.ndarray, sensor: np.ndarray, actuator: np.ndarray,
               timing: np.ndarray, dt: float, n_steps: int, n_sub: int, seed: int,
               faults: np.ndarray, error_bound: float, log: np.ndarray, log_every: int,
               metrics: np.ndarray, advance_fn: Any, derivative_fn: Any,
               model_fn: Any) -> None:
    """``closed_loop`` called from Python: the same work arrays (``work_arrays``) and
    controller argument (``controller_function`` of the kind and parameters), then the same
    compiled cycles.  A single run thus compiles ``_cycles`` alone; ``closed_loop`` (which
    links and optimizes all of ``_cycles`` again) only where a compiled batch calls it
    (docs/benchmarks.md, "Cold compile")."""
    scratch = work_arrays(int(plant_kind), x.shape[0], outputs.shape[0], ctrl_p, timing)
    _cycles(plant_kind, plant_p, plant_ref, x, outputs, ctrl_kind, ctrl_p, ctrl_s, traj_p,
            sensor, actuator, timing, float(dt), int(n_steps), int(n_sub), int(seed), faults,
            float(error_bound), log, int(log_every), metrics, advance_fn, derivative_fn,
            model_fn, controller_function(ctrl_kind, ctrl_p), scratch)


@njit(cache=True, error_model="numpy", _nrt=False)
def _cycles(plant_kind: int, plant_p: np.ndarray, plant_ref: int, x: np.ndarray,
            outputs: np.ndarray, ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
            traj_p: np.ndarray, sensor: np.ndarray, actuator: np.ndarray, timing: np.ndarray,
            dt: float, n_steps: int, n_sub: int, seed: int, faults: np.ndarray,
            error_bound: float, log: np.ndarray, log_every: int, metrics: np.ndarray,
            advance_fn, derivative_fn, model_fn, controller_fn, scratch: tuple) -> None:
    """The cycles of ``closed_loop`` on its work arrays.  Compiled without numba's
    reference counting (``_nrt=False``; it allocates nothing): the arrays it hands to the
    inlined controller, plant and trajectory would otherwise cost two atomic operations each
    per cycle, more than the controller's arithmetic (docs/architecture.md, "Hot path")."""
    n = outputs.shape[0]
    n_log = log.shape[0]
    np.random.seed(seed)  # noqa: NPY002 -- numba: per-thread legacy MT19937, seeded per run
    init_metrics(metrics)
    dx, work, vin, v, forced, cursor, rng, p_ctrl = scratch
    h = dt / n_sub
    ss_start = n_steps // 2
    jitter_kind = int(timing[T_JITTER_KIND])
    jitter_scale = timing[T_JITTER_SCALE]
    timer_model = int(timing[T_JITTER_MODEL]) == MODEL_TIMER
    measured_dt = timing[T_MEASURED_DT] != 0.0
    dt_index = int(timing[T_DT_INDEX])
    read_latency = timing[T_READ_LATENCY]
    output_latency = timing[T_OUTPUT_LATENCY]
    p_miss = timing[T_MISS_PROBABILITY]
    rng_seed(rng, seed)
    # saturation-aware deformation: the controller is told the applied input each cycle
    anti_windup = ctrl_kind == CONTROLLER_RFPT and ctrl_p[P_ANTI_WINDUP] != 0.0
    # measured dt with RFPT: each sample's own spacing, eq. 32 on unequal spacing
    timestamps = measured_dt and ctrl_kind == CONTROLLER_RFPT
    offset_limit = TIMER_OFFSET_LIMIT * dt
    t = 0.0  # realized instant of the cycle
    eps = 0.0  # its offset from the timer's tick
    t_exec = -dt  # instants of the three latest executed cycles (measured dt)
    t_exec2 = -2.0 * dt
    t_exec3 = -3.0 * dt
    steps = 0
    log_row = np.int64(0)  # not a literal 0: _log compiled once
    log_countdown = 0
    any_timing = (jitter_kind != JITTER_NONE or read_latency > 0.0 or output_latency > 0.0
                  or p_miss > 0.0)
    delayed = read_latency > 0.0
    # the state derivative at the instant: for a measured acceleration and the log's column
    # (skipped otherwise: a Python plant's call costs microseconds)
    measured = ctrl_kind == CONTROLLER_RFPT and ctrl_p[P_DERIVATIVES] != 0.0 and not delayed
    in_python = loop_plant_in_python(plant_kind)
    fresh = False  # dx holds this cycle's derivative already (a Python plant's last call)
    for k in range(n_steps):
        if (k == 0 or measured or (log_countdown == 0 and log_row < n_log)) and not fresh:
            loop_plant_derivative(plant_kind, plant_p, plant_ref, x, vin[V_UAPP], t, dx,
                                  work, derivative_fn)  # one call site: inlined once
        if k == 0:  # the sample of cycle 0 is taken at -read_latency: the plant at rest
            _take_sample(v, x, dx, outputs)
        fresh = False
        missed_random = p_miss > 0.0 and k > 0 and rng_uniform(rng) < p_miss
        if measured_dt:  # the controller's period from the executed cycles' instants
            if timestamps:
                p_ctrl[P_SPACING] = t - t_exec  # this sample's spacing
            else:
                p_ctrl[dt_index] = (t - t_exec3) / 3.0  # mean period over eq. 32b's stencil
        # the controller's cycle (rfpt.sim._cycle_steps; one call site: inlined once)
        missed, diverged, log_row, log_countdown = control_cycle(
            k, t, t if measured_dt else k * dt, ctrl_kind, p_ctrl, ctrl_s, traj_p, sensor,
            actuator, faults, error_bound, outputs, x, dx, v, vin, forced, cursor, metrics, log,
            log_row, log_countdown, log_every, ss_start, delayed, True, missed_random,
            anti_windup, model_fn, controller_fn)
        steps = k + 1
        if diverged:
            break
        if not missed:
            t_exec3 = t_exec2
            t_exec2 = t_exec
            t_exec = t
        if not any_timing:  # the fixed cycle: n_sub equal sub-steps, output applied at once
            for j in range(n):
                vin[V_UAPP, j] = v[V_UOUT, j]
            t_next = (k + 1) * dt
            if in_python and k + 1 < n_steps and (measured or (log_countdown == 0
                                                              and log_row < n_log)):
                # the next cycle's derivative in the same call into Python
                python_plant_advance_derivative(plant_ref, plant_p, x, vin[V_UAPP], t, h, n_sub,
                                                work, t_next, dx)
                fresh = True
            else:
                loop_plant_advance(plant_kind, plant_p, plant_ref, x, vin[V_UAPP], t, h,
                                   n_sub, work, advance_fn)
            t = t_next
            continue
        eps_next, length, t_next = _next_instant(jitter_kind, timer_model, jitter_scale,
                                                 offset_limit, dt, k, t, eps, rng)
        forced_any = _any_forced(forced)
        _events(plant_kind, plant_p, plant_ref, x, dx, v, vin[V_UAPP], outputs, t, length, h,
                work, output_latency if not missed or forced_any else -1.0, read_latency,
                advance_fn, derivative_fn)
        t = t_next
        eps = eps_next
    _store_metrics(metrics, v, n, steps)


@njit(cache=True, error_model="numpy")
def _events(plant_kind: int, plant_p: np.ndarray, plant_ref: int, x: np.ndarray,
            dx: np.ndarray, v: np.ndarray, u_applied: np.ndarray, outputs: np.ndarray,
            t: float, length: float, h: float, work: np.ndarray, output_latency: float,
            read_latency: float, advance_fn, derivative_fn) -> None:
    """The period ``[t, t + length]`` with its events: the new output applied after
    ``output_latency`` (< 0: not applied this period), the next sample taken
    ``read_latency`` before its end; the plant integrated with the inputs held between."""
    n = outputs.shape[0]
    apply_at = min(output_latency, length) if output_latency >= 0.0 else -1.0
    sample_at = max(length - read_latency, 0.0) if read_latency > 0.0 else -1.0
    if apply_at == 0.0:
        for j in range(n):
            u_applied[j] = v[V_UOUT, j]
        apply_at = -1.0
    pos = 0.0
    for _ in range(3):  # the next event (the output, the sample, the period's end): one
        # call site of the integration, inlined once
        applying = apply_at >= 0.0 and (sample_at < 0.0 or apply_at <= sample_at)
        sampling = not applying and sample_at >= 0.0
        end = apply_at if applying else (sample_at if sampling else length)
        integrate_held(plant_kind, plant_p, plant_ref, x, u_applied, t + pos, end - pos, h,
                       work, advance_fn)
        pos = end
        if applying:
            for j in range(n):
                u_applied[j] = v[V_UOUT, j]
            apply_at = -1.0
        elif sampling:
            loop_plant_derivative(plant_kind, plant_p, plant_ref, x, u_applied, t + pos, dx,
                                  work, derivative_fn)
            _take_sample(v, x, dx, outputs)
            sample_at = -1.0
        else:
            break
