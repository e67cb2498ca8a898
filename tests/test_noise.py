"""The loop's inlined sensor-noise draw (rfpt.sim._noise) is numba's np.random stream."""

import numpy as np
from numba import njit

from rfpt.sim._noise import standard_normal


@njit(cache=True)
def _draws(seed, pattern, out):
    """``out[k]``: the inlined draw where ``pattern[k]`` is 1, numba's own where 0, from one
    seeded state."""
    np.random.seed(seed)  # noqa: NPY002 -- numba's generator, as the loop seeds it
    for k in range(out.shape[0]):
        out[k] = standard_normal() if pattern[k] else np.random.standard_normal()  # noqa: NPY002


@njit(cache=True)
def _numba_draws(seed, out):
    np.random.seed(seed)  # noqa: NPY002 -- numba's generator, as the loop seeds it
    for k in range(out.shape[0]):
        out[k] = np.random.standard_normal()  # noqa: NPY002


def test_inlined_draw_is_numba_stream_mixed_in_any_order():
    n = 5000  # > 624 words: the generator's state is refilled several times
    expected = np.empty(n)
    _numba_draws(7, expected)
    pattern = np.random.default_rng(3).integers(0, 2, n)
    for pat in (np.ones(n, dtype=np.int64), pattern, 1 - pattern):
        got = np.empty(n)
        _draws(7, pat, got)
        np.testing.assert_array_equal(got, expected)
    # numpy's legacy generator with the same integer seed: the same MT19937 stream
    np.testing.assert_array_equal(expected, np.random.RandomState(7).standard_normal(n))  # noqa: NPY002
