"""The compiled side of the MuJoCo batch (``rfpt.sim._mujoco_batch``): every run's controller
cycle of one control period, the state read back after MuJoCo stepped the period, and the
noise each run's loop would have drawn.

Per control cycle ``k``:

1. ``cycle_all``: for every run still going, the one loop's cycle up to the plant, the very
   ``control_cycle_with`` that ``rfpt.sim._kernel._cycles`` inlines (reference, samples, faults,
   the controller's compiled step, actuators, divergence check, metrics on the fly, the log
   row) over a leading run axis; the held torques go straight into the batch's state rows
   (``ctrl`` or ``qfrc_applied``, saturated at the plant's ``torque_limit`` as
   ``MujocoPlant.step`` does);
2. ``Batch.step(ids, n_sub)`` (Python side): MuJoCo advances those simulations;
3. ``read_back``: each run's ``[q, dq]`` from the state rows, NaN for a run whose MuJoCo reset
   a blown-up state (``MujocoPlant.unstable``), and the stepper's acceleration estimate
   (``StepperPlant.derivative``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..controllers._dispatch import CONTROLLER_RFPT
from ..controllers._rfpt_layout import P_ANTI_WINDUP, P_DERIVATIVES
from ._cycle_steps import (
    V_NOISE,
    V_SDDQ,
    V_SDQ,
    V_SQ,
    V_UAPP,
    V_UOUT,
    _store_metrics,
    control_cycle_with,
)
from ._loop import init_metrics


@njit(cache=True, error_model="numpy")
def draw_noise(seeds: np.ndarray, count: int, out: np.ndarray) -> None:
    """Row ``r`` of ``out``: the first ``count`` standard normals of numba's generator seeded
    with ``seeds[r]``, the noise the one loop draws in a run of that seed (one per joint and
    cycle, in joint order, ``_sample_joint``)."""
    for r in range(seeds.shape[0]):
        np.random.seed(seeds[r])  # noqa: NPY002 -- numba's generator, as closed_loop seeds it
        for i in range(count):
            out[r, i] = np.random.standard_normal()  # noqa: NPY002


@njit(cache=True, error_model="numpy", inline="always")
def _stepper_derivative(x: np.ndarray, acc: float, dx: np.ndarray) -> None:
    """A robot stepper's state derivative as the loop sees it (``StepperPlant.derivative``):
    ``dx[0] = x[1]``, ``dx[1]`` the estimate of the latest period, the rest NaN."""
    for i in range(dx.shape[0]):
        dx[i] = np.nan
    dx[0] = x[1]
    dx[1] = acc


@njit(cache=True, error_model="numpy")
def start(x: np.ndarray, dx: np.ndarray, acc: np.ndarray, v: np.ndarray,
          outputs: np.ndarray, metrics: np.ndarray) -> None:
    """Before cycle 0 (``closed_loop``): metrics reset, the sample taken at rest."""
    for r in range(x.shape[0]):
        init_metrics(metrics[r])
        acc[r] = 0.0
        _stepper_derivative(x[r], 0.0, dx[r])
        for j in range(outputs.shape[0]):  # _take_sample
            v[r, V_SQ, j] = x[r, outputs[j, 0]]
            v[r, V_SDQ, j] = x[r, outputs[j, 1]]
            v[r, V_SDDQ, j] = dx[r, outputs[j, 1]]


@njit(cache=True, error_model="numpy", _nrt=False)
def cycle_all(k: int, going: np.ndarray, stepped: np.ndarray, x: np.ndarray,
              dx: np.ndarray, acc: np.ndarray, state: np.ndarray, at_input: int,
              torque_limit: np.ndarray, outputs: np.ndarray, ctrl_kind: int,
              ctrl_p: np.ndarray, ctrl_s: np.ndarray, traj_p: np.ndarray, sensor: np.ndarray,
              actuator: np.ndarray, dt: np.ndarray, n_steps: np.ndarray, noise: np.ndarray,
              faults: np.ndarray, error_bound: np.ndarray, metrics: np.ndarray,
              vin: np.ndarray, v: np.ndarray, forced: np.ndarray, cursor: np.ndarray,
              steps: np.ndarray, log: np.ndarray, log_at: np.ndarray, log_every: int,
              model_fn, controller_fn, step_fn) -> int:
    """Cycle ``k`` of every run still ``going``, up to the plant (``control_cycle_with``, the
    one loop's fixed cycle); the held torques into the batch's state rows ``state`` at column
    ``at_input`` (its ``ctrl`` or ``qfrc_applied``), ``stepped[r]``: run ``r``'s simulation is
    to be advanced.  Returns how many are.  ``log_at[r]``: run ``r``'s next log row and the
    cycles until it.  (The whole C-contiguous state array and column offsets, not views of it:
    a view of one row would be typed otherwise and compile a second copy.)  ``step_fn``: the
    controller's step compiled by itself (``controller_step_function``), called through its
    address: the one loop inlines the step, this cycle compiles none of it."""
    n = outputs.shape[0]
    count = 0
    for r in range(x.shape[0]):
        stepped[r] = False
        if not going[r]:
            continue
        if k >= n_steps[r]:
            going[r] = False
            continue
        p = ctrl_p[r]
        t = k * dt[r]
        vinr = vin[r]
        log_row, log_countdown = log_at[r, 0], log_at[r, 1]
        measured = ctrl_kind == CONTROLLER_RFPT and p[P_DERIVATIVES] != 0.0
        if measured or (log_countdown == 0 and log_row < log.shape[1]):
            _stepper_derivative(x[r], acc[r], dx[r])
        for j in range(n):  # the run's own noise, drawn beforehand
            vinr[V_NOISE, j] = noise[r, k * n + j]
        anti_windup = ctrl_kind == CONTROLLER_RFPT and p[P_ANTI_WINDUP] != 0.0
        _, diverged, log_row, log_countdown = control_cycle_with(
            step_fn, k, t, t, ctrl_kind, p, ctrl_s[r], traj_p[r], sensor[r], actuator[r],
            faults[r], error_bound[r], outputs, x[r], dx[r], v[r], vinr, forced[r], cursor[r],
            metrics[r], log[r], (log_row, log_countdown), log_every, n_steps[r] // 2, False,
            False, False, anti_windup, model_fn, controller_fn)
        log_at[r, 0] = log_row
        log_at[r, 1] = log_countdown
        steps[r] = k + 1
        if diverged:
            going[r] = False
            continue
        for j in range(n):  # the fixed cycle: the output held over the period
            u = v[r, V_UOUT, j]
            vinr[V_UAPP, j] = u
            lim = torque_limit[r, j]
            state[r, at_input + j] = min(max(u, -lim), lim) if lim < np.inf else u
        stepped[r] = True
        count += 1
    return count


@njit(cache=True, error_model="numpy")
def read_back(stepped: np.ndarray, x: np.ndarray, acc: np.ndarray, state: np.ndarray,
              at_qpos: int, at_qvel: int, warning: np.ndarray, bad: np.ndarray,
              length: np.ndarray, unstable: np.ndarray) -> None:
    """The state of every stepped run after its period: ``[q, dq]`` (NaN once MuJoCo reset a
    blown-up state, ``RobotStepper``) and the stepper's acceleration estimate
    ``(dq_1 new - dq_1 old) / period`` (``StepperPlant.advance``)."""
    nq = x.shape[1] // 2
    for r in range(x.shape[0]):
        if not stepped[r]:
            continue
        for w in range(bad.shape[0]):
            if warning[r, bad[w], 1] > 0:
                unstable[r] = True
        old = x[r, 1]
        for i in range(nq):
            x[r, i] = np.nan if unstable[r] else state[r, at_qpos + i]
            x[r, nq + i] = np.nan if unstable[r] else state[r, at_qvel + i]
        acc[r] = (x[r, 1] - old) / length[r] if length[r] > 0 else acc[r]


@njit(cache=True, error_model="numpy")
def finish(metrics: np.ndarray, v: np.ndarray, steps: np.ndarray) -> None:
    """Every run's accumulators into its metrics row (``_store_metrics``)."""
    for r in range(metrics.shape[0]):
        _store_metrics(metrics[r], v[r], v.shape[2], steps[r])
