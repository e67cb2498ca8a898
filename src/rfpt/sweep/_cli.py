"""CLI sub-command ``rfpt sweep``."""

from __future__ import annotations

import argparse

from .._cli_common import add_command, finished


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to the ``rfpt`` command line."""
    p = add_command(sub, "sweep", cmd_sweep, "run a parameter sweep / Monte Carlo study to "
                    "NetCDF", out=True)
    p.add_argument("sweep", help="sweep TOML file (base scenario + [axes])")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep in --out (runs only missing chunks)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="Dask scheduler address (tcp://host:port): chunks run there")
    where.add_argument("--workers", type=int, metavar="N",
                       help="start a loopback Dask LocalCluster with N worker processes")
    p.add_argument("--threads", type=int, default=None,
                   help="numba threads in-process (default: all cores)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="runs per chunk (overrides sweep.chunk_size)")
    p.add_argument("--max-chunks", type=int, default=None,
                   help="stop after N chunks (continue later with --resume)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar on stderr (as --quiet)")
    p.add_argument("--no-report", action="store_true", help="no summary table / plot")


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run every point of a sweep file (grid or Monte Carlo) in the compiled batch engine;
    write DIR/sweep.nc, a summary (CSV, markdown) and a plot."""
    from pathlib import Path

    from ._api import run_sweep
    from ._spec import SweepError, load_sweep

    sweep = load_sweep(args.sweep, validate=False)
    if args.chunk_size is not None:
        if args.chunk_size < 1:
            raise SweepError(f"--chunk-size must be >= 1, got {args.chunk_size}")
        sweep.chunk_size = args.chunk_size
    sweep.validate()
    ds = run_sweep(sweep, args.out, resume=args.resume, scheduler=args.scheduler,
                   workers=args.workers, threads=args.threads, max_chunks=args.max_chunks,
                   progress=not args.no_progress,  # a bar unless --quiet or stderr no tty
                   report=not args.no_report)
    out = Path(args.out)
    state = "complete" if ds.attrs["complete"] else \
        f"partial ({ds.attrs['runs_done']}/{ds.attrs['runs']} runs; continue with --resume)"
    import json

    errors = json.loads(ds.attrs.get("run_errors", "{}"))
    failed = json.loads(ds.attrs.get("failed_chunks", "{}"))
    extra = (f"; {len(errors)} runs raised (run_error = 1)" if errors else "") + \
        (f"; {len(failed)} chunks failed (rerun with --resume)" if failed else "")
    dims = ", ".join(f"{d}={n}" for d, n in ds.sizes.items())
    return finished(f"{sweep.name}: {state}", f"{out / 'sweep.nc'} (dims: {dims}){extra}")
