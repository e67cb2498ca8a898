"""CLI sub-commands ``rfpt run`` and ``rfpt reproduce``."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``reproduce`` to the ``rfpt`` command line."""
    from . import _commands

    p = sub.add_parser("run", help="run one scenario file and write its time series and figures")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=["csv", "nc"], default="nc", help="time-series format")
    p.set_defaults(func=_commands.cmd_run)

    r = sub.add_parser("reproduce", help="reproduce a result of the paper")
    r.add_argument("case", choices=list(_commands.REPRODUCTIONS),
                   help="which result: " + ", ".join(h for _, h in
                                                      _commands.REPRODUCTIONS.values()))
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--seeds", type=int, default=5,
                   help="seeds per case where randomness enters (noise, timing effects)")
    r.add_argument("--duration", type=float, default=None,
                   help="motor and arm only: simulated time per run [s] (default: 20 s motor, "
                        "10 s arm)")
    r.set_defaults(func=_commands.cmd_reproduce)
