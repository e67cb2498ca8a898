"""One tuning procedure for every controller: the same budget of closed-loop evaluations.

Procedure (the same for every controller, RFPT included):

1. fix the closed-loop bandwidth at the paper's ``Lambda`` and start the other parameters at
   the points of ``._roster`` (the paper's values for RFPT);
2. search those parameters in log space with the tuner of ``rfpt tune``
   (``rfpt.tune.minimize``: optuna's seeded multivariate TPE sampler, the first 10
   evaluations random) within ``[start / 20, 20 start]`` (``/ 4``, ``4 x`` for ``A_c K_c``,
   ``/ 8``, ``8 x`` for ``tau``, ``[3 Lambda, 10 Lambda]`` for the ADRC observer bandwidth),
   for a fixed ``budget`` of cost evaluations, the start point counting as the first;
3. cost of a parameter set: the mean over the training runs of ``rms_error +
   steady_state_max_error`` [m or rad]; a run that diverges costs infinity.  Training runs: the
   training trajectory (never evaluated), once noise-free and once per training noise seed
   (never used in the evaluation), for ``duration`` seconds each.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from .. import _validate as check
from ..sim import Sensor, simulate
from ._roster import Entry, PlantContext

TRAINING_SEEDS = (1001, 1002)
"""Noise seeds of the tuning runs (the evaluation uses others)."""
DEFAULT_BUDGET = 40
"""Cost evaluations per controller."""


@dataclass
class TuningResult:
    """Outcome of tuning one controller."""

    name: str
    start: dict[str, float]
    best: dict[str, float]
    start_cost: float
    best_cost: float
    evaluations: int
    history: list[float] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"controller": self.name, "start": self.start, "tuned": self.best,
                "start_cost": _finite(self.start_cost), "tuned_cost": _finite(self.best_cost),
                "evaluations": self.evaluations}


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def training_cost(entry: Entry, values: dict[str, float], ctx: PlantContext, duration: float,
                  seeds: tuple[int, ...] = TRAINING_SEEDS) -> float:
    """Cost of ``values`` (module docstring, step 3)."""
    try:
        cfg = entry.build(values)
    except ValueError:
        return math.inf
    total = 0.0
    runs = [(Sensor(), 0)] + [(ctx.noisy_sensor, s) for s in seeds]
    for sensor, seed in runs:
        m = simulate(ctx.base.plant, cfg, ctx.training, duration, sensor=sensor,
                     actuator=ctx.base.actuator, seed=seed, substeps=ctx.base.substeps,
                     log_every=10**9, error_bound=ctx.error_bound).metrics()
        if m.diverged or not math.isfinite(m.rms_error + m.steady_state_max_error):
            return math.inf
        total += m.rms_error + m.steady_state_max_error
    return total / len(runs)


def tune(entry: Entry, ctx: PlantContext, *, budget: int = DEFAULT_BUDGET,
         duration: float = 10.0, seed: int = 0,
         on_evaluation: Callable[[float], None] | None = None) -> TuningResult:
    """Tune ``entry`` on the training runs with ``budget`` cost evaluations (module docstring).

    Entries without tunable parameters are evaluated once at their (fixed) values.
    ``on_evaluation(cost)`` is called after every evaluation (the progress bar).
    """
    from ..tune import ParamRange, minimize

    check.integer("budget", budget, ge=1)
    start = entry.start()
    if not entry.tunables:
        cost = training_cost(entry, start, ctx, duration)
        if on_evaluation is not None:
            on_evaluation(cost)
        return TuningResult(entry.name, start, start, cost, cost, 1, [cost])
    space = [ParamRange(t.name, t.low, t.high, True, t.start) for t in entry.tunables]
    best, best_cost, history = minimize(
        lambda values: training_cost(entry, values, ctx, duration), space, budget, seed=seed,
        on_trial=on_evaluation)
    return TuningResult(entry.name, start, best, history[0], best_cost, len(history), history)
