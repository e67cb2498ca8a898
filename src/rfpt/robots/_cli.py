"""Command-line entry points of the robots package: ``rfpt run ROBOT.toml``, ``rfpt analyze
convergence --scenario ROBOT.toml`` and ``rfpt reproduce arm`` (hooked into those commands)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._output import atomic_path, check_out, inside, output_folder, save_figure, write_json
from .._validate import number
from ._convergence import convergence_summary, rho_along_run
from ._scenario import is_robot_scenario, load_robot_scenario

__all__ = ["cmd_convergence_robot", "cmd_reproduce_arm", "cmd_run_robot", "is_robot_scenario"]


def cmd_run_robot(args: argparse.Namespace) -> int:
    """``rfpt run ROBOT.toml --out DIR``: metrics.json, the time series (CSV) and a figure."""
    scenario = load_robot_scenario(args.scenario)
    check_out(args.out)
    run = scenario.simulate()
    n = run.q.shape[1]
    metrics = {"scenario": scenario.name, "max_error": run.max_error.tolist(),
               "steady_state_max_error": run.steady_state_max_error.tolist(),
               "diverged": run.diverged, "n_cycles": int(run.t.size),
               "seconds": run.seconds}
    cols = [run.t[:, None], run.q_nominal, run.q, run.tau, run.ddq_des, run.ddq_def]
    header = ",".join(["t"] + [f"{name}_{j + 1}" for name in ("q_nominal", "q", "tau",
                                                              "ddq_des", "ddq_def")
                               for j in range(n)])
    with output_folder(args.out, command="rfpt run") as folder:
        write_json(folder / "metrics.json", metrics, indent=2)
        with atomic_path(inside(folder, f"{scenario.name}.csv")) as tmp:
            np.savetxt(tmp, np.hstack(cols), delimiter=",", header=header, comments="")
        _plot(run, inside(folder, f"{scenario.name}.png"), scenario.name)
    out = Path(args.out)
    series = out / f"{scenario.name}.csv"
    print(f"{scenario.name}: max error {np.array2string(run.max_error, precision=4)} rad, "
          f"steady-state max error {np.array2string(run.steady_state_max_error, precision=4)} "
          f"rad{' (diverged)' if run.diverged else ''}; wrote {series}, {out / 'metrics.json'}")
    return 0


def _plot(run, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = run.q.shape[1]
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for j in range(n):
        ax[0].semilogy(run.t, np.abs(run.q_nominal[:, j] - run.q[:, j]) + 1e-12, lw=0.7,
                       label=f"joint {j + 1}")
        ax[1].plot(run.t, run.tau[:, j], lw=0.7)
    ax[0].set_ylabel("|q_N - q| [rad]")
    ax[1].set_ylabel("tau [N m]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=7, ncol=3)
    ax[0].set_title(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def cmd_convergence_robot(args: argparse.Namespace) -> int:
    """``rfpt analyze convergence --scenario ROBOT.toml --out DIR``: rho along a run."""
    scenario = load_robot_scenario(args.scenario)
    check_out(args.out)
    run = scenario.simulate(seed=args.seed)
    model = scenario.build_model()
    cfg = scenario.build_controller(model, run.q.shape[1])
    if not hasattr(cfg, "k_c"):
        raise ValueError(f"controller.kind must be 'rfpt' or 'ctc' for a convergence "
                         f"analysis, got {scenario.controller.get('kind')!r}")
    rho, eig = rho_along_run(run.q, scenario.true_mass_matrix(), model.mass_matrix, cfg.k_c,
                             cfg.b_c, cfg.a_c)
    summary = {"scenario": scenario.name,
               **convergence_summary(rho, eig, cfg.k_c, cfg.b_c, cfg.a_c,
                                     model_error=args.mass_error),
               "n_cycles": int(rho.size), "diverged": run.diverged}
    with output_folder(args.out, command="rfpt analyze convergence") as folder:
        write_json(folder / "convergence.json", summary, indent=2)
    out = Path(args.out)
    lo, hi = summary["a_c_range"]
    print(f"convergence: {scenario.name}: rho in [{summary['rho_min']:.3g}, "
          f"{summary['rho_max']:.3g}], share rho >= 1 = {summary['share_rho_ge_1']:.3%}; "
          f"A_c in ({lo:.3g}, {hi:.3g}) contracts on the run; wrote {out}/convergence.json")
    return 0


def cmd_reproduce_arm(args: argparse.Namespace) -> int:
    """``rfpt reproduce arm --out DIR``."""
    from .reproduce_arm import reproduce_arm

    duration = 10.0 if getattr(args, "duration", None) is None else args.duration
    number("--duration", duration, gt=0.0, unit="s")
    doc = reproduce_arm(Path(args.out), n_seeds=args.seeds, duration=duration)
    print(f"reproduce arm: {len(doc['cases'])} runs + {len(doc['encoder_cases'])} encoder runs "
          f"in {doc['seconds']:.1f} s; wrote {args.out}/metrics.json, report.md, figures")
    return 0
