"""Nominal trajectories q_N(t) with their first and second derivatives.

``sine``: ``q_N = offset + A sin(omega t + phase)``.
``smooth_sine``: the same sine multiplied by a quintic ramp ``r(t)`` that rises from 0 to 1
over ``ramp_time`` with zero slope and curvature at both ends, so that the trajectory starts
gently from rest (paper §2.2: "slowly increasing velocity, i.e., small initial acceleration").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from .. import _validate as check

TRAJ_SINE = 0
TRAJ_SMOOTH_SINE = 1
TRAJECTORY_KINDS = {"sine": TRAJ_SINE, "smooth_sine": TRAJ_SMOOTH_SINE}

# layout of the packed trajectory
T_KIND, T_AMPLITUDE, T_OMEGA, T_PHASE, T_OFFSET, T_RAMP = range(6)
N_TRAJECTORY = 6


@dataclass(frozen=True)
class Trajectory:
    """A nominal trajectory (SI: position in m or rad, ``omega`` in rad/s, times in s).

    Defaults: docs/conventions.md §3.1, ``q_N(t) = 1.5 sin(10 t)``.
    """

    kind: Literal["sine", "smooth_sine"] = "sine"
    amplitude: float = 1.5
    omega: float = 10.0
    phase: float = 0.0
    offset: float = 0.0
    ramp_time: float = 1.0

    def __post_init__(self) -> None:
        check.choice("trajectory.kind", self.kind, TRAJECTORY_KINDS)
        for name in ("amplitude", "omega", "phase", "offset"):
            check.number(f"trajectory.{name}", getattr(self, name))
        check.number("trajectory.ramp_time", self.ramp_time, gt=0.0, unit="s")
        self._check_peaks()

    def _check_peaks(self) -> None:
        """The nominal position, velocity and acceleration must stay finite: bounds of their
        peaks (the ramp's: max r' = 1.875 / T, max r'' = 10 / (sqrt(3) T^2)); otherwise the
        field that makes the peak overflow is named."""
        a, w, off = (np.float64(abs(v)) for v in (self.amplitude, self.omega, self.offset))
        smooth = self.kind == "smooth_sine"
        with np.errstate(over="ignore", divide="ignore"):
            big_t = np.float64(self.ramp_time)
            dr = 1.875 / big_t if smooth else 0.0
            ddr = 10.0 / math.sqrt(3.0) / big_t / big_t if smooth else 0.0
            peaks = (("position", off + a, {"amplitude": 1, "offset": 1}),
                     ("velocity", a * (dr + w), {"amplitude": 1, "omega": 1, "ramp_time": -1}),
                     ("acceleration", a * (ddr + 2.0 * dr * w + w * w),
                      {"amplitude": 1, "omega": 2, "ramp_time": -2}))
        for what, peak, powers in peaks:
            if math.isfinite(peak):
                continue
            if not smooth:
                powers.pop("ramp_time", None)

            logs = {n: k * math.log(abs(getattr(self, n))) if getattr(self, n) else -math.inf
                    for n, k in powers.items()}
            name = max(logs, key=logs.__getitem__)
            raise check.ConfigError(f"trajectory.{name}", f"a value that keeps the nominal "
                                    f"{what} finite (its peak overflows with amplitude "
                                    f"{self.amplitude:g}, omega {self.omega:g} rad/s)",
                                    getattr(self, name))

    def pack(self) -> np.ndarray:
        """Flat array for the compiled loop."""
        return np.array([TRAJECTORY_KINDS[self.kind], self.amplitude, self.omega, self.phase,
                         self.offset, self.ramp_time], dtype=float)

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_N, dq_N, ddq_N)`` at times ``t`` [s]."""
        p = self.pack()
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, tt.size))
        for i, ti in enumerate(tt):
            out[:, i] = nominal(p, ti)
        return out[0], out[1], out[2]


@njit(cache=True, error_model="numpy")
def nominal(p: np.ndarray, t: float) -> tuple[float, float, float]:
    """Nominal position, velocity and acceleration at time ``t`` of a packed trajectory."""
    a = p[T_AMPLITUDE]
    w = p[T_OMEGA]
    th = w * t + p[T_PHASE]
    sn = math.sin(th)
    cs = math.cos(th)
    if int(p[T_KIND]) == TRAJ_SMOOTH_SINE:
        big_t = p[T_RAMP]
        s = min(max(t / big_t, 0.0), 1.0)
        r = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        dr = 30.0 * s * s * (1.0 - s) * (1.0 - s) / big_t
        ddr = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (big_t * big_t)
        q = p[T_OFFSET] + a * r * sn
        dq = a * (dr * sn + r * w * cs)
        ddq = a * (ddr * sn + 2.0 * dr * w * cs - r * w * w * sn)
        return q, dq, ddq
    return p[T_OFFSET] + a * sn, a * w * cs, -a * w * w * sn
