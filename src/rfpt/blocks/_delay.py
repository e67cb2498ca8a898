"""Exact delay line of a whole number of samples (the "formerly used" treatment, paper §1, §3)."""

from __future__ import annotations

import numpy as np
from numba import njit


def delay_line_state(n_samples: int, initial: float = 0.0) -> np.ndarray:
    """State of a delay line of ``n_samples`` samples: the buffer followed by the write index.

    The past is ``initial`` (a quiet past by default).
    """
    if not (isinstance(n_samples, int | np.integer) and n_samples >= 0):
        raise ValueError(f"n_samples must be an integer >= 0, got {n_samples!r}")
    state = np.full(n_samples + 1, float(initial))
    state[-1] = 0.0
    return state


@njit(cache=True, error_model="numpy")
def delay_line_step(state: np.ndarray, u: float) -> float:
    """Push ``u`` and return the sample that entered ``n`` steps ago: ``y[k] = u[k - n]``.

    ``state`` comes from ``delay_line_state`` and is updated in place; ``n = 0`` passes
    ``u`` through.
    """
    n = state.shape[0] - 1
    if n == 0:
        return u
    idx = int(state[n])
    y = state[idx]
    state[idx] = u
    state[n] = (idx + 1) % n
    return y
