"""The batch kernel: ``N`` closed loops of ``rfpt.sim._kernel.closed_loop`` in one parallel
region, the runs handed out one at a time to whichever thread is free.

Numba's parallel loop does not balance: with the ``omp`` threading layer its ``prange`` is an
``omp for`` with OpenMP's default (static) schedule over numba's chunks, so even with
``numba.parallel_chunksize(1)`` each thread gets a fixed, contiguous half of the runs up front
and the batch waits for the thread that was slowest (descheduled by the OS, or its core
slowed by a neighbour).  The kernel therefore runs one ``prange`` iteration per thread
(``workers``), and each iteration claims the next run from the shared counter ``claimed``
(``fetch_add``, one atomic add per run) until none is left, in the order ``order``
(longest runs first: ``run_order``).  A run's result does not depend on the thread it lands
on (``closed_loop`` seeds the thread's generator at the start of the run); docs/benchmarks.md,
"The UR5 batch on two threads", has the measurements.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from rfpt._pointers import fetch_add
from rfpt.sim._kernel import closed_loop

__all__ = ["batch_closed_loop", "run_order"]


def run_order(n_steps: np.ndarray, n_sub: np.ndarray) -> np.ndarray:
    """The order in which the batch hands out its runs: the costliest first (control cycles
    times RK4 sub-steps; ties in the given order), so that no long run starts last while the
    other threads have nothing left to do."""
    cost = np.asarray(n_steps, dtype=np.int64) * np.asarray(n_sub, dtype=np.int64)
    return np.argsort(-cost, kind="stable").astype(np.int64)


@njit(parallel=True, cache=True, error_model="numpy")
def batch_closed_loop(workers: int, order: np.ndarray, claimed: np.ndarray, plant_kind: int,
                      plant_p: np.ndarray,
                      plant_ref: int, x0: np.ndarray, outputs: np.ndarray, ctrl_kind: int,
                      ctrl_p: np.ndarray, ctrl_state_size: int, traj_p: np.ndarray,
                      sensor: np.ndarray, actuator: np.ndarray, timing: np.ndarray,
                      dt: np.ndarray, n_steps: np.ndarray, n_sub: np.ndarray,
                      seeds: np.ndarray, faults: np.ndarray, error_bound: np.ndarray,
                      log: np.ndarray, log_every: int, metrics: np.ndarray,
                      final_state: np.ndarray, advance_fn, derivative_fn, model_fn,
                      controller_fn) -> None:
    """Run ``N`` closed loops, row ``i`` of every stacked array being run ``i``.

    Parameters
    ----------
    workers : int
        Iterations of the parallel loop: the threads the call runs on (each claims runs until
        none is left).
    order : ndarray of int64, shape (N,)
        The runs in the order they are handed out (``run_order``).
    claimed : ndarray of int64, shape (1,)
        The runs handed out so far: 0 at the call (the caller's array, so that every thread
        sees the one counter; numba may privatize an array made inside the parallel
        function).
    plant_p, x0, ctrl_p, traj_p, sensor, actuator, timing : ndarray, shape (N, ...)
        Stacked packed arrays, one row per run.
    dt, n_steps, n_sub, seeds, error_bound : ndarray, shape (N,)
        Control period [s], control cycles, RK4 sub-steps, noise seed, error bound of each run.
    faults : ndarray, shape (N, E, N_FAULT_FIELDS)
        Fault schedule of each run (``rfpt.sim._faults.pad_schedules``; padding rows never
        start).
    log : ndarray, shape (N, n_log, n_log_columns)
        Decimated time series (``n_log = 0``: summary only).
    log_every : int
        Keep every ``log_every``-th cycle in ``log``.
    metrics : ndarray, shape (N, n_metrics(n))
        Output: the metrics of each run (layout ``M_*`` of the loop).
    final_state : ndarray, shape (N, S)
        Output: the plant state at the end of each run.
    """
    n = plant_p.shape[0]
    for _ in prange(workers):
        while True:
            c = fetch_add(claimed, 0)
            if c >= n:
                break
            i = order[c]
            # every run on private copies of its rows: a row view shares the stacked array's
            # reference count, which the plant's and model's compiled functions update at
            # every slice they take (docs/benchmarks.md, "Batch engine on two threads")
            x = x0[i].copy()
            state = np.zeros(ctrl_state_size)
            run_log = log[i].copy()
            run_metrics = metrics[i].copy()
            closed_loop(plant_kind, plant_p[i].copy(), plant_ref, x, outputs.copy(), ctrl_kind,
                        ctrl_p[i].copy(), state, traj_p[i].copy(), sensor[i].copy(),
                        actuator[i].copy(), timing[i].copy(), dt[i], n_steps[i], n_sub[i],
                        seeds[i], faults[i].copy(), error_bound[i], run_log, log_every,
                        run_metrics, advance_fn, derivative_fn, model_fn, controller_fn)
            log[i] = run_log
            metrics[i] = run_metrics
            final_state[i] = x
