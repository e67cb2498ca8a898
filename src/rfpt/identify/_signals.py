"""The signal treatment of identification, in one place.

1. **Uniform grid.**  The samples are put on the grid ``t_0 + k dt`` of the fitted period
   (``rfpt.logs.fit_timing``): positions by linear interpolation in their stamps, the
   command as the zero-order hold it is (each command held from its stamp to the next),
   averaged exactly over each grid cell -- so the command sample ``k`` stands for the cell
   centred half a period after ``t_k``.
2. **The filters.**  Zero-phase Butterworth low-passes (order ``FILTER_ORDER``,
   ``scipy.signal.sosfiltfilt``), each applied to both sides of the regression alike, so
   their phase and gain cancel: a *state filter* at ``STATE_CUTOFF_FACTOR x f_c`` on the
   position and on the command; velocities and accelerations are central differences
   (``numpy.gradient``) of the state-filtered position, never of the raw samples; the
   regressor's columns are evaluated on these states (a nonlinear column such as
   ``tanh(q'/w_c)`` sees the motion, not a smoothed one) and then the *main filter* at the
   cutoff ``f_c`` runs on every regressor column and on the command.  ``EDGE_PERIODS / f_c``
   at both ends are dropped (the filters' start-up).
3. **Decimation.**  The filtered signals carry nothing above ``f_c``: every
   ``decimation(fs, f_c)``-th sample (``fs / (DECIMATION_NYQUIST f_c)``) is kept for the
   regression.  The standard errors use these samples as the independent ones.
4. **The sensor noise.**  The residual of a smooth fit: a Savitzky-Golay local cubic over
   ``NOISE_WINDOW`` samples; its residual variance is ``sigma^2 (1 - h_0)`` for white noise
   (``h_0`` the fit's central weight), corrected by that factor.  Positions on a grid of
   one quantum (an encoder) give the quantum; the quantization alone has ``sigma = quantum /
   sqrt(12)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..logs._mapping import Signals

FILTER_ORDER = 4
"""Order of the Butterworth low-pass (applied forward and backward: 2 x 4 poles, zero phase)."""
EDGE_PERIODS = 3.0
"""Start-up of the filter dropped at each end: this many periods of the cutoff."""
DECIMATION_NYQUIST = 4.0
"""Samples kept per cutoff period (fs / (this x f_c) is the decimation factor)."""
NOISE_WINDOW = 31
"""Samples of the local cubic fit whose residual is the sensor noise."""
NOISE_ORDER = 3
"""Its polynomial order."""
STATE_CUTOFF_FACTOR = 5.0
"""The state filter's cutoff, in main cutoffs."""
QUANTIZATION_ONLY = 0.5
"""Noise beside the quantization below this fraction of ``quantum / sqrt(12)`` counts as none
(the local cubic's residual of a quantized smooth motion is not exactly white)."""


def uniform_grid(t: np.ndarray, dt: float) -> np.ndarray:
    """The grid ``t_0 + k dt`` inside the stamps' span."""
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    return t[0] + dt * np.arange(n)


def on_grid(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Samples ``x`` (N, n) at stamps ``t`` linearly interpolated onto ``grid``."""
    return np.column_stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])])


def held_on_grid(t: np.ndarray, u: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A zero-order-hold command (``u_i`` from ``t_i`` to ``t_{i+1}``) as its exact average
    over each grid cell ``[grid_k, grid_k + dt)`` (jittered stamps included); the last
    command is held past the last stamp."""
    dt = grid[1] - grid[0] if grid.size > 1 else 1.0
    edges = np.append(grid, grid[-1] + dt)
    area = np.concatenate([np.zeros((1, u.shape[1])),
                           np.cumsum(u[:-1] * np.diff(t)[:, None], axis=0)])
    j = np.clip(np.searchsorted(t, edges, side="right") - 1, 0, None)
    at = area[j] + u[j] * (edges - t[j])[:, None]
    return np.diff(at, axis=0) / dt


def lowpass(x: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """The zero-phase Butterworth low-pass of the module docstring, along axis 0."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(FILTER_ORDER, cutoff, fs=fs, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def edge(fs: float, cutoff: float) -> int:
    """Samples dropped at each end."""
    return int(math.ceil(EDGE_PERIODS * fs / cutoff))


def decimation(fs: float, cutoff: float) -> int:
    """Decimation factor of the filtered signals (at least 1)."""
    return max(1, int(fs / (DECIMATION_NYQUIST * cutoff)))


@dataclass(frozen=True)
class Filtered:
    """Signals on the uniform grid for the regression (module docstring).

    ``q``, ``dq``, ``ddq`` (N, n): the states from the state filter, on the full grid; ``u``
    (N, n) the command through the state filter.  ``rows`` applies the main filter to
    regressor columns and the command alike and keeps the decimated rows ``keep``.
    """

    grid: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    keep: np.ndarray
    fs: float
    cutoff: float

    @property
    def t(self) -> np.ndarray:
        """The kept instants."""
        return self.grid[self.keep]

    def main(self, x: np.ndarray) -> np.ndarray:
        """The main filter on ``x`` (full grid, axis 0), at the kept rows."""
        return lowpass(x, self.fs, self.cutoff)[self.keep]

    def command(self, delay: float = 0.0) -> np.ndarray:
        """The command through both filters, ``delay`` [s] earlier, at the kept rows."""
        uf = self.__dict__.get("_uf")
        if uf is None:
            uf = lowpass(self.u, self.fs, self.cutoff)
            object.__setattr__(self, "_uf", uf)
        if delay == 0.0:
            return uf[self.keep]
        tk = self.t - delay
        return np.column_stack([np.interp(tk, self.grid, uf[:, j])
                                for j in range(uf.shape[1])])


def state_cutoff(fs: float, cutoff: float) -> float:
    """Cutoff of the state filter [Hz]: ``STATE_CUTOFF_FACTOR`` x the main cutoff, below
    ``0.4 fs``."""
    return min(STATE_CUTOFF_FACTOR * cutoff, 0.4 * fs)


def filtered_signals(t: np.ndarray, q: np.ndarray, u: np.ndarray, dt: float,
                     cutoff: float) -> Filtered:
    """Steps 1-3 of the module docstring."""
    from .._validate import number

    fs = 1.0 / dt
    number("identify.cutoff", cutoff, gt=0.0, lt=0.4 * fs / STATE_CUTOFF_FACTOR, unit="Hz")
    grid = uniform_grid(t, dt)
    fc1 = state_cutoff(fs, cutoff)
    qf = lowpass(on_grid(t, q, grid), fs, fc1)
    uf = lowpass(held_on_grid(t, u, grid), fs, fc1)
    dq = np.gradient(qf, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    e = edge(fs, cutoff)
    if grid.size <= 2 * e + 10:
        from ..logs._log import LogError

        raise LogError(f"log: {grid.size} samples are too few to identify with a "
                       f"{cutoff:g} Hz filter (its start-up alone is {e} samples at each end)")
    keep = np.arange(e, grid.size - e, decimation(fs, cutoff))
    return Filtered(grid, qf, dq, ddq, uf, keep, fs, cutoff)


@dataclass(frozen=True)
class Noise:
    """The sensor noise of one channel: ``sigma`` [unit of q], the ``quantum`` (0: none) and
    the noise beside the quantization (``sigma_beyond_quantization``)."""

    sigma: float
    quantum: float
    sigma_beyond_quantization: float


def _quantum(x: np.ndarray) -> float:
    u = np.unique(x)
    if u.size < 3:
        return 0.0
    d = np.diff(u)
    q = float(np.min(d))
    if not q > 0:
        return 0.0
    r = d / q
    if np.all(np.abs(r - np.rint(r)) < 1e-4) and np.all(
            np.abs((u - u[0]) / q - np.rint((u - u[0]) / q)) < 1e-3):
        return q
    return 0.0


def sensor_noise(q: np.ndarray) -> list[Noise]:
    """Step 4 of the module docstring, per column of ``q`` (N, n)."""
    from scipy.signal import savgol_coeffs, savgol_filter

    h0 = float(savgol_coeffs(NOISE_WINDOW, NOISE_ORDER)[NOISE_WINDOW // 2])
    out = []
    for j in range(q.shape[1]):
        x = q[:, j]
        r = x - savgol_filter(x, NOISE_WINDOW, NOISE_ORDER)
        r = r[NOISE_WINDOW:-NOISE_WINDOW] if r.size > 3 * NOISE_WINDOW else r
        sigma = float(np.sqrt(np.mean(r * r) / (1.0 - h0)))
        quantum = _quantum(x)
        beyond = sigma
        if quantum > 0:
            qs = quantum / math.sqrt(12.0)
            beyond = math.sqrt(max(sigma * sigma - qs * qs, 0.0))
            if beyond < QUANTIZATION_ONLY * qs:  # the residual is the quantization's
                beyond = 0.0
        out.append(Noise(sigma, quantum, beyond))
    return out


@dataclass
class FittedRun:
    """What an identification fitted and how (the common part of ``AxisIdentification`` and
    ``RobotIdentification``).

    Attributes
    ----------
    cutoff : float
        Cutoff of the zero-phase filter [Hz].
    holdout : float
        The fraction of the log held out of the fit.
    filtered : Filtered
        The filtered signals of the regression.
    split : int
        The first held-out row.
    prediction, measured : ndarray
        The predicted and the measured command on the rows.
    signals : Signals
        The log's signals the identification read (``rfpt.logs``).
    """

    cutoff: float
    holdout: float
    filtered: Filtered
    split: int
    prediction: np.ndarray
    measured: np.ndarray
    signals: Signals
