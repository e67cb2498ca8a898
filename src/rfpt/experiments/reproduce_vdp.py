"""Reproduction of the paper's van der Pol simulation (§4.1, Figs. 4-6, Table 1).

Runs the shipped van der Pol scenarios, noise-free and with sigma = 5e-4 m over several seeds,
for RFPT with the exact delay, with the double compartment, with the time-aligned double
compartment, and for plain computed torque; writes figures in the manner of Figs. 4, 5 and 6,
``metrics.json`` and ``report.md`` with the paper's numbers next to ours.  Nothing is tuned to
the paper's numbers: the settings are Table 1, §4.1 and docs/conventions.md §3.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._output import check_out, output_folder, save_figure, write_json, write_text
from .._progress import start_bar
from ..controllers import Guards
from ._scenario import Scenario, load_scenario

PAPER = {
    "source": "Varga, Horvath, Tar, Actuators 2025, 14, 490, §4.1 and Fig. 5 (noise-free)",
    "noise_sigma": 0.0,
    "exact_delay": {"max_error": 0.274, "steady_state_max_error": 0.082},
    "double_compartment": {"max_error": 0.147, "steady_state_max_error": 0.025},
}
"""The paper's four numbers [m]: 'without the counterpart delay model' and 'with it'."""

NOISE_SIGMA = 5.0e-4
"""Position noise of §4.1 [m]."""

VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned", "ctc")
LABELS = {
    "exact_delay": "RFPT, exact delay (formerly used)",
    "double_compartment": "RFPT, double compartment (paper)",
    "double_compartment_aligned": "RFPT, double compartment, aligned nominal",
    "ctc": "CTC, approximate model, no adaptation",
}
COLORS = {"exact_delay": "C3", "double_compartment": "C0", "double_compartment_aligned": "C2",
          "ctc": "C7"}


def case_scenario(variant: str, noise_sigma: float) -> Scenario:
    """The shipped scenario of a case, with the noise level set."""
    if variant == "ctc":
        base = load_scenario("vdp_ctc_noisy")
        return base.with_overrides({"sensor.noise_sigma": noise_sigma})
    base = load_scenario("vdp_double_compartment")
    sc = base.with_overrides({"controller.variant": variant, "sensor.noise_sigma": noise_sigma})
    # the paper's controller: no runtime guards (the shipped ones are calibrated for one
    # variant and noise level, docs/guards.md)
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller,
                                                                  guards=Guards()))


def run_cases(n_seeds: int) -> tuple[list[dict[str, Any]], dict[tuple[str, float], Any]]:
    """Every case; returns the metrics rows and, per (variant, sigma), one run for figures."""
    rows: list[dict[str, Any]] = []
    examples: dict[tuple[str, float], Any] = {}
    bar = start_bar(len(VARIANTS) * (1 + n_seeds), "reproduce vdp", unit="run")
    for sigma in (0.0, NOISE_SIGMA):
        seeds: list[int | None] = [None] if sigma == 0.0 else list(range(1, n_seeds + 1))
        for variant in VARIANTS:
            sc = case_scenario(variant, sigma)
            for seed in seeds:
                res = sc.simulate(seed=0 if seed is None else seed)
                bar.update(1)
                m = res.metrics()
                rows.append({"variant": variant, "noise_sigma": sigma, "seed": seed,
                             "max_error": m.max_error,
                             "steady_state_max_error": m.steady_state_max_error,
                             "rms_error": m.rms_error, "diverged": m.diverged})
                examples.setdefault((variant, sigma), res)
    bar.close()
    return rows, examples


def summarize(rows: list[dict[str, Any]]) -> dict[tuple[str, float], dict[str, float]]:
    """Median, min and max of each metric per (variant, sigma)."""
    out: dict[tuple[str, float], dict[str, float]] = {}
    for variant in VARIANTS:
        for sigma in sorted({r["noise_sigma"] for r in rows}):
            sel = [r for r in rows if r["variant"] == variant and r["noise_sigma"] == sigma]
            if not sel:
                continue
            d: dict[str, float] = {"n": len(sel)}
            for key in ("max_error", "steady_state_max_error"):
                v = np.array([r[key] for r in sel])
                d[f"{key}_median"] = float(np.median(v))
                d[f"{key}_min"] = float(v.min())
                d[f"{key}_max"] = float(v.max())
            out[(variant, sigma)] = d
    return out


# --- figures ---------------------------------------------------------------------------------
def _zoom(res, t0=5.0, t1=5.6):
    return (res.t >= t0) & (res.t <= t1)


def _figure(*shape: int, **kw: Any) -> tuple[Any, Any]:
    """``(fig, axes)`` of a reproduction figure (constrained layout)."""
    from ..io.plots import _plt

    return _plt().subplots(*shape, constrained_layout=True, **kw)


def _finish(fig: Any, axes: Any, title: str, path: Path, legend_size: float = 8) -> None:
    """Grid and legend on every panel, the title; saved to ``path`` and closed."""
    from ..io.plots import _plt

    for a in np.ravel(axes):
        a.grid(alpha=0.3)
        a.legend(fontsize=legend_size, loc="upper right")
    fig.suptitle(title)
    save_figure(fig, path, dpi=110)
    _plt().close(fig)


def _filtered_panel(a: Any, t: np.ndarray, raw: tuple[np.ndarray, str, dict], used: np.ndarray,
                    nominal: np.ndarray, **labels: str) -> None:
    """One signal as the controller saw it (``raw``: values, label, line style), the double
    compartment's output and the nominal, then ``a.set(**labels)``."""
    a.plot(t, raw[0], label=raw[1], **raw[2])
    a.plot(t, used, lw=1, label="double compartment output")
    a.plot(t, nominal, "k--", lw=1, label="nominal")
    a.set(xlabel="time [s]", **labels)


def figure_4(examples, path: Path) -> None:
    """Fig. 4 manner: q, dq, ddq (measured vs filtered) and desired vs deformed, noise-free."""
    from ..io.plots import robust_limits

    r = examples[("double_compartment", 0.0)]
    fig, ax = _figure(2, 2, figsize=(12, 7))
    z = _zoom(r)
    a = ax[0, 0]
    a.plot(r.t, r.q_nominal, "k--", lw=1, label="nominal $q^N$")
    a.plot(r.t, r.q, lw=1, label="realized $q^R$")
    a.plot(r.t, r.q_used, lw=1, ls=":", label="compartment output $S_2/\\tau$")
    a.set(xlabel="time [s]", ylabel="position [m]", title="(a) generalized coordinate")
    _filtered_panel(ax[0, 1], r.t[z], (r.dq_raw[z], "eq. 32a estimate", {"lw": 1}),
                    r.dq_used[z], r.dq_nominal[z], ylabel="velocity [m/s]",
                    title="(b) first derivative (zoom 5.0-5.6 s)")
    _filtered_panel(ax[1, 0], r.t[z], (r.ddq_raw[z], "eq. 32b estimate", {"lw": 1}),
                    r.ddq_real_used[z], r.ddq_nominal[z], ylabel="acceleration [m/s²]",
                    title="(c) second derivative (zoom)")
    a = ax[1, 1]
    a.plot(r.t, r.ddq_des, lw=1, label=r"desired $\ddot q^{Des}$")
    a.plot(r.t, r.ddq_def, lw=0.8, label=r"deformed $\ddot q^{Def}$")
    a.plot(r.t, r.ddq, lw=0.8, ls=":", label=r"realized $\ddot q^{R}$ (true)")
    a.set_ylim(*robust_limits(r.ddq_des, r.ddq_def, pct=99.8))
    a.set(xlabel="time [s]", ylabel="acceleration [m/s²]", title="(d) desired and deformed")
    _finish(fig, ax, "Fig. 4 (reproduction): RFPT + double compartment, van der Pol, noise-free",
            path)


def figure_5(examples, path: Path) -> None:
    """Fig. 5 manner: control force and tracking error, noise-free, every variant."""
    from ..io.plots import robust_limits

    fig, ax = _figure(2, 1, figsize=(11, 7), sharex=True)
    res = [examples[(v, 0.0)] for v in VARIANTS]
    for v, r in zip(VARIANTS, res, strict=True):
        ax[0].plot(r.t, r.u_applied, lw=0.8, color=COLORS[v], label=LABELS[v])
        ax[1].plot(r.t, r.error, lw=0.8, color=COLORS[v], label=LABELS[v])
    ax[0].set_ylim(*robust_limits(*[r.u_applied for r in res], pct=99.5))
    ax[0].set(ylabel="control force Q [N]", title="(a) control force")
    ax[1].set(xlabel="time [s]", ylabel="error $q^N - q^R$ [m]", title="(b) tracking error")
    ax[1].axvspan(10, 20, color="0.9", zorder=-1, label="steady state (last half)")
    _finish(fig, ax, "Fig. 5 (reproduction): van der Pol, noise-free", path)


def figure_6(examples, path: Path) -> None:
    """Fig. 6 manner: noisy measurement, raw vs filtered derivatives, accelerations, error, Q."""
    from ..io.plots import robust_limits

    r = examples[("double_compartment", NOISE_SIGMA)]
    re = examples[("exact_delay", NOISE_SIGMA)]
    z = _zoom(r)
    fig, ax = _figure(3, 2, figsize=(12, 10))
    grey = {"lw": 0.5, "color": "0.5"}
    _filtered_panel(ax[0, 0], r.t[z], (r.q_measured[z], "measured (σ = 5e-4 m)",
                                       {**grey, "lw": 0.6}), r.q_used[z], r.q_nominal[z],
                    ylabel="position [m]", title="(a) position measurement (zoom)")
    _filtered_panel(ax[0, 1], r.t[z], (r.dq_raw[z], "eq. 32a estimate", grey), r.dq_used[z],
                    r.dq_nominal[z], ylabel="velocity [m/s]", title="(b) velocity (zoom)")
    _filtered_panel(ax[1, 0], r.t[z], (r.ddq_raw[z], "eq. 32b estimate", grey),
                    r.ddq_real_used[z], r.ddq_nominal[z], ylabel="acceleration [m/s²]",
                    title="(c) acceleration (zoom)")
    a = ax[1, 1]
    a.plot(r.t[z], r.ddq_def[z], lw=0.6, color="0.5", label=r"deformed $\ddot q^{Def}$")
    a.plot(r.t[z], r.ddq_def_used[z], lw=1, label=r"filtered deformed $\ddot q^{SDef}$")
    a.plot(r.t[z], r.ddq_des[z], lw=1, label=r"desired $\ddot q^{Des}$")
    a.set(xlabel="time [s]", ylabel="acceleration [m/s²]",
          title="(d) desired and deformed (zoom)")
    for a, key, lw in ((ax[2, 0], "error", 0.8), (ax[2, 1], "u_applied", 0.4)):
        for v, res in (("exact_delay", re), ("double_compartment", r)):
            a.plot(res.t, getattr(res, key), lw=lw, color=COLORS[v], label=LABELS[v])
    ax[2, 0].set(xlabel="time [s]", ylabel="error [m]", title="(e) trajectory tracking error")
    ax[2, 1].set_ylim(*robust_limits(re.u_applied, r.u_applied, pct=99.0))
    ax[2, 1].set(xlabel="time [s]", ylabel="control force Q [N]",
                 title="(f) applied control force")
    _finish(fig, ax, "Fig. 6 (reproduction): van der Pol with position noise σ = 5e-4 m "
            "(seed 1)", path, legend_size=7)


def figure_summary(summary, path: Path) -> None:
    """Steady-state max error per case with the seed spread, next to the paper's."""
    from ..io.plots import _plt

    fig, ax = _figure(figsize=(10, 4.5))
    x = np.arange(len(VARIANTS))
    for j, (sigma, hatch) in enumerate(((0.0, ""), (NOISE_SIGMA, "//"))):
        med = [summary[(v, sigma)]["steady_state_max_error_median"] for v in VARIANTS]
        lo = [summary[(v, sigma)]["steady_state_max_error_min"] for v in VARIANTS]
        hi = [summary[(v, sigma)]["steady_state_max_error_max"] for v in VARIANTS]
        err = [np.subtract(med, lo), np.subtract(hi, med)]
        ax.bar(x + (j - 0.5) * 0.38, med, 0.36, yerr=err, capsize=3, hatch=hatch,
               color=[COLORS[v] for v in VARIANTS], edgecolor="k",
               label=f"σ = {sigma:g} m" + (" (median, min-max over seeds)" if sigma else ""))
    for v, key in (("exact_delay", 0), ("double_compartment", 1)):
        ax.plot([key - 0.45, key + 0.45], [PAPER[v]["steady_state_max_error"]] * 2, "k--", lw=2)
    ax.plot([], [], "k--", lw=2, label="paper (noise-free, Fig. 5)")
    ax.set_xticks(x, [LABELS[v].replace(", ", ",\n", 1) for v in VARIANTS], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("steady-state max |e| [m] (last 10 s)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title("van der Pol: steady-state tracking error, reproduction vs paper")
    save_figure(fig, path, dpi=110)
    _plt().close(fig)


# --- report ----------------------------------------------------------------------------------
def _fmt(d: dict[str, float], key: str) -> str:
    if d["n"] == 1:
        return f"{d[key + '_median']:.4f}"
    return f"{d[key + '_median']:.4f} [{d[key + '_min']:.4f}–{d[key + '_max']:.4f}]"


def write_report(summary, n_seeds: int, elapsed_s: float, path: Path) -> None:
    """``report.md``: our numbers next to the paper's, and why they differ."""
    sc = load_scenario("vdp_double_compartment")
    tau = sc.controller.tau
    amp, omega = sc.trajectory.amplitude, sc.trajectory.omega
    lag_error = 2 * tau * amp * omega  # |dq_N| max times the low-frequency delay 2 tau (eq. 29)
    ed0 = summary[("exact_delay", 0.0)]
    dc0 = summary[("double_compartment", 0.0)]
    al0 = summary[("double_compartment_aligned", 0.0)]
    edn = summary[("exact_delay", NOISE_SIGMA)]
    dcn = summary[("double_compartment", NOISE_SIGMA)]
    aln = summary[("double_compartment_aligned", NOISE_SIGMA)]
    ctn = summary[("ctc", NOISE_SIGMA)]
    gentle = load_scenario("vdp_gentle_start").simulate().metrics()
    lines = [
        "# Reproduction of the van der Pol simulation (paper §4.1, Figs. 4–6)",
        "",
        f"Generated by `rfpt reproduce vdp` in {elapsed_s:.1f} s. Settings: Table 1 (exact plant,"
        " approximate model), Λ = 16 s⁻¹, K_c = 1e5, B_c = −1, A_c = 0.9/K_c, δt = τ = 1 ms, "
        f"q_N(t) = {amp:g} sin({omega:g} t) m for 20 s from rest, eq. 32 derivatives on the "
        "sampled position, exact ZOH compartments with a quiet past, 4 RK4 sub-steps per cycle "
        "(docs/conventions.md §3). e = q_N − q on the true position; steady state = last 10 s. "
        f"Noisy cases: σ = {NOISE_SIGMA:g} m, seeds 1–{n_seeds}, shown as median "
        "[min–max]. Nothing was tuned to the paper's numbers.",
        "",
        "| case | σ [m] | max error [m] | steady-state max error [m] | paper max | paper steady |",
        "|---|---|---|---|---|---|",
    ]
    for sigma in (0.0, NOISE_SIGMA):
        for v in VARIANTS:
            d = summary[(v, sigma)]
            paper = PAPER.get(v) if sigma == 0.0 else None
            pm = f"{paper['max_error']:.3f}" if paper else "–"
            ps = f"{paper['steady_state_max_error']:.3f}" if paper else "–"
            lines.append(f"| {LABELS[v]} | {sigma:g} | {_fmt(d, 'max_error')} | "
                         f"{_fmt(d, 'steady_state_max_error')} | {pm} | {ps} |")
    ratio_n = edn["steady_state_max_error_median"] / dcn["steady_state_max_error_median"]
    lines += [
        "",
        "## Where the reproduction agrees, where it does not, and why",
        "",
        f"- **Double compartment, noise-free: agrees.** Steady-state max error "
        f"{dc0['steady_state_max_error_median']:.4f} m against the paper's 0.025 m. Most of it "
        f"is the lag the compartments put on q and q̇: at low frequency they delay by 2τ "
        f"(eq. 29), and 2τ·A·ω = {lag_error:.4f} m is the error a 2τ-late copy of the "
        "nominal sine would show.",
        f"- **Exact delay, noise-free: does not agree.** We get "
        f"{ed0['steady_state_max_error_median']:.4f} m steady state, the paper 0.082 m. With "
        "unfiltered, one-cycle-old signals and no noise, the iteration tracks almost "
        "perfectly in our simulation. The paper does not give its trajectory, the alignment "
        "of its samples or how it got its velocity and acceleration "
        "(docs/conventions.md §3.1–3.3), "
        "so we cannot tell which of these makes its exact-delay case worse. What we can say: "
        f"with noise, our exact-delay steady-state error is "
        f"{edn['steady_state_max_error_median']:.4f} m, the same order as the paper's 0.082 m, "
        "as if the paper's 'noise-free' exact-delay curve carried measurement or estimation "
        "noise (one possible reading, not a finding).",
        f"- **With noise (σ = 5e-4 m), the compartments help, as the paper says.** Exact delay "
        f"{edn['steady_state_max_error_median']:.4f} m against double compartment "
        f"{dcn['steady_state_max_error_median']:.4f} m steady state, a factor of "
        f"{ratio_n:.1f}. The eq. 32b acceleration estimate carries noise of σ·√46/δt² ≈ "
        f"{NOISE_SIGMA * 46 ** 0.5 / 1e-6:.0f} m/s², and the iteration feeds that straight "
        "into the control force unless it is filtered.",
        f"- **Maximum error (the start-up transient): does not agree.** We get "
        f"{ed0['max_error_median']:.3f} m (exact delay) and {dc0['max_error_median']:.3f} m "
        "(double compartment), the paper 0.274 m and 0.147 m. The plant starts at rest while "
        f"q̇_N(0) = {amp * omega:g} m/s, so the first tenths of a second dominate the maximum, "
        "and they depend on the trajectory and start state the paper leaves open. On the "
        "gently starting scenario `vdp_gentle_start` (same sine under a 2 s quintic ramp, "
        f"σ = 5e-4 m, seed 1) the double compartment's maximum error is {gentle.max_error:.4f} m "
        f"and its steady-state one {gentle.steady_state_max_error:.4f} m: the start, not the "
        "filter, makes the maximum.",
        f"- **Beyond the paper: time-aligned compartments.** Passing q_N and q̇_N through "
        "the same compartments takes the lag out of the error rule and keeps the filtering: "
        f"{al0['steady_state_max_error_median']:.4f} m noise-free, "
        f"{aln['steady_state_max_error_median']:.4f} m with noise.",
        f"- **Baseline.** Plain computed torque with the approximate model reaches "
        f"{ctn['steady_state_max_error_median']:.4f} m with noise. It uses no realized "
        "acceleration, so the 1/δt² noise of eq. 32b never reaches it; what the iteration "
        "gains against the model error it pays back in noise unless the pair is filtered.",
        "",
        "Figures: `fig4_states.png`, `fig5_force_error.png`, `fig6_noisy.png`, "
        "`summary_steady_state.png`. Numbers: `metrics.json`.",
    ]
    write_text(path, "\n".join(lines) + "\n")


def reproduce_vdp(out: Path, n_seeds: int = 5) -> dict[str, Any]:
    """Run the reproduction and write figures, ``metrics.json`` and ``report.md`` to ``out``."""
    t0 = time.perf_counter()
    check_out(out)
    rows, examples = run_cases(n_seeds)
    summary = summarize(rows)
    metrics = {"paper": PAPER, "cases": rows}
    with output_folder(out, command="rfpt reproduce vdp") as folder:
        write_json(folder / "metrics.json", metrics, indent=2)
        figure_4(examples, folder / "fig4_states.png")
        figure_5(examples, folder / "fig5_force_error.png")
        figure_6(examples, folder / "fig6_noisy.png")
        figure_summary(summary, folder / "summary_steady_state.png")
        write_report(summary, n_seeds, time.perf_counter() - t0, folder / "report.md")
    print(f"rfpt reproduce vdp: {len(rows)} runs; wrote {out / 'metrics.json'}, "
          f"{out / 'report.md'} and 4 figures in {time.perf_counter() - t0:.1f} s")
    return metrics
