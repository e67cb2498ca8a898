"""``run_comparison``: tune, evaluate, report (the body of ``rfpt compare``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from .._output import check_out, output_folder, write_json
from .._progress import start_bar
from ..faults._table import joint_amplitude
from . import _roster, _tuning
from ._report import plot_traces, write_report
from ._roster import plant_context, roster
from ._runner import EVALUATION_SEEDS, evaluate, monte_carlo
from ._tuning import DEFAULT_BUDGET, tune


def procedure_text(budget: int, training_duration: float, robot: bool = False) -> str:
    """The tuning procedure as stated in the report (``robot``: the n-joint roster's)."""
    from . import _robots

    roster_doc = (_robots.__doc__.split("Context:")[0] if robot
                  else _roster.__doc__.split('.. ')[0])
    return (f"Same closed-loop bandwidth, same budget. {roster_doc}"
            f"\n\nSearch: {_tuning.__doc__.split('Procedure')[1]}"
            f"\nBudget here: {budget} cost evaluations per controller; training runs of "
            f"{training_duration:g} s, noise seeds {list(_tuning.TRAINING_SEEDS)}.")


def run_comparison(plant: str, out: Path, *, quick: bool = False, budget: int | None = None,
                   monte_carlo_runs: int = 0, mc_seed: int = 12345,
                   converged_below: float | None = None, log=print,
                   controllers: Sequence[str] | None = None) -> dict:
    """Tune every controller, run the comparison, write ``out``; returns what was written.

    ``quick``: one evaluation seed, short runs and a small budget (for tests);
    ``controllers``: a subset of the roster (default: all of it).  A robot scenario
    (``n`` joints, ``rfpt.compare._robots``): the n-joint roster, worst-joint metrics and a
    table per joint.
    """
    t0 = time.perf_counter()
    ctx = plant_context(plant)
    if plant not in ("vdp", "motor"):  # a scenario file: named after its scenario
        plant = ctx.base.name
    check_out(out)
    budget = budget if budget is not None else (4 if quick else DEFAULT_BUDGET)
    train_dur = 3.0 if quick else 10.0
    duration = 4.0 if quick else float(ctx.base.duration)
    seeds = EVALUATION_SEEDS[:1] if quick else EVALUATION_SEEDS
    notes: list[str] = []
    if ctx.n_joints > 1:
        from ._robots import robot_roster

        entries, notes = robot_roster(ctx)
    else:
        entries = roster(ctx)
    if controllers is not None:
        known = [e.name for e in entries]
        for name in controllers:
            if name not in known:
                raise ValueError(f"--controllers: {name!r} is not in the roster of {plant} "
                                 f"({', '.join(known)})")
        entries = [e for e in entries if e.name in controllers]
    tuned, tuning = {}, []
    bar = start_bar(sum(budget if e.tunables else 1 for e in entries), "compare: tuning",
                    unit="eval")
    for e in entries:
        r = tune(e, ctx, budget=budget, duration=train_dur, on_evaluation=lambda c: bar.update())
        tuned[e.name] = r.best
        tuning.append(r.to_dict())
        log(f"tuned {e.name}: cost {r.start_cost:.4g} -> {r.best_cost:.4g} {r.best}")
    bar.close()
    rows, traces = evaluate(ctx, entries, tuned, duration, seeds)
    mc = mc_info = None
    if monte_carlo_runs:
        amp = max(joint_amplitude(ctx.base.trajectory, j) for j in range(ctx.n_joints))
        thr = converged_below if converged_below is not None else 0.05 * amp
        mc_dur = 4.0 if quick else float(ctx.base.duration)
        mc = monte_carlo(ctx, {e.name: e.build(tuned[e.name]) for e in entries},
                         monte_carlo_runs, mc_seed, mc_dur, thr)
        mc_info = {"runs": monte_carlo_runs, "seed": mc_seed, "duration": mc_dur,
                   "converged_below": thr,
                   "engine": "compiled batch engine (rfpt.sim.simulate_batch)"}
    with output_folder(out, command="rfpt compare") as folder:
        write_json(folder / "comparison.json", {"rows": rows}, indent=1)
        procedure = procedure_text(budget, train_dur, ctx.n_joints > 1)
        write_json(folder / "tuning.json", {"procedure": procedure,
                                            "controllers": tuning}, indent=1)
        plots = plot_traces(traces, folder, plant)
        if mc is not None:
            write_json(folder / "monte_carlo.json", {**mc_info, "controllers": mc}, indent=1)
        elapsed = time.perf_counter() - t0
        write_report(folder, plant=plant, ctx=ctx, rows=rows, tuning=tuning,
                     procedure=procedure, plots=plots,
                     controllers=[e.name for e in entries], monte_carlo=mc, mc_info=mc_info,
                     seeds=seeds, duration=duration, elapsed=elapsed, notes=notes)
    log(f"wrote {out / 'comparison.json'}, {out / 'report.md'} and {len(plots)} figures in "
        f"{elapsed:.1f} s")
    return {"rows": rows, "tuning": tuning, "monte_carlo": mc, "plots": plots}
