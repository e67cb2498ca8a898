"""``report.md`` and the overlay plots of a comparison."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._output import save_figure, write_text
from ._runner import METRIC_KEYS

COLUMNS = {"max_error": "max abs(e)", "steady_state_max_error": "steady-state max abs(e)",
           "rms_error": "rms e", "control_effort": "rms u",
           "control_total_variation": "TV(u)", "diverged": "diverged"}
PAPER_VDP = ("Paper §4.1 (noise-free; the paper's figures, docs/conventions.md §1): without the "
             "compartment model max |e| ≈ 0.274 m, steady-state ≈ 0.082 m; with it ≈ 0.147 m "
             "and ≈ 0.025 m.")


def _fmt(v: float | bool) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if not math.isfinite(v):
        return "inf"
    return f"{v:.4g}"


def summarize(rows: list[dict]) -> dict[tuple[str, str], dict]:
    """Per (controller, trajectory/noise) the metrics; noisy runs: the median over seeds and
    the number of diverged seeds."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        traj, noise = r["scenario"].split("/")
        key = "noise_free" if noise == "noise_free" else "noisy"
        groups.setdefault((r["controller"], f"{traj}/{key}"), []).append(r)
    out = {}
    for key, rs in groups.items():
        s = {k: float(np.median([r[k] for r in rs])) for k in METRIC_KEYS if k != "diverged"}
        s["diverged"] = sum(bool(r["diverged"]) for r in rs)
        s["runs"] = len(rs)
        out[key] = s
    return out


def _table(summary: dict, controllers: list[str], case: str) -> list[str]:
    present = [c for c in controllers if (c, case) in summary]
    head = "| controller | " + " | ".join(COLUMNS.values()) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 1)]
    best = {k: min(summary[(c, case)][k] for c in present) for k in COLUMNS}
    for c in present:
        s = summary[(c, case)]
        cells = []
        for k in COLUMNS:
            txt = _fmt(s[k]) if k != "diverged" else f"{s[k]}/{s['runs']}"
            cells.append(f"**{txt}**" if s[k] == best[k] else txt)
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def plot_traces(traces: dict, out: Path, plant: str) -> list[str]:
    """One PNG per case: the tracking errors of every controller overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for case, per in traces.items():
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7))
        for name, (t, e) in per.items():
            ls = "--" if name.startswith("rfpt") else "-"
            ax1.plot(t, e, ls, lw=0.8, label=name)
            half = t >= t[-1] / 2
            ax2.plot(t[half], e[half], ls, lw=0.8, label=name)
        ax1.set_title(f"{plant}: tracking error e = q_N - q, {case}")
        ax1.set_ylabel("e (whole run)")
        ax2.set_ylabel("e (steady state: last half)")
        ax2.set_xlabel("t [s]")
        ax1.legend(fontsize=7, ncol=3)
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fname = f"errors_{case.replace('/', '_')}.png"
        save_figure(fig, out / fname, dpi=100)
        plt.close(fig)
        files.append(fname)
    return files


def _numbers(v) -> str:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    return f"{a[0]:g}" if a.size == 1 else "[" + ", ".join(f"{x:g}" for x in a) + "]"


def trajectory_text(t) -> str:
    """``kind A=.. ω=..`` of a one-axis trajectory, ``cosine A=[..] f=[..] Hz`` of a robot's."""
    if hasattr(t, "omega"):
        return (f"{t.kind} A={_numbers(t.amplitude)} ω={_numbers(t.omega)}"
                + (f" ramp {_numbers(t.ramp_time)} s" if t.kind == "smooth_sine" else ""))
    return f"{t.kind} A={_numbers(t.amplitude)} f={_numbers(t.frequency)} Hz"


def summarize_joints(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """A robot's rows: per (controller, trajectory/noise) each joint's metrics (the median
    over the noisy seeds)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        if "joints" not in r:
            continue
        traj, noise = r["scenario"].split("/")
        key = "noise_free" if noise == "noise_free" else "noisy"
        groups.setdefault((r["controller"], f"{traj}/{key}"), []).append(r)
    out = {}
    for key, rs in groups.items():
        n = len(rs[0]["joints"])
        out[key] = [{k: float(np.median([r["joints"][j][k] for r in rs]))
                     for k in METRIC_KEYS if k != "diverged"} for j in range(n)]
    return out


def _joint_table(per_joint: dict, controllers: list[str], case: str) -> list[str]:
    keys = [k for k in COLUMNS if k != "diverged"]
    lines = ["| controller | joint | " + " | ".join(COLUMNS[k] for k in keys) + " |",
             "|" + "---|" * (len(keys) + 2)]
    for c in controllers:
        for j, m in enumerate(per_joint.get((c, case), [])):
            lines.append(f"| {c} | {j} | " + " | ".join(_fmt(m[k]) for k in keys) + " |")
    return lines


def write_report(out: Path, *, plant: str, ctx, rows: list[dict], tuning: list[dict],
                 procedure: str, plots: list[str], controllers: list[str],
                 monte_carlo: dict | None, mc_info: dict | None, seeds, duration: float,
                 elapsed: float, notes: list[str] | None = None) -> Path:
    """Write ``out/report.md`` (a robot's: the worst joint's metrics per controller, then a
    table per joint)."""
    summary = summarize(rows)
    per_joint = summarize_joints(rows)
    base = ctx.base
    lines = [f"# Controller comparison: {plant}", "",
             f"Base scenario `{base.name}` (plant, approximate model, dt = {ctx.dt:g} s, "
             f"actuator [{base.actuator.u_min:g}, {base.actuator.u_max:g}]); noisy sensor: "
             f"σ = {ctx.noisy_sensor.noise_sigma:g}, quantum = {ctx.noisy_sensor.quantum:g}; "
             f"{duration:g} s per run; noise seeds {list(seeds)} for every controller. "
             f"Errors on the true position; steady state = last half of the run. "
             f"Best value per column in **bold** (lowest; for TV and rms u too, which rewards "
             f"a quiet input). Wall time {elapsed:.1f} s.", "",
             "Trajectories: " + "; ".join(f"`{n}` = {trajectory_text(t)}"
                                          for n, t in ctx.trajectories.items())
             + f". Training trajectory (tuning only): {trajectory_text(ctx.training)}.", ""]
    if ctx.n_joints > 1:
        lines += [f"A robot of {ctx.n_joints} joints: every metric is the worst joint's "
                  f"(each its own worst); the tables per joint follow each case.", ""]
    lines += [f"Note: {n}" for n in notes or ()] + ([""] if notes else [])
    if plant == "vdp":
        lines += [PAPER_VDP, ""]
    lines += ["## How each controller was tuned", "", procedure.strip(), "",
              "| controller | start | tuned | training cost start → tuned | evaluations |",
              "|---|---|---|---|---|"]
    for t in tuning:
        def d(v: dict) -> str:
            return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items()) or "(fixed)"
        sc = "inf" if t["start_cost"] is None else f"{t['start_cost']:.4g}"
        tc = "inf" if t["tuned_cost"] is None else f"{t['tuned_cost']:.4g}"
        lines.append(f"| {t['controller']} | {d(t['start'])} | {d(t['tuned'])} | {sc} → {tc} "
                     f"| {t['evaluations']} |")
    lines += [""]
    cases_ = sorted({k[1] for k in summary}, key=lambda c: (c.split("/")[0], c))
    for case in cases_:
        traj, noise = case.split("/")
        what = "noise-free" if noise == "noise_free" else \
            f"noisy, median over seeds {list(seeds)}"
        lines += [f"## `{traj}`, {what}", ""] + _table(summary, controllers, case) + [""]
        if per_joint:
            lines += [f"Per joint (`{traj}`, {what}):", ""]
            lines += _joint_table(per_joint, controllers, case) + [""]
    if monte_carlo:
        lines += ["## Robustness Monte Carlo", "",
                  f"{mc_info['runs']} plants, "
                  + ("the robot's bodies (the arm's physical parameters, MuJoCo body masses "
                     "and inertias, Pinocchio links) each" if ctx.n_joints > 1 else
                     "every nonzero parameter")
                  + " uniform within ±50 % of "
                  f"its nominal value (seed {mc_info['seed']}), noisy sensor, trajectory of "
                  f"`{base.name}`, {mc_info['duration']:g} s; converged = not diverged and "
                  f"steady-state max abs(e) < {mc_info['converged_below']:g}. "
                  f"{mc_info['engine']}.", "",
                  "| controller | converged | diverged | steady-state max abs(e): median "
                  "| p90 | p99 |",
                  "|---|---|---|---|---|---|"]
        for name, m in monte_carlo.items():
            lines.append(f"| {name} | {m['converged_share']:.1%} | {m['diverged_share']:.1%} | "
                         f"{_fmt(m['ss_error_median'])} | {_fmt(m['ss_error_p90'])} | "
                         f"{_fmt(m['ss_error_p99'])} |")
        lines += [""]
    lines += ["## Figures", ""] + [f"![{p}]({p})" for p in plots] + [""]
    return write_text(out / "report.md", "\n".join(lines))
