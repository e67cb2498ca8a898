"""Many closed loops with MuJoCo plants at once: MuJoCo's own batch (``mujoco.batch.Batch``,
MuJoCo >= 4.1) steps every simulation of a group on a thread pool, and one compiled call per
control cycle steps every run's controller (``rfpt.sim._mujoco_cycles``: the one loop's
cycle, ``control_cycle``, over a leading run axis).

A group is runs whose MuJoCo models give MjData one layout (the same robot file; perturbed
bodies, damping, integrator and time step may differ: each simulation runs on its run's own
``MjModel``, ``Batch.set_models``), with the same sub-steps per period, joints, controller kind
and sizes.

Each run's sensor noise is drawn before the run from numba's generator seeded with the run's
seed, in the order the loop draws it (one standard normal per joint and cycle), so every run
equals ``rfpt.simulate`` of the same run bit for bit, metrics, final state and time series
(tests/test_mujoco_batch.py).  ``simulate_batch`` (and so ``rfpt tune --robust``, ``rfpt
faults``, ``rfpt calibrate``, ``rfpt compare``) and a sweep's robot chunks run their MuJoCo
runs here.  Runs with timing effects (jitter, latencies, missed cycles, a measured dt) or a
plant that is not MuJoCo go through the one loop run by run (``batchable``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._cycle_steps import N_V, N_VIN
from ._faults import pad_schedules
from ._loop import M_RUN_ERROR, n_metrics
from ._loop import n_log as log_columns
from ._mujoco_cycles import cycle_all, draw_noise, finish, read_back, start
from ._saturation import applied_at_plant, loop_actuator
from ._steppers import mujoco_plant_of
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
    """Metrics, final states and time series of runs of a MuJoCo batch, one row per run given
    (the fields of ``rfpt.sim.BatchResult``)."""

    metrics_array: np.ndarray
    final_state: np.ndarray
    errors: dict[int, str] = field(default_factory=dict)
    """Runs that raised (row -> one-line message); their metrics are NaN with
    ``M_RUN_ERROR = 1``."""
    log: np.ndarray | None = None
    """``(runs, n_log, n_log_columns)``, every ``log_every``-th cycle (``None``: summary
    only)."""
    log_every: int = 0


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
            len(spec.sensor.pack()), len(loop_actuator(spec.actuator, spec.plant)),
            len(spec.plant.x0), model)


def _entry_point(dispatcher: Any, args: Sequence[Any]) -> Any:
    """The compiled function of ``dispatcher`` for the types of ``args`` itself (compiled or
    loaded once): called once per control cycle with the same objects, it skips numba's typing
    of every argument at every call (three first-class functions: tens of microseconds)."""
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    dispatcher.compile(sig)  # nothing when compiled already
    return dispatcher.get_overload(sig)


def run_mujoco_batch(specs: Sequence[Any], threads: int = 0, packs: _Packs | None = None,
                     log_every: int = 0, n_log: int | None = None) -> MujocoBatchResult:
    """Run ``RunSpec`` s with MuJoCo plants (``batchable``) as MuJoCo batches, one per
    ``group_key``; row ``i`` equals ``rfpt.simulate`` of run ``i`` bit for bit.

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs (``rfpt.sim._batch.run_spec`` of a scenario and seed).
    threads : int
        MuJoCo batch threads (0: all CPUs).
    packs : optional
        Packed controllers and model layouts already made (a sweep's chunk).
    log_every : int
        ``0``: summary only; ``k >= 1``: keep every ``k``-th cycle of each run.
    n_log : int, optional
        Rows of the time series (default: enough for the longest run).
    """
    packs = packs or _Packs()
    joints = max((s.plant.n_joints for s in specs), default=1)
    width = max((len(s.plant.x0) for s in specs), default=0)
    longest = max((_n_steps(s) for s in specs), default=0)
    if log_every and n_log is None:
        n_log = (longest + log_every - 1) // log_every
    metrics = np.full((len(specs), n_metrics(joints)), np.nan)
    final = np.full((len(specs), width), np.nan)
    log = np.full((len(specs), int(n_log), log_columns(joints)), np.nan) if log_every \
        else None
    errors: dict[int, str] = {}
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(group_key(s, packs), []).append(i)
    for idx in groups.values():
        per_run = max(_n_steps(specs[i]) for i in idx) * specs[idx[0]].plant.n_joints * 8
        size = max(1, NOISE_BYTES // max(per_run, 1))
        for begin in range(0, len(idx), size):
            part = idx[begin:begin + size]
            m, f, lg, e = _run_group([specs[i] for i in part], threads, packs, log_every,
                                     int(n_log or 0))
            metrics[part, :m.shape[1]] = m
            final[part, :f.shape[1]] = f
            if log is not None:
                log[part, :, :lg.shape[2]] = lg
            errors.update({part[row]: msg for row, msg in e.items()})
    return MujocoBatchResult(metrics, final, errors, log, int(log_every))


def simulate_mujoco(specs: Sequence[Any], log_every: int, n_log: int, threads: int | None,
                    metrics: np.ndarray, final: np.ndarray, log: np.ndarray | None,
                    errors: dict[int, str] | None = None) -> set[int]:
    """The runs of ``specs`` that are ``batchable`` through the MuJoCo batch, into rows of
    ``metrics``, ``final`` and ``log`` (``simulate_batch``'s, a sweep chunk's); returns the
    rows done.  A group whose batch raises (a Python model raising, say) is left to the
    run-by-run loop, where each run raises or reports for itself; so is a group in which MuJoCo
    raised in some simulation, unless ``errors`` is given: it then takes those runs' one-line
    messages (their metrics NaN, ``M_RUN_ERROR = 1``).  ``threads``: MuJoCo's batch threads
    (``None``: numba's current thread count, as the batch engine)."""
    rows = [i for i, s in enumerate(specs) if batchable(s)]
    if not rows:
        return set()
    import numba

    from .._validate import integer

    if threads is not None:
        integer("threads", threads, ge=1, le=numba.config.NUMBA_NUM_THREADS)
    nthread = int(threads or numba.get_num_threads())
    packs = _Packs()
    groups: dict[tuple, list[int]] = {}
    for i in rows:
        groups.setdefault(group_key(specs[i], packs), []).append(i)
    done: set[int] = set()
    for idx in groups.values():
        try:
            res = run_mujoco_batch([specs[i] for i in idx], nthread, packs, log_every, n_log)
        except Exception:  # noqa: BLE001, S112 -- run by run instead: one bad run costs itself
            continue
        if res.errors and errors is None:
            continue
        width = min(metrics.shape[1], res.metrics_array.shape[1])
        metrics[idx, :width] = res.metrics_array[:, :width]
        final[idx, :res.final_state.shape[1]] = res.final_state
        if log is not None:
            log[idx, :, :res.log.shape[2]] = res.log
        if errors is not None:
            errors.update({idx[j]: msg for j, msg in res.errors.items()})
        done.update(idx)
    return done


def _column(state: np.ndarray, view: np.ndarray) -> int:
    """The first column of ``state`` that the bound field ``view`` (its rows' columns) is."""
    offset = view.__array_interface__["data"][0] - state.__array_interface__["data"][0]
    assert state.flags.c_contiguous and view.strides[0] == state.strides[0]  # noqa: S101
    return offset // state.itemsize


def _n_steps(spec: Any) -> int:
    return int(round(float(spec.duration) / float(spec.controller.dt)))


def _runs_of(specs: Sequence[Any], packs: _Packs) -> list[_Run]:
    """The group's runs checked (joint counts, seed) with their packed controller, fault
    schedule and cycles."""
    from .._validate import integer
    from ._simulate import check_joint_counts, fault_schedule

    runs = []
    for s in specs:
        check_joint_counts(s.plant, s.controller, s.trajectory)
        integer("seed", s.seed, ge=0, le=2**32 - 1)
        n_steps = _n_steps(s)
        runs.append(_Run(s, mujoco_plant_of(s.plant), packs.controller(s.controller),
                         fault_schedule(s.faults, float(s.controller.dt), n_steps, s.sensor,
                                        s.actuator), n_steps))
    return runs


def _stacked(runs: Sequence[_Run]) -> dict[str, np.ndarray]:
    """The runs' packed arrays, one row per run (``cycle_all``'s arguments), each run's error
    bound as ``rfpt.simulate`` takes it (``divergence_bound``)."""
    from ._run import divergence_bound

    def rows(arrays: Sequence[Any]) -> np.ndarray:
        return np.ascontiguousarray(np.stack([np.asarray(a, dtype=float) for a in arrays]))

    traj_p = rows([r.spec.trajectory.pack() for r in runs])
    dt = np.array([float(r.spec.controller.dt) for r in runs])
    outputs = runs[0].spec.plant.output_indices
    return {
        "ctrl_p": rows([r.ctrl_p for r in runs]), "traj_p": traj_p,
        "sensor": rows([r.spec.sensor.pack() for r in runs]),
        "actuator": rows([loop_actuator(r.spec.actuator, r.spec.plant) for r in runs]),
        "faults": pad_schedules([r.schedule for r in runs]), "dt": dt,
        "n_steps": np.array([r.n_steps for r in runs], dtype=np.int64),
        "bound": np.array([divergence_bound(float(r.spec.error_bound), traj_p[i], dt[i],
                                            r.n_steps, r.spec.plant.x0, outputs)
                           for i, r in enumerate(runs)]),
        "limit": rows([r.robot.torque_limit for r in runs]),
        "x0": rows([r.spec.plant.x0 for r in runs])}


def _run_group(specs: Sequence[Any], threads: int, packs: _Packs, log_every: int,
               n_log: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, str]]:
    """One batch of runs sharing a ``group_key``: ``(metrics, final states, time series,
    errors)``."""
    import mujoco
    from mujoco import batch as mjbatch

    from ..controllers import controller_kind
    from ..controllers._dispatch import controller_function, controller_step_function
    from ..plants._model import model_function
    from ..plants._mujoco import _mujoco_call

    first = specs[0]
    n = int(first.plant.n_joints)
    outputs = first.plant.output_indices
    kind, state_size = controller_kind(first.controller)
    runs = _runs_of(specs, packs)
    a = _stacked(runs)
    r_count = len(runs)
    models = [r.robot.model for r in runs]
    b = mjbatch.Batch(models[0], r_count, int(threads))
    # each simulation on its run's own (perturbed) model
    b.set_models(models if any(m is not models[0] for m in models) else models[0])
    qpos, qvel = b.bind("qpos"), b.bind("qvel")
    target = b.bind("ctrl" if runs[0].robot._use_ctrl else "qfrc_applied")
    state = b.state  # (nsim, nstate), C-contiguous; the bound fields are column ranges of it
    at_qpos, at_qvel, at_input = (_column(state, f) for f in (qpos, qvel, target))
    # the start (RobotStepper.reset -> MujocoPlant.reset): reset, the state, mj_forward
    b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    x = a["x0"]
    qpos[:] = x[:, :n]
    qvel[:] = x[:, n:2 * n]
    _mujoco_call(mujoco, b.forward)
    x[:, :n] = qpos
    x[:, n:2 * n] = qvel

    longest = int(a["n_steps"].max())
    noise = np.empty((r_count, longest * n))
    draw_noise(np.array([r.spec.seed for r in runs], dtype=np.int64), longest * n, noise)
    n_sub = int(first.substeps)
    length = np.array([(d / n_sub) * n_sub for d in a["dt"]])  # StepperPlant: h * n_steps
    ctrl_s = np.zeros((r_count, state_size))
    metrics = np.zeros((r_count, n_metrics(n)))
    log = np.full((r_count, n_log if log_every else 0, log_columns(n)), np.nan)
    log_at = np.zeros((r_count, 2), dtype=np.int64)
    vin, v = np.zeros((r_count, N_VIN, n)), np.zeros((r_count, N_V, n))
    forced = np.zeros((r_count, n), dtype=np.bool_)
    cursor = np.zeros((r_count, 2), dtype=np.int64)
    steps = np.zeros(r_count, dtype=np.int64)
    dx, acc = np.empty_like(x), np.zeros(r_count)
    going = np.ones(r_count, dtype=np.bool_)
    stepped, unstable = np.zeros(r_count, dtype=np.bool_), np.zeros(r_count, dtype=np.bool_)
    bad = np.array(_BAD_STATE, dtype=np.int64)
    model_fn = model_function(getattr(first.controller, "model", None))
    controller_fn = controller_function(kind, a["ctrl_p"])
    step_fn = controller_step_function()
    errors: dict[int, str] = {}
    start(x, dx, acc, v, outputs, metrics)
    args = [0, going, stepped, x, dx, acc, state, at_input, a["limit"], outputs, kind,
            a["ctrl_p"], ctrl_s, a["traj_p"], a["sensor"], a["actuator"], a["dt"], a["n_steps"],
            noise, a["faults"], a["bound"], metrics, vin, v, forced, cursor, steps, log, log_at,
            max(int(log_every), 1), model_fn, controller_fn, step_fn]
    cycle = _entry_point(cycle_all, args)
    for k in range(longest):
        args[0] = k
        count = cycle(*args)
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
        read_back(stepped, x, acc, state, at_qpos, at_qvel, b.warning, bad, length, unstable)
    finish(metrics, v, steps)
    if log.shape[1]:  # the plants' own torque limits: what each received
        for i in range(r_count):
            applied_at_plant(log[i], a["limit"][i])
    for i in errors:
        metrics[i] = np.nan
        metrics[i, M_RUN_ERROR] = 1.0
        x[i] = np.nan
        log[i] = np.nan
    return metrics, x, log, errors


__all__ = ["MujocoBatchResult", "batchable", "run_mujoco_batch", "simulate_mujoco"]
