"""Complete analyses with figures and JSON, as ``rfpt analyze`` runs them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import _output
from .. import _validate as check
from ..experiments._commands import DEFAULT_SCENARIO
from . import _convergence as cv
from . import _convergence_maps as cm
from . import _filtered_loop as floop
from . import _filters as fl


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` as JSON (non-finite numbers become ``null``), atomically."""
    return _output.write_text(path, json.dumps(_output.json_safe(data), indent=2) + "\n")


def filter_analysis(out: str | Path, tau: float = fl.PAPER_TAU, n: int = 2,
                    dt: float = fl.PAPER_DT, seed: int = 0, n_samples: int = 200_000,
                    figures: bool = True) -> dict:
    """Filter analysis into folder ``out``: ``filter.json`` and the PNG figures.

    Besides ``rfpt.analysis.filter_summary``, the JSON holds the seeded-simulation check of
    every noise gain (``noise_gain_simulated_by_source``, ``seed``, ``n_samples``) and the
    list of figures.
    """
    tau = check.number("tau", tau, gt=0.0)
    dt = check.number("dt", dt, gt=0.0)
    check.integer("n", n, ge=1)  # the number of compartments
    out = Path(out)
    _output.check_out(out)
    summary = fl.filter_summary(tau, n, dt)
    summary["seed"] = int(seed)
    summary["n_samples"] = int(n_samples)
    summary["noise_gain_simulated_by_source"] = {
        s: fl.simulated_noise_gain(tau, dt, n, "exact", s, n_samples, seed)
        for s in ("white", "velocity", "acceleration")}
    with _output.output_folder(out, command="rfpt analyze filter") as folder:
        if figures:
            from ._plots import filter_figures

            summary["figures"] = [p.name for p in filter_figures(tau, n, dt, folder, seed)]
        write_json(folder / "filter.json", summary)
    return summary


def _response_slope(result, sc, cfg, slope_range) -> tuple[np.ndarray | None, float]:
    """``F'`` along the run (None when the plant has more than two states) and its nominal
    value: the run's median, or the middle of the given ``slope_range``."""
    try:
        slope_run = cv.response_slope_along_run(result, sc.plant, cfg, sc.actuator)
    except ValueError:
        slope_run = None
    if slope_run is None and slope_range is None:
        raise ValueError("slope_range: the scenario's plant has more than two states; give the "
                         "bounds of F' explicitly")
    slope_nom = float(np.median(slope_run)) if slope_run is not None else \
        float(np.mean(slope_range))
    return slope_run, slope_nom


def _assumed_slope_range(slope_range, mass_error: float, slope_run,
                         slope_nom: float) -> tuple[tuple[float, float], str, list[str]]:
    """The range of ``F'`` the recommendation assumes, where it comes from, and a note when the
    run's ``F'`` lies outside it."""
    notes = []
    if slope_range is None:
        # the model believes F' = 1 (its inverse is exact); a true mass m within
        # m~ (1 +- mass_error) makes F' = m~ / m range over:
        slope_range = cv.slope_range_from_mass_error(mass_error)
        slope_source = (f"true mass within +-{mass_error:g} of the model's: F' = m~/m in "
                        f"[{slope_range[0]:.4g}, {slope_range[1]:.4g}]")
    else:
        slope_range = (float(min(slope_range)), float(max(slope_range)))
        slope_source = "given"
    if slope_run is not None and not (slope_range[0] - 1e-9 <= slope_nom
                                      <= slope_range[1] + 1e-9):
        notes.append(f"the run's F' = {slope_nom:.4g} lies outside the assumed range "
                     f"[{slope_range[0]:.4g}, {slope_range[1]:.4g}]")
    return slope_range, slope_source, notes


def _filtered_loop_of(cfg) -> tuple[dict, str, float, str]:
    """The filtered loop the controller iterates (keyword arguments of
    ``filtered_loop_spectral_radius``), with the variant, ``tau_acc`` and measurement."""
    variant = getattr(cfg, "variant", "double_compartment")
    filtered = variant != "exact_delay"
    tau_acc = cfg.tau if getattr(cfg, "tau_acc", None) is None else cfg.tau_acc
    measurement = "ideal" if getattr(cfg, "derivatives", "") == "measured" else \
        "backward_difference"
    loop = {"tau_acc": tau_acc, "dt": cfg.dt, "n": 2, "method": cfg.discretization,
            "measurement": measurement, "filtered": filtered}
    return loop, variant, tau_acc, measurement


def _maps(grid: int, slope_nom: float, q_des: float, offset: float, k_c: float,
          b_c: float) -> tuple:
    """The basin maps (gain x slope, B_c x A_c) and the bifurcation diagram with the Lyapunov
    exponents of the simple map at the operating point."""
    # basin maps
    ak_axis = np.linspace(0.02, 8.0, grid)
    sl_axis = np.linspace(-2.5, 2.5, grid)
    bm1 = cm.basin_map_gain_slope(ak_axis, sl_axis, q_des=q_des, offset=offset, k_c=k_c,
                                  b_c=b_c)
    bc_axis = np.linspace(-1.0, 1.0, grid)
    ac_axis = np.geomspace(1e-3 / k_c, 30.0 / k_c, grid)
    bm2 = cm.basin_map_bc_ac(bc_axis, ac_axis, slope=slope_nom, q_des=q_des, offset=offset,
                             k_c=k_c)
    # chaos
    bif_axis = np.linspace(0.02, 12.0, 5 * grid)
    orbits = cm.bifurcation_diagram(bif_axis, slope=slope_nom, offset=offset, q_des=q_des,
                                    k_c=k_c, b_c=b_c)
    lyap = np.array([cm.lyapunov_exponent(a / k_c, slope=slope_nom, offset=offset, q_des=q_des,
                                          k_c=k_c, b_c=b_c, n=5000) for a in bif_axis])
    return bm1, bm2, bif_axis, orbits, lyap


def _loop_curves(loop: dict) -> tuple[np.ndarray, dict]:
    """Spectral radius of the simple map vs the filtered loop over ``kappa = 1 - G'``."""
    kappa = np.linspace(0.0, 4.0, 161)
    curves = {
        "pair one cycle old, eq. 32b (exact_delay)": floop.filtered_loop_spectral_radius(
            1 - kappa, **{**loop, "filtered": False}),
        "compartments on the pair, eq. 32b": floop.filtered_loop_spectral_radius(
            1 - kappa, **{**loop, "filtered": True}),
        "compartments, true acceleration": floop.filtered_loop_spectral_radius(
            1 - kappa, **{**loop, "filtered": True, "measurement": "ideal"}),
        "compartments, Euler (pure delay)": floop.filtered_loop_spectral_radius(
            1 - kappa, **{**loop, "filtered": True, "method": "euler"}),
    }
    return kappa, curves


def _figures(folder: Path, name: str, result, g_run, share, bm1, bm2, bif_axis, orbits, lyap,
             kappa, curves, rho_of_g, slope_nom: float, a_c: float, b_c: float, k_c: float,
             kappa_run: float) -> list[str]:
    """The convergence figures into ``folder``; their file names."""
    from . import _plots as pl

    t = result.t
    figs = [
        pl.plot_g_prime_run(t, g_run, share, folder / "g_prime_run.png"),
        pl.plot_basin_gain_slope(bm1, folder / "basin_gain_slope.png",
                                 [(a_c * k_c, slope_nom, f"{name}")], rho_of_g),
        pl.plot_basin_bc_ac(bm2, folder / "basin_bc_ac.png",
                            [(b_c, a_c, f"{name}")]),
        pl.plot_bifurcation(bif_axis, orbits, lyap, folder / "bifurcation.png",
                            slope_nom, k_c,
                            [(a_c * k_c, f"scenario A_c K_c = {a_c * k_c:g}")]),
        pl.plot_filtered_loop(kappa, curves, folder / "filtered_loop.png",
                              [(kappa_run, f"scenario: 1 - G' = {kappa_run:.3g}")]),
    ]
    return [p.name for p in figs]


def convergence_analysis(out: str | Path, scenario: str | Path = DEFAULT_SCENARIO,
                         seed: int | None = None, mass_error: float = 0.5,
                         slope_range: tuple[float, float] | None = None,
                         contraction: float = 0.9, grid: int = 61,
                         figures: bool = True) -> dict:
    """Convergence analysis of a scenario into ``out``: ``convergence.json`` and PNG figures.

    Parameters
    ----------
    out : path
        Output folder.
    scenario : path or shipped name
        Scenario file (``rfpt.experiments.load_scenario``); default the paper's van der
        Pol case with noise.
    seed : int, optional
        Noise seed of the run (default: the scenario's).
    mass_error : float
        Relative bound on the model's mass error for the recommendation (``F' = m~/m``); used
        when ``slope_range`` is not given.
    slope_range : (float, float), optional
        Bounds of ``F'`` for the recommendation.
    contraction : float
        Required contraction factor of the recommendation.
    grid : int
        Points per axis of the basin maps.
    """
    from ..experiments import load_scenario

    check.integer("grid", grid, ge=5)
    sc = load_scenario(scenario)
    cfg = sc.controller
    if not hasattr(cfg, "a_c") or getattr(cfg, "pack", None) is None:
        raise ValueError(f"scenario {sc.name!r}: the controller has no deformation (eq. 15)")
    out = Path(out)
    _output.check_out(out)
    result = sc.simulate(seed=seed)
    slope_run, slope_nom = _response_slope(result, sc, cfg, slope_range)
    g_run = cv.g_prime_along_run(result, cfg, slope_run if slope_run is not None else slope_nom)
    share = cv.share_abs_ge_1(g_run)
    k_c, b_c, a_c = float(cfg.k_c), float(cfg.b_c), float(cfg.a_c)
    # the operating point: typical desired acceleration and response offset of the run
    half = slice(len(result.t) // 2, None)
    q_des = float(np.percentile(np.abs(result.ddq_des[half]), 95))
    offset = float(np.median((result.ddq - slope_nom * result.ddq_def)[half]))
    slope_range, slope_source, notes = _assumed_slope_range(slope_range, mass_error, slope_run,
                                                            slope_nom)
    fixed = (float(np.min(result.ddq_def[half])), float(np.max(result.ddq_def[half])))
    loop, variant, tau_acc, measurement = _filtered_loop_of(cfg)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = cv.recommend_deformation(slope_range, k_c, fixed, contraction=contraction,
                                       a_c=a_c, loop=loop)
    notes.extend(rec.warnings)
    bm1, bm2, bif_axis, orbits, lyap = _maps(grid, slope_nom, q_des, offset, k_c, b_c)
    kappa, curves = _loop_curves(loop)
    x_star = (q_des - offset) / slope_nom
    g_star = 1.0 + b_c * a_c * (x_star + k_c) * slope_nom
    kappa_run = 1.0 - g_star
    rho_loop = floop.filtered_loop_spectral_radius(g_star, **loop)
    g_axis = np.linspace(min(-15.0, float(np.min(bm1.g_prime))),
                         max(15.0, float(np.max(bm1.g_prime))), 600)
    rho_axis = floop.filtered_loop_spectral_radius(g_axis, **loop)

    def rho_of_g(g):
        return np.interp(g, g_axis, rho_axis)

    summary = {
        "scenario": sc.name,
        "seed": int(result.meta.get("seed", -1)),
        "controller": {"variant": variant, "k_c": k_c, "b_c": b_c, "a_c": a_c,
                       "tau_acc": tau_acc, "dt": cfg.dt, "derivatives": measurement},
        "response_slope": {"median": slope_nom,
                           "min": None if slope_run is None else float(np.min(slope_run)),
                           "max": None if slope_run is None else float(np.max(slope_run))},
        "operating_point": {"q_des": q_des, "offset": offset, "fixed_point": x_star,
                            "fixed_point_range_run": list(fixed)},
        "share_abs_g_prime_ge_1": share,
        "g_prime_run": {k: float(v) for k, v in zip(
            ("p0", "p1", "p50", "p99", "p100"),
            np.nanpercentile(g_run, [0, 1, 50, 99, 100]), strict=True)},
        "g_prime_at_fixed_point": g_star,
        "filtered_loop_spectral_radius": rho_loop,
        "lyapunov_exponent_at_a_c": cm.lyapunov_exponent(a_c, slope=slope_nom, offset=offset,
                                                         q_des=q_des, k_c=k_c, b_c=b_c),
        "recommended_b_c_sign": int(rec.b_c),
        "a_c_range": list(rec.a_c_range),
        "recommendation": {**rec.to_dict(), "slope_range": list(slope_range),
                           "slope_source": slope_source, "contraction": contraction},
        "warnings": notes,
        "basin": bm1.to_dict(),
        "basin_bc_ac": bm2.to_dict(),
        "filtered_loop": {"kappa": kappa.tolist(),
                          **{k: v.tolist() for k, v in curves.items()}},
    }
    with _output.output_folder(out, command="rfpt analyze convergence") as folder:
        if figures:
            summary["figures"] = _figures(folder, sc.name, result, g_run, share, bm1, bm2,
                                          bif_axis, orbits, lyap, kappa, curves, rho_of_g,
                                          slope_nom, a_c, b_c, k_c, kappa_run)
        write_json(folder / "convergence.json", summary)
    return summary
