"""Running a sweep end to end: validate, run pending chunks, store, assemble the Dataset."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import IO, Any

from .. import _progress
from .. import _validate as check
from .._output import check_out
from ._runner import execute, in_process
from ._spec import Sweep, load_sweep
from ._store import SweepStore


def run_sweep(sweep: Sweep | str | Path, out: str | Path, *, resume: bool = False,
              scheduler: str | None = None, workers: int | None = None,
              threads: int | None = None, max_chunks: int | None = None,
              progress: bool | IO[str] = True, report: bool = True) -> Any:
    """Run a sweep into folder ``out`` and return its ``xarray.Dataset``.

    Parameters
    ----------
    sweep : Sweep or path
        A validated sweep, or a sweep TOML file (validated here, before any run).
    out : path
        Output folder: chunk files, ``sweep.nc``, summary and plot.
    resume : bool
        Continue an interrupted sweep in ``out`` (only the chunks not stored yet run).
    scheduler : str, optional
        Address of a Dask scheduler: chunks run there as tasks.
    workers : int, optional
        Start a loopback ``LocalCluster`` with this many single-threaded worker processes.
    threads : int, optional
        numba threads in-process (default: all); Dask workers use one each.
    max_chunks : int, optional
        Stop after this many chunks (the rest with ``resume=True``); the partial Dataset
        is written all the same.
    progress : bool or stream
        A progress bar (runs done/total, rate, ETA; ``rfpt._progress``) on standard error,
        or on the given stream, when that is a terminal and rfpt is not quiet
        (``rfpt._progress.set_quiet``, the CLI's ``--quiet``); ``False``: none.
    report : bool
        Also write the summary (CSV, markdown) and the plot.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    if scheduler is not None and workers is not None:
        raise ValueError("give --scheduler or --workers, not both")
    if max_chunks is not None:
        check.integer("--max-chunks", max_chunks, ge=0)
    check_out(out, replace=False)  # the store is added to (and resumed) in place
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler is not None:  # reached before anything is written (fails fast)
            from ._dask import dask_client

            client = stack.enter_context(dask_client(scheduler, None))
        return _run(sweep, out, stack, client, resume=resume, workers=workers,
                    threads=threads, max_chunks=max_chunks, progress=progress, report=report)


def _run(sweep: Sweep, out: str | Path, stack: contextlib.ExitStack, client: Any, *,
         resume: bool, workers: int | None, threads: int | None, max_chunks: int | None,
         progress: Any, report: bool) -> Any:
    store = SweepStore(out, sweep, resume=resume)
    pending = store.pending_chunks()
    if max_chunks is not None:
        pending = pending[:max_chunks]
    done_runs = sweep.size - sum(len(sweep.chunk_range(c)) for c in store.pending_chunks())
    stream = progress if not isinstance(progress, bool) else None
    if pending:
        with _progress.progress(sweep.size, f"sweep {sweep.name}", unit="run", file=stream,
                                initial=done_runs,
                                quiet=True if progress is False else None) as bar:
            if client is None and workers is None:
                execute(sweep, store, chunks=pending, submit=in_process(sweep, threads),
                        progress=bar)
            else:
                from ._dask import dask_client, on_client

                if client is None:
                    client = stack.enter_context(dask_client(None, workers))
                execute(sweep, store, chunks=pending, submit=on_client(sweep, client),
                        progress=bar)
    ds = store.write_dataset()
    if report:
        from ._report import write_report

        write_report(ds, sweep, Path(out))
    return ds
