"""CLI sub-command ``rfpt analyze`` (``filter``, ``convergence``)."""

from __future__ import annotations

import argparse
import math

from .._cli_common import EXIT_OK, add_command, finished


def _positive_float(name: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {text!r}")
        return v

    return parse


def _check_int(name: str, v: int, lo: int) -> int:
    if v < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    return v


def _cmd_filter(args: argparse.Namespace) -> int:
    """Frequency response, delay and noise gain of a chain of n compartments (paper §2.2,
    Figs. 2-3); writes filter.json and PNG figures."""
    from ._report import filter_analysis

    tau = _positive_float("--tau")(args.tau)
    dt = _positive_float("--dt")(args.dt)
    n = _check_int("--n", args.n, 1)
    s = filter_analysis(args.out, tau=tau, n=n, dt=dt, seed=args.seed,
                        n_samples=_check_int("--samples", args.samples, 1000))
    return finished(f"filter: {n} compartments, tau = {tau:g} s: low-frequency delay "
                    f"{s['low_frequency_delay_s']:.4g} s, noise gain {s['noise_gain']:.4g} "
                    f"(white), {s['noise_gain_by_source']['acceleration']:.4g} (eq. 32b)",
                    f"{args.out}/filter.json and {len(s.get('figures', []))} figures")


def _cmd_convergence(args: argparse.Namespace) -> int:
    """G' along a run, basin maps, chaos, the filtered loop and the recommended B_c and A_c
    (paper §3; a robot: the spectral radius along a run, docs/robots.md §2); writes
    convergence.json and PNG figures."""
    from ..experiments import load_scenario
    from ._report import convergence_analysis

    scenario = load_scenario(args.scenario)
    if scenario.n_joints > 1:
        return _convergence_joints(args, scenario)

    if args.mass_error is not None and not (0 <= args.mass_error < 1):
        raise ValueError(f"--mass-error must be in [0, 1), got {args.mass_error!r}")
    if not (0 < args.contraction < 1):
        raise ValueError(f"--contraction must be in (0, 1), got {args.contraction!r}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed!r}")
    s = convergence_analysis(args.out, args.scenario, seed=args.seed,
                             mass_error=args.mass_error,
                             slope_range=tuple(args.slope_range) if args.slope_range else None,
                             contraction=args.contraction,
                             grid=_check_int("--grid", args.grid, 5))
    lo, hi = s["a_c_range"]
    finished(f"convergence: {s['scenario']}: share |G'| >= 1 = {s['share_abs_g_prime_ge_1']:.3%}"
             f", G'* = {s['g_prime_at_fixed_point']:.3g}, filtered-loop spectral radius "
             f"{s['filtered_loop_spectral_radius']:.3g}; recommended B_c = "
             f"{s['recommended_b_c_sign']:+d}, A_c in [{lo}, {hi}]",
             f"{args.out}/convergence.json")
    for w in s["warnings"]:
        print(f"warning: {w}")
    return EXIT_OK


def _convergence_joints(args: argparse.Namespace, scenario) -> int:
    """``rfpt analyze convergence --scenario ROBOT.toml``: the spectral radius of the joint
    deformation's response along a run (docs/robots.md §2)."""
    from .._output import check_out, output_folder, write_json
    from ._robot_convergence import convergence_summary, rho_along_run

    cfg = scenario.controller
    if not hasattr(cfg, "k_c"):
        raise ValueError(f"controller.kind: 'rfpt' for a convergence analysis, got "
                         f"{type(cfg).__name__}")
    true_h, model_h = scenario.mass_matrices()
    check_out(args.out)
    run = scenario.simulate(seed=args.seed)
    rho, eig = rho_along_run(run.q, true_h, model_h, cfg.k_c, cfg.b_c, cfg.a_c)
    summary = {"scenario": scenario.name,
               **convergence_summary(rho, eig, cfg.k_c, cfg.b_c, cfg.a_c,
                                     model_error=args.mass_error),
               "n_cycles": int(rho.size), "diverged": run.diverged}
    with output_folder(args.out, command="rfpt analyze convergence") as folder:
        write_json(folder / "convergence.json", summary, indent=2)
    lo, hi = summary["a_c_range"]
    return finished(f"convergence: {scenario.name}: rho in [{summary['rho_min']:.3g}, "
                    f"{summary['rho_max']:.3g}], share rho >= 1 = "
                    f"{summary['share_rho_ge_1']:.3%}; A_c in ({lo:.3g}, {hi:.3g}) contracts "
                    "on the run", f"{args.out}/convergence.json")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``analyze filter`` and ``analyze convergence`` to the ``rfpt`` command line."""
    from ..experiments._commands import DEFAULT_SCENARIO

    p = sub.add_parser("analyze", help="analyse the compartment filters or the convergence of "
                                       "the deformation (paper §2.2, §3)")
    asub = p.add_subparsers(dest="analysis", metavar="ANALYSIS", required=True)

    f = add_command(asub, "filter", _cmd_filter, "frequency response, delay and noise gain of "
                    "the compartments (Figs. 2-3)", out="output folder (filter.json, PNG figures)")
    f.add_argument("--tau", default="1e-3", help="compartment time constant [s] (1e-3)")
    f.add_argument("--n", type=int, default=2, help="number of compartments (2: the paper's)")
    f.add_argument("--dt", default="1e-3", help="control period [s] (1e-3)")
    f.add_argument("--seed", type=int, default=0, help="seed of the noise-gain simulation")
    f.add_argument("--samples", type=int, default=200_000,
                   help="samples of the noise-gain simulation")

    c = add_command(asub, "convergence", _cmd_convergence, "G' along a run, basin maps, chaos, "
                    "filtered loop, recommended B_c and A_c",
                    out="output folder (convergence.json, PNG figures)")
    c.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"scenario file or shipped name (default {DEFAULT_SCENARIO})")
    c.add_argument("--seed", type=int, default=None, help="noise seed (default: the scenario's)")
    c.add_argument("--mass-error", type=float, default=0.5,
                   help="relative bound of the model's mass error for the recommendation (0.5)")
    c.add_argument("--slope-range", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="bounds of F' for the recommendation (instead of --mass-error)")
    c.add_argument("--contraction", type=float, default=0.9,
                   help="required contraction factor of the recommendation (0.9)")
    c.add_argument("--grid", type=int, default=61, help="points per axis of the basin maps")
