"""CLI sub-command ``rfpt tune``."""

from __future__ import annotations

import argparse

from .._cli_common import EXIT_OK, add_command


def _cmd(args: argparse.Namespace) -> int:
    """Tune the scenario's RFPT gains with optuna (one or more objectives, optionally robust
    over Monte Carlo draws); the study lives in a database and resumes (docs/tuning.md)."""
    from ._space import parse_range
    from ._tune import tune_scenario

    ranges = {}
    for text in args.range or []:
        name, low, high = parse_range(text)
        ranges[name] = (low, high)
    tune_scenario(args.scenario, args.out, trials=args.trials,
                  storage=None if args.storage == "memory" else args.storage,
                  objectives=args.objective, robust=args.robust, spread=args.spread,
                  workers=args.workers, seed=args.seed, study_name=args.study_name,
                  sampler=args.sampler, ranges=ranges)
    return EXIT_OK


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``tune`` to the ``rfpt`` command line."""
    p = add_command(sub, "tune", _cmd, "tune an RFPT scenario (Lambda, Kc*Ac, tau, tau_acc) "
                    "with optuna in a resumable study database; writes tune.json, the tuned "
                    "scenario, figures", scenario=True, out=True)
    p.add_argument("--trials", type=int, default=60,
                   help="trials to add in this invocation (default 60)")
    p.add_argument("--storage", default="default",
                   help="optuna storage URL (default sqlite:///OUT/study.db; 'memory': none); "
                        "the same storage and study name resume the study")
    p.add_argument("--objective", default="ss_max_error,control_total_variation",
                   help="comma-separated objectives: ss_max_error, control_total_variation, "
                        "rms_error, max_error, control_effort (two or more: Pareto front)")
    p.add_argument("--robust", type=int, default=0, metavar="N",
                   help="evaluate each trial on N Monte Carlo draws of model mismatch and "
                        "noise (default 0: the nominal plant, three noise seeds)")
    p.add_argument("--spread", type=float, default=0.3,
                   help="relative half-width of the mismatch draws (default 0.3)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes adding trials to the study at once (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampler and the draws")
    p.add_argument("--study-name", default=None, help="default: the scenario's name")
    p.add_argument("--sampler", default="tpe", help="tpe (default) or nsga2")
    p.add_argument("--range", action="append", metavar="NAME=LOW:HIGH",
                   help="search range of lambda, kc_ac, tau or tau_acc (repeatable)")
