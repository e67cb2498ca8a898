"""Reproduction of the DC motor experiment in simulation (paper §4.2, Figs. 8-10, Table 2),
with the digital-controller effects the paper could not simulate.

Runs the shipped motor scenarios (FIT0185 from Table 2, quadrature encoder of 8384 counts per
revolution, 8-bit PWM through an H-bridge, quasi model-free RFPT of eq. 33 with τ = 5 δt,
Λ = 15 s⁻¹, K_c = 1e6, A_c = 0.6/K_c), unloaded and with the 0.822 N/mm spring, for the exact
delay, the double compartment and the time-aligned double compartment:

- the ideal fixed cycle (deterministic: the encoder is noise-free, so no seed);
- a "realistic MCU" timing (jitter, read and output latency, rare overruns; several seeds);
- the B_c sign / drive polarity question (docs/conventions.md §3.8);
- a study of the steady-state error against jitter, latencies and missed cycles.

Writes figures in the manner of Figs. 8, 9 and 10, ``metrics.json`` and ``report.md``.
Nothing is tuned to the paper's numbers.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._output import check_out, output_folder, save_figure, write_json, write_text
from .._progress import start_bar
from .._validate import fits_in_memory
from ..controllers import Guards
from ..sim._loop import M_MISSED_CYCLES
from ..sim._simulate import log_bytes
from ._scenario import Scenario, load_scenario

PAPER = {
    "source": "Varga, Horvath, Tar, Actuators 2025, 14, 490, §4.2, Figs. 9-10 (measured)",
    "unloaded": {"steady_state_max_error": 0.002},
    "spring": {"steady_state_max_error": 0.003, "spring_stiffness_n_per_mm": 0.822},
    "encoder_resolution_rad": 0.00075,
    "controller": {"tau_s": 0.005, "dt_s": 0.001, "lambda_per_s": 15.0, "k_c": 1.0e6,
                   "b_c": 1.0, "a_c": 0.6e-6, "model": "Q = ddq_def (eq. 33)"},
    "motor_table_2": {"no_load_speed_rpm": 83.0, "no_load_current_a": 0.35,
                      "stall_torque_kg_cm": 45.0, "stall_current_a": 7.0, "gear_ratio": 131,
                      "encoder_cpr": 2096},
}
"""The paper's numbers: measured steady-state max errors [rad] and the settings of §4.2."""

VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned")
STUDY_VARIANTS = ("exact_delay", "double_compartment")
LABELS = {
    "exact_delay": "exact delay (raw eq. 32)",
    "double_compartment": "double compartment (paper)",
    "double_compartment_aligned": "double compartment, aligned nominal",
}
COLORS = {"exact_delay": "C3", "double_compartment": "C0", "double_compartment_aligned": "C2"}
LOADS = {"none": "motor_double_compartment", "spring": "motor_double_compartment_spring"}

REALISTIC_TIMING = {"jitter": "uniform", "jitter_scale": 5.0e-5, "jitter_model": "timer",
                    "read_latency": 1.0e-4, "output_latency": 2.0e-4,
                    "miss_probability": 1.0e-3}
"""The assumed 'realistic MCU' timing (as in ``motor_double_compartment_spring_jitter``)."""

STUDY = (
    ("jitter (uniform, timer), nominal dt", "jitter_scale",
     [0.0, 5.0e-5, 1.0e-4, 2.0e-4, 4.0e-4],
     lambda v: {"jitter": "uniform" if v else "none", "jitter_scale": v}),
    ("jitter (uniform, timer), measured dt", "jitter_scale",
     [1.0e-4, 4.0e-4],
     lambda v: {"jitter": "uniform", "jitter_scale": v, "controller_dt": "measured"}),
    ("encoder read latency", "read_latency", [1.0e-4, 2.5e-4, 5.0e-4],
     lambda v: {"read_latency": v}),
    ("output (computation-to-PWM) latency", "output_latency", [1.0e-4, 2.5e-4, 5.0e-4],
     lambda v: {"output_latency": v}),
    ("missed cycles", "miss_probability", [1.0e-3, 1.0e-2, 5.0e-2],
     lambda v: {"miss_probability": v}),
)
"""The timing study: (effect, parameter, levels, timing table for a level)."""


def case_scenario(variant: str, load: str, timing: dict[str, Any] | None = None,
                  duration: float | None = None, **overrides: Any) -> Scenario:
    """The shipped motor scenario of a load case with the variant and timing set."""
    ov: dict[str, Any] = {"controller.variant": variant}
    for k, v in (timing or {}).items():
        ov[f"timing.{k}"] = v
    if duration is not None:
        ov["duration"] = duration
    ov.update(overrides)
    sc = load_scenario(LOADS[load]).with_overrides(ov)
    # the paper's controller: no runtime guards (the shipped ones are calibrated for one
    # variant and timing, docs/guards.md)
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller,
                                                                  guards=Guards()))


def _row(sc: Scenario, res, load: str, seed: int | None, group: str) -> dict[str, Any]:
    m = res.metrics()
    u = np.abs(res.u_applied)
    half = len(u) // 2
    return {"variant": sc.controller.variant, "noise_sigma": sc.sensor.noise_sigma,
            "seed": seed, "max_error": m.max_error,
            "steady_state_max_error": m.steady_state_max_error, "load": load,
            "timing": sc.timing.effects(), "group": group, "rms_error": m.rms_error,
            "diverged": m.diverged, "b_c": sc.controller.b_c, "polarity": sc.actuator.polarity,
            "steady_state_saturated_fraction": float(np.mean(u[half:] >= sc.actuator.pwm_max)),
            "missed_cycles": int(res.metrics_array[M_MISSED_CYCLES])}


def _run(sc: Scenario, load: str, seeds: list[int | None], group: str, rows: list,
         bar: Any = None) -> Any:
    first = None
    for seed in seeds:
        res = sc.simulate(seed=0 if seed is None else seed)
        if bar is not None:
            bar.update(1)
        rows.append(_row(sc, res, load, seed, group))
        if first is None:
            first = res
    return first


def run_cases(n_seeds: int, duration: float | None = None) -> tuple[list[dict[str, Any]],
                                                                     dict[Any, Any]]:
    """Every case; returns the metrics rows and example runs for the figures."""
    rows: list[dict[str, Any]] = []
    examples: dict[Any, Any] = {}
    seeds: list[int | None] = list(range(1, n_seeds + 1))
    n_study = sum(len(STUDY_VARIANTS) * (n_seeds if any(
        k in timing_of(level) for k in ("jitter_scale", "miss_probability")) and level else 1)
        for _, _, levels, timing_of in STUDY for level in levels)
    bar = start_bar(len(LOADS) * len(VARIANTS) * (1 + n_seeds) + 2 + n_study,
                    "reproduce motor", unit="run")
    for load in LOADS:
        for variant in VARIANTS:
            sc = case_scenario(variant, load, duration=duration)
            examples[("ideal", load, variant)] = _run(sc, load, [None], "ideal", rows, bar)
            sc = case_scenario(variant, load, REALISTIC_TIMING, duration=duration)
            examples[("realistic", load, variant)] = _run(sc, load, seeds, "realistic", rows,
                                                          bar)
    for polarity in (1, -1):  # the paper's B_c = +1 with either drive polarity
        sc = case_scenario("double_compartment", "none", duration=duration,
                           **{"controller.b_c": 1, "actuator.polarity": polarity})
        examples[("paper_bc", polarity)] = _run(sc, "none", [None], "paper_b_c", rows, bar)
    for _, _, levels, timing_of in STUDY:
        for level in levels:
            timing = timing_of(level)
            random = any(k in timing for k in ("jitter_scale", "miss_probability")) and level
            for variant in STUDY_VARIANTS:
                sc = case_scenario(variant, "none", timing, duration=duration)
                _run(sc, "none", seeds if random else [None], "study", rows, bar)
    bar.close()
    return rows, examples


def _stats(values: list[float]) -> dict[str, float]:
    v = np.array(values, dtype=float)
    return {"n": int(v.size), "median": float(np.median(v)), "min": float(v.min()),
            "max": float(v.max())}


def _select(rows, **kw) -> list[dict[str, Any]]:
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def _study_errors(rows, variant: str, timing: dict[str, Any]) -> list[float]:
    """Steady-state max errors of the timing study's runs of ``variant`` with ``timing``."""
    return [r["steady_state_max_error"]
            for r in _select(rows, group="study", variant=variant, timing=timing)]


def _fmt(s: dict[str, float], digits: int = 4) -> str:
    if s["n"] == 1:
        return f"{s['median']:.{digits}f}"
    return f"{s['median']:.{digits}f} [{s['min']:.{digits}f}–{s['max']:.{digits}f}]"


# --- figures ---------------------------------------------------------------------------------
def _zoom(res, t0: float, t1: float):
    return (res.t >= t0) & (res.t <= t1)


def figure_8(res, path: Path, title: str) -> None:
    """Fig. 8 manner: encoder position (quantization visible), raw vs filtered velocity and
    acceleration estimates, phase trajectory."""
    from ..io.plots import _plt, robust_limits

    plt = _plt()
    t_end = res.t[-1]
    t0 = min(10.0, 0.5 * t_end)
    z = _zoom(res, t0, t0 + 0.6)
    zq = _zoom(res, t0, t0 + 0.05)
    fig, ax = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    a = ax[0, 0]
    a.step(res.t[zq], res.q_measured[zq], where="post", lw=1, label="encoder (8384 counts/rev)")
    a.plot(res.t[zq], res.q[zq], lw=1, label="true shaft angle")
    a.plot(res.t[zq], res.q_nominal[zq], "k--", lw=1, label="nominal $q^N$")
    a.set(xlabel="time [s]", ylabel="position [rad]",
          title=f"(a) position measurement (zoom {t0:g}–{t0 + 0.05:g} s)")
    a = ax[0, 1]
    a.plot(res.t[z], res.dq_raw[z], lw=0.5, color="0.55", label="eq. 32a estimate")
    a.plot(res.t[z], res.dq_used[z], lw=1.2, label="double compartment output")
    a.plot(res.t[z], res.dq_nominal[z], "k--", lw=1, label="nominal")
    a.set_ylim(*robust_limits(res.dq_raw[z], res.dq_nominal[z], pct=99.0))
    a.set(xlabel="time [s]", ylabel="velocity [rad/s]", title="(b) velocity estimation")
    a = ax[1, 0]
    a.plot(res.t[z], res.ddq_raw[z], lw=0.4, color="0.55", label="eq. 32b estimate")
    a.plot(res.t[z], res.ddq_real_used[z], lw=1.2, label="double compartment output")
    a.plot(res.t[z], res.ddq_nominal[z], "k--", lw=1, label="nominal")
    a.set_ylim(*robust_limits(res.ddq_real_used[z], res.ddq_nominal[z], pct=99.5, pad=0.6))
    a.set(xlabel="time [s]", ylabel="acceleration [rad/s²]",
          title="(c) acceleration estimation (raw spikes clipped from view)")
    a = ax[1, 1]
    a.plot(res.q_measured, res.dq_used, lw=0.6, label="realized (encoder, filtered velocity)")
    a.plot(res.q_nominal, res.dq_nominal, "k--", lw=1, label="nominal")
    a.set(xlabel="position [rad]", ylabel="velocity [rad/s]", title="(d) phase trajectory")
    for a in ax.ravel():
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def figure_9(res, path: Path, title: str, pwm_max: float) -> None:
    """Fig. 9/10 manner: deformed vs desired accelerations with the actuator limits, error."""
    from ..io.plots import _plt, robust_limits

    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True, constrained_layout=True)
    a = ax[0]
    a.plot(res.t, res.ddq_def, lw=0.6, label=r"deformed $\ddot q^{Def}$ (= Q, eq. 33)")
    a.plot(res.t, res.ddq_des, lw=0.8, label=r"desired $\ddot q^{Des}$")
    for s in (1, -1):
        a.axhline(s * pwm_max, color="r", ls="--", lw=1,
                  label="actuator limits ±255" if s > 0 else None)
    lo, hi = robust_limits(res.ddq_def, res.ddq_des, pct=99.8)
    a.set_ylim(min(lo, -1.3 * pwm_max), max(hi, 1.3 * pwm_max))
    a.set(ylabel="acceleration [rad/s²] / PWM counts",
          title="(a) deformed and desired acceleration commands")
    a = ax[1]
    a.plot(res.t, res.error, lw=0.7, label="$q^N - q$ (true angle)")
    half = res.t[len(res.t) // 2]
    a.axvspan(half, res.t[-1], color="0.92", zorder=-1, label="steady state (last half)")
    a.set_ylim(*robust_limits(res.error[len(res.t) // 10:], pct=100, pad=0.3))
    a.set(xlabel="time [s]", ylabel="error [rad]", title="(b) trajectory tracking error")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def figure_study(rows, path: Path) -> None:
    """Steady-state error against each timing effect's level, both variants."""
    from ..io.plots import _plt

    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(15, 4), constrained_layout=True, sharey=True)
    panels = [("jitter_scale", "jitter half-width [ms]", 1e3), ("read_latency",
              "read latency [ms]", 1e3), ("output_latency", "output latency [ms]", 1e3),
              ("miss_probability", "missed-cycle probability", 1.0)]
    base = {v: _stats([r["steady_state_max_error"] for r in
                       _select(rows, group="ideal", load="none", variant=v)])["median"]
            for v in STUDY_VARIANTS}
    for a, (key, label, scale) in zip(axes, panels, strict=True):
        for v in STUDY_VARIANTS:
            xs, ys, lo, hi = [0.0], [base[v]], [base[v]], [base[v]]
            levels = sorted({r["timing"][key] for r in rows if r["group"] == "study"
                             and r["variant"] == v and key in r["timing"]
                             and r["timing"].get("controller_dt") is None})
            for lev in levels:
                sel = [r["steady_state_max_error"] for r in rows if r["group"] == "study"
                       and r["variant"] == v and r["timing"].get(key) == lev
                       and r["timing"].get("controller_dt") is None]
                s = _stats(sel)
                xs.append(lev * scale)
                ys.append(s["median"])
                lo.append(s["min"])
                hi.append(s["max"])
            a.errorbar(xs, ys, yerr=[np.subtract(ys, lo), np.subtract(hi, ys)], marker="o",
                       capsize=3, color=COLORS[v], label=LABELS[v])
        a.set(xlabel=label, yscale="log")
        a.grid(alpha=0.3)
    axes[0].set_ylabel("steady-state max |e| [rad]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Unloaded motor: steady-state tracking error against digital-controller "
                 "effects (median, min–max over seeds)")
    save_figure(fig, path, dpi=110)
    plt.close(fig)


# --- report ----------------------------------------------------------------------------------
def _timing_label(timing: dict[str, Any]) -> str:
    if not timing:
        return "none"
    parts = []
    for k, v in timing.items():
        if k in ("jitter_scale", "read_latency", "output_latency"):
            parts.append(f"{k} {v * 1e6:g} µs")
        elif k == "jitter_model":
            continue
        else:
            parts.append(f"{k} {v}")
    return ", ".join(parts)


def write_report(rows, n_seeds: int, elapsed_s: float, path: Path, duration: float) -> None:
    """``report.md``: our numbers next to the paper's, the timing study and explanations."""
    from ..plants import MotorParameters, steady_state

    sc = load_scenario(LOADS["none"])
    scs = load_scenario(LOADS["spring"])
    info = sc.plant.info
    params = MotorParameters(**{k: info[k] for k in MotorParameters._fields})
    nl = steady_state(params, params.pwm_max)
    st = steady_state(params, params.pwm_max, blocked=True)
    tr = sc.trajectory
    quantum = sc.sensor.quantum
    lines = [
        "# DC motor experiment in simulation (paper §4.2, Figs. 8–10)",
        "",
        f"Generated by `rfpt reproduce motor` in {elapsed_s:.1f} s ({len(rows)} runs of "
        f"{duration:g} s). Nothing was tuned to the paper's numbers.",
        "",
        "## Setting",
        "",
        "- **Motor** (FIT0185, Table 2) at the output shaft, R = "
        f"{params.resistance:.3f} Ω, k_e = {params.back_emf_constant:.3f} V·s/rad, k_t = "
        f"{params.torque_constant:.3f} N·m/A (derived); J = {params.inertia:.4f} kg·m², "
        f"L = {params.inductance * 1e3:g} mH, Coulomb {params.coulomb_friction:.3f} N·m "
        f"(tanh, w_c = {params.coulomb_speed:g} rad/s), viscous "
        f"{params.viscous_friction:.4f} N·m·s/rad (assumed or split by assumption; see the "
        "scenario files). At 12 V the model runs at "
        f"{nl['speed'] * 60 / (2 * math.pi):.1f} RPM no-load drawing {nl['current']:.3f} A "
        f"(Table 2: 83 RPM ± 10 %, 0.350 A) and stalls at {st['torque'] / 0.0980665:.1f} kg·cm "
        f"with {st['current']:.2f} A (Table 2: 45.0 kg·cm, 7.0 A).",
        f"- **Spring**: 0.822 N/mm on an assumed 20 mm lever arm, linearized: "
        f"{scs.plant.info['spring_stiffness']:.3f} N·m/rad.",
        f"- **Encoder**: 8384 counts/rev (2096 CPR × 4), {quantum:.3e} rad per count, counting "
        "the true angle (floor to whole counts); no other noise. Velocity and acceleration by "
        "eq. 32 on the counts; the compartments filter the estimates, not q (§4.2, "
        "docs/conventions.md §3.10).",
        "- **Drive**: eq. 34, 8-bit signed PWM from 12 V, averaged H-bridge.",
        "- **Controller**: eq. 33 with A_m = 1, B_m = 0 (Q = q̈Def in PWM counts), "
        "τ = 5 ms, δt = 1 ms, Λ = 15 s⁻¹, K_c = 1e6, A_c = 0.6/K_c, **B_c = −1 with polarity "
        "+1** (see below).",
        f"- **Trajectory** (the paper gives none): q_N = {tr.amplitude:g} sin({tr.omega:g} t) "
        f"rad under a {tr.ramp_time:g} s quintic ramp from rest; peak speed "
        f"{tr.amplitude * tr.omega:.2f} rad/s = "
        f"{100 * tr.amplitude * tr.omega / nl['speed']:.0f} % of the no-load speed.",
        f"- Errors e = q_N − q on the true angle [rad]; steady state = last half "
        f"({duration / 2:g} s). Randomness enters only through the timing effects: those "
        f"cases use seeds 1–{n_seeds}, shown as median [min–max].",
        "",
        "## Steady-state max error against the paper",
        "",
        "| load | variant | ideal fixed cycle | realistic MCU timing | paper (measured) |",
        "|---|---|---|---|---|",
    ]
    for load in LOADS:
        paper = PAPER["unloaded" if load == "none" else "spring"]["steady_state_max_error"]
        for v in VARIANTS:
            ideal = _stats([r["steady_state_max_error"] for r in
                            _select(rows, group="ideal", load=load, variant=v)])
            real = _stats([r["steady_state_max_error"] for r in
                           _select(rows, group="realistic", load=load, variant=v)])
            p = f"≈ {paper:g}" if v == "double_compartment" else "–"
            lines.append(f"| {load} | {LABELS[v]} | {_fmt(ideal)} | {_fmt(real)} | {p} |")
    lines += [
        "",
        f"Realistic MCU timing (assumed): {_timing_label(REALISTIC_TIMING)}.",
        "",
        "| load | variant | max error, ideal | steady-state saturated share, ideal |",
        "|---|---|---|---|",
    ]
    for load in LOADS:
        for v in VARIANTS:
            r = _select(rows, group="ideal", load=load, variant=v)[0]
            lines.append(f"| {load} | {LABELS[v]} | {r['max_error']:.4f} | "
                         f"{100 * r['steady_state_saturated_fraction']:.0f} % |")
    bc = {r["polarity"]: r for r in _select(rows, group="paper_b_c")}
    lines += [
        "",
        "## The sign of B_c and the drive polarity",
        "",
        "With a drive whose positive PWM accelerates positively, F′ = ∂q̈R/∂q̈Def > 0 and "
        "G′ ≈ 1 + B_c·A_c·K_c·F′: the iteration contracts only for B_c = −1. The paper's "
        "B_c = +1 (double compartment, unloaded):",
        "",
        f"- polarity +1: steady-state max error {bc[1.0]['steady_state_max_error']:.4g} rad, "
        f"PWM at the limit {100 * bc[1.0]['steady_state_saturated_fraction']:.0f} % of the "
        "steady state (q̈Def runs to the false fixed point −K_c"
        + (", the run diverged" if bc[1.0]["diverged"] else "") + ");",
        f"- polarity −1 (motor leads or encoder channels swapped): "
        f"{bc[-1.0]['steady_state_max_error']:.4g} rad, the same as B_c = −1 with polarity +1. "
        "So the paper's setup most likely had the reversed polarity; the shipped scenarios use "
        "the equivalent B_c = −1, polarity +1 and say so.",
        "",
        "## Digital-controller effects (unloaded, one effect at a time)",
        "",
        "| effect | level | exact delay | double compartment |",
        "|---|---|---|---|",
    ]
    cells = [_fmt(_stats([r["steady_state_max_error"] for r in
                          _select(rows, group="ideal", load="none", variant=x)]))
             for x in STUDY_VARIANTS]
    lines.append(f"| none (ideal fixed cycle) | – | {cells[0]} | {cells[1]} |")
    for name, key, levels, timing_of in STUDY:
        for level in levels:
            want = _effects_of(timing_of(level))
            cells = []
            for x in STUDY_VARIANTS:
                sel = _study_errors(rows, x, want)
                cells.append(_fmt(_stats(sel)) if sel else "–")
            unit = f"{level * 1e6:g} µs" if key != "miss_probability" else f"{level:g}"
            lines.append(f"| {name} | {unit} | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "## What the numbers say, and why they differ from the paper",
        "",
        "- **Double compartment vs exact delay.** The encoder quantum of 7.5e-4 rad makes the "
        "eq. 32b acceleration estimate jump by multiples of q_Res/δt² ≈ 750 rad/s² (in PWM "
        "counts after eq. 33, three times the actuator range). Fed raw into the deformation "
        "(exact delay) the PWM chatters between its limits and the error is several times "
        "larger; the compartments on the estimates remove this, as §4.2 reports.",
        "- **Against the paper's ≈ 0.002 / 0.003 rad.** The simulated double-compartment "
        "steady-state error is of the same order but larger (see the table). It is dominated "
        "by the quantization: a few counts of error, largest around the velocity reversals "
        "where the smoothed Coulomb friction switches. The paper's trajectory, the real "
        "motor's friction and inertia, and how the paper measured its error (most likely on "
        "the encoder counts, i.e. quantized, while we use the true angle) are unknown; any of "
        "them moves the number by a count or two (1 count = 7.5e-4 rad). The spring adds "
        "little, as in the paper.",
        "- **Timing effects with the nominal δt (what a timer-driven firmware does).** "
        "A jitter ε makes the sample a position error of about |q̇|·ε, which eq. 32b "
        "amplifies by 1/δt². The double compartment shrugs off uniform jitter up to ±400 µs "
        "(40 % of the cycle), the exact delay roughly doubles its error at ±400 µs "
        "(statements about the default 20 s run). Read and output "
        "latencies up to half a cycle change little: the iteration learns a consistent delay "
        "away, since it only compares the response with the command of one cycle ago. Missed "
        "cycles matter most: each one gives eq. 32 an interval of 2δt taken as δt, a spike in "
        "the velocity and acceleration estimates; at 1 % of the cycles the double "
        "compartment's error grows by about two thirds, at 5 % it is several times larger. At the "
        "levels of a Cortex-M7 loop (tens of µs, rare overruns) the effects are small, in line "
        "with the paper's statement that the neglected details do not play a significant role.",
        "- **Measured instants.** With `controller_dt = \"measured\"` the controller gets "
        "each sample's spacing: eq. 32a is evaluated on the unequally spaced samples, eq. 32b "
        "stays per nominal cycle (docs/conventions.md §3.11: eq. 32b's own unequal-spacing "
        "weights change every cycle and turn quantization error into low-frequency "
        "acceleration error, which the per-cycle deformation integrates; writing the mean "
        "measured period into eq. 32 was worse still). Steady-state max error, measured / "
        "nominal δt at the same jitter: " + _measured_vs_nominal(rows) + ".",
        "",
        "Figures: `fig8_unloaded.png`, `fig9_unloaded.png`, `fig10_spring.png`, "
        "`fig10_spring_realistic_timing.png`, `timing_study.png`. Numbers: `metrics.json`.",
    ]
    write_text(path, "\n".join(lines) + "\n")


def _measured_vs_nominal(rows: list[dict[str, Any]]) -> str:
    """'variant at level: ratio' of the study's measured-dt rows to its nominal-dt rows."""
    parts = []
    measured = next(s for s in STUDY if s[0].endswith("measured dt"))
    nominal = next(s for s in STUDY if s[0].endswith("nominal dt"))
    for level in measured[2]:
        for x in STUDY_VARIANTS:
            pair = []
            for study in (measured, nominal):
                sel = _study_errors(rows, x, _effects_of(study[3](level)))
                pair.append(_stats(sel)["median"] if sel else float("nan"))
            parts.append(f"{x} at ±{level * 1e6:g} µs {pair[0] / pair[1]:.2f}x")
    return ", ".join(parts)


def _effects_of(timing: dict[str, Any]) -> dict[str, Any]:
    """The ``effects()`` dictionary a ``[timing]`` table produces (to match study rows)."""
    from ..sim import Timing

    return Timing(**timing).effects()


def reproduce_motor(out: Path, n_seeds: int = 5, duration: float | None = None) -> dict:
    """Run the motor reproduction and write figures, ``metrics.json`` and ``report.md``.

    Parameters
    ----------
    out : Path
        Output folder (created).
    n_seeds : int
        Seeds per case where randomness enters (the timing effects), >= 1.
    duration : float, optional
        Simulated time per run [s]; default: the scenarios' 20 s.
    """
    if n_seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_seeds}")
    if duration is not None and not (math.isfinite(duration) and duration >= 0.1):
        raise ValueError(f"--duration must be >= 0.1 s, got {duration}")
    base = load_scenario(LOADS["none"])
    dur = float(duration if duration is not None else base.duration)
    n_cycles = int(round(dur / base.controller.dt))
    fits_in_memory("--duration", dur, len(LOADS) * 4 * log_bytes(n_cycles),
                   f"the time series of the runs it keeps, {n_cycles} cycles each")
    check_out(out)
    t0 = time.perf_counter()
    rows, ex = run_cases(n_seeds, duration)
    metrics = {"paper": PAPER, "cases": rows}
    pwm = base.actuator.pwm_max
    with output_folder(out, command="rfpt reproduce motor") as folder:
        write_json(folder / "metrics.json", metrics, indent=2)
        figure_8(ex[("ideal", "none", "double_compartment")], folder / "fig8_unloaded.png",
                 "Fig. 8 (simulation): RFPT + double compartment, FIT0185 model, no load")
        figure_9(ex[("ideal", "none", "double_compartment")], folder / "fig9_unloaded.png",
                 "Fig. 9 (simulation): no load", pwm)
        figure_9(ex[("ideal", "spring", "double_compartment")], folder / "fig10_spring.png",
                 "Fig. 10 (simulation): spring load k = 0.822 N/mm", pwm)
        figure_9(ex[("realistic", "spring", "double_compartment")],
                 folder / "fig10_spring_realistic_timing.png",
                 "Fig. 10 with realistic MCU timing (jitter, latencies, overruns; seed 1)", pwm)
        figure_study(rows, folder / "timing_study.png")
        write_report(rows, n_seeds, time.perf_counter() - t0, folder / "report.md", dur)
    print(f"rfpt reproduce motor: {len(rows)} runs; wrote {out / 'metrics.json'}, "
          f"{out / 'report.md'} and 5 figures in {time.perf_counter() - t0:.1f} s")
    return metrics
