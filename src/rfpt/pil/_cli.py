"""CLI sub-commands ``rfpt pil`` (QEMU) and ``rfpt hil`` (a real serial port)."""

from __future__ import annotations

import argparse
import sys

from .._cli_common import add_command


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cycles", type=int, default=None,
                   help="control cycles to run (default: the scenario's duration / dt)")
    p.add_argument("--realtime", action="store_true",
                   help="pace the cycles at dt on the wall clock (default: lockstep)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="lockstep: seconds to wait for an answer before the cycle counts as "
                        "lost; real time: age after which an unanswered frame is presumed "
                        "lost (default 2)")
    p.add_argument("--silent-after", type=float, default=None, metavar="S",
                   help="a target silent this long is declared dead and the plant stopped "
                        "(default 5)")
    for name, what in (("corrupt", "one bit flipped"), ("drop", "never sent"),
                       ("duplicate", "sent twice"), ("late", "sent after its deadline")):
        p.add_argument(f"--{name}", type=float, default=0.0, metavar="P",
                       help=f"probability per cycle that the frame is {what}")
    p.add_argument("--link-seed", type=int, default=0, help="seed of the injected link faults")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE@CYCLE",
                   help="send a parameter update of the controller (a field of its config, "
                        "e.g. lambda=12@2000) with the frame of that cycle; the target checks "
                        "and applies it bumplessly or refuses it (recorded in pil.json); "
                        "repeatable")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``pil`` and ``hil`` to the ``rfpt`` command line."""
    p = add_command(sub, "pil", cmd_pil,
                    "processor in the loop: the C controller on QEMU's Cortex-M7 over a UART",
                    scenario=True, out=True)
    _common(p)
    p.add_argument("--precision", choices=["double", "float"], default="double",
                   help="RFPT_REAL of the target build")
    h = add_command(sub, "hil", cmd_hil,
                    "hardware in the loop: the same host side on a real serial port",
                    scenario=True, out=True)
    _common(h)
    h.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyACM0")
    h.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")


def _options(args: argparse.Namespace) -> dict:
    from ._session import LOCKSTEP_TIMEOUT_S, SILENT_AFTER_S, LinkFaults
    from ._updates import parse_set

    faults = LinkFaults(corrupt=args.corrupt, drop=args.drop, duplicate=args.duplicate,
                        late=args.late, seed=args.link_seed)
    updates = [parse_set(text) for text in args.set]
    return {"cycles": args.cycles, "realtime": args.realtime,
            "timeout": LOCKSTEP_TIMEOUT_S if args.timeout is None else args.timeout,
            "silent_after": SILENT_AFTER_S if args.silent_after is None else args.silent_after,
            "faults": faults, "updates": updates}


def _report(run, out) -> int:
    s = run.summary()
    name = run.result.meta.get("scenario")
    print(f"{name}: {s['mode']}, {s['cycles']} cycles, frames sent "
          f"{s['frames_sent']}, lost {s['frames_lost']}, CRC errors {s['crc_errors']}, max "
          f"deviation vs simulation {s['max_abs_deviation_vs_simulation']:.3g} "
          f"({s['max_rel_deviation_vs_simulation']:.3g} relative), RTT median "
          f"{s['rtt_us_median']:.0f} us, p99 {s['rtt_us_p99']:.0f} us; wrote {out}/pil.json")
    for u in s.get("parameter_updates", []):
        verdict = {True: "applied", False: "refused", None: "not sent"}[u["accepted"]]
        print(f"  --set {u['name']}={u['value']}@{u['cycle']}: {verdict} ({u['reason']})")
    if run.stopped:
        print(f"rfpt: {s['mode']}: stopped at {run.stopped}", file=sys.stderr)
        return 1
    return 0


def _guard(fn):
    """Turn link failures into the CLI's one-line errors."""
    from ._protocol import ProtocolError
    from ._session import TargetSilent

    try:
        return fn()
    except ProtocolError as exc:
        raise ValueError(str(exc)) from None
    except TargetSilent as exc:
        print(f"rfpt: error: {exc}", file=sys.stderr)
        return None
    except (RuntimeError, TimeoutError, ConnectionError) as exc:
        raise ValueError(str(exc).strip().splitlines()[0]) from None


def cmd_pil(args: argparse.Namespace) -> int:
    """Build the firmware controller for QEMU mps2-an500 with the scenario's rfpt_config.h, start
    QEMU with UART0 on a loopback TCP socket, simulate the plant on the host and exchange
    one frame per control cycle (docs/pil.md).  Writes pil.json, metrics.json, the time
    series and a figure."""
    from ..experiments import load_scenario
    from ._api import run_pil

    opts = _options(args)
    scenario = load_scenario(args.scenario)
    run = _guard(lambda: run_pil(scenario, args.out, precision=args.precision, **opts))
    return 1 if run is None else _report(run, args.out)


def cmd_hil(args: argparse.Namespace) -> int:
    """Close the loop with a board running firmware/link (rfpt_link) on a serial port; the board
    must run the scenario's configuration (rfpt export c).  Writes the same files as rfpt
    pil."""
    from ..experiments import load_scenario
    from ._api import run_hil

    opts = _options(args)
    scenario = load_scenario(args.scenario)
    run = _guard(lambda: run_hil(scenario, args.out, port=args.port, baud=args.baud, **opts))
    return 1 if run is None else _report(run, args.out)
