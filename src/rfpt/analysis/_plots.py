"""Figures of the analysis toolkit (matplotlib, Agg backend, imported only here)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._output import save_figure
from . import _convergence_maps as cm
from . import _filters as fl


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    _plt().close(fig)
    return path


def _mark_omega(ax, label: bool = True) -> None:
    ax.axvline(fl.PAPER_OMEGA, color="tab:red", ls=":", lw=1.2,
               label=r"paper's $\Omega$ = 12 s$^{-1}$" if label else None)


# --------------------------------------------------------------------------------------------
# filters
# --------------------------------------------------------------------------------------------

def plot_low_frequency(tau: float, n: int, path: Path) -> Path:
    """Fig. 2: ``|T(i omega)|``, phase and phase delay at low frequency (linear omega axis)."""
    plt = _plt()
    w = np.linspace(0.05, 2.5 * fl.PAPER_OMEGA, 400)
    t_raw = fl.compartment_transfer_function(tau, n, normalized=False)
    r = fl.frequency_response(t_raw, w)
    fig, ax = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    ax[0].plot(w, r.magnitude * 1e3, color="tab:blue")
    ax[0].axhline(tau * 1e3 if n == 2 else np.nan, color="k", ls="--", lw=0.8,
                  label=r"$T(0)=\tau$ (eq. 24)")
    ax[0].set_ylabel(r"$|T(i\omega)|$ [ms]")
    ax[0].ticklabel_format(useOffset=False)
    ax[1].plot(w, np.degrees(r.phase), color="tab:blue")
    ax[1].set_ylabel(r"phase $\Phi$ [deg]")
    ax[2].plot(w, r.phase_delay * 1e3, color="tab:blue", label=r"$-\Phi/\omega$ (eq. 28)")
    ax[2].axhline(n * tau * 1e3, color="k", ls="--", lw=0.8, label=rf"${n}\tau$")
    ax[2].set_ylabel("phase delay [ms]")
    ax[2].set_xlabel(r"angular frequency $\omega$ [s$^{-1}$]")
    for a in ax:
        _mark_omega(a)
        a.grid(alpha=0.3)
    ax[0].legend(loc="lower left", fontsize=8)
    ax[2].legend(loc="lower left", fontsize=8)
    ax[2].set_ylim(n * tau * 1e3 * 0.99, n * tau * 1e3 * 1.002)
    fig.suptitle(f"Low-frequency part, {n} compartments, $\\tau$ = {tau * 1e3:g} ms (Fig. 2)")
    return _save(fig, path)


def plot_bode(tau: float, n: int, dt: float, path: Path) -> Path:
    """Fig. 3: Bode plot of the chain, continuous and discretized (exact ZOH, Euler)."""
    plt = _plt()
    nyq = np.pi / dt
    w = np.geomspace(0.1, nyq * 0.999, 800)
    systems = [("continuous (eq. 24/29)", fl.compartment_transfer_function(tau, n), "tab:blue",
                "-")]
    systems.append((f"exact ZOH, $\\delta t$ = {dt * 1e3:g} ms",
                    fl.compartment_discrete_transfer_function(tau, dt, n, "exact"),
                    "tab:green", "--"))
    try:
        systems.append(("explicit Euler (contrast)",
                        fl.compartment_discrete_transfer_function(tau, dt, n, "euler"),
                        "tab:gray", ":"))
    except ValueError:  # pragma: no cover
        pass
    fig, ax = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    for name, sys, c, ls in systems:
        r = fl.frequency_response(sys, w)
        ax[0].semilogx(w, 20 * np.log10(np.maximum(r.magnitude, 1e-12)), color=c, ls=ls,
                       label=name)
        ax[1].semilogx(w, np.degrees(r.phase), color=c, ls=ls, label=name)
    for a in ax:
        _mark_omega(a)
        a.axvline(1 / tau, color="tab:orange", ls="-.", lw=1,
                  label=r"corner $1/\tau$ = %g s$^{-1}$" % (1 / tau))
        a.axvline(nyq, color="k", ls="-", lw=0.6, label=r"Nyquist $\pi/\delta t$")
        a.grid(alpha=0.3, which="both")
    ax[0].set_ylabel(r"magnitude $|S_n/\tau\,/\,U|$ [dB]")
    ax[0].set_ylim(bottom=max(ax[0].get_ylim()[0], -60), top=5)
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel(r"angular frequency $\omega$ [s$^{-1}$]")
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Bode plot, {n} compartments, $\\tau$ = {tau * 1e3:g} ms (Fig. 3)")
    return _save(fig, path)


def plot_delay(tau: float, n: int, dt: float, path: Path) -> Path:
    """Phase delay and group delay against the exact delay ``n tau`` they approximate."""
    plt = _plt()
    w = np.geomspace(0.1, np.pi / dt * 0.999, 600)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for a, what in zip(ax, ("phase_delay", "group_delay"), strict=True):
        for name, sys, c, ls in (
                ("continuous", fl.compartment_transfer_function(tau, n), "tab:blue", "-"),
                ("discrete, as the controller runs it",
                 fl.compartment_discrete_transfer_function(tau, dt, n, "exact", "controller"),
                 "tab:green", "--"),
                ("discrete, textbook ZOH",
                 fl.compartment_discrete_transfer_function(tau, dt, n, "exact", "zoh"),
                 "tab:purple", ":")):
            r = fl.frequency_response(sys, w)
            a.semilogx(w, getattr(r, what) * 1e3, color=c, ls=ls, label=name)
        a.axhline(n * tau * 1e3, color="k", ls="--", lw=0.8, label=rf"exact delay ${n}\tau$")
        _mark_omega(a)
        a.grid(alpha=0.3, which="both")
        a.set_xlabel(r"angular frequency $\omega$ [s$^{-1}$]")
        a.set_title(r"phase delay $-\Phi/\omega$ (eq. 28)" if what == "phase_delay"
                    else r"group delay $-d\Phi/d\omega$")
    ax[0].set_ylabel("delay [ms]")
    ax[0].legend(fontsize=8)
    fig.suptitle(f"Delay of {n} compartments, $\\tau$ = {tau * 1e3:g} ms, "
                 f"$\\delta t$ = {dt * 1e3:g} ms")
    return _save(fig, path)


def plot_chain(tau: float, n: int, dt: float, path: Path) -> Path:
    """Step responses of N-chains with the same total delay ``n tau``: N -> inf is a delay."""
    plt = _plt()
    import control

    total = n * tau
    t = np.linspace(0, 4 * total, 800)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for m in (1, 2, 4, 8, 32):
        sys = fl.compartment_state_space(total / m, m)
        _, y = control.step_response(sys, t)
        ax.plot(t * 1e3, np.squeeze(y), label=f"N = {m}, $\\tau$ = {total / m * 1e3:.3g} ms")
    ax.plot(t * 1e3, (t >= total).astype(float), "k--", lw=1, label=f"exact delay {total*1e3:g} ms")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("step response [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Chains of N compartments with the same low-frequency delay N$\\tau$ = "
                 f"{total * 1e3:g} ms")
    return _save(fig, path)


def plot_noise(tau: float, n: int, dt: float, path: Path, seed: int = 0,
               sigma: float = 5e-4) -> Path:
    """Noise: eq. 32b on white position noise, filtered by compartments vs low-pass + delay."""
    plt = _plt()
    from ..blocks import filter_signal

    rng = np.random.default_rng(seed)
    k = 400
    noise = sigma * rng.standard_normal(k)
    acc = np.convolve(noise, np.squeeze(fl.difference_filter(dt, "acceleration").num[0][0]))[:k]
    filt = filter_signal(acc, tau, dt, n)
    former = fl.former_treatment(tau, dt, n, "acceleration")
    import control

    _, lp = control.forced_response(former.system, np.arange(k) * dt, acc)
    t = np.arange(k) * dt * 1e3
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    sl = slice(100, 200)
    ax[0].plot(t[sl], acc[sl], color="0.6", lw=0.8, label="eq. 32b, unfiltered")
    ax[0].plot(t[sl], filt[sl], color="tab:blue", label=f"{n} compartments")
    ax[0].plot(t[sl], np.squeeze(lp)[sl], color="tab:orange", ls="--",
               label="low-pass (equal noise gain) + exact delay")
    ax[0].set_xlabel("time [ms]")
    ax[0].set_ylabel(r"acceleration estimate [m/s$^2$]")
    ax[0].set_title(f"white position noise $\\sigma$ = {sigma:g} m")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    sources = ("white", "velocity", "acceleration")
    ana = [fl.noise_gain(tau, dt, n, "exact", s) / fl.unfiltered_noise_gain(dt, s)
           for s in sources]
    sim = [fl.simulated_noise_gain(tau, dt, n, "exact", s, 100_000, seed) /
           fl.unfiltered_noise_gain(dt, s) for s in sources]
    x = np.arange(3)
    ax[1].bar(x - 0.2, ana, 0.4, label="analytic (H2 norm)")
    ax[1].bar(x + 0.2, sim, 0.4, label="seeded simulation")
    ax[1].set_xticks(x, ["white input", "eq. 32a\n(velocity)", "eq. 32b\n(acceleration)"])
    ax[1].set_ylabel("std after / std before compartments [-]")
    ax[1].set_title("noise gain of the compartments")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3, axis="y")
    return _save(fig, path)


def plot_former(tau: float, n: int, dt: float, path: Path) -> Path:
    """Compartments vs the formerly used low-pass filter + exact delay, at equal noise gain."""
    plt = _plt()
    import control

    former = fl.former_treatment(tau, dt, n, "acceleration")
    comp = fl.compartment_discrete_transfer_function(tau, dt, n, "exact", "controller")
    k = np.arange(int(round(5 * max(n * tau, former.total_delay_s) / dt)) + 1)
    _, yc = control.step_response(comp, k * dt)
    _, yf = control.step_response(former.system, k * dt)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.2))
    ax[0].step(k * dt * 1e3, np.squeeze(yc), where="post", color="tab:blue",
               label=f"{n} compartments (delay {former.compartment_delay_s * 1e3:.2f} ms)")
    ax[0].step(k * dt * 1e3, np.squeeze(yf), where="post", color="tab:orange", ls="--",
               label=f"low-pass {former.cutoff_hz:.0f} Hz + exact {former.exact_delay_s * 1e3:g}"
                     f" ms (total {former.total_delay_s * 1e3:.2f} ms)")
    ax[0].set_xlabel("time [ms]")
    ax[0].set_ylabel("step response [-]")
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[0].set_title("equal noise gain on eq. 32b acceleration estimates")
    w = np.geomspace(0.1, np.pi / dt * 0.999, 500)
    ax[1].semilogx(w, fl.phase_delay(comp, w) * 1e3, color="tab:blue", label="compartments")
    ax[1].semilogx(w, fl.phase_delay(former.system, w) * 1e3, color="tab:orange", ls="--",
                   label="low-pass + exact delay")
    ax[1].axhline(n * tau * 1e3, color="k", ls=":", lw=0.8, label=rf"${n}\tau$")
    _mark_omega(ax[1])
    ax[1].set_xlabel(r"angular frequency $\omega$ [s$^{-1}$]")
    ax[1].set_ylabel(r"phase delay $-\Phi/\omega$ [ms]")
    ax[1].grid(alpha=0.3, which="both")
    ax[1].legend(fontsize=8)
    ax[1].set_title("accumulated delay (discrete, sample-aligned)")
    return _save(fig, path)


def filter_figures(tau: float, n: int, dt: float, out: Path, seed: int = 0) -> list[Path]:
    """Every filter figure into folder ``out``; returns the paths."""
    return [plot_low_frequency(tau, n, out / "low_frequency.png"),
            plot_bode(tau, n, dt, out / "bode.png"),
            plot_delay(tau, n, dt, out / "delay.png"),
            plot_chain(tau, n, dt, out / "chain.png"),
            plot_noise(tau, n, dt, out / "noise.png", seed),
            plot_former(tau, n, dt, out / "former.png")]


# --------------------------------------------------------------------------------------------
# convergence
# --------------------------------------------------------------------------------------------

_CODE_COLORS = ["#4c9a4c", "#d9a400", "#7f7fd6", "#c0392b"]


def _codes_mesh(ax, bm: cm.BasinMap, logy: bool = False, logx: bool = False):
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap(_CODE_COLORS)
    norm = BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5], 4)
    ax.pcolormesh(bm.x, bm.y, bm.codes, cmap=cmap, norm=norm, shading="nearest")
    ax.contour(bm.x, bm.y, np.abs(bm.g_prime), levels=[1.0], colors="k", linewidths=1.5)
    if logy:
        ax.set_yscale("log")
    if logx:
        ax.set_xscale("log")
    handles = [Patch(color=c, label=cm.ORBIT_CODE_NAMES[i]) for i, c in enumerate(_CODE_COLORS)]
    from matplotlib.lines import Line2D

    handles.append(Line2D([], [], color="k", label=r"predicted $|G'(q_\star)|=1$"))
    return handles


def _mark_settings(ax: Any, marks: list[tuple[float, float, str]]) -> None:
    """The marked settings ``(x, y, label)`` of a basin map: white stars, labelled."""
    for x, y, label in marks:
        ax.plot(x, y, "w*", ms=14, mec="k")
        ax.annotate(label, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=8,
                    color="w", bbox={"fc": "k", "alpha": 0.5, "pad": 1})


def plot_basin_gain_slope(bm: cm.BasinMap, path: Path, marks: list[tuple[float, float, str]],
                          rho_of_g=None) -> Path:
    """Basin map over ``(A_c K_c, F')`` with the predicted boundary and the marked settings."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    handles = _codes_mesh(ax, bm)
    if rho_of_g is not None:
        rho = rho_of_g(bm.g_prime)
        rho[bm.y == 0, :] = np.nan  # F' = 0: not controllable, no boundary to draw
        cs = ax.contour(bm.x, bm.y, rho, levels=[1.0], colors="w", linewidths=1.5,
                        linestyles="--")
        if cs.allsegs and any(len(s) for s in cs.allsegs[0]):
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], color="w", ls="--",
                                  label="filtered loop: spectral radius 1"))
    _mark_settings(ax, marks)
    ax.set_xlabel(r"$A_c K_c$ [-]")
    ax.set_ylabel(r"response slope $F' = \partial\ddot q^R/\partial\ddot q^{Def}$ [-]")
    p = bm.params
    ax.set_title(f"Simple map eq. 17: $B_c$ = {p['b_c']:+g}, $K_c$ = {p['k_c']:g}, "
                 f"$\\ddot q^{{Des}}$ = {p['q_des']:.3g}, offset = {p['offset']:.3g} m/s$^2$",
                 fontsize=9)
    ax.legend(handles=handles, fontsize=7, loc="lower right", framealpha=0.9)
    return _save(fig, path)


def plot_basin_bc_ac(bm: cm.BasinMap, path: Path, marks: list[tuple[float, float, str]]) -> Path:
    """Basin map over ``(B_c, A_c)``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    handles = _codes_mesh(ax, bm, logy=True)
    _mark_settings(ax, marks)
    ax.set_xlabel(r"$B_c$ [-]")
    ax.set_ylabel(r"$A_c$ [s$^2$/m]")
    p = bm.params
    ax.set_title(f"Simple map eq. 17: $F'$ = {p['slope']:.3g}, $K_c$ = {p['k_c']:g}; "
                 r"$B_c$ with the wrong sign runs to $-K_c$", fontsize=9)
    ax.legend(handles=handles, fontsize=7, loc="upper left", framealpha=0.9)
    return _save(fig, path)


def plot_bifurcation(a_k: np.ndarray, orbits: np.ndarray, lyap: np.ndarray, path: Path,
                     slope: float, k_c: float, marks: list[tuple[float, str]]) -> Path:
    """Bifurcation diagram of the simple map over ``A_c K_c`` and its Lyapunov exponent."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                           gridspec_kw={"height_ratios": [2, 1]})
    xx = np.repeat(a_k, orbits.shape[1])
    yy = orbits.ravel()
    ok = np.isfinite(yy)
    ax[0].plot(xx[ok], yy[ok] / k_c, ",", color="k", alpha=0.5)
    ax[0].axhline(-1, color="tab:orange", ls="--", lw=1, label=r"false fixed point $-K_c$")
    ax[0].set_ylabel(r"late $\ddot q^{Def}$ / $K_c$ [-]")
    ax[1].plot(a_k, lyap, color="tab:blue")
    ax[1].axhline(0, color="k", lw=0.8)
    ax[1].set_ylabel(r"Lyapunov exponent [1/iteration]")
    ax[1].set_xlabel(r"$A_c K_c$ [-]")
    kappa2 = 2.0 / slope
    for a in ax:
        a.axvline(kappa2, color="tab:red", ls=":", lw=1,
                  label=r"$G'(q_\star)=-1$ (period doubling)")
        for x, label in marks:
            a.axvline(x, color="tab:green", ls="--", lw=1.2, label=label)
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8, loc="lower left")
    ax[0].set_title(f"Chaotic regime of eq. 15 for $F'$ = {slope:.3g}, $K_c$ = {k_c:g}")
    return _save(fig, path)


def plot_filtered_loop(kappa: np.ndarray, curves: dict[str, np.ndarray], path: Path,
                       marks: list[tuple[float, str]]) -> Path:
    """Spectral radius of the simple map and of the filtered loop over ``1 - G'``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(kappa, np.abs(1 - kappa), "k", lw=2, label=r"simple map eq. 19: $|G'|$")
    for name, rho in curves.items():
        ax.plot(kappa, rho, label=name)
    ax.axhline(1, color="tab:red", lw=0.8)
    for x, label in marks:
        ax.axvline(x, color="tab:green", ls="--", lw=1.2, label=label)
    ax.set_xlabel(r"$1 - G'(q_\star) = -B_c A_c (q_\star + K_c) F'$ [-]")
    ax.set_ylabel("spectral radius per control cycle [-]")
    ax.set_ylim(0, 2)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Contraction of the deformation: simple map vs the loop the controller runs")
    return _save(fig, path)


def plot_g_prime_run(t: np.ndarray, g: np.ndarray, share: float, path: Path) -> Path:
    """``G'`` along a simulated run (eq. 21)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, g, lw=0.6)
    for y in (-1, 1):
        ax.axhline(y, color="tab:red", ls="--", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$G'$ (eq. 21) [-]")
    ax.set_title(f"G' along the run: share of cycles with |G'| >= 1: {share:.3%}")
    ax.grid(alpha=0.3)
    return _save(fig, path)
