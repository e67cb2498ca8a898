"""Implementations of the ``rfpt run`` and ``rfpt reproduce`` sub-commands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._scenario import load_scenario


def cmd_run(args: argparse.Namespace) -> int:
    """``rfpt run SCENARIO --out DIR``: one run, its time series, metrics and figure."""
    from ..robots._cli import cmd_run_robot, is_robot_scenario

    if is_robot_scenario(args.scenario):
        return cmd_run_robot(args)
    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = scenario.simulate()
    series = out / f"{scenario.name}.{args.format}"
    result.save(series)
    metrics = result.metrics().to_dict()
    faults = [f.__dict__ for f in result.faults]
    (out / "metrics.json").write_text(json.dumps(
        {"scenario": scenario.name, **metrics, "faults": faults[:100],
         "n_faults": len(faults)}, indent=2))
    fig = result.plot(title=scenario.name)
    fig.savefig(out / f"{scenario.name}.png", dpi=110)
    print(f"{scenario.name}: max error {metrics['max_error']:.4g}, steady-state max error "
          f"{metrics['steady_state_max_error']:.4g}; wrote {series}, {out / 'metrics.json'}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``rfpt reproduce vdp|motor --out DIR``."""
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if args.case == "arm":
        from ..robots._cli import cmd_reproduce_arm

        return cmd_reproduce_arm(args)
    if args.case == "motor":
        from .reproduce_motor import reproduce_motor

        reproduce_motor(Path(args.out), n_seeds=args.seeds, duration=args.duration)
        return 0
    from .reproduce_vdp import reproduce_vdp

    reproduce_vdp(Path(args.out), n_seeds=args.seeds)
    return 0
