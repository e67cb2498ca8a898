"""The figures of the DC motor reproduction, in the manner of the paper's Figs. 8-10, and the
timing study's figure (``rfpt.experiments.reproduce_motor``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._output import save_figure
from ._motor_cases import COLORS, LABELS, STUDY_VARIANTS, _select, _stats

__all__ = ["figure_8", "figure_9", "figure_study"]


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
