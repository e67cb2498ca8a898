"""CLI sub-commands ``rfpt export c``/``golden-set``/``fmu``: the scenario for the firmware
and as a co-simulation FMU."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._cli_common import add_command


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``export c`` to the ``rfpt`` command line."""
    p = sub.add_parser("export", help="export a scenario for another realization")
    targets = p.add_subparsers(dest="target", metavar="TARGET")
    targets.required = True
    c = add_command(targets, "c", cmd_export_c,
                    "C configuration header for the firmware controller (firmware/)",
                    scenario=True, out=True)
    c.add_argument("--golden", action="store_true",
                   help="also run the scenario in Python and write its golden vectors")
    c.add_argument("--entry-points", action="store_true",
                   help="golden vectors that also exercise rfpt_step_timed, rfpt_applied and "
                        "rfpt_start_from, recorded per step (implies --golden; --cycles: per "
                        "segment; docs/firmware.md)")
    c.add_argument("--cycles", type=int, default=None,
                   help="keep only the first N control cycles of the golden run")
    c.add_argument("--report", action="store_true",
                   help="build the controller for the Cortex-M7 (arm-none-eabi-gcc) in double "
                        "and float and print the text size and the worst stack of the step, "
                        "with the header's model (also OUT/report.json; docs/firmware.md)")
    c.add_argument("--pwm-max", type=int, default=None, help="PWM full scale of eq. 34")
    c.add_argument("--polarity", type=int, default=None, choices=[-1, 1],
                   help="PWM polarity (+1: a positive command drives positively)")

    gs = add_command(targets, "golden-set", cmd_export_golden_set,
                     "headers and golden vectors of the firmware replay's scenarios", out=True)
    gs.add_argument("scenarios", nargs="*", help="scenario files or shipped names")
    gs.add_argument("--cycles", type=int, default=None,
                    help="keep only the first N control cycles of each run")

    f = add_command(targets, "fmu", cmd_export_fmu,
                    "co-simulation FMU (FMI 2 or 3) of the C controller", scenario=True, out=True)
    f.add_argument("--fmi", default="2", help="FMI version: 2 (default) or 3")
    f.add_argument("--precision", default="double",
                   help="RFPT_REAL of the compiled controller: double (default) or float")


def cmd_export_c(args: argparse.Namespace) -> int:
    """Write rfpt_config.h (the packed controller parameters as exact C99 literals, compartment
    coefficients included) for the C library in firmware/; with --golden also the golden
    vectors of the scenario's Python run (golden.npz, vectors.bin).  A robot whose model is
    a URDF ([controller.model] kind = 'pinocchio') gets its rigid-body table (the vector
    model's parameters) and the firmware's RNEA as its model."""
    from .._validate import ConfigError
    from ..experiments import load_scenario
    from ._scenario import export_scenario

    scenario = load_scenario(args.scenario)
    if scenario.n_joints > 1:
        for flag, value in (("--pwm-max", args.pwm_max), ("--polarity", args.polarity),
                            ("--entry-points", args.entry_points or None)):
            if value is not None:
                raise ConfigError(flag, "left out for a robot scenario (PWM drive of eq. 34 "
                                  "and entry-point vectors: one-axis scenarios only)", value)
    if args.report:
        import shutil

        from ._target import CC, SIZE

        for tool in (CC, SIZE):
            if shutil.which(tool) is None:
                raise ConfigError("--report", f"a Cortex-M7 toolchain on PATH ({tool}: apt-get "
                                  "install gcc-arm-none-eabi libnewlib-arm-none-eabi)", tool)
    from .._output import check_out, output_folder

    check_out(args.out)
    lines = []
    with output_folder(args.out, command="rfpt export c") as folder:
        written = export_scenario(scenario, folder, golden=args.golden or args.entry_points,
                                  cycles=args.cycles, pwm_max=args.pwm_max,
                                  polarity=args.polarity, source=str(args.scenario),
                                  entry_points=args.entry_points)
        if args.report:
            from .._output import write_json
            from ._target import firmware_report

            reports = [firmware_report(written["header"], precision)
                       for precision in ("double", "float")]
            written["report"] = write_json(folder / "report.json",
                                           [r.to_dict() for r in reports], indent=2)
            lines = [line for r in reports for line in r.lines()]
    for path in written.values():
        print(Path(args.out) / path.relative_to(folder))
    for line in lines:
        print(line)
    return 0


def cmd_export_golden_set(args: argparse.Namespace) -> int:
    """Write OUT/NAME/{rfpt_config.h, golden.npz, vectors.bin} for each scenario (default: the van
    der Pol, the motor, the fault and the entry-point scenarios of the firmware tests,
    rfpt.export.firmware_scenarios)."""
    from .._output import check_out, output_folder
    from ._scenario import export_golden_set

    check_out(args.out)
    with output_folder(args.out, command="rfpt export golden-set") as folder:
        written = export_golden_set(folder, args.scenarios or None, args.cycles)
    for path in written:
        print(Path(args.out) / path.relative_to(folder))
    return 0


def cmd_export_fmu(args: argparse.Namespace) -> int:
    """Build OUT/NAME.fmu: the C99 controller of firmware/ with the scenario's configuration
    compiled in (host C compiler: $CC or gcc, Linux x86-64), its modelDescription.xml and
    its sources (docs/fmu.md)."""
    from ..experiments import load_scenario
    from ._fmu import export_fmu, fmu_parameters
    from ._scenario import controller_of

    scenario = load_scenario(args.scenario)
    if scenario.n_joints > 1:  # one axis only: refused by the FMU's parameters
        fmu_parameters(controller_of(scenario))
    from .._output import check_out, output_folder

    check_out(args.out)
    with output_folder(args.out, command="rfpt export fmu") as folder:
        fmu = export_fmu(scenario, folder, fmi=args.fmi, precision=args.precision,
                         source=str(args.scenario))
    print(Path(args.out) / fmu.relative_to(folder))
    return 0
