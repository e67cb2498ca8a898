"""What one trial of ``rfpt tune`` computes: the objectives on the training runs, and the
convergence constraint.

Training runs (never used for the held-out check): the scenario's plant with noise seeds
:data:`TRAINING_SEEDS`, or, with ``robust = N``, ``N`` Monte Carlo draws of model mismatch (every
nonzero parameter of the simulated plant times ``U(1 - spread, 1 + spread)``, seeded; the
controller's approximate model unchanged) each with its own noise seed ``1001 + i``.  All runs of
a trial go through the compiled batch engine (:func:`rfpt.sim._batch.simulate_batch`) in one call.

Objective value of a parameter set: the mean of the metric over the training runs; a run that
diverges makes it ``inf``.

Constraint (eq. 19-21, :func:`rfpt.analysis.recommend_deformation`): the simple map contracts at
the fixed point iff ``|G'| < 1``, ``G' = 1 + B_c A_c (x* + K_c) F'``; the constraint value is
``max |G'| - 1`` over the response slopes ``F'`` of the training plants (measured along a 1 s
run by :func:`rfpt.analysis.response_slope_along_run`) and the fixed points ``x*`` within
``+- A omega^2`` (the trajectory's peak acceleration), feasible when ``<= 0``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..sim import Plant, simulate
from ..sim._batch import RunSpec, simulate_batch
from ._space import ParamRange, overrides_for

TRAINING_SEEDS = (1001, 1002, 1003)
"""Noise seeds of the training runs without ``robust`` (the held-out check uses others)."""
HELD_OUT_SEEDS = (1, 2, 3, 4, 5)
"""Noise seeds of the held-out check of the start and the best parameters."""
HELD_OUT_DRAW_SEED = 2001
"""First noise seed of the held-out mismatch draws (``robust``)."""
OBJECTIVES = {"ss_max_error": "steady_state_max_error",
              "control_total_variation": "control_total_variation",
              "rms_error": "rms_error", "max_error": "max_error",
              "control_effort": "control_effort"}
"""Objective names of ``--objective`` and the run metric each one averages (all minimized):
steady-state max error [m or rad], control total variation ``sum |u_k - u_k-1|`` [input
units], rms error, max error, rms control input."""
DEFAULT_OBJECTIVES = ("ss_max_error", "control_total_variation")


def parse_objectives(text: str | Sequence[str]) -> tuple[str, ...]:
    """``--objective``: comma-separated names of :data:`OBJECTIVES` (no repeats)."""
    names = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    if not names or any(not n for n in names):
        raise _validate.ConfigError("--objective", "one or more comma-separated names", text)
    out = tuple(_validate.choice("--objective", n, OBJECTIVES) for n in names)
    if len(set(out)) != len(out):
        raise _validate.ConfigError("--objective", "names without repeats", text)
    return out


def draw_mismatch(plant: Plant, n: int, seed: int, spread: float) -> list[Plant]:
    """``n`` plants, every nonzero parameter times ``U(1 - spread, 1 + spread)`` (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        f = rng.uniform(1.0 - spread, 1.0 + spread, plant.params.size)
        # replace keeps a user plant's implementation (and n_joints, parameter names)
        out.append(dataclasses.replace(plant, params=plant.params * f, x0=plant.x0.copy(),
                                       info={**plant.info, "factors": f.tolist()}))
    return out


def response_slope_range(scenario: Any, plants: Sequence[Plant],
                         duration: float = 1.0) -> tuple[float, float]:
    """Range of ``F'`` (eq. 16) along a short run of the scenario's controller on each plant
    (cycles with a saturated actuator, ``F' = 0``, left out)."""
    from ..analysis import response_slope_along_run

    slopes = []
    for plant in plants:
        res = simulate(plant, scenario.controller, scenario.trajectory,
                       min(duration, scenario.duration), sensor=scenario.sensor,
                       actuator=scenario.actuator, seed=0, substeps=scenario.substeps,
                       log_every=1)
        s = response_slope_along_run(res, plant, scenario.controller, scenario.actuator)
        slopes.append(s[np.isfinite(s) & (s != 0)])
    s = np.concatenate(slopes)
    if s.size == 0:
        raise ValueError("no finite nonzero response slope F' along the run")
    return float(s.min()), float(s.max())


def g_prime_margin(slope_range: tuple[float, float], k_c: float,
                   fixed_point_range: tuple[float, float], a_c: float) -> float:
    """``max |G'| - 1`` (eq. 21) over the ranges, with ``B_c = -sign(F')`` (the constraint:
    feasible when ``<= 0``)."""
    from ..analysis import recommend_deformation

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = recommend_deformation(slope_range, k_c, fixed_point_range, a_c=a_c)
    lo, hi = rec.g_prime_range_at_a_c
    return max(abs(lo), abs(hi)) - 1.0


@dataclass
class Problem:
    """The tuning problem of one scenario (module docstring).

    Build it with :func:`make_problem`.
    """

    scenario: Any
    space: list[ParamRange]
    objectives: tuple[str, ...]
    plants: list[Plant]
    seeds: list[int]
    b_c: float
    slope_range: tuple[float, float] | None
    fixed_point_range: tuple[float, float]
    constraint_note: str = ""
    threads: int | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def k_c(self) -> float:
        return float(self.scenario.controller.k_c)

    def overrides(self, params: Mapping[str, float]) -> dict[str, Any]:
        """Dotted-path overrides of the scenario that set ``params`` and ``B_c``."""
        return overrides_for(params, self.k_c, self.b_c)

    def scenario_at(self, params: Mapping[str, float]) -> Any:
        """The scenario with ``params`` (raises ``ValueError`` if the controller rejects them)."""
        return self.scenario.with_overrides(self.overrides(params))

    def margin(self, params: Mapping[str, float]) -> float | None:
        """The constraint value ``max |G'| - 1`` (``None`` when it cannot be computed)."""
        if self.slope_range is None:
            return None
        kc_ac = params.get("kc_ac", self.k_c * self.scenario.controller.a_c)
        return g_prime_margin(self.slope_range, self.k_c, self.fixed_point_range,
                              kc_ac / self.k_c)

    def run_metrics(self, params: Mapping[str, float], plants: Sequence[Plant],
                    seeds: Sequence[int]) -> dict[str, np.ndarray]:
        """Metrics of ``params`` on the runs ``zip(plants, seeds)`` (one batch call)."""
        sc = self.scenario_at(params)
        specs = [RunSpec(p, sc.controller, sc.trajectory, sc.sensor, sc.actuator,
                         float(sc.duration), int(s), int(sc.substeps), timing=sc.timing,
                         faults=sc.faults) for p, s in zip(plants, seeds, strict=True)]
        return simulate_batch(specs, threads=self.threads).metrics_columns()

    def evaluate(self, params: Mapping[str, float]) -> tuple[list[float], int]:
        """Objective values of ``params`` on the training runs, and how many runs diverged."""
        cols = self.run_metrics(params, self.plants, self.seeds)
        diverged = int(cols["diverged"].sum())
        values = [math.inf if diverged else float(np.mean(cols[OBJECTIVES[o]]))
                  for o in self.objectives]
        return [v if math.isfinite(v) else math.inf for v in values], diverged

    def held_out(self, params: Mapping[str, float],
                 seeds: Sequence[int] = HELD_OUT_SEEDS) -> dict[str, Any]:
        """Metrics of ``params`` on the scenario's own plant with the held-out noise seeds:
        per metric the mean and the max over the seeds.  With ``robust = N`` also on ``N``
        fresh mismatch draws (draw seed ``seed + 1``, noise seeds ``2001 + i``): ``"draws"``."""
        out = _summary(self.run_metrics(params, [self.scenario.plant] * len(seeds), seeds))
        n = self.settings.get("robust", 0)
        if n:
            plants = draw_mismatch(self.scenario.plant, n, self.settings["seed"] + 1,
                                   self.settings["spread"])
            out["draws"] = _summary(self.run_metrics(
                params, plants, [HELD_OUT_DRAW_SEED + i for i in range(n)]))
        return out


def _summary(cols: dict[str, np.ndarray]) -> dict[str, Any]:
    out: dict[str, Any] = {"diverged_runs": int(cols["diverged"].sum())}
    for key in ("steady_state_max_error", "rms_error", "max_error", "control_total_variation"):
        v = cols[key]
        out[key] = {"mean": float(np.mean(v)), "max": float(np.max(v)),
                    "per_seed": [float(x) for x in v]}
    return out


def make_problem(scenario: Any, space: list[ParamRange], objectives: tuple[str, ...], *,
                 robust: int = 0, spread: float = 0.3, seed: int = 0,
                 threads: int | None = None) -> Problem:
    """The :class:`Problem` of ``scenario`` (module docstring).

    Parameters
    ----------
    robust : int
        ``0``: the scenario's plant with :data:`TRAINING_SEEDS`; ``N >= 1``: ``N`` drawn plants.
    spread : float
        Half-width of the relative model mismatch of the draws, in ``[0, 1)``.
    seed : int
        Seed of the draws.
    """
    robust = _validate.integer("--robust", robust, ge=0, le=10_000)
    spread = _validate.number("--spread", spread, ge=0.0, lt=1.0)
    if robust:
        plants = draw_mismatch(scenario.plant, robust, seed, spread)
        seeds = [TRAINING_SEEDS[0] + i for i in range(robust)]
    else:
        plants = [scenario.plant] * len(TRAINING_SEEDS)
        seeds = list(TRAINING_SEEDS)
    ctrl = scenario.controller
    note = ""
    slope_range: tuple[float, float] | None
    b_c = float(ctrl.b_c)
    try:
        unique = [scenario.plant] + (plants if robust else [])
        slope_range = response_slope_range(scenario, unique)
        if slope_range[0] * slope_range[1] <= 0:
            raise ValueError(f"F' changes sign along the run ({slope_range[0]:.3g} .. "
                             f"{slope_range[1]:.3g})")
        b_c = -1.0 if slope_range[0] > 0 else 1.0
    except ValueError as exc:
        slope_range = None
        note = f"no convergence constraint: {str(exc).splitlines()[0]}"
    amp = abs(scenario.trajectory.amplitude) * scenario.trajectory.omega ** 2
    fixed = (-amp, amp)
    return Problem(scenario, space, objectives, plants, seeds, b_c, slope_range, fixed, note,
                   threads, {"robust": robust, "spread": spread, "seed": seed})
