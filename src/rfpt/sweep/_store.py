"""Storage of a sweep: finished chunks on disk (atomically), the assembled xarray Dataset.

Layout of the output folder::

    DIR/sweep.json                the sweep (resolved axes, base scenario) and its fingerprint
    DIR/chunks/chunk_000012.npy   metrics of the runs of chunk 12 (N x N_METRICS), written to
                                  a temporary file then renamed: a chunk file is whole or absent
    DIR/chunks/errors_000012.json messages of the runs of chunk 12 that raised (only if any;
                                  written, atomically, before the chunk file)
    DIR/failed_chunks.json        chunks whose task failed as a whole (left pending: --resume
                                  runs them again)
    DIR/sweep.nc                  the Dataset (NetCDF), rewritten (atomically) at the end

``--resume`` reads ``sweep.json``, checks that the sweep is the same (fingerprint), and runs
only the chunks whose file is missing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._output import atomic_path
from ..controllers import FAULT_REASONS
from ..sim._loop import (
    M_DIVERGED_AT,
    M_FIRST_FAULT_AT,
    M_FIRST_FAULT_CODE,
    M_MISSED_CYCLES,
    M_N_FAULTS,
    M_RUN_ERROR,
    M_STEPS,
    N_JOINT_METRICS,
    N_METRICS,
)
from ..sim._result import Metrics, joint_metrics_array, metrics_from_array
from ._spec import Sweep, SweepError

METRIC_DOCS = {
    "max_error": ("max |e| over the run, e = q_N - q (true position)", "plant position unit"),
    "steady_state_max_error": ("max |e| over the second half of the run", "plant position unit"),
    "rms_error": ("root mean square of e over the run", "plant position unit"),
    "control_effort": ("root mean square of the applied input", "input unit"),
    "control_total_variation": ("sum |u_k - u_(k-1)| of the applied input", "input unit"),
    "diverged": ("1: the run diverged (error bound exceeded or non-finite state)", "1"),
    "diverged_at": ("time of divergence (-1: none)", "s"),
    "n_faults": ("control cycles with a controller fault", "1"),
    "first_fault_at": ("time of the first fault (-1: none)", "s"),
    "first_fault_code": ("fault code of the first fault (0: none; names in the attribute "
                         "fault_reasons)", "1"),
    "missed_cycles": ("control cycles missed (overruns)", "1"),
    "run_error": ("1: the run raised an exception (metrics NaN; message in the attribute "
                  "run_errors)", "1"),
    "steps": ("control cycles run", "1"),
}
"""Metric variables of a sweep Dataset: description and unit."""


def netcdf_engine() -> str:
    """``h5netcdf`` when its h5py backend imports, else ``netcdf4``."""
    try:
        import h5py  # noqa: F401

        return "h5netcdf"
    except ImportError:
        return "netcdf4"


def _atomic_write(path: Path, write) -> None:
    with atomic_path(path) as tmp:  # never a truncated file (rfpt._output)
        write(tmp)


class SweepStore:
    """The output folder of a sweep.

    Parameters
    ----------
    out : path
        Output folder (created).
    sweep : Sweep
        The validated sweep.
    resume : bool
        Continue the sweep already in ``out`` (same fingerprint required); without it, a folder
        that already holds a sweep is refused.
    """

    def __init__(self, out: str | Path, sweep: Sweep, resume: bool = False) -> None:
        self.out = Path(out)
        self.sweep = sweep
        self.chunk_dir = self.out / "chunks"
        manifest = self.out / "sweep.json"
        fp = sweep.fingerprint()
        if manifest.exists():
            old = json.loads(manifest.read_text())
            if not resume:
                raise SweepError(f"--out {str(out)!r}: already holds a sweep "
                                 f"({old.get('name')!r}); use --resume or another folder")
            if old.get("fingerprint") != fp:
                raise SweepError(f"--resume: {str(out)!r} holds a different sweep "
                                 f"({old.get('name')!r}, fingerprint "
                                 f"{str(old.get('fingerprint'))[:12]}, this one {fp[:12]})")
        self.chunk_dir.mkdir(parents=True, exist_ok=True)
        if not manifest.exists():
            doc = {"name": sweep.name, "fingerprint": fp, "dims": list(sweep.dims),
                   "shape": list(sweep.shape), "chunk_size": sweep.chunk_size,
                   "n_chunks": sweep.n_chunks, "sweep": sweep.source, "base": sweep.base}
            _atomic_write(manifest, lambda p: p.write_text(json.dumps(doc, indent=1,
                                                                      default=str)))

    def chunk_path(self, c: int) -> Path:
        return self.chunk_dir / f"chunk_{c:06d}.npy"

    def done_chunks(self) -> set[int]:
        """Chunks whose file is complete (only whole files exist, by the atomic rename)."""
        out = set()
        for p in self.chunk_dir.glob("chunk_*.npy"):
            try:
                out.add(int(p.stem.split("_")[1]))
            except ValueError:
                continue
        return {c for c in out if c < self.sweep.n_chunks}

    def pending_chunks(self) -> list[int]:
        done = self.done_chunks()
        return [c for c in range(self.sweep.n_chunks) if c not in done]

    def errors_path(self, c: int) -> Path:
        return self.chunk_dir / f"errors_{c:06d}.json"

    def write_chunk(self, c: int, metrics: np.ndarray,
                    errors: dict[int, str] | None = None) -> None:
        """Store the metrics of chunk ``c`` (atomically), and the messages of failed runs."""
        expected = (len(self.sweep.chunk_range(c)), self.sweep.metrics_width)
        if metrics.shape != expected:
            raise ValueError(f"chunk {c}: metrics of shape {metrics.shape}, expected {expected}")
        if errors:
            doc = {str(int(k)): str(v) for k, v in errors.items()}
            _atomic_write(self.errors_path(c), lambda p: p.write_text(json.dumps(doc)))

        def write(p: Path) -> None:
            with open(p, "wb") as f:
                np.save(f, metrics)
        _atomic_write(self.chunk_path(c), write)

    def record_failed_chunk(self, c: int, message: str) -> None:
        """Note a chunk whose task failed as a whole; it stays pending (``--resume``)."""
        path = self.out / "failed_chunks.json"
        doc = json.loads(path.read_text()) if path.exists() else {}
        doc[str(int(c))] = str(message)
        _atomic_write(path, lambda p: p.write_text(json.dumps(doc, indent=1)))

    def failed_chunks(self) -> dict[int, str]:
        """Chunks whose task failed as a whole and have not been stored since."""
        path = self.out / "failed_chunks.json"
        if not path.exists():
            return {}
        done = self.done_chunks()
        return {int(k): v for k, v in json.loads(path.read_text()).items()
                if int(k) not in done}

    def run_errors(self) -> dict[int, str]:
        """Messages of the runs that raised, by flat run index."""
        out: dict[int, str] = {}
        for c in self.done_chunks():
            p = self.errors_path(c)
            if p.exists():
                start = self.sweep.chunk_range(c).start
                out.update({start + int(k): v for k, v in json.loads(p.read_text()).items()})
        return out

    def metrics_array(self) -> tuple[np.ndarray, np.ndarray]:
        """``(metrics size x Sweep.metrics_width, done mask size)``: NaN rows for chunks not
        run yet."""
        size = self.sweep.size
        m = np.full((size, self.sweep.metrics_width), np.nan)
        done = np.zeros(size, dtype=bool)
        for c in self.done_chunks():
            r = self.sweep.chunk_range(c)
            rows = np.load(self.chunk_path(c))
            m[r.start:r.stop, :rows.shape[1]] = rows[:, :m.shape[1]]
            done[r.start:r.stop] = True
        return m, done

    def dataset(self):
        """The sweep as an ``xarray.Dataset`` (runs not done yet: NaN, ``run_done`` false)."""
        m, done = self.metrics_array()
        ds = build_dataset(self.sweep, m, done)
        ds.attrs["run_errors"] = json.dumps({str(k): v for k, v in self.run_errors().items()})
        ds.attrs["failed_chunks"] = json.dumps({str(k): v for k, v in
                                                self.failed_chunks().items()})
        return ds

    def write_dataset(self, name: str = "sweep.nc"):
        """Assemble and write the Dataset to ``DIR/name`` (atomically); returns it."""
        ds = self.dataset()
        engine = netcdf_engine()
        _atomic_write(self.out / name, lambda p: ds.to_netcdf(p, engine=engine))
        return ds


def _named_metrics(m: np.ndarray, done: np.ndarray) -> dict[str, np.ndarray]:
    names = list(Metrics.__dataclass_fields__)
    cols = {n: np.full(m.shape[0], np.nan) for n in names}
    ok = done & ~(m[:, M_RUN_ERROR] == 1.0)
    for i in np.flatnonzero(ok):
        d = metrics_from_array(m[i]).to_dict()
        for n in names:
            cols[n][i] = float(d[n])
    cols["diverged_at"] = m[:, M_DIVERGED_AT]
    cols["n_faults"] = m[:, M_N_FAULTS]
    cols["first_fault_at"] = m[:, M_FIRST_FAULT_AT]
    cols["first_fault_code"] = m[:, M_FIRST_FAULT_CODE]
    cols["missed_cycles"] = m[:, M_MISSED_CYCLES]
    cols["run_error"] = np.where(done, np.nan_to_num(m[:, M_RUN_ERROR]), np.nan)
    cols["steps"] = m[:, M_STEPS]
    return cols


JOINT_METRICS = ("max_error", "steady_state_max_error", "rms_error", "control_effort",
                 "control_total_variation")
"""Metrics a robot sweep also keeps per joint (variables ``joint_<name>``, dimension
``joint``)."""


def _joint_metrics(m: np.ndarray, done: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """Each joint's metrics of every run, ``(runs, n)`` per name (NaN: not run, or raised)."""
    cols = {name: np.full((m.shape[0], n), np.nan) for name in JOINT_METRICS} if n else {}
    if not n:
        return cols
    ok = done & ~(m[:, M_RUN_ERROR] == 1.0)
    for i in np.flatnonzero(ok):
        for j in range(n):
            d = metrics_from_array(joint_metrics_array(m[i], j)).to_dict()
            for name in JOINT_METRICS:
                cols[name][i, j] = float(d[name])
    return cols


def _coord(values: tuple[Any, ...]) -> np.ndarray:
    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int8)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float)
    return np.array([str(v) for v in values], dtype=object)


def build_dataset(sweep: Sweep, metrics: np.ndarray, done: np.ndarray):
    """Dataset with one dimension per grid axis (and ``sample``), metrics as variables."""
    import xarray as xr

    shape = sweep.shape
    dims = sweep.dims
    cols = _named_metrics(metrics, done)
    data = {}
    for name, arr in cols.items():
        desc, unit = METRIC_DOCS[name]
        data[name] = (dims, arr.reshape(shape), {"description": desc, "units": unit})
    n_joints = (metrics.shape[1] - N_METRICS) // N_JOINT_METRICS
    for name, arr in _joint_metrics(metrics, done, n_joints).items():
        desc, unit = METRIC_DOCS[name]
        data[f"joint_{name}"] = ((*dims, "joint"), arr.reshape((*shape, n_joints)),
                                 {"description": f"{desc}, per joint", "units": unit})
    data["run_done"] = (dims, done.reshape(shape).astype(np.int8),
                        {"description": "1: the run is in the dataset; 0: not run yet"})
    coords: dict[str, Any] = {}
    if n_joints:
        coords["joint"] = ("joint", np.arange(n_joints), {"description": "joint index"})
    for a in sweep.grid_axes:
        coords[a.name] = (a.name, _coord(a.values), {"description": f"axis {a.name}"})
    if sweep.mode == "monte_carlo":
        coords["sample"] = ("sample", np.arange(sweep.samples))
        for a in sweep.sample_axes:
            coords[a.name] = ("sample", _coord(a.values), {"description": f"random axis {a.name}"})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({
        "title": f"rfpt sweep {sweep.name}",
        "sweep_name": sweep.name,
        "sweep_mode": sweep.mode,
        "sweep_fingerprint": sweep.fingerprint(),
        "sweep_json": json.dumps(sweep.source, default=str),
        "scenario_json": json.dumps(sweep.base, default=str),
        "runs": int(sweep.size),
        "runs_done": int(done.sum()),
        "fault_reasons": json.dumps({str(k): v for k, v in FAULT_REASONS.items()}),
        "complete": int(bool(done.all())),
    })
    return ds
