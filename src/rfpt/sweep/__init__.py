"""Parameter sweeps and Monte Carlo studies: TOML description, batch runs, NetCDF results.

>>> from rfpt.sweep import load_sweep, run_sweep          # doctest: +SKIP
>>> ds = run_sweep(load_sweep("examples/tau_noise_sweep.toml"), "out/")  # doctest: +SKIP
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._api import run_sweep
    from ._runner import ChunkTask, pack_chunk, run_chunk
    from ._spec import Axis, Sweep, SweepError, load_sweep, sweep_from_dict
    from ._store import METRIC_DOCS, SweepStore, build_dataset, netcdf_engine

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "Axis",
    "ChunkTask",
    "METRIC_DOCS",
    "Sweep",
    "SweepError",
    "SweepStore",
    "build_dataset",
    "load_sweep",
    "netcdf_engine",
    "pack_chunk",
    "run_chunk",
    "run_sweep",
    "sweep_from_dict",
]
