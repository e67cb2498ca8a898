"""CLI sub-commands ``rfpt log inspect LOG`` and ``rfpt replay LOG --scenario S --out DIR``."""

from __future__ import annotations

import argparse
import json

from .._cli_common import EXIT_OK, add_command, finished


def add_mapping_options(p: argparse.ArgumentParser) -> None:
    """The ``[log]`` mapping as options (docs/logs.md); ``--map FILE`` reads the table."""
    g = p.add_argument_group("which fields are what (the [log] table, docs/logs.md)")
    g.add_argument("--map", metavar="FILE", help="a TOML file with a [log] table; the options "
                   "below override its entries")
    g.add_argument("--topic", help="default topic of the fields")
    for role, what in (("q", "the measured position"), ("u", "the command sent"),
                       ("reference", "the reference q_N"),
                       ("reference-velocity", "its velocity"),
                       ("reference-acceleration", "its acceleration")):
        g.add_argument(f"--{role}", metavar="FIELD", help=f"{what}: [TOPIC:]PATH[INDEX]; "
                       "comma-separated for one field per joint")
    g.add_argument("--stamps", metavar="FIELD", help="the sample instants: a field of the q "
                   "topic, or 'log' (receive time)")
    g.add_argument("--time-unit", choices=["s", "ms", "us", "ns"], help="unit of the stamps")
    g.add_argument("--joints", help="comma-separated joint names (labels) or indices")
    g.add_argument("--format", help="the log's format (default: by its name)")


def mapping_from_args(args: argparse.Namespace):
    """The ``rfpt.logs.LogMapping`` of ``--map`` and the options."""
    from ._mapping import ROLES, load_mapping, mapping_from_dict

    table: dict = {}
    if args.map:
        import dataclasses

        m = load_mapping(args.map)
        table = {k: (list(v) if isinstance(v, tuple) else v)
                 for k, v in dataclasses.asdict(m).items() if v is not None}
    for role in ROLES:
        v = getattr(args, role)
        if v is not None:
            parts = [x.strip() for x in v.split(",")]
            table[role] = parts[0] if len(parts) == 1 else parts
    if args.topic is not None:
        table["topic"] = args.topic
    if args.stamps is not None:
        table["stamps"] = args.stamps
    if args.time_unit is not None:
        table["time_unit"] = args.time_unit
    if args.joints is not None:
        table["joints"] = [x.strip() for x in args.joints.split(",")]
    if "q" not in table:
        raise ValueError("log.q: missing: name the measured position with --q FIELD or in "
                         "the [log] table of --map FILE")
    return mapping_from_dict(table)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``log`` (``log inspect``) and ``replay`` to the ``rfpt`` command line."""
    p = sub.add_parser("log", help="read measured runs (ROS 2/ROS 1 bags, MCAP, ULog, CSV, "
                       "Parquet, NPZ)", description="Commands on measured runs (docs/logs.md).")
    s = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND")
    i = add_command(s, "inspect", cmd_inspect, "list topics, fields, rates, time span and gaps")
    i.add_argument("log", help="the log file, or a ROS 2 bag folder")
    i.add_argument("--format", help="the log's format (default: by its name)")
    i.add_argument("--json", action="store_true", help="print JSON instead of text")
    r = add_command(sub, "replay", cmd_replay, "run a scenario's controller offline on a log",
                    out=True)
    r.add_argument("log", help="the log file, or a ROS 2 bag folder")
    r.add_argument("--scenario", required=True, help="scenario TOML (one-axis or robot), or a "
                   "shipped scenario's name")
    add_mapping_options(r)


def cmd_inspect(args: argparse.Namespace) -> int:
    """List what a log holds: topics and message types, every numeric field with its columns
    (joint names), message rates, time span and gaps."""
    from ._inspect import inspect_log, render_inspection
    from ._readers import read_log

    log = read_log(args.log, args.format)
    rows = inspect_log(log)
    if args.json:
        from .._output import json_safe

        print(json.dumps(json_safe(rows), indent=1))
    else:
        print(render_inspection(log, rows))
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    """Run the scenario's controller on the logged measurements (and the logged reference, or
    the scenario's): its commands, q''_des / q''_def, faults and guards, the cycle timing of
    the stamps, beside the logged command.  Writes report.md, replay.json, replay.nc and
    replay.png under --out."""
    from ._adapter import load_any_scenario
    from ._output import check_out
    from ._readers import read_log
    from ._replay import replay, write_replay

    check_out(args.out)
    mapping = mapping_from_args(args)
    scenario = load_any_scenario(args.scenario)
    log = read_log(args.log, args.format)
    res = replay(log, mapping, scenario)
    write_replay(res, args.out)
    c = res.comparison()
    tail = ""
    if c["logged_command"]:
        tail = (f"; replayed vs logged command: bit-equal {c['bit_equal']}, max |diff| "
                + ", ".join(f"{x:.3g}" for x in c["max_abs_difference"]))
    return finished(f"{res.scenario}: replayed {res.t.size} cycles ({res.signals.dropped} NaN "
                    f"rows dropped){tail}", f"{args.out}/report.md")
