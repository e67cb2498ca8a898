"""Implementations of the ``rfpt run`` and ``rfpt reproduce`` sub-commands."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

DEFAULT_SCENARIO = "vdp_double_compartment_noisy"
"""The shipped scenario ``rfpt app`` and ``rfpt analyze convergence`` open by default: the
paper's van der Pol case with noise (§4.1, Fig. 6)."""


def cmd_run(args: argparse.Namespace) -> int:
    """``rfpt run SCENARIO --out DIR``: one run, its time series, metrics and figure (the
    folder replaced as a whole when all are written: rfpt._output)."""
    from .._output import check_out, inside, output_folder, save_figure, write_json
    from ._scenario import load_scenario

    scenario = load_scenario(args.scenario)
    check_out(args.out)
    result = scenario.simulate()
    metrics = result.metrics().to_dict()
    doc = {"scenario": scenario.name, "n_joints": scenario.n_joints, **metrics}
    saturation = _saturation(scenario, result)
    if saturation is not None:
        doc["saturated_share"] = saturation
    if scenario.n_joints > 1:  # the worst joint's above, every joint's here
        doc["joints"] = [m.to_dict() for m in result.joint_metrics()]
    faults = [f.__dict__ for f in result.faults]
    from ..io.plots import run_figure

    fig = run_figure(result, title=scenario.name)  # lines drawn as their envelope (decimated)
    with output_folder(args.out, command="rfpt run") as folder:
        result.save(inside(folder, f"{scenario.name}.{args.format}"))
        write_json(folder / "metrics.json", {**doc, "seconds": result.seconds,
                                             "faults": faults[:100], "n_faults": len(faults)},
                   indent=2)
        save_figure(fig, inside(folder, f"{scenario.name}.png"), dpi=110)
    out = Path(args.out)
    if scenario.n_joints > 1:
        errors = ", ".join(f"{m.steady_state_max_error:.3g}" for m in result.joint_metrics())
        per_joint = f" (per joint: {errors})"
    else:
        per_joint = ""
    print(f"{scenario.name}: max error {metrics['max_error']:.4g}, steady-state max error "
          f"{metrics['steady_state_max_error']:.4g}{per_joint}"
          f"{' (diverged)' if metrics['diverged'] else ''}; wrote "
          f"{out / f'{scenario.name}.{args.format}'}, {out / 'metrics.json'}")
    return 0


def _saturation(scenario, result) -> float | None:
    """The share of cycles whose commanded torque saturates (some joint at or beyond its
    limit), warned on standard error above ``SATURATION_WARN_SHARE``; ``None`` without
    limits."""
    import sys

    from ..sim._saturation import SATURATION_WARN_SHARE, saturated_share, torque_limits

    limits = torque_limits(scenario)
    if limits is None:
        return None
    share = saturated_share(result.u_command, limits[1], limits[0])
    if share > SATURATION_WARN_SHARE:
        print(f"rfpt: warning: {share:.1%} of the cycles of {scenario.name} saturate (a joint's "
              f"commanded torque at its limit; more than {SATURATION_WARN_SHARE:.0%}): the "
              f"plant received less than the controller asked (rfpt setup picks gains within "
              f"the limits)", file=sys.stderr)
    return share


REPRODUCTIONS: dict[str, tuple[Callable[[argparse.Namespace], int], str]] = {}
"""``rfpt reproduce`` cases: name -> (command, help); the paper's two here, others register
(``register_reproduction``) from the package that holds them."""


def register_reproduction(name: str, command: Callable[[argparse.Namespace], int],
                          help: str) -> None:
    """Make ``rfpt reproduce NAME`` run ``command(args)`` (before the parser is built)."""
    REPRODUCTIONS[name] = (command, help)


def _reproduce_vdp(args: argparse.Namespace) -> int:
    from .reproduce_vdp import reproduce_vdp

    reproduce_vdp(Path(args.out), n_seeds=args.seeds)
    return 0


def _reproduce_motor(args: argparse.Namespace) -> int:
    from .reproduce_motor import reproduce_motor

    reproduce_motor(Path(args.out), n_seeds=args.seeds, duration=args.duration)
    return 0


register_reproduction("vdp", _reproduce_vdp, "vdp (§4.1, Figs. 4-6)")
register_reproduction("motor", _reproduce_motor, "motor (§4.2, Figs. 8-10)")


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``rfpt reproduce CASE --out DIR``."""
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    return REPRODUCTIONS[args.case][0](args)
