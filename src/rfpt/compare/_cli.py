"""CLI sub-command ``rfpt compare``."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._cli_common import EXIT_OK, OUT_HELP, add_command


def _cmd(args: argparse.Namespace) -> int:
    """Tune every controller of the roster on the same plant, trajectories and noise seeds,
    compare them (optionally under Monte Carlo draws of the plant) and write the comparison
    (docs/comparison.md)."""
    from ._compare import run_comparison

    if args.monte_carlo < 0:
        raise ValueError(f"--monte-carlo must be >= 0, got {args.monte_carlo}")
    if args.budget is not None and args.budget < 1:
        raise ValueError(f"--budget must be >= 1, got {args.budget}")
    run_comparison(args.plant, Path(args.out), quick=args.quick, budget=args.budget,
                   monte_carlo_runs=args.monte_carlo, mc_seed=args.seed,
                   converged_below=args.converged_below,
                   controllers=None if args.controllers is None else
                   [c.strip() for c in args.controllers.split(",") if c.strip()])
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``compare`` to the ``rfpt`` command line."""
    p = add_command(sub, "compare", _cmd, "tune and compare RFPT against PID, CTC, ADRC and "
                    "SMC on the same plant, trajectories and noise seeds")
    p.add_argument("--plant", default="vdp",
                   help="vdp, motor, a shipped scenario's name or an RFPT scenario file "
                        "(.toml) whose plant to use (a robot: the n-joint roster)")
    p.add_argument("--out", required=True, help=OUT_HELP)
    p.add_argument("--quick", action="store_true",
                   help="one seed, short runs, small tuning budget (smoke test)")
    p.add_argument("--budget", type=int, default=None,
                   help="tuning budget: cost evaluations per controller (default 40)")
    p.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                   help="also run N robustness draws (plant parameters within +-50 %%)")
    p.add_argument("--seed", type=int, default=12345, help="seed of the Monte Carlo draws")
    p.add_argument("--converged-below", type=float, default=None,
                   help="steady-state max error counted as converged (default 5 %% of the "
                        "trajectory amplitude)")
    p.add_argument("--controllers", default=None, metavar="NAMES",
                   help="comma-separated subset of the roster (default: every controller)")
