"""Storage of a sweep: finished chunks on disk (atomically), the assembled xarray Dataset.

Layout of the output folder::

    DIR/sweep.json                the sweep (resolved axes, base scenario) and its fingerprint
    DIR/chunks/chunk_000012.npy   metrics of the runs of chunk 12 (N x N_METRICS), written to
                                  a temporary file then renamed: a chunk file is whole or absent
    DIR/sweep.nc                  the Dataset (NetCDF), rewritten (atomically) at the end

``--resume`` reads ``sweep.json``, checks that the sweep is the same (fingerprint), and runs
only the chunks whose file is missing.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..sim._loop import (
    M_DIVERGED_AT,
    M_FIRST_FAULT_AT,
    M_N_FAULTS,
    M_STEPS,
    N_METRICS,
)
from ..sim._result import Metrics, metrics_from_array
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
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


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

    def write_chunk(self, c: int, metrics: np.ndarray) -> None:
        """Store the metrics of chunk ``c`` (atomically)."""
        expected = (len(self.sweep.chunk_range(c)), N_METRICS)
        if metrics.shape != expected:
            raise ValueError(f"chunk {c}: metrics of shape {metrics.shape}, expected {expected}")

        def write(p: Path) -> None:
            with open(p, "wb") as f:
                np.save(f, metrics)
        _atomic_write(self.chunk_path(c), write)

    def metrics_array(self) -> tuple[np.ndarray, np.ndarray]:
        """``(metrics size x N_METRICS, done mask size)``: NaN rows for chunks not run yet."""
        size = self.sweep.size
        m = np.full((size, N_METRICS), np.nan)
        done = np.zeros(size, dtype=bool)
        for c in self.done_chunks():
            r = self.sweep.chunk_range(c)
            m[r.start:r.stop] = np.load(self.chunk_path(c))
            done[r.start:r.stop] = True
        return m, done

    def dataset(self):
        """The sweep as an ``xarray.Dataset`` (runs not done yet: NaN, ``run_done`` false)."""
        m, done = self.metrics_array()
        return build_dataset(self.sweep, m, done)

    def write_dataset(self, name: str = "sweep.nc"):
        """Assemble and write the Dataset to ``DIR/name`` (atomically); returns it."""
        ds = self.dataset()
        engine = netcdf_engine()
        _atomic_write(self.out / name, lambda p: ds.to_netcdf(p, engine=engine))
        return ds


def _named_metrics(m: np.ndarray, done: np.ndarray) -> dict[str, np.ndarray]:
    names = list(Metrics.__dataclass_fields__)
    cols = {n: np.full(m.shape[0], np.nan) for n in names}
    for i in np.flatnonzero(done):
        d = metrics_from_array(m[i]).to_dict()
        for n in names:
            cols[n][i] = float(d[n])
    cols["diverged_at"] = m[:, M_DIVERGED_AT]
    cols["n_faults"] = m[:, M_N_FAULTS]
    cols["first_fault_at"] = m[:, M_FIRST_FAULT_AT]
    cols["steps"] = m[:, M_STEPS]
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
    data["run_done"] = (dims, done.reshape(shape).astype(np.int8),
                        {"description": "1: the run is in the dataset; 0: not run yet"})
    coords: dict[str, Any] = {}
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
        "complete": int(bool(done.all())),
    })
    return ds
