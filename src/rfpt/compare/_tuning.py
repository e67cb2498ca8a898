"""One tuning procedure for every controller: the same budget of closed-loop evaluations.

Procedure (the same for every controller, RFPT included):

1. fix the closed-loop bandwidth at the paper's ``Lambda`` and start the other parameters at
   the points of :mod:`._roster` (the paper's values for RFPT);
2. search those parameters in log space with a seeded (1+1) evolution strategy (Rechenberg's
   1/5 success rule: the step grows by 1.5 after a success and shrinks by 1.5^(-1/4) after a
   failure), initial step ``ln 2``, within ``[start / 20, 20 start]`` (``/ 4``, ``4 x`` for
   ``A_c K_c``, ``/ 8``, ``8 x`` for ``tau``, ``[3 Lambda, 10 Lambda]`` for the ADRC
   observer bandwidth), for a fixed ``budget`` of cost
   evaluations, the start point counting as the first;
3. cost of a parameter set: the mean over the training runs of ``rms_error +
   steady_state_max_error`` [m or rad]; a run that diverges costs infinity.  Training runs: the
   training trajectory (never evaluated), once noise-free and once per training noise seed
   (never used in the evaluation), for ``duration`` seconds each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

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
                     log_every=10**9).metrics()
        if m.diverged or not math.isfinite(m.rms_error + m.steady_state_max_error):
            return math.inf
        total += m.rms_error + m.steady_state_max_error
    return total / len(runs)


def tune(entry: Entry, ctx: PlantContext, *, budget: int = DEFAULT_BUDGET,
         duration: float = 10.0, seed: int = 0) -> TuningResult:
    """Tune ``entry`` on the training runs with ``budget`` cost evaluations (module docstring).

    Entries without tunable parameters are evaluated once at their (fixed) values.
    """
    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"budget must be an integer >= 1, got {budget!r}")
    start = entry.start()
    best_cost = training_cost(entry, start, ctx, duration)
    history = [best_cost]
    if not entry.tunables:
        return TuningResult(entry.name, start, start, best_cost, best_cost, 1, history)
    rng = np.random.default_rng(seed)
    lo = np.log([t.low for t in entry.tunables])
    hi = np.log([t.high for t in entry.tunables])
    x = np.log([t.start for t in entry.tunables])
    step = math.log(2.0)
    for _ in range(budget - 1):
        cand = np.clip(x + step * rng.standard_normal(x.size), lo, hi)
        values = {t.name: float(math.exp(c)) for t, c in zip(entry.tunables, cand, strict=True)}
        cost = training_cost(entry, values, ctx, duration)
        history.append(cost)
        if cost < best_cost:
            x, best_cost = cand, cost
            step *= 1.5
        else:
            step *= 1.5 ** -0.25
    best = {t.name: float(math.exp(c)) for t, c in zip(entry.tunables, x, strict=True)}
    return TuningResult(entry.name, start, best, history[0], best_cost, len(history), history)
