"""CLI sub-command ``rfpt faults``."""

from __future__ import annotations

import argparse

from .._cli_common import add_command, finished


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``faults`` to the ``rfpt`` command line."""
    p = add_command(sub, "faults", cmd_faults,
                    "run a scenario under injected faults, write a report", scenario=True,
                    out=True, threads=True)
    p.add_argument("--start", type=float, default=3.0, help="fault start [s] (default 3)")
    p.add_argument("--duration", type=float, default=6.0,
                   help="simulated time per run [s] (default 6)")
    p.add_argument("--seed", type=int, default=None, help="noise seed (default: scenario's)")
    p.add_argument("--variants", nargs="+", default=None, metavar="VARIANT",
                   help="RFPT variants (default: all three; the scenario's own variant when "
                        "it carries guards, which are calibrated per variant)")
    p.add_argument("--kinds", nargs="+", default=None, metavar="KIND",
                   help="fault kinds (default: all)")
    p.add_argument("--actuator-limit", type=float, default=None, metavar="U",
                   help="symmetric actuator limits [-U, U] for a scenario without limits")
    p.add_argument("--joints", nargs="+", type=int, default=None, metavar="J",
                   help="a robot's joints the faults act on, one at a time (default: all)")


def cmd_faults(args: argparse.Namespace) -> int:
    """Run an RFPT scenario under each fault kind (sensor dropout, stuck, spikes, encoder
    counts, NaN, actuator stuck and saturated, overruns) at a few severities, for each RFPT
    variant; write DIR/faults.json, DIR/report.md and figures."""
    from .._output import check_out
    from ..experiments import load_scenario
    from ._report import write_fault_report
    from ._table import VARIANTS, fault_table

    sc = load_scenario(args.scenario)
    check_out(args.out)
    guarded = getattr(getattr(sc.controller, "guards", None), "active", False)
    default = (sc.controller.variant,) if guarded else VARIANTS
    rows, notes = fault_table(sc, variants=args.variants or default, start=args.start,
                              duration=args.duration, kinds=args.kinds, seed=args.seed,
                              actuator_limit=args.actuator_limit, threads=args.threads,
                              joints=args.joints)
    out = write_fault_report(rows, notes, args.out, title=sc.name,
                             meta={"scenario": sc.name, "start": args.start,
                                   "duration": args.duration, "seed": args.seed,
                                   "actuator_limit": args.actuator_limit,
                                   "n_joints": sc.n_joints, "joints": args.joints})
    n_flag = sum(r["fault_flagged"] for r in rows)
    n_rec = sum(r["recovered"] for r in rows)
    return finished(f"{sc.name}: {len(rows)} fault runs, {n_flag} flagged, {n_rec} recovered",
                    out / "faults.json", out / "report.md")
