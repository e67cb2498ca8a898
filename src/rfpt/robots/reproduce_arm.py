"""``rfpt reproduce arm``: the benchmark run of docs/robots.md §3.

Controllers on the closed-form Slotine-Li arm (exact values) with the approximate model:
RFPT in the variants ``exact_delay``, ``double_compartment`` and ``double_compartment_aligned``,
each with the ``projection`` and the ``componentwise`` deformation; computed torque (CTC, the
same model, no adaptation); independent-joint PID at the same bandwidth; Slotine-Li adaptive
control tuned at the same bandwidth (``rfpt.robots._tuning``).  Noise cases: noise-free,
sigma = 1e-4 and 5e-4 rad (seeds 1-5); an 8384-count encoder (noise-free).  Writes
``metrics.json``, ``report.md`` and the figures.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .._output import check_out, output_folder, save_figure, write_json, write_text
from .._validate import fits_in_memory
from ..analysis._robot_convergence import convergence_summary, rho_along_run
from ..controllers import JointPIDConfig, JointRFPTConfig, SlotineLiConfig
from ..plants._arm2 import Arm2Model, Arm2Parameters
from ._loop import RobotRun, simulate_arm2
from ._tuning import tune_slotine_li

VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned")
FORMS = ("projection", "componentwise")
NOISE_SIGMAS = (1e-4, 5e-4)
ENCODER_COUNTS = 8384
LAMBDA = 16.0


def _controllers(gamma: float) -> list[tuple[dict, object]]:
    approx = Arm2Parameters.approximate()
    h0 = Arm2Model(approx).mass_matrix(np.zeros(2))
    out: list[tuple[dict, object]] = []
    for variant in VARIANTS:
        for form in FORMS:
            out.append(({"controller": "rfpt", "variant": variant, "deformation": form},
                        JointRFPTConfig(variant=variant, deformation=form, lambda_=LAMBDA)))
    out.append(({"controller": "ctc"}, JointRFPTConfig(adaptive=False, lambda_=LAMBDA)))
    out.append(({"controller": "pid"}, JointPIDConfig.pole_placement(LAMBDA, np.diag(h0))))
    out.append(({"controller": "slotine_li"}, SlotineLiConfig.same_bandwidth(LAMBDA, gamma)))
    return out


def _case(label: dict, run: RobotRun, sigma: float, seed: int | None) -> dict:
    """One entry of ``metrics.json``; a run that diverged has ``null`` errors (and is listed
    under ``diverged``)."""
    def values(v: np.ndarray) -> list[float | None]:
        return [None if run.diverged else float(x) for x in v]

    return {**label, "noise_sigma": sigma, "seed": seed, "max_error": values(run.max_error),
            "steady_state_max_error": values(run.steady_state_max_error)}


def _name(label: dict) -> str:
    if label["controller"] == "rfpt":
        return f"rfpt {label['variant']} {label['deformation']}"
    return label["controller"]


def reproduce_arm(out: Path, *, n_seeds: int = 5, duration: float = 10.0,
                  tuning_budget: int = 40) -> dict:
    """Run the benchmark (module docstring), write its files into ``out``; returns the
    metrics document (the folder replaced as a whole when all are written: rfpt._output)."""
    check_out(out)
    n_cycles = int(round(duration / JointRFPTConfig().dt))
    fits_in_memory("--duration", duration, 10.0 * n_cycles * (1 + 8 * 2) * 8,
                   f"the time series of the 10 runs it keeps, {n_cycles} cycles each")
    start = time.perf_counter()
    tuning = tune_slotine_li(LAMBDA, budget=tuning_budget)
    controllers = _controllers(tuning["gamma"])
    cases: list[dict] = []
    encoder_cases: list[dict] = []
    clean_runs: dict[str, RobotRun] = {}
    for label, cfg in controllers:
        run = simulate_arm2(cfg, duration)
        clean_runs[_name(label)] = run
        cases.append(_case(label, run, 0.0, None))
        for sigma in NOISE_SIGMAS:
            for seed in range(1, n_seeds + 1):
                cases.append(_case(label, simulate_arm2(cfg, duration, noise_sigma=sigma,
                                                        seed=seed), sigma, seed))
        encoder_cases.append(_case(label, simulate_arm2(cfg, duration,
                                                        encoder_counts=ENCODER_COUNTS),
                                   0.0, None))
    ref = clean_runs["rfpt double_compartment projection"]
    cfg0 = JointRFPTConfig()
    rho, eig = rho_along_run(ref.q, Arm2Model().mass_matrix,
                             Arm2Model(Arm2Parameters.approximate()).mass_matrix, cfg0.k_c,
                             cfg0.b_c, cfg0.a_c)
    conv = convergence_summary(rho, eig, cfg0.k_c, cfg0.b_c, cfg0.a_c, model_error=0.5)
    seconds = time.perf_counter() - start
    diverged = [{k: c[k] for k in c if "error" not in k} for c in cases + encoder_cases
                if c["max_error"][0] is None]
    doc = {"cases": cases, "encoder_cases": encoder_cases, "diverged": diverged,
           "encoder_counts": ENCODER_COUNTS, "duration": duration,
           "slotine_li_tuning": tuning, "convergence": conv, "seconds": seconds}
    with output_folder(out, command="rfpt reproduce arm") as folder:
        write_json(folder / "metrics.json", doc, indent=2)
        _figures(folder, clean_runs, ref, rho)
        write_text(folder / "report.md", _report(doc, n_seeds))
    return doc


def _figures(out: Path, runs: dict[str, RobotRun], ref: RobotRun, rho: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = ("rfpt double_compartment projection", "rfpt exact_delay projection", "ctc", "pid",
             "slotine_li")
    fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for j in range(2):
        ax[0, j].plot(ref.t, np.degrees(ref.q_nominal[:, j]), "k--", lw=1, label="nominal")
        for name in shown:
            r = runs[name]
            ax[0, j].plot(r.t, np.degrees(r.q[:, j]), lw=0.8, label=name)
            ax[1, j].semilogy(r.t, np.abs(r.q_nominal[:, j] - r.q[:, j]) + 1e-12, lw=0.6,
                              label=name)
        ax[0, j].set_title(f"joint {j + 1}")
        ax[0, j].set_ylabel("q [deg]")
        ax[1, j].set_ylabel("|q_N - q| [rad]")
        ax[1, j].set_xlabel("t [s]")
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "tracking.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for j in range(2):
        for name in shown:
            ax[j].plot(runs[name].t, runs[name].tau[:, j], lw=0.6, label=name)
        ax[j].set_ylabel(f"tau_{j + 1} [N m]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "torques.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for j in range(2):
        ax[j].plot(ref.t, ref.ddq_des[:, j], lw=0.8, label="ddq_des (eq. 14)")
        ax[j].plot(ref.t, ref.ddq_def[:, j], lw=0.8, label="ddq_def (deformed)")
        ax[j].set_ylabel(f"joint {j + 1} [rad/s^2]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    ax[0].set_title("RFPT double_compartment, projection: desired vs deformed acceleration")
    fig.tight_layout()
    save_figure(fig, out / "deformation.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3))
    ax.plot(ref.t, rho, lw=0.8)
    ax.axhline(1.0, color="r", lw=0.8, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rho(I + B_c A_c K_c J)")
    ax.set_title("local contraction of the deformation along the run (J = H^-1 H~)")
    fig.tight_layout()
    save_figure(fig, out / "rho.png", dpi=110)
    plt.close(fig)


def _report(doc: dict, n_seeds: int) -> str:
    cases = doc["cases"]

    def rows(sigma: float) -> dict[str, np.ndarray]:
        acc: dict[str, list] = {}
        for c in cases:
            if c["noise_sigma"] == sigma:
                e = c["steady_state_max_error"]
                acc.setdefault(_name(c), []).append([math.inf, math.inf] if e[0] is None
                                                    else e)
        return {k: np.mean(v, axis=0) for k, v in acc.items()}

    lines = ["# Benchmark arm (docs/robots.md §3): reproduction", "",
             f"Closed-form Slotine-Li arm, exact values; every controller uses the approximate "
             f"model. {doc['duration']:g} s, 1 ms, RK4 x 4. Steady state: the second half. "
             f"Noisy cases: mean over seeds 1-{n_seeds}.", "",
             "| controller | noise-free e_ss [rad] (joint 1, 2) | sigma 1e-4 | sigma 5e-4 | "
             f"encoder {doc['encoder_counts']} | CTC / this, noise-free |",
             "|---|---|---|---|---|---|"]
    clean, s1, s5 = rows(0.0), rows(1e-4), rows(5e-4)
    enc = {_name(c): c["steady_state_max_error"] for c in doc["encoder_cases"]}
    ctc = clean["ctc"]

    def fmt(v) -> str:
        if v[0] is None or not math.isfinite(v[0]):
            return "diverged"
        return f"{v[0]:.3g}, {v[1]:.3g}"

    for name in clean:
        ratio = ctc / clean[name]
        lines.append(f"| {name} | {fmt(clean[name])} | {fmt(s1[name])} | {fmt(s5[name])} | "
                     f"{fmt(enc[name])} | {ratio[0]:.1f}, {ratio[1]:.1f} |")
    lines += ["", "A noisy column is the mean over the seeds; \"diverged\": at least one seed's "
              "error left 10 rad (listed under `diverged` in metrics.json)."]
    worst = _worst_ratio(doc, (0.0, 1e-4))
    lines += ["", "Smallest CTC / RFPT steady-state ratio over every seed, noise-free and sigma = "
              "1e-4 (the issue asks >= 5 on both joints):", ""]
    for name, r in worst.items():
        lines.append(f"- {name}: {r[0]:.1f}, {r[1]:.1f}")
    t = doc["slotine_li_tuning"]
    c = doc["convergence"]
    lines += ["", "## Gains", "",
              "- RFPT / CTC: Lambda = 16 1/s per joint (eq. 14, third order), K_c = 1e5, "
              "B_c = -1, A_c = 0.9 / K_c, tau = 1 ms.",
              "- PID: per joint, triple pole at -Lambda on H~_jj(q = 0) "
              "(K_p = 3 Lambda^2 H~_jj, K_i = Lambda^3 H~_jj, K_d = 3 Lambda H~_jj).",
              f"- Slotine-Li: Lambda_s = {t['lambda_s']:g} 1/s, K_D = 2 Lambda H~_jj(0) = "
              f"{t['k_d'][0]:.3g}, {t['k_d'][1]:.3g} N m s/rad, Gamma = {t['gamma']:.4g} I "
              f"(tuned: rfpt.tune.minimize, optuna TPE, {t['evaluations']} evaluations, "
              f"training cost {t['start_cost']:.4g} -> {t['cost']:.4g}).", "",
              "## Convergence (docs/robots.md §2)", "",
              f"rho(I + B_c A_c K_c H^-1 H~) along the RFPT double-compartment run: "
              f"{c['rho_min']:.3f} .. {c['rho_max']:.3f}, share of cycles with rho >= 1: "
              f"{c['share_rho_ge_1']:.1%}. A_c K_c that contracts on every cycle: "
              f"(0, {c['a_c_kc_range'][1]:.3f}); for any model within 50 % "
              f"(|lambda(J) - 1| <= 0.5): (0, {c['a_c_kc_range_for_model_error'][1]:.3f}).",
              "", "Figures: tracking.png, torques.png, deformation.png, rho.png.", "",
              f"Wall time: {doc['seconds']:.1f} s."]
    return "\n".join(lines) + "\n"


def _worst_ratio(doc: dict, sigmas: tuple[float, ...]) -> dict[str, list[float]]:
    """Per RFPT controller: the smallest ``CTC / RFPT`` steady-state error ratio per joint over
    the cases with the given noise levels (same seed against same seed)."""
    ctc = {(c["noise_sigma"], c["seed"]): c["steady_state_max_error"] for c in doc["cases"]
           if c["controller"] == "ctc"}
    out: dict[str, list[float]] = {}
    for c in doc["cases"]:
        if c["controller"] != "rfpt" or c["noise_sigma"] not in sigmas:
            continue
        e = c["steady_state_max_error"]
        ref = ctc[(c["noise_sigma"], c["seed"])]
        r = [0.0, 0.0] if e[0] is None else [a / b for a, b in zip(ref, e, strict=True)]
        prev = out.get(_name(c), [math.inf, math.inf])
        out[_name(c)] = [min(prev[0], r[0]), min(prev[1], r[1])]
    return out


__all__ = ["reproduce_arm"]
