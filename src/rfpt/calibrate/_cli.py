"""CLI sub-command ``rfpt calibrate``."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._cli_common import EXIT_OK, add_command, finished


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``calibrate`` and ``setup`` to the ``rfpt`` command line."""
    p = add_command(sub, "calibrate", cmd_calibrate,
                    "derive the runtime-guard bounds from healthy runs", scenario=True,
                    out=True, threads=True)
    p.add_argument("--seeds", type=int, default=20, help="healthy seeds 1..N (default 20)")
    s = add_command(sub, "setup", cmd_setup,
                    "pick a robot's per-joint gains within its torque limits",
                    scenario="robot scenario TOML file or the name of a shipped scenario",
                    out=True)
    s.add_argument("--measure", type=float, default=None, metavar="SECONDS",
                   help="simulated seconds of the measuring runs (default: the scenario's "
                        "duration; 0: predict only)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--log", metavar="LOG", help="a recorded run on the robot (rfpt run's CSV, "
                   "a bag, ...; the mapping options below): the rule ranks under the per-joint "
                   "model error identified from it instead of +-30 %% (docs/robots.md §5)")
    g.add_argument("--probe", type=float, default=None, metavar="SECONDS",
                   help="record a probe run of SECONDS first (the rule's +-30 %% picks on the "
                        "plant, written as DIR/probe.csv) and rank under the model error "
                        "identified from it")
    s.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="--log/--probe: cutoff of the identification's zero-phase filter "
                        "(default 5 Hz)")
    from ..logs._cli import add_mapping_options

    add_mapping_options(s)


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Run the healthy scenario over N seeds (batch engine), derive every guard bound from the
    healthy extremes with the stated margins (docs/guards.md) and write DIR/SCENARIO.toml with
    a commented [controller.guards] table plus DIR/calibration.json."""
    from .._output import check_out
    from ..experiments import load_scenario
    from ..experiments._scenario import SCENARIO_DIR
    from ._calibrate import _fmt_values, calibrate, write_calibration

    path = Path(args.scenario)
    if not path.exists():
        path = SCENARIO_DIR / f"{path.name.removesuffix('.toml')}.toml"
    sc = load_scenario(args.scenario)
    check_out(args.out)
    cal = calibrate(sc, args.seeds, threads=args.threads)
    written = write_calibration(cal, path.read_text(encoding="utf-8"), args.out,
                                f"{path.stem}.toml")
    g = cal.guards
    bounds = ", ".join(f"{name} {_fmt_values(getattr(g, name))}"
                       for name in ("max_jump", "max_deformation", "max_error", "u_limit"))
    return finished(f"{sc.name} ({cal.variant}, {args.seeds} seeds): {bounds}",
                    written["scenario"], written["calibration"])


def cmd_setup(args: argparse.Namespace) -> int:
    """From the scenario's sensor noise, torque limits (plant.torque_limit or the URDF's effort
    limits) and model, pick per joint lambda, tau, tau_acc and the variant so that the
    predicted RMS torque (the reference's and the noise-driven part) stays within 30 % of each
    limit (docs/robots.md §5); print the prediction beside the measured value and write
    DIR/SCENARIO.toml and DIR/setup.json.  With --log (a recorded run) or --probe (a probe
    run recorded first, DIR/probe.csv) the rule ranks each joint under the model error
    identified from it (the plant's inertia and bias torque per unit of the model's) instead
    of +-30 %."""
    from .._output import check_out
    from .._validate import number
    from ._setup import print_setup, setup_scenario

    measure = None if args.measure is None else number("--measure", args.measure, ge=0.0,
                                                        unit="s")
    probe = None if args.probe is None else number("--probe", args.probe, gt=0.0, unit="s")
    mapping = None
    if args.log is not None and (args.q is not None or args.map):
        from ..logs._cli import mapping_from_args

        mapping = mapping_from_args(args)
    check_out(args.out)
    result, written = setup_scenario(args.scenario, args.out, measure=measure, log=args.log,
                                     mapping=mapping, probe=probe, cutoff=args.cutoff,
                                     fmt=args.format)
    if result.model_error:
        from ..identify._model_error import ModelErrorEstimate
        from ._setup_model_error import print_model_error

        print_model_error(ModelErrorEstimate(**result.model_error))
    print_setup(result)
    print("wrote " + ", ".join(str(p) for p in written.values()))
    return EXIT_OK
