"""Seeded plant draws for robust tuning: every nonzero parameter of a plant scaled (the
one-axis draw; robots draw their bodies in ``rfpt.tune._robots``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..sim import Plant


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
