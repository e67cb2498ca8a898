"""The comparison runs: every controller on the same scenarios, plants and noise seeds.

Evaluation cases per plant: each shipped trajectory of the plant plus ``"unseen"`` (a faster
one the tuning never saw), each once noise-free and once per evaluation noise seed (the same
seeds for every controller, none used by the tuning).  The robustness Monte Carlo draws every
nonzero plant parameter uniformly within +-50 % of its nominal value (seeded; a robot: its
bodies, ``rfpt.tune._robots``), and runs every controller on each draw with the noisy
sensor and the base scenario's trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._progress import track
from ..sim import Plant, Sensor, SimulationResult, simulate
from ..sim._batch import RunSpec, simulate_batch
from ._roster import Entry, PlantContext

EVALUATION_SEEDS = (1, 2, 3)
"""Noise seeds of the evaluation (the tuning uses ``TRAINING_SEEDS``)."""
METRIC_KEYS = ("max_error", "steady_state_max_error", "rms_error", "control_effort",
               "control_total_variation", "diverged")


@dataclass(frozen=True)
class Case:
    """One evaluation run setting: a trajectory name and a seed (``None``: noise-free)."""

    trajectory: str
    seed: int | None

    @property
    def name(self) -> str:
        noise = "noise_free" if self.seed is None else f"noisy_seed{self.seed}"
        return f"{self.trajectory}/{noise}"


def cases(ctx: PlantContext, seeds: tuple[int, ...] = EVALUATION_SEEDS) -> list[Case]:
    """Every evaluation case of ``ctx``, in report order."""
    return [Case(t, s) for t in ctx.trajectories for s in (None, *seeds)]


def run_case(ctx: PlantContext, config: object, case: Case, duration: float,
             plant: Plant | None = None, log_every: int = 10**9) -> SimulationResult:
    """One closed-loop run of ``config`` in ``case``."""
    sensor = Sensor() if case.seed is None else ctx.noisy_sensor
    return simulate(plant or ctx.base.plant, config, ctx.trajectories[case.trajectory],
                    duration, sensor=sensor, actuator=ctx.base.actuator,
                    seed=0 if case.seed is None else case.seed, substeps=ctx.base.substeps,
                    log_every=log_every, error_bound=ctx.error_bound)


def row(controller: str, scenario: str, result: SimulationResult) -> dict:
    """One row of ``comparison.json`` (a robot: the worst joint's metrics, and every joint's
    under ``"joints"``)."""
    m = result.metrics().to_dict()
    out = {"controller": controller, "scenario": scenario, **{k: m[k] for k in METRIC_KEYS}}
    if result.n_joints > 1:
        out["joints"] = [{k: jm.to_dict()[k] for k in METRIC_KEYS}
                         for jm in result.joint_metrics()]
    return out


def draw_plants(plant: Plant, n: int, seed: int, spread: float = 0.5) -> list[Plant]:
    """``n`` plants with every nonzero parameter drawn uniformly in ``[1 - spread, 1 +
    spread]`` times its nominal value (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        factors = rng.uniform(1.0 - spread, 1.0 + spread, plant.params.size)
        out.append(replace(plant, params=plant.params * factors, x0=plant.x0.copy(),
                           info={"factors": factors.tolist()}))
    return out


def monte_carlo(ctx: PlantContext, configs: dict[str, object], n: int, seed: int,
                duration: float, converged_below: float) -> dict:
    """Robustness Monte Carlo (module docstring), in the compiled batch engine.

    Every controller runs on the same ``n`` drawn plants with the same noise seeds, all runs of
    a controller in one ``simulate_batch`` call (parallel over cores; each run
    equals the single run ``simulate(...)``).  Returns, per controller, the share of runs that
    converge (not diverged, steady-state max error below ``converged_below``) and quantiles of
    the steady-state max error.
    """
    if ctx.n_joints > 1:  # a robot: its bodies drawn (rfpt.tune._robots)
        from ..tune._robots import draw_robot_plants

        plants = [p for p, _ in draw_robot_plants(ctx.base, n, seed, 0.5)]
    else:
        plants = draw_plants(ctx.base.plant, n, seed)
    traj = ctx.base.trajectory
    out: dict[str, dict] = {}
    for name, cfg in track(configs.items(), "compare: Monte Carlo", unit="controller"):
        specs = [RunSpec(plant, cfg, traj, ctx.noisy_sensor, ctx.base.actuator, duration,
                         seed + 1 + i, ctx.base.substeps, error_bound=ctx.error_bound)
                 for i, plant in enumerate(plants)]
        batch = simulate_batch(specs) if specs else None
        ss = np.empty(n)
        for i in range(n):
            m = batch.metrics(i)
            ss[i] = math.inf if m.diverged else m.steady_state_max_error
        conv = ss < converged_below
        q = np.quantile(ss, [0.5, 0.9, 0.99]) if n else [math.nan] * 3
        out[name] = {"runs": n, "converged_share": float(conv.mean()) if n else math.nan,
                     "diverged_share": float(np.isinf(ss).mean()) if n else math.nan,
                     "ss_error_median": float(q[0]), "ss_error_p90": float(q[1]),
                     "ss_error_p99": float(q[2]),
                     "ss_error_max_converged": float(ss[conv].max()) if conv.any() else None}
    return out


def evaluate(ctx: PlantContext, entries: list[Entry], tuned: dict[str, dict[str, float]],
             duration: float, seeds: tuple[int, ...]) -> tuple[list[dict], dict]:
    """Run every controller in every case; returns the rows and the error traces to plot."""
    rows: list[dict] = []
    traces: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    every = max(1, int(round(0.005 / ctx.dt)))
    for entry in entries:
        cfg = entry.build(tuned[entry.name])
        for case in cases(ctx, seeds):
            res = run_case(ctx, cfg, case, duration, log_every=every)
            rows.append(row(entry.name, case.name, res))
            if case.seed in (None, seeds[0]):
                traces.setdefault(case.name, {})[entry.name] = (res.t.copy(), res.error.copy())
    return rows, traces
