"""Batch engine: many closed-loop runs in one compiled call, parallel over cores.

Runs that share the plant kind and the controller kind (the integer codes and the lengths of
their packed arrays) form one batch.  Their packed parameter arrays are stacked row by row
(plant parameters ``N x P``, initial states ``N x S``, controller parameters ``N x C``,
trajectories, sensors, actuators, timing, control periods, step counts, sub-steps, seeds) and
``batch_closed_loop`` (``rfpt.sim._batch_kernel``) calls the very ``closed_loop`` of the single
run on each row, one thread per core, each thread claiming the next run when it is done with
one (a user's compiled plant and model as first-class arguments, ``rfpt.sim._run``; Python
plants and models run row by row).  Every run gets its own state arrays; ``closed_loop`` seeds
numba's per-thread random generator at the start of the run, so a run's result does not
depend on the thread it lands on, nor on the other runs of the batch.

Metrics are accumulated on the fly by ``closed_loop``; time series are kept only when asked
(``log_every > 0``), decimated, so that memory stays bounded by ``N x N_METRICS`` floats for
summary-only batches.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from .. import _validate as check
from ..controllers import controller_kind
from ..plants._user import PLANT_COMPILED, PLANT_PYTHON, CheckedRhs, plant_identity
from ..trajectories._base import compiled_reference
from ._faults import Faults, pad_schedules
from ._loop import n_log as log_columns
from ._loop import n_metrics
from ._result import Metrics, metrics_from_array
from ._run import (
    divergence_bound,
    model_identity,
    plant_arguments,
    run_closed_loop,
    runs_in_python,
)

DEFAULT_ERROR_BOUND = 1.0e6
"""Error bound of a run (the default of ``rfpt.simulate``); the loop stops a run already at
``DIVERGENCE_FACTOR`` times the reference's scale (``rfpt.sim._run.divergence_bound``)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: what ``rfpt.simulate`` takes, as plain objects.

    ``plant``, ``controller``, ``trajectory``, ``sensor``, ``actuator``, ``timing`` and
    ``faults`` are those of ``rfpt.simulate``; a ``rfpt.experiments.Scenario``
    converts with ``run_spec``.
    """

    plant: Any
    controller: Any
    trajectory: Any
    sensor: Any
    actuator: Any
    duration: float
    seed: int
    substeps: int = 4
    error_bound: float = DEFAULT_ERROR_BOUND
    timing: Any = None
    faults: Faults | None = None

    def __post_init__(self) -> None:
        # a Python-callable reference is sampled at the run's control instants, once
        n_steps = _n_steps(float(self.duration), float(self.controller.dt))
        object.__setattr__(self, "trajectory",
                           compiled_reference(self.trajectory, float(self.controller.dt),
                                              n_steps))


def run_spec(scenario: Any, seed: int | None = None,
             error_bound: float = DEFAULT_ERROR_BOUND) -> RunSpec:
    """The ``RunSpec`` of a scenario (with its own seed unless ``seed`` is given)."""
    return RunSpec(scenario.plant, scenario.controller, scenario.trajectory, scenario.sensor,
                   scenario.actuator, float(scenario.duration),
                   int(scenario.seed if seed is None else seed), int(scenario.substeps),
                   float(error_bound), getattr(scenario, "timing", None),
                   getattr(scenario, "faults", None))


@dataclass
class PackedBatch:
    """Stacked packed arrays of runs that share plant and controller kinds (one batch).

    Plain numpy arrays only, so that a batch pickles cheaply to a Dask worker.
    """

    plant_kind: int
    ctrl_kind: int
    ctrl_state_size: int
    plant_p: np.ndarray
    x0: np.ndarray
    ctrl_p: np.ndarray
    traj_p: np.ndarray
    sensor: np.ndarray
    actuator: np.ndarray
    timing: np.ndarray
    dt: np.ndarray
    n_steps: np.ndarray
    n_sub: np.ndarray
    seeds: np.ndarray
    error_bound: np.ndarray
    faults: np.ndarray
    outputs: np.ndarray = None  # type: ignore[assignment]
    """Each joint's position and velocity state entries, ``(n, 2)`` int64 (one axis
    ``[[0, 1]]``)."""
    plant_impl: Any = None
    """A user plant's implementation (``None``: built-in plant)."""
    controller: Any = None
    """The first run's controller config: its model (a user's function, a Python model) is the
    batch's."""

    def __post_init__(self) -> None:
        if self.outputs is None:
            self.outputs = np.array([[0, 1]], dtype=np.int64)

    def __len__(self) -> int:
        return int(self.seeds.shape[0])

    @property
    def n_joints(self) -> int:
        """Joints of the batch's plant."""
        return int(self.outputs.shape[0])

    def take(self, idx: np.ndarray) -> PackedBatch:
        """The runs ``idx`` of this batch, as a new batch."""
        arrays = {k: getattr(self, k)[idx] for k in _ROW_FIELDS}
        return PackedBatch(self.plant_kind, self.ctrl_kind, self.ctrl_state_size, **arrays,
                           outputs=self.outputs, plant_impl=self.plant_impl,
                           controller=self.controller)


_ROW_FIELDS = ("plant_p", "x0", "ctrl_p", "traj_p", "sensor", "actuator", "timing", "dt",
               "n_steps", "n_sub", "seeds", "error_bound", "faults")


def batch_key(spec: RunSpec) -> tuple[Any, ...]:
    """Runs with equal keys can share one compiled batch call (a user plant adds the
    identity of its implementation: same function, same compiled loop)."""
    kind, size = controller_kind(spec.controller)
    impl = spec.plant.impl
    ident = "" if impl is None else plant_identity(impl)
    outputs = tuple(map(tuple, spec.plant.output_indices.tolist()))
    return (int(spec.plant.kind), len(spec.plant.params), len(spec.plant.x0), kind,
            len(spec.controller.pack()), size, ident, model_identity(spec.controller),
            outputs)


def batch_keys(specs: Sequence[RunSpec]) -> list[tuple[Any, ...]]:
    """``batch_key`` of every run, computed once per distinct plant and controller object
    (the runs of a sweep share them: packing a controller costs a millisecond)."""
    seen: dict[tuple[int, int], tuple[Any, ...]] = {}
    out = []
    for s in specs:
        ident = (id(s.plant), id(s.controller))
        if ident not in seen:
            seen[ident] = batch_key(s)
        out.append(seen[ident])
    return out


class _Once:
    """Values computed once per distinct object for one ``pack_runs`` call (the objects are
    alive for the whole call, so their ``id`` is stable): a sweep's runs share their
    scenario's controller, trajectory, sensor, actuator and timing, and packing those per run
    cost milliseconds (docs/benchmarks.md, "Batch engine on two threads")."""

    def __init__(self) -> None:
        self._values: dict[tuple[Any, ...], Any] = {}

    def __call__(self, key: tuple[Any, ...], make: Any) -> Any:
        if key not in self._values:
            self._values[key] = make()
        return self._values[key]


def _n_steps(duration: float, dt: float) -> int:
    return int(round(duration / dt))


def pack_runs(specs: Sequence[RunSpec]) -> PackedBatch:
    """Stack the packed arrays of runs that share one ``batch_key``.

    Raises
    ------
    ValueError
        If the runs do not share plant and controller kinds, or a seed is out of range.
    """
    if not specs:
        raise ValueError("pack_runs: no runs given")
    keys = batch_keys(specs)
    key = keys[0]
    for j in range(len(specs)):
        if keys[j] != key:
            raise ValueError(f"run {j}: plant/controller kind {keys[j]} differs from the "
                             f"batch's {key}; group runs with batch_key()")
    return _pack(specs, key)


def packed_groups(specs: Sequence[RunSpec]) -> Iterator[tuple[np.ndarray, PackedBatch]]:
    """The runs grouped by ``batch_key`` (in the order each key first appears), each group
    packed as ``pack_runs`` packs it: ``(indices of its runs in specs, packed batch)``, one
    group at a time."""
    groups: dict[tuple, list[int]] = {}
    for i, k in enumerate(batch_keys(specs)):
        groups.setdefault(k, []).append(i)
    for k, idx in groups.items():
        yield np.array(idx, dtype=np.int64), _pack([specs[i] for i in idx], k)


def _pack(specs: Sequence[RunSpec], key: tuple[Any, ...]) -> PackedBatch:
    """``pack_runs`` of runs whose ``batch_key`` is ``key``."""
    from ._saturation import loop_actuator
    from ._simulate import controller_dt_index, fault_schedule
    from ._timing import Timing

    rows: dict[str, list[Any]] = {k: [] for k in _ROW_FIELDS}
    once = _Once()
    for j, s in enumerate(specs):
        check.integer(f"specs[{j}].seed", s.seed, ge=0, le=2**32 - 1)
        dt = float(s.controller.dt)
        n_steps = _n_steps(s.duration, dt)
        traj_p = once(("traj", id(s.trajectory)), s.trajectory.pack)
        rows["plant_p"].append(s.plant.params)
        rows["x0"].append(s.plant.x0)
        rows["ctrl_p"].append(once(("ctrl", id(s.controller)), s.controller.pack))
        rows["traj_p"].append(traj_p)
        rows["sensor"].append(once(("sensor", id(s.sensor)), s.sensor.pack))
        rows["actuator"].append(once(("actuator", id(s.actuator), id(s.plant)),
                                     lambda s=s: loop_actuator(s.actuator, s.plant)))

        def timing_row(s: RunSpec = s, dt: float = dt) -> np.ndarray:
            timing = s.timing if s.timing is not None else Timing()
            timing.check(dt)
            dt_index = controller_dt_index(s.controller) \
                if timing.controller_dt == "measured" else -1
            return timing.pack(dt_index)
        rows["timing"].append(once(("timing", id(s.timing), id(s.controller), dt), timing_row))
        rows["dt"].append(dt)
        rows["n_steps"].append(n_steps)
        rows["faults"].append(once(
            ("faults", id(s.faults), dt, n_steps, id(s.sensor), id(s.actuator)),
            lambda s=s, dt=dt, n_steps=n_steps: fault_schedule(s.faults, dt, n_steps, s.sensor,
                                                               s.actuator)))
        rows["n_sub"].append(int(s.substeps))
        rows["seeds"].append(int(s.seed))
        rows["error_bound"].append(once(
            ("bound", float(s.error_bound), id(s.trajectory), id(s.plant), dt, n_steps),
            lambda s=s, traj_p=traj_p, dt=dt, n_steps=n_steps: divergence_bound(
                float(s.error_bound), traj_p, dt, n_steps, s.plant.x0,
                s.plant.output_indices)))
    ints = {"n_steps", "n_sub", "seeds"}
    arrays = {k: np.ascontiguousarray(np.array(v, dtype=np.int64 if k in ints else float))
              for k, v in rows.items() if k != "faults"}
    arrays["faults"] = pad_schedules(rows["faults"])
    return PackedBatch(key[0], key[3], key[5], **arrays,
                       outputs=specs[0].plant.output_indices, plant_impl=specs[0].plant.impl,
                       controller=specs[0].controller)


@dataclass
class BatchResult:
    """Outcome of a batch, one row per run in the order the runs were given.

    Attributes
    ----------
    metrics_array : ndarray, shape (N, n_metrics(n))
        On-the-fly metrics of each run (layout ``M_*``); ``metrics`` names them.
    final_state : ndarray, shape (N, S_max)
        Plant state at the end of each run (NaN-padded to the longest state).
    log : ndarray or None, shape (N, n_log, n_log_columns(n))
        Decimated time series when asked for (``log_every > 0``), else ``None``.
    log_every : int
        Decimation of ``log``.
    """

    metrics_array: np.ndarray
    final_state: np.ndarray
    log: np.ndarray | None = None
    log_every: int = 0

    def __len__(self) -> int:
        return int(self.metrics_array.shape[0])

    def metrics(self, i: int) -> Metrics:
        """Named metrics of run ``i`` (the same conversion as a single run's)."""
        return metrics_from_array(self.metrics_array[i])

    def metrics_columns(self) -> dict[str, np.ndarray]:
        """Every named metric as an array over the runs (``diverged`` as bool)."""
        rows = [metrics_from_array(m).to_dict() for m in self.metrics_array]
        names = list(Metrics.__dataclass_fields__)
        out = {name: np.array([r[name] for r in rows]) for name in names}
        out["diverged"] = out["diverged"].astype(bool)
        return out


def _check_log_every(log_every: object) -> None:
    check.integer("log_every", log_every, ge=0)


def _run_rows_in_python(batch: PackedBatch, log: np.ndarray, log_every: int,
                        metrics: np.ndarray, final: np.ndarray) -> None:
    """The batch kernel's loop for plants called in Python: the runs one after the other,
    each through the same closed loop as ``rfpt.simulate`` (parallelism: processes or
    Dask workers, one chunk each)."""
    for i in range(len(batch)):
        x = batch.x0[i].copy()
        state = np.zeros(batch.ctrl_state_size)
        run_closed_loop(batch.plant_kind, batch.plant_impl, batch.plant_p[i], x,
                        batch.outputs, batch.ctrl_kind, batch.ctrl_p[i], state,
                        batch.traj_p[i], batch.sensor[i], batch.actuator[i], batch.timing[i],
                        float(batch.dt[i]), int(batch.n_steps[i]), int(batch.n_sub[i]),
                        int(batch.seeds[i]), batch.faults[i], float(batch.error_bound[i]),
                        log[i], log_every, metrics[i], controller=batch.controller)
        final[i] = x


def run_packed(batch: PackedBatch, *, log_every: int = 0, n_log: int | None = None,
               threads: int | None = None) -> BatchResult:
    """Run one packed batch in the compiled engine.

    Parameters
    ----------
    batch : PackedBatch
        From ``pack_runs``.
    log_every : int
        ``0``: summary only; ``k >= 1``: keep every ``k``-th cycle of each run.
    n_log : int, optional
        Rows of the time series (default: enough for the longest run).
    threads : int, optional
        numba threads for this call (default: numba's current setting).
    """
    _check_log_every(log_every)
    n = len(batch)
    width = log_columns(batch.n_joints)
    if log_every:
        longest = int(batch.n_steps.max()) if n else 0
        rows = (longest + log_every - 1) // log_every if n_log is None else int(n_log)
        log = np.full((n, rows, width), np.nan)
    else:
        log = np.zeros((n, 0, width))
    metrics = np.zeros((n, n_metrics(batch.n_joints)))
    final = np.zeros_like(batch.x0)
    old = numba.get_num_threads()
    if threads is not None:
        check.integer("threads", threads, ge=1, le=numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(threads)
    try:
        if n and runs_in_python(batch.plant_kind, batch.controller):
            _run_rows_in_python(batch, log, max(log_every, 1), metrics, final)
        elif n:
            from ..controllers._dispatch import controller_function
            from ..plants._model import model_function
            from ._batch_kernel import batch_closed_loop, run_order

            ref, advance, derivative = plant_arguments(batch.plant_kind, batch.plant_impl,
                                                       batch.n_joints)
            # one parallel iteration per thread, each claiming runs until none is left (the
            # parallel loop's own schedule is static: rfpt.sim._batch_kernel)
            workers = min(numba.get_num_threads(), n)
            batch_closed_loop(workers, run_order(batch.n_steps, batch.n_sub),
                              np.zeros(1, dtype=np.int64), batch.plant_kind, batch.plant_p,
                              ref, batch.x0, batch.outputs, batch.ctrl_kind, batch.ctrl_p,
                              batch.ctrl_state_size, batch.traj_p, batch.sensor,
                              batch.actuator, batch.timing, batch.dt, batch.n_steps,
                              batch.n_sub, batch.seeds, batch.faults, batch.error_bound, log,
                              max(log_every, 1), metrics, final, advance, derivative,
                              model_function(getattr(batch.controller, "model", None)),
                              controller_function(batch.ctrl_kind, batch.ctrl_p))
    finally:
        numba.set_num_threads(old)
    if n and batch.plant_kind in (PLANT_PYTHON, PLANT_COMPILED):
        _locate_nonfinite_rhs(batch, final)
    return BatchResult(metrics, final, log if log_every else None, int(log_every))


def _locate_nonfinite_rhs(batch: PackedBatch, final: np.ndarray) -> None:
    """A run whose state turned non-finite is run again in Python with the user's derivative
    checked (``CheckedRhs``): a derivative that is NaN or inf at a finite state raises the
    ``UserCodeError`` naming the function, the time and the state (a sweep records it as that
    run's error); a plain divergence stays as recorded."""
    for i in np.flatnonzero(~np.isfinite(final).all(axis=1)):
        one = batch.take(np.array([i]))
        impl = batch.plant_impl
        one.plant_kind = PLANT_PYTHON
        one.plant_impl = CheckedRhs(impl.func, impl.form, impl.n_state)
        _run_rows_in_python(one, np.full((1, 1, log_columns(one.n_joints)), np.nan), 1,
                            np.zeros((1, n_metrics(one.n_joints))), np.zeros_like(one.x0))


def simulate_batch(runs: Sequence[Any], *, seeds: Sequence[int] | None = None,
                   log_every: int = 0, threads: int | None = None) -> BatchResult:
    """Run many closed loops (scenarios or ``RunSpec``) in compiled, parallel code.

    Parameters
    ----------
    runs : sequence of Scenario or RunSpec
        The runs; they may differ in any numeric parameter.  Runs of different plant or
        controller kinds are grouped into separate compiled calls.
    seeds : sequence of int, optional
        Noise seed of each run (default: each run's own seed).
    log_every : int
        ``0``: summary only (metrics); ``k >= 1``: keep every ``k``-th cycle.
    threads : int, optional
        numba threads (default: all that numba uses).

    Returns
    -------
    BatchResult
        Rows in the order of ``runs``; run ``i`` equals
        ``simulate(..., seed=seeds[i])`` of the same run.
    """
    _check_log_every(log_every)
    if seeds is not None and len(seeds) != len(runs):
        raise ValueError(f"seeds: expected {len(runs)} seeds (one per run), got {len(seeds)}")
    specs = []
    for i, r in enumerate(runs):
        seed = None if seeds is None else seeds[i]
        if isinstance(r, RunSpec):
            specs.append(r if seed is None else RunSpec(**{**r.__dict__, "seed": int(seed)}))
        else:
            specs.append(run_spec(r, seed))
    n = len(specs)
    s_max = max((len(s.plant.x0) for s in specs), default=0)
    joints = max((s.plant.n_joints for s in specs), default=1)
    metrics = np.full((n, n_metrics(joints)), np.nan)
    final = np.full((n, s_max), np.nan)
    longest = max((_n_steps(s.duration, float(s.controller.dt)) for s in specs), default=0)
    n_log = (longest + log_every - 1) // log_every if log_every else 0
    if log_every:  # the result's time series and one packed group's, at most
        check.fits_in_memory("duration", max(s.duration for s in specs),
                             2.0 * n * n_log * log_columns(joints) * 8,
                             f"the time series of {n} runs of up to {longest} cycles")
    log = np.full((n, n_log, log_columns(joints)), np.nan) if log_every else None
    from ._mujoco_batch import simulate_mujoco

    done = simulate_mujoco(specs, log_every, n_log, threads, metrics, final, log)  # mujoco.batch
    rest = np.array([i for i in range(n) if i not in done], dtype=np.int64)  # MuJoCo's left
    for group, batch in packed_groups([specs[i] for i in rest]):
        idx = rest[group]
        res = run_packed(batch, log_every=log_every, n_log=n_log, threads=threads)
        metrics[idx, :res.metrics_array.shape[1]] = res.metrics_array
        final[idx, :res.final_state.shape[1]] = res.final_state
        if log is not None:
            log[idx, :, :res.log.shape[2]] = res.log
    return BatchResult(metrics, final, log, int(log_every))


def steps_of(batch: PackedBatch) -> int:
    """Total control cycles a batch asks for (for rates: cycles per second)."""
    return int(batch.n_steps.sum())


__all__ = ["BatchResult", "RunSpec", "simulate_batch"]
