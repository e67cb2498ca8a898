"""Running a sweep: chunks of runs through the batch engine, in-process or on Dask workers.

A chunk is a contiguous range of flat run indices.  It is packed here (plain numpy arrays,
grouped by plant/controller kind) and run by ``run_chunk``, the same function in-process
and on a Dask worker; every finished chunk goes to the ``SweepStore``
at once, so an interrupted sweep keeps what it did.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..sim._batch import PackedBatch, packed_groups, run_packed, run_spec
from ..sim._loop import (
    M_RUN_ERROR,
    N_METRICS,
)
from ._spec import Sweep
from ._store import SweepStore


@dataclass
class ChunkTask:
    """Everything a worker needs to run one chunk: packed groups and where their rows go."""

    chunk: int
    n_runs: int
    groups: list[tuple[np.ndarray, PackedBatch]]
    width: int = N_METRICS
    """Entries of each run's metrics row (``Sweep.metrics_width``)."""


@dataclass
class RobotChunkTask:
    """The runs of one chunk of a sweep over a robot stepped in Python (MuJoCo, Pinocchio ABA):
    validated scenarios and their seeds.  MuJoCo runs on the fixed cycle go through MuJoCo's
    batch (``rfpt.sim._mujoco_batch``), the others one by one by ``Scenario.simulate``.  Robots
    with a compiled plant (the closed-form arm, a URDF robot's table, a user's n-joint rhs) go
    through the batch engine like one-axis runs."""

    chunk: int
    runs: list[tuple[Any, int]]
    width: int = N_METRICS
    """Entries of each run's metrics row (``Sweep.metrics_width``)."""
    error_bound: float | None = None
    """``sweep.error_bound`` (``None``: each run's scenario's)."""

    @property
    def n_runs(self) -> int:
        return len(self.runs)


def robot_metrics(run: Any) -> np.ndarray:
    """The sweep's metrics row of a run of any number of joints: the run's own metrics array
    (layout ``M_*``, the first entries the worst joint's accumulators, each metric its own
    worst, as ``SimulationResult.metrics()``; for n joints each joint's after them), the same
    as the batch engine's."""
    return np.array(run.metrics_array, dtype=float)


def stepped_in_python(scenario: Any) -> bool:
    """A scenario whose robot plant is stepped in Python (MuJoCo, Pinocchio ABA with
    ``engine = "pinocchio"``): its runs go one by one through ``Scenario.simulate`` (the batch
    engine takes compiled plants -- the closed-form arm, a URDF robot's rigid-body table --,
    user Python plants and FMUs)."""
    from ..experiments._toml_plants import ROBOT_PLANTS
    from ..plants._user import PLANT_STEPPER

    kind = scenario.source.get("plant", {}).get("kind") if isinstance(scenario.source, dict) \
        else None
    return kind in ROBOT_PLANTS and int(scenario.plant.kind) == PLANT_STEPPER


def pack_chunk(sweep: Sweep, chunk: int) -> ChunkTask | RobotChunkTask:
    """Pack the runs of chunk ``chunk`` of a validated sweep."""
    runs = [sweep.scenario_of(flat) for flat in sweep.chunk_range(chunk)]
    width = sweep.metrics_width
    distinct = {id(sc): sc for sc, _ in runs}.values()  # a chunk's runs share scenarios
    if any(stepped_in_python(sc) for sc in distinct):
        return RobotChunkTask(chunk, runs, width, sweep.error_bound)
    specs = [run_spec(sc, seed, sc.error_bound if sweep.error_bound is None
                      else sweep.error_bound) for sc, seed in runs]
    return ChunkTask(chunk, len(specs), list(packed_groups(specs)), width)


def batch_robot_runs(runs: Sequence[tuple[Any, int]], error_bound: float | None,
                     threads: int | None, metrics: np.ndarray,
                     errors: dict[int, str]) -> set[int]:
    """A robot chunk's runs ``(scenario, seed)`` that are MuJoCo-``batchable``, run as MuJoCo
    batches (``rfpt.sim._mujoco_batch.simulate_mujoco``) into rows of ``metrics``
    (``errors``: the messages of runs that raised in MuJoCo); returns the rows done, the others
    are left to the run-by-run path, where each run reports for itself.

    ``error_bound``: the sweep's (``None``: each run's scenario's); ``threads``: MuJoCo's batch
    threads (``None``: numba's current thread count, as the batch engine)."""
    from ..sim._mujoco_batch import batchable, simulate_mujoco

    rows, specs = [], []
    for row, (scenario, seed) in enumerate(runs):
        if not batchable(scenario):
            continue
        try:
            specs.append(run_spec(scenario, seed, scenario.error_bound if error_bound is None
                                  else error_bound))
        except Exception:  # noqa: BLE001, S112 -- the run-by-run path reports it
            continue
        rows.append(row)
    part = np.full((len(specs), metrics.shape[1]), np.nan)
    final = np.full((len(specs), max((len(s.plant.x0) for s in specs), default=0)), np.nan)
    found: dict[int, str] = {}
    done = simulate_mujoco(specs, 0, 0, threads, part, final, None, found)
    for j in done:
        metrics[rows[j]] = part[j]
    errors.update({rows[j]: msg for j, msg in found.items()})
    return {rows[j] for j in done}


def run_chunk(task: ChunkTask | RobotChunkTask,
              threads: int | None = None) -> tuple[int, np.ndarray]:
    """Run a packed chunk in the compiled batch engine; ``(chunk, metrics N x N_METRICS)``.

    An exception never escapes: a group whose batch call raises is re-run one run at a time,
    and a run that raises on its own gets NaN metrics with ``M_RUN_ERROR = 1``
    (``run_errors`` has the messages), so one bad run costs only itself.  A robot chunk
    (a robot stepped in Python: MuJoCo, Pinocchio) runs its MuJoCo runs in MuJoCo's batch
    and the others ``Scenario.simulate`` run by run.
    """
    metrics = np.full((task.n_runs, task.width), np.nan)
    errors: dict[int, str] = {}
    if isinstance(task, RobotChunkTask):
        done = batch_robot_runs(task.runs, task.error_bound, threads, metrics, errors)
        for row, (scenario, seed) in enumerate(task.runs):
            if row in done:
                continue
            try:
                m = robot_metrics(scenario.simulate(seed=seed, error_bound=task.error_bound)
                                  )[:task.width]
                metrics[row, :m.size] = m
            except Exception as exc:  # noqa: BLE001 -- a failed run is data, not a crash
                metrics[row, M_RUN_ERROR] = 1.0
                errors[row] = _one_line(exc)
        _LAST_ERRORS[task.chunk] = errors
        return task.chunk, metrics
    for idx, batch in task.groups:
        try:
            m = run_packed(batch, threads=threads).metrics_array[:, :task.width]
            metrics[idx, :m.shape[1]] = m
            continue
        except Exception:  # noqa: BLE001 -- recorded per run below
            pass
        for j, row in enumerate(idx):
            try:
                m = run_packed(batch.take(np.array([j])),
                               threads=threads).metrics_array[0, :task.width]
                metrics[row, :m.size] = m
            except Exception as exc:  # noqa: BLE001 -- a failed run is data, not a crash
                metrics[row] = np.nan
                metrics[row, M_RUN_ERROR] = 1.0
                errors[int(row)] = _one_line(exc)
    _LAST_ERRORS[task.chunk] = errors
    return task.chunk, metrics


_LAST_ERRORS: dict[int, dict[int, str]] = {}
"""Messages of the failed runs of the chunks this process ran (chunk -> row -> message)."""


def run_errors(chunk: int) -> dict[int, str]:
    """Messages of the runs of ``chunk`` that raised (row within the chunk -> message)."""
    return _LAST_ERRORS.pop(chunk, {})


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:500]


def execute(sweep: Sweep, store: SweepStore, *, chunks: Iterable[int],
            submit: Callable[[list[int]], Iterable[tuple[int, np.ndarray]]],
            progress: Any = None) -> int:
    """Hand ``chunks`` to ``submit`` (which yields finished chunks) and store each one.

    ``progress`` (a bar of ``rfpt._progress``) is advanced by the runs of every stored
    chunk.  Returns the number of chunks stored.
    """
    todo = list(chunks)
    stored = 0
    for item in submit(todo):
        chunk, metrics = item[0], item[1]
        if metrics is None:  # the whole chunk failed (e.g. a lost worker): stays pending
            store.record_failed_chunk(chunk, item[2] if len(item) > 2 else "unknown error")
            continue
        errors = item[2] if len(item) > 2 else run_errors(chunk)
        store.write_chunk(chunk, metrics, errors)
        stored += 1
        if progress is not None:
            progress.update(metrics.shape[0])
    return stored


def in_process(sweep: Sweep, threads: int | None = None) -> Callable[[list[int]], Any]:
    """A ``submit`` that runs chunks one after the other in this process, on all cores."""
    def submit(todo: list[int]):
        for c in todo:
            try:
                task = pack_chunk(sweep, c)
            except Exception as exc:  # noqa: BLE001 -- recorded, the sweep goes on
                yield c, None, _one_line(exc)
                continue
            chunk, metrics = run_chunk(task, threads=threads)
            yield chunk, metrics, run_errors(chunk)
    return submit
