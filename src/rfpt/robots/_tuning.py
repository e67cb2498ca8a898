"""Tuning the Slotine-Li baseline at the benchmark's closed-loop bandwidth.

The procedure of the project's controller comparison (docs/comparison.md), applied to the
adaptation gain: ``Lambda_s = Lambda`` and ``K_D`` fixed by
:meth:`~rfpt.robots.SlotineLiConfig.same_bandwidth` (the bandwidth), ``Gamma = gamma I``
searched in log space by a seeded (1+1) evolution strategy (1/5 success rule: step x 1.5 after a
success, x 1.5^(-1/4) after a failure; initial step ln 2) within ``[start / 20, 20 start]`` for
a fixed budget of cost evaluations.  Cost: the mean over the training runs of ``rms error +
steady-state max error`` [rad] (both joints summed); a diverging run costs infinity.  Training
runs: a training trajectory (amplitudes 20 deg and 35 deg, 0.8 Hz; never evaluated), once
noise-free and with sigma = 1e-4 rad for the training seeds 1001 and 1002 (never evaluated).
"""

from __future__ import annotations

import math

import numpy as np

from ._arm2 import Arm2Parameters
from ._baselines import SlotineLiConfig
from ._loop import CosineTrajectory, simulate_arm2

TRAINING_TRAJECTORY = CosineTrajectory((math.radians(20.0), math.radians(35.0)), 0.8)
TRAINING_SEEDS = (1001, 1002)
TRAINING_SIGMA = 1e-4


def slotine_li_cost(gamma: float, lambda_: float = 16.0, duration: float = 4.0,
                    plant: Arm2Parameters | None = None) -> float:
    """Training cost of ``Gamma = gamma I`` (module docstring)."""
    cfg = SlotineLiConfig.same_bandwidth(lambda_, gamma)
    costs = []
    for sigma, seed in ((0.0, None), *((TRAINING_SIGMA, s) for s in TRAINING_SEEDS)):
        r = simulate_arm2(cfg, duration, plant=plant, trajectory=TRAINING_TRAJECTORY,
                          noise_sigma=sigma, seed=seed)
        if r.diverged:
            return math.inf
        rms = np.sqrt(np.mean((r.q_nominal - r.q) ** 2, axis=0))
        costs.append(float(np.sum(rms + r.steady_state_max_error)))
    return float(np.mean(costs))


def tune_slotine_li(lambda_: float = 16.0, *, start: float = 1.0, budget: int = 40,
                    seed: int = 0, duration: float = 4.0) -> dict:
    """Tune ``gamma`` (module docstring); returns ``{"gamma", "cost", "start_cost",
    "evaluations", "k_d", "lambda_s"}``."""
    rng = np.random.default_rng(seed)
    lo, hi = math.log(start / 20.0), math.log(start * 20.0)
    x = math.log(start)
    best = slotine_li_cost(start, lambda_, duration)
    first = best
    step = math.log(2.0)
    for _ in range(budget - 1):
        cand = min(max(x + step * rng.standard_normal(), lo), hi)
        cost = slotine_li_cost(math.exp(cand), lambda_, duration)
        if cost < best:
            x, best = cand, cost
            step *= 1.5
        else:
            step *= 1.5 ** -0.25
    cfg = SlotineLiConfig.same_bandwidth(lambda_, math.exp(x))
    return {"gamma": math.exp(x), "cost": best, "start_cost": first, "evaluations": budget,
            "k_d": list(cfg.k_d), "lambda_s": cfg.lambda_s}
