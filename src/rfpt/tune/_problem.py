"""What one trial of ``rfpt tune`` computes: the objectives on the training runs, and the
convergence constraint.

Training runs (never used for the held-out check): the scenario's plant with noise seeds
``TRAINING_SEEDS``, or, with ``robust = N``, ``N`` Monte Carlo draws of model mismatch (every
nonzero parameter of the simulated plant times ``U(1 - spread, 1 + spread)``, seeded; the
controller's approximate model unchanged) each with its own noise seed ``1001 + i``.  All runs of
a trial go through the compiled batch engine (``rfpt.sim._batch.simulate_batch``) in one call.

Objective value of a parameter set: the mean of the metric over the training runs; a run that
diverges makes it ``inf``.

Constraint (eq. 19-21, ``rfpt.analysis.recommend_deformation``): the simple map contracts at
the fixed point iff ``|G'| < 1``, ``G' = 1 + B_c A_c (x* + K_c) F'``; the constraint value is
``max |G'| - 1`` over the response slopes ``F'`` of the training plants (measured along a 1 s
run by ``rfpt.analysis.response_slope_along_run``) and the fixed points ``x*`` within
the trajectory's peak acceleration ``+- max |ddq_N|``, feasible when ``<= 0``.

Robots (a plant of ``n > 1`` joints, ``rfpt.tune._robots``): the objectives are the metrics
of the worst joint (``SimulationResult.metrics()``), the held-out check adds each joint's; the
draws of ``robust`` perturb the robot's bodies, and the constraint is the spectral radius of
the linearized n-joint deformation, ``max rho(I + B_c K_c A_c H^-1 H~) - 1`` (docs/robots.md
§2).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate
from ..sim import Plant, simulate
from ..sim._batch import RunSpec, simulate_batch
from ..sim._result import joint_metrics_array, metrics_from_array
from ._draws import draw_mismatch
from ._robots import b_c_of, draw_robot_plants, is_robot, jacobian_eigenvalues, rho_margin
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
    """``--objective``: comma-separated names of ``OBJECTIVES`` (no repeats)."""
    names = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    if not names or any(not n for n in names):
        raise _validate.ConfigError("--objective", "one or more comma-separated names", text)
    out = tuple(_validate.choice("--objective", n, OBJECTIVES) for n in names)
    if len(set(out)) != len(out):
        raise _validate.ConfigError("--objective", "names without repeats", text)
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

    Build it with ``make_problem``.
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
    eigenvalues: np.ndarray | None = None
    """Robots: the eigenvalues of ``J = H^-1 H~`` along the training runs (the constraint)."""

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
        """The constraint value ``max |G'| - 1`` (robots: ``max rho - 1``; ``None`` when it
        cannot be computed)."""
        kc_ac = params.get("kc_ac", self.k_c * self.scenario.controller.a_c)
        if self.eigenvalues is not None:
            return rho_margin(self.eigenvalues, kc_ac, self.b_c)
        if self.slope_range is None:
            return None
        return g_prime_margin(self.slope_range, self.k_c, self.fixed_point_range,
                              kc_ac / self.k_c)

    def run_metrics(self, params: Mapping[str, float], plants: Sequence[Plant],
                    seeds: Sequence[int]) -> dict[str, np.ndarray]:
        """Metrics of ``params`` on the runs ``zip(plants, seeds)`` (one batch call)."""
        sc = self.scenario_at(params)
        specs = [RunSpec(p, sc.controller, sc.trajectory, sc.sensor, sc.actuator,
                         float(sc.duration), int(s), int(sc.substeps),
                         error_bound=float(sc.error_bound), timing=sc.timing,
                         faults=sc.faults) for p, s in zip(plants, seeds, strict=True)]
        res = simulate_batch(specs, threads=self.threads)
        cols = res.metrics_columns()
        n = int(self.scenario.n_joints)
        if n > 1:  # each joint's steady-state max error, (runs, joints)
            cols["joint_steady_state_max_error"] = np.array(
                [[metrics_from_array(joint_metrics_array(m, j)).steady_state_max_error
                  for j in range(n)] for m in res.metrics_array])
        return cols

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
            plants = draw_plants(self.scenario, n, self.settings["seed"] + 1,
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
    if "joint_steady_state_max_error" in cols:  # a robot: each joint's, over the runs
        v = cols["joint_steady_state_max_error"]
        out["joints"] = {"steady_state_max_error": {"mean": [float(x) for x in v.mean(axis=0)],
                                                    "max": [float(x) for x in v.max(axis=0)]}}
    return out


def draw_plants(scenario: Any, n: int, seed: int, spread: float) -> list[Plant]:
    """The ``n`` mismatch draws of ``robust`` for ``scenario`` (one axis:
    ``draw_mismatch``; robots: ``rfpt.tune._robots.draw_robot_plants``)."""
    if is_robot(scenario):
        return [p for p, _ in draw_robot_plants(scenario, n, seed, spread)]
    return draw_mismatch(scenario.plant, n, seed, spread)


def peak_acceleration(scenario: Any) -> float:
    """``max |ddq_N|`` of the scenario's trajectory over its duration (every joint)."""
    from ..sim import Trajectory

    traj = scenario.trajectory
    if isinstance(traj, Trajectory):  # one axis: A omega^2
        return float(abs(traj.amplitude) * traj.omega ** 2)
    dt = float(scenario.controller.dt)
    t = np.arange(0.0, float(scenario.duration) + dt / 2, dt)
    return float(np.max(np.abs(np.asarray(traj.sample(t)[2]))))


def make_problem(scenario: Any, space: list[ParamRange], objectives: tuple[str, ...], *,
                 robust: int = 0, spread: float = 0.3, seed: int = 0,
                 threads: int | None = None) -> Problem:
    """The ``Problem`` of ``scenario`` (module docstring).

    Parameters
    ----------
    robust : int
        ``0``: the scenario's plant with ``TRAINING_SEEDS``; ``N >= 1``: ``N`` drawn plants.
    spread : float
        Half-width of the relative model mismatch of the draws, in ``[0, 1)``.
    seed : int
        Seed of the draws.
    """
    robust = _validate.integer("--robust", robust, ge=0, le=10_000)
    spread = _validate.number("--spread", spread, ge=0.0, lt=1.0)
    if is_robot(scenario):
        return _robot_problem(scenario, space, objectives, robust, spread, seed, threads)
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
    amp = peak_acceleration(scenario)
    fixed = (-amp, amp)
    return Problem(scenario, space, objectives, plants, seeds, b_c, slope_range, fixed, note,
                   threads, {"robust": robust, "spread": spread, "seed": seed})


def _robot_problem(scenario: Any, space: list[ParamRange], objectives: tuple[str, ...],
                   robust: int, spread: float, seed: int, threads: int | None) -> Problem:
    """The ``Problem`` of a robot scenario (module docstring)."""
    if robust:
        drawn = draw_robot_plants(scenario, robust, seed, spread)
        plants = [p for p, _ in drawn]
        seeds = [TRAINING_SEEDS[0] + i for i in range(robust)]
    else:
        drawn = []
        plants = [scenario.plant] * len(TRAINING_SEEDS)
        seeds = list(TRAINING_SEEDS)
    b_c = float(scenario.controller.b_c)
    note = ""
    eig: np.ndarray | None = None
    try:
        eig = jacobian_eigenvalues(scenario, [(scenario.plant, scenario.dynamics[0]), *drawn])
        b = b_c_of(eig)
        if not math.isfinite(b):
            raise ValueError("the real parts of the eigenvalues of H^-1 H~ change sign along "
                             "the run")
        b_c = b
    except ValueError as exc:
        eig = None
        note = f"no convergence constraint: {str(exc).splitlines()[0]}"
    amp = peak_acceleration(scenario)
    return Problem(scenario, space, objectives, plants, seeds, b_c, None, (-amp, amp), note,
                   threads, {"robust": robust, "spread": spread, "seed": seed}, eig)
