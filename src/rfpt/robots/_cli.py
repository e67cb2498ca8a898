"""Command-line entry point of the robots package: ``rfpt reproduce arm`` (registered as a case
of ``rfpt reproduce``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._cli_common import finished

__all__ = ["cmd_reproduce_arm", "register"]


def cmd_reproduce_arm(args: argparse.Namespace) -> int:
    """``rfpt reproduce arm --out DIR``."""
    from .._validate import number
    from .reproduce_arm import reproduce_arm

    duration = 10.0 if getattr(args, "duration", None) is None else args.duration
    number("--duration", duration, gt=0.0, unit="s")
    doc = reproduce_arm(Path(args.out), n_seeds=args.seeds, duration=duration)
    return finished(f"reproduce arm: {len(doc['cases'])} runs + {len(doc['encoder_cases'])} "
                    f"encoder runs in {doc['seconds']:.1f} s", f"{args.out}/metrics.json",
                    "report.md", "figures")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``arm`` to the cases of ``rfpt reproduce`` (called before ``reproduce`` is built)."""
    from ..experiments._commands import register_reproduction

    register_reproduction("arm", cmd_reproduce_arm, "arm (the benchmark arm, docs/robots.md)")
