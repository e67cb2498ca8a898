"""The simulator's timing model (``rfpt.Timing``) fitted to the sample stamps of a log.

With ``dt`` the nominal period (given, or the median spacing of the stamps), each stamp gets
its tick ``k_i = round((t_i - t_0) / dt)``; a step of ``k`` by more than one is a missed cycle
(``miss_probability`` = missed ticks / ticks).  The period and the phase are refined by least
squares ``t_i = t_0 + k_i dt + eps_i`` (timer model) or the period is the mean spacing of
consecutive ticks (free running).  Which jitter model: the timer model
(``t_k = k dt + eps_k``) makes consecutive spacings ``dt + eps_k - eps_{k-1}`` anti-correlated
(lag-1 correlation -1/2), the free-running model (``t_k - t_{k-1} = dt + eps_k``) leaves them
uncorrelated; the fit takes "timer" when the lag-1 correlation of the spacings is below -1/4.
The jitter ``eps`` is the timer residual or the spacing deviation; its distribution is
"uniform" (half-width ``sqrt(3)`` x its standard deviation) when its excess kurtosis is below
-0.6 (uniform: -1.2, normal: 0), else "normal" (standard deviation); "none" below
``JITTER_FLOOR`` x dt.  Latencies are not visible in stamps: the transport delay is identified
from the response (``rfpt.identify``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import number
from ..sim._timing import Timing
from ._log import LogError

JITTER_FLOOR = 1e-6
"""Jitter below this fraction of dt counts as none (stamp resolution)."""
TIMER_CORRELATION = -0.25
"""Lag-1 correlation of the spacings below which the jitter is the timer model's."""
UNIFORM_KURTOSIS = -0.6
"""Excess kurtosis below which the jitter is taken as uniform."""


@dataclass(frozen=True)
class TimingFit:
    """The timing model of a log's stamps (module docstring).

    Attributes
    ----------
    timing : rfpt.Timing
        Jitter distribution, scale and model, missed cycles (latencies 0).
    dt : float
        Fitted period [s].
    jitter_sigma : float
        Standard deviation of the jitter [s].
    missed : int
        Missed ticks.
    ticks : int
        Ticks spanned by the stamps.
    lag1_correlation : float
        Of the spacings between consecutive ticks.
    excess_kurtosis : float
        Of the jitter.
    """

    timing: Timing
    dt: float
    jitter_sigma: float
    missed: int
    ticks: int
    lag1_correlation: float
    excess_kurtosis: float

    def to_dict(self) -> dict:
        """For ``identification.json`` / the replay report."""
        return {"dt": self.dt, "jitter_sigma": self.jitter_sigma, "missed": self.missed,
                "ticks": self.ticks, "lag1_correlation": self.lag1_correlation,
                "excess_kurtosis": self.excess_kurtosis, "timing": self.timing.effects()}


def _kurtosis(x: np.ndarray) -> float:
    s = float(np.std(x))
    if not s > 0:
        return math.nan
    return float(np.mean((x - np.mean(x)) ** 4) / s**4 - 3.0)


def fit_timing(t: np.ndarray, dt: float | None = None) -> TimingFit:
    """Fit ``rfpt.Timing`` to sample stamps ``t`` [s] (module docstring).

    Raises
    ------
    rfpt.logs.LogError
        Fewer than 4 stamps, or stamps that do not increase strictly.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 4:
        raise LogError(f"log.stamps: need at least 4 samples to fit the timing, got {t.size}")
    d = np.diff(t)
    if not np.all(d > 0):
        raise LogError("log.stamps: must increase strictly")
    if dt is None:
        med = float(np.median(d))
        dt = float(np.median(d[d < 1.5 * med]))
    dt = number("dt", dt, gt=0.0)
    # each spacing is a whole number of ticks plus jitter well below dt / 2: count them one
    # spacing at a time (no drift of a global rounding), then t = t0 + k dt by least squares
    steps = np.maximum(np.rint(d / dt), 1.0)
    k = np.concatenate([[0.0], np.cumsum(steps)])
    a = np.column_stack([np.ones_like(k), k])
    (t0, dt_fit), *_ = np.linalg.lstsq(a, t, rcond=None)
    missed = int(np.sum(np.maximum(steps - 1, 0)))
    ticks = int(k[-1] - k[0]) + 1
    consecutive = steps == 1
    dev = d[consecutive] - dt_fit
    rho = math.nan
    if dev.size > 3 and np.std(dev) > 0:
        rho = float(np.corrcoef(dev[:-1], dev[1:])[0, 1])
    timer = not (rho >= TIMER_CORRELATION)
    if not timer:  # free running: the periods themselves (a random walk biases the slope)
        dt_fit = float(np.mean(d[consecutive]))
        dev = d[consecutive] - dt_fit
    eps = (t - t0 - k * dt_fit) if timer else dev
    sigma = float(np.std(eps))
    kurt = _kurtosis(eps)
    if sigma < JITTER_FLOOR * dt_fit:
        kind, scale = "none", 0.0
    elif kurt < UNIFORM_KURTOSIS:
        kind, scale = "uniform", math.sqrt(3.0) * sigma
    else:
        kind, scale = "normal", sigma
    timing = Timing(jitter=kind, jitter_scale=scale,
                    jitter_model="timer" if timer else "free_running",
                    miss_probability=min(missed / max(ticks, 1), 0.99))
    return TimingFit(timing, float(dt_fit), sigma, missed, ticks, rho, kurt)
