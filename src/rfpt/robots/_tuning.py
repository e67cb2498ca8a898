"""Tuning the Slotine-Li baseline at the benchmark's closed-loop bandwidth.

The procedure of the project's controller comparison (docs/comparison.md), applied to the
adaptation gain: ``Lambda_s = Lambda`` and ``K_D`` fixed by
``same_bandwidth`` (the bandwidth), ``Gamma = gamma I``
searched in log space by the tuner of ``rfpt tune`` (``rfpt.tune.minimize``: optuna's
seeded multivariate TPE sampler, the start point evaluated first) within
``[start / 20, 20 start]`` for a fixed budget of cost evaluations.  Cost: the mean over the
training runs of ``rms error + steady-state max error`` [rad] (both joints summed); a
diverging run costs infinity.  Training runs: a training trajectory (amplitudes 20 deg and
35 deg, 0.8 Hz; never evaluated), once noise-free and with sigma = 1e-4 rad for the training
seeds 1001 and 1002 (never evaluated).
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers import SlotineLiConfig
from ..plants._arm2 import Arm2Parameters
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
    from ..tune import ParamRange, minimize

    space = [ParamRange("gamma", start / 20.0, start * 20.0, True, start)]
    best, cost, history = minimize(
        lambda v: slotine_li_cost(v["gamma"], lambda_, duration), space, budget, seed=seed)
    gamma = best["gamma"]
    cfg = SlotineLiConfig.same_bandwidth(lambda_, gamma)
    return {"gamma": gamma, "cost": cost, "start_cost": history[0],
            "evaluations": len(history), "k_d": list(cfg.k_d), "lambda_s": cfg.lambda_s}
