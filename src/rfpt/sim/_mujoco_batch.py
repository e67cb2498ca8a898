"""Many closed loops with MuJoCo plants at once: MuJoCo's own batch (``mujoco.batch.Batch``,
MuJoCo >= 4.1) steps every simulation of a group on a thread pool, and one compiled call per
control cycle steps every run's controller.

A group is runs whose MuJoCo models give MjData one layout (the same robot file; perturbed
bodies, damping, integrator and time step may differ: each simulation runs on its run's own
``MjModel``, ``Batch.set_models``), with the same sub-steps per period, joints, controller kind
and sizes.  Per control cycle ``k``:

1. ``_cycle_all`` (compiled): for every run still going, the cycle of the one loop
   (``rfpt.sim._kernel``) up to the plant: reference, sample, faults, the controller's compiled
   step (``controller_step``, the very function the loop inlines: one controller, now over a
   leading run axis), actuators, divergence check, metrics on the fly; the held torques go
   straight into the batch's state rows (``ctrl`` or ``qfrc_applied``, saturated at the plant's
   ``torque_limit`` as ``MujocoPlant.step`` does);
2. ``Batch.step(ids, n_sub)``: MuJoCo advances those simulations ``n_sub`` steps on its
   threads (bit-identical to one ``MjData`` per simulation at any thread count);
3. ``_read_back`` (compiled): each run's ``[q, dq]`` from the state rows, NaN for a run whose
   MuJoCo reset a blown-up state (``MujocoPlant.unstable``), and the stepper's acceleration
   estimate (``StepperPlant.derivative``).

Each run's sensor noise is drawn before the run from numba's generator seeded with the run's
seed, in the order the loop draws it (one standard normal per joint and cycle), so every run
equals ``rfpt.simulate`` of the same run bit for bit (tests/test_mujoco_batch.py).  Runs with
timing effects (jitter, latencies, missed cycles, a measured dt) or a plant that is not
MuJoCo go through the one loop run by run (``batchable``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from ..controllers._dispatch import CONTROLLER_RFPT, controller_applied, controller_step
from ..controllers._rfpt_layout import P_ANTI_WINDUP, P_DERIVATIVES
from ..trajectories import reference_at
from ._cycle_steps import (
    N_V,
    N_VIN,
    V_APPLIED,
    V_CDDQ,
    V_CDQ,
    V_CQ,
    V_DDQN,
    V_DDQS,
    V_DQN,
    V_DQS,
    V_FVAL,
    V_QN,
    V_SDDQ,
    V_SDQ,
    V_SQ,
    V_U,
    V_UAPP,
    V_UOUT,
    V_UPREV,
    V_Y,
    V_YLAST,
    _accumulate,
    _actuate,
    _count_fault,
    _store_metrics,
)
from ._faults import apply_faults, pad_schedules
from ._loop import (
    M_DIVERGED,
    M_DIVERGED_AT,
    M_MISSED_CYCLES,
    M_RUN_ERROR,
    init_metrics,
    measure_at,
    n_metrics,
)
from ._timing import (
    JITTER_NONE,
    T_JITTER_KIND,
    T_MEASURED_DT,
    T_MISS_PROBABILITY,
    T_OUTPUT_LATENCY,
    T_READ_LATENCY,
)

NOISE_BYTES = 64 * 2**20
"""Most bytes of pre-drawn sensor noise of one group (runs x cycles x joints x 8): larger
groups are run in parts."""

_BAD_STATE = (3, 4, 5)
"""``mjtWarning`` codes of a non-finite or huge position, velocity, acceleration
(``mjWARN_BADQPOS``, ``mjWARN_BADQVEL``, ``mjWARN_BADQACC``): MuJoCo reset the state."""


# --- compiled side ---------------------------------------------------------------------------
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
def _start(x: np.ndarray, dx: np.ndarray, acc: np.ndarray, v: np.ndarray,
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


@njit(cache=True, error_model="numpy")
def _cycle_all(k: int, going: np.ndarray, stepped: np.ndarray, x: np.ndarray,
               dx: np.ndarray, acc: np.ndarray, state: np.ndarray, at_input: int,
               torque_limit: np.ndarray,
               outputs: np.ndarray, ctrl_kind: int, ctrl_p: np.ndarray, ctrl_s: np.ndarray,
               traj_p: np.ndarray, sensor: np.ndarray, actuator: np.ndarray,
               dt: np.ndarray, n_steps: np.ndarray, noise: np.ndarray, faults: np.ndarray,
               error_bound: np.ndarray, metrics: np.ndarray, vin: np.ndarray, v: np.ndarray,
               forced: np.ndarray, cursor: np.ndarray, steps: np.ndarray, model_fn) -> int:
    """Cycle ``k`` of every run still ``going``, up to the plant (the fixed cycle of
    ``rfpt.sim._kernel._cycles``: same steps, same order); the held torques into the batch's
    state rows ``state`` at column ``at_input`` (its ``ctrl`` or ``qfrc_applied``),
    ``stepped[r]``: run ``r``'s simulation is to be advanced.  Returns how many are.  (The
    whole C-contiguous state array and column offsets, not views of it: a view of one row
    would be typed otherwise and compile a second copy.)"""
    n = outputs.shape[0]
    has_faults = faults.shape[1] > 0
    count = 0
    for r in range(x.shape[0]):
        stepped[r] = False
        if not going[r]:
            continue
        if k >= n_steps[r]:
            going[r] = False
            continue
        xr = x[r]
        vr = v[r]
        vinr = vin[r]
        p = ctrl_p[r]
        s = ctrl_s[r]
        mr = metrics[r]
        t = k * dt[r]
        if ctrl_kind == CONTROLLER_RFPT and p[P_DERIVATIVES] != 0.0:
            _stepper_derivative(xr, acc[r], dx[r])
        dxr = dx[r]
        reference_at(traj_p[r], t, vinr[V_QN], vinr[V_DQN], vinr[V_DDQN])
        for j in range(n):  # _sample_all with the run's own noise (not delayed)
            vr[V_UPREV, j] = vr[V_UOUT, j]
            vinr[V_Y, j] = measure_at(sensor[r], j, xr[outputs[j, 0]], noise[r, k * n + j])
            vinr[V_DQS, j] = xr[outputs[j, 1]]
            vinr[V_DDQS, j] = dxr[outputs[j, 1]]
            vinr[V_CQ, j] = vinr[V_QN, j]
            vinr[V_CDQ, j] = vinr[V_DQN, j]
            vinr[V_CDDQ, j] = vinr[V_DDQN, j]
        overrun = False
        if has_faults:
            overrun = apply_faults(faults[r], cursor[r], k, vinr[V_Y], vinr[V_YLAST],
                                   forced[r], vinr[V_FVAL])
        missed = overrun and k > 0
        fault = 0
        if missed:
            mr[M_MISSED_CYCLES] += 1.0
        else:
            fault = controller_step(ctrl_kind, p, s, vinr[V_Y], vinr[V_DQS], vinr[V_DDQS],
                                    vinr[V_CQ], vinr[V_CDQ], vinr[V_CDDQ], vinr[V_U],
                                    model_fn)
        anti_windup = ctrl_kind == CONTROLLER_RFPT and p[P_ANTI_WINDUP] != 0.0
        diverged = _actuate(actuator[r], vr, vinr, forced[r], xr, outputs, missed,
                            anti_windup, error_bound[r])
        if anti_windup and not missed:
            controller_applied(ctrl_kind, p, s, vinr[V_APPLIED], model_fn)
        steps[r] = k + 1
        if diverged:
            mr[M_DIVERGED] = 1.0
            mr[M_DIVERGED_AT] = t
            _accumulate(vinr[V_QN], vr, xr, outputs, k, n_steps[r] // 2, True)
            going[r] = False
            continue
        _accumulate(vinr[V_QN], vr, xr, outputs, k, n_steps[r] // 2, False)
        if not missed and fault != 0:
            _count_fault(mr, t, fault)
        for j in range(n):  # the fixed cycle: the output held over the period
            u = vr[V_UOUT, j]
            vinr[V_UAPP, j] = u
            lim = torque_limit[r, j]
            state[r, at_input + j] = min(max(u, -lim), lim) if lim < np.inf else u
        stepped[r] = True
        count += 1
    return count


@njit(cache=True, error_model="numpy")
def _read_back(stepped: np.ndarray, x: np.ndarray, acc: np.ndarray, state: np.ndarray,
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
def _finish(metrics: np.ndarray, v: np.ndarray, steps: np.ndarray) -> None:
    for r in range(metrics.shape[0]):
        _store_metrics(metrics[r], v[r], v.shape[2], steps[r])


# --- Python side -----------------------------------------------------------------------------
def mujoco_plant_of(plant: Any) -> Any:
    """The ``MujocoPlant`` a loop plant steps (``rfpt.sim._steppers.robot_plant``), or None."""
    from ..plants._mujoco import MujocoPlant

    stepper = getattr(getattr(plant, "impl", None), "stepper", None)
    robot = getattr(stepper, "plant", None)
    return robot if isinstance(robot, MujocoPlant) else None


def ideal_timing(timing: Any) -> bool:
    """No timing effect (jitter, latencies, missed cycles, a measured dt): the fixed cycle."""
    if timing is None:
        return True
    a = timing.pack(-1)
    return (int(a[T_JITTER_KIND]) == JITTER_NONE and a[T_READ_LATENCY] == 0.0
            and a[T_OUTPUT_LATENCY] == 0.0 and a[T_MISS_PROBABILITY] == 0.0
            and a[T_MEASURED_DT] == 0.0)


def batchable(scenario: Any) -> bool:
    """Whether a scenario's runs can go through the MuJoCo batch: a MuJoCo plant, the fixed
    cycle, and ``mujoco.batch`` available.  Any controller and model kind: a compiled model is
    called in compiled code, a Python one (Pinocchio) in object mode, run by run inside the one
    compiled call per cycle."""
    if mujoco_plant_of(getattr(scenario, "plant", None)) is None:
        return False
    if not ideal_timing(getattr(scenario, "timing", None)):
        return False
    try:
        from mujoco import batch  # noqa: F401 -- MuJoCo >= 4.1
    except ImportError:
        return False
    return True


def _layout(model: Any) -> tuple[int, ...]:
    """What must agree for MuJoCo models to share one batch (MjData's sizes)."""
    return tuple(int(getattr(model, a)) for a in sorted(dir(model))
                 if a.startswith("n") and isinstance(getattr(model, a, None), int))


@dataclass
class _Run:
    spec: Any
    robot: Any
    ctrl_p: np.ndarray
    schedule: np.ndarray
    n_steps: int


@dataclass
class MujocoBatchResult:
    """Metrics and final states of runs of a MuJoCo batch, one row per run given."""

    metrics_array: np.ndarray
    final_state: np.ndarray
    errors: dict[int, str] = field(default_factory=dict)
    """Runs that raised (row -> one-line message); their metrics are NaN with
    ``M_RUN_ERROR = 1``."""


class _Packs:
    """Each controller's packed parameters and each model's layout, made once per object
    (runs of one sweep point share them; packing a robot controller costs milliseconds)."""

    def __init__(self) -> None:
        self._ctrl: dict[int, tuple[Any, np.ndarray]] = {}
        self._layout: dict[int, tuple[Any, tuple[int, ...]]] = {}

    def controller(self, cfg: Any) -> np.ndarray:
        got = self._ctrl.get(id(cfg))
        if got is None:
            got = self._ctrl[id(cfg)] = (cfg, cfg.pack())  # cfg kept: its id stays its own
        return got[1]

    def layout(self, model: Any) -> tuple[int, ...]:
        got = self._layout.get(id(model))
        if got is None:
            got = self._layout[id(model)] = (model, _layout(model))
        return got[1]


def group_key(spec: Any, packs: _Packs | None = None) -> tuple[Any, ...]:
    """Runs with equal keys share one batch: MjData's layout, sub-steps, joints, controller
    kind and sizes, and the compiled model function (a Python model is reached by its key in
    each run's packed parameters, so any Python models share)."""
    from ..controllers import controller_kind
    from ._run import model_identity, model_in_python

    packs = packs or _Packs()
    robot = mujoco_plant_of(spec.plant)
    kind, size = controller_kind(spec.controller)
    model = "python" if model_in_python(spec.controller) else model_identity(spec.controller)
    return (packs.layout(robot.model), bool(robot._use_ctrl), int(spec.substeps),
            int(spec.plant.n_joints), tuple(map(tuple, spec.plant.output_indices.tolist())),
            kind, size, len(packs.controller(spec.controller)), len(spec.trajectory.pack()),
            len(spec.sensor.pack()), len(spec.actuator.pack()), len(spec.plant.x0), model)


def run_mujoco_batch(specs: Sequence[Any], threads: int = 0,
                     packs: _Packs | None = None) -> MujocoBatchResult:
    """Run ``RunSpec`` s with MuJoCo plants (``batchable``) as MuJoCo batches, one per
    ``group_key``; row ``i`` equals ``rfpt.simulate`` of run ``i`` bit for bit.

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs (``rfpt.sim._batch.run_spec`` of a scenario and seed).
    threads : int
        MuJoCo batch threads (0: all CPUs).
    packs : optional
        Packed controllers and model layouts already made (``batch_robot_runs``).
    """
    packs = packs or _Packs()
    joints = max((s.plant.n_joints for s in specs), default=1)
    width = max((len(s.plant.x0) for s in specs), default=0)
    metrics = np.full((len(specs), n_metrics(joints)), np.nan)
    final = np.full((len(specs), width), np.nan)
    errors: dict[int, str] = {}
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(group_key(s, packs), []).append(i)
    for idx in groups.values():
        per_run = max(_n_steps(specs[i]) for i in idx) * specs[idx[0]].plant.n_joints * 8
        size = max(1, NOISE_BYTES // max(per_run, 1))
        for start in range(0, len(idx), size):
            part = idx[start:start + size]
            m, f, e = _run_group([specs[i] for i in part], threads, packs)
            metrics[part, :m.shape[1]] = m
            final[part, :f.shape[1]] = f
            errors.update({part[row]: msg for row, msg in e.items()})
    return MujocoBatchResult(metrics, final, errors)


def _column(state: np.ndarray, view: np.ndarray) -> int:
    """The first column of ``state`` that the bound field ``view`` (its rows' columns) is."""
    offset = view.__array_interface__["data"][0] - state.__array_interface__["data"][0]
    assert state.flags.c_contiguous and view.strides[0] == state.strides[0]  # noqa: S101
    return offset // state.itemsize


def _n_steps(spec: Any) -> int:
    return int(round(float(spec.duration) / float(spec.controller.dt)))


def _run_group(specs: Sequence[Any], threads: int,
               packs: _Packs) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
    """One batch of runs sharing a ``group_key``: ``(metrics, final states, errors)``."""
    import mujoco
    from mujoco import batch as mjbatch

    from .._validate import integer
    from ..controllers import controller_kind
    from ..plants._model import model_function
    from ..plants._mujoco import _mujoco_call
    from ._simulate import check_joint_counts, fault_schedule

    first = specs[0]
    n = int(first.plant.n_joints)
    kind, state_size = controller_kind(first.controller)
    runs = []
    for s in specs:
        check_joint_counts(s.plant, s.controller, s.trajectory)
        integer("seed", s.seed, ge=0, le=2**32 - 1)
        n_steps = _n_steps(s)
        runs.append(_Run(s, mujoco_plant_of(s.plant), packs.controller(s.controller),
                         fault_schedule(s.faults, float(s.controller.dt), n_steps, s.sensor,
                                        s.actuator), n_steps))
    r_count = len(runs)
    models = [r.robot.model for r in runs]
    b = mjbatch.Batch(models[0], r_count, int(threads))
    if any(m is not models[0] for m in models):
        b.set_models(models)  # each simulation on its run's own (perturbed) model
    else:
        b.set_models(models[0])
    qpos, qvel = b.bind("qpos"), b.bind("qvel")
    target = b.bind("ctrl" if runs[0].robot._use_ctrl else "qfrc_applied")
    state = b.state  # (nsim, nstate), C-contiguous; the bound fields are column ranges of it
    at_qpos, at_qvel, at_input = (_column(state, a) for a in (qpos, qvel, target))
    # the start (RobotStepper.reset -> MujocoPlant.reset): reset, the state, mj_forward
    b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    x = np.ascontiguousarray(np.stack([np.asarray(r.spec.plant.x0, dtype=float)
                                       for r in runs]))
    qpos[:] = x[:, :n]
    qvel[:] = x[:, n:2 * n]
    _mujoco_call(mujoco, b.forward)
    x[:, :n] = qpos
    x[:, n:2 * n] = qvel

    steps_of = np.array([r.n_steps for r in runs], dtype=np.int64)
    longest = int(steps_of.max())
    noise = np.empty((r_count, longest * n))
    draw_noise(np.array([r.spec.seed for r in runs], dtype=np.int64), longest * n, noise)
    stack = np.ascontiguousarray
    ctrl_p = stack(np.stack([r.ctrl_p for r in runs]))
    traj_p = stack(np.stack([r.spec.trajectory.pack() for r in runs]))
    sensor = stack(np.stack([r.spec.sensor.pack() for r in runs]))
    actuator = stack(np.stack([r.spec.actuator.pack() for r in runs]))
    faults = pad_schedules([r.schedule for r in runs])
    dt = np.array([float(r.spec.controller.dt) for r in runs])
    n_sub = int(first.substeps)
    length = np.array([(d / n_sub) * n_sub for d in dt])  # StepperPlant: h * n_steps
    bound = np.array([float(r.spec.error_bound) for r in runs])
    limit = stack(np.stack([np.asarray(r.robot.torque_limit, dtype=float) for r in runs]))
    ctrl_s = np.zeros((r_count, state_size))
    metrics = np.zeros((r_count, n_metrics(n)))
    vin = np.zeros((r_count, N_VIN, n))
    v = np.zeros((r_count, N_V, n))
    forced = np.zeros((r_count, n), dtype=np.bool_)
    cursor = np.zeros((r_count, 2), dtype=np.int64)
    steps = np.zeros(r_count, dtype=np.int64)
    dx = np.empty_like(x)
    acc = np.zeros(r_count)
    going = np.ones(r_count, dtype=np.bool_)
    stepped = np.zeros(r_count, dtype=np.bool_)
    unstable = np.zeros(r_count, dtype=np.bool_)
    bad = np.array(_BAD_STATE, dtype=np.int64)
    model_fn = model_function(getattr(first.controller, "model", None))
    errors: dict[int, str] = {}
    _start(x, dx, acc, v, first.plant.output_indices, metrics)
    for k in range(longest):
        count = _cycle_all(k, going, stepped, x, dx, acc, state, at_input, limit,
                           first.plant.output_indices, kind, ctrl_p, ctrl_s, traj_p, sensor,
                           actuator, dt, steps_of, noise, faults, bound, metrics, vin, v,
                           forced, cursor, steps, model_fn)
        if count == 0:
            break
        ids = None if count == r_count else np.flatnonzero(stepped).astype(np.int32)
        try:
            _mujoco_call(mujoco, b.step, ids, n_sub)
        except mjbatch.SimulationError as exc:  # MuJoCo raised in some simulations
            for i in exc.ids:
                errors[int(i)] = f"{type(exc).__name__}: {b.error(int(i))}"[:500]
                going[int(i)] = False
                stepped[int(i)] = False
        _read_back(stepped, x, acc, state, at_qpos, at_qvel, b.warning, bad, length,
                   unstable)
    _finish(metrics, v, steps)
    for i in errors:
        metrics[i] = np.nan
        metrics[i, M_RUN_ERROR] = 1.0
        x[i] = np.nan
    return metrics, x, errors





def batch_robot_runs(runs: Sequence[tuple[Any, int]], error_bound: float | None,
                     threads: int | None, metrics: np.ndarray,
                     errors: dict[int, str]) -> set[int]:
    """A sweep's robot runs ``(scenario, seed)`` that are ``batchable``, run as MuJoCo batches
    into rows of ``metrics`` (``errors``: the messages of runs that raised); returns the rows
    done.  A group whose batch raises (a Python model raising, say) is left to the caller's
    run-by-run path, where each run reports for itself.

    ``error_bound``: the sweep's (``None``: each run's scenario's); ``threads``: MuJoCo's batch
    threads (``None``: numba's current thread count, as the batch engine)."""
    import numba

    from ._batch import run_spec

    specs: dict[int, Any] = {}
    for row, (scenario, seed) in enumerate(runs):
        if not batchable(scenario):
            continue
        try:
            specs[row] = run_spec(scenario, seed, scenario.error_bound if error_bound is None
                                  else error_bound)
        except Exception:  # noqa: BLE001, S112 -- the run-by-run path reports it
            continue
    packs = _Packs()
    groups: dict[tuple, list[int]] = {}
    for row, spec in specs.items():
        groups.setdefault(group_key(spec, packs), []).append(row)
    nthread = int(threads) if threads else numba.get_num_threads()
    done: set[int] = set()
    width = metrics.shape[1]
    for rows in groups.values():
        try:
            res = run_mujoco_batch([specs[r] for r in rows], threads=nthread, packs=packs)
        except Exception:  # noqa: BLE001, S112 -- run by run instead: one bad run costs itself
            continue
        for j, row in enumerate(rows):
            m = res.metrics_array[j, :width]
            metrics[row, :m.size] = m
            if j in res.errors:
                errors[row] = res.errors[j]
            done.add(row)
    return done
__all__ = ["MujocoBatchResult", "batch_robot_runs", "batchable", "run_mujoco_batch"]
