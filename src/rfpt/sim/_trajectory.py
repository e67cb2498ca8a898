"""One-axis nominal trajectories q_N(t) with their first and second derivatives (the
scenario's ``sine`` / ``smooth_sine``; every kind for n joints: ``rfpt.trajectories``).

``sine``: ``q_N = offset + A sin(omega t + phase)``.
``smooth_sine``: the same sine multiplied by a quintic ramp ``r(t)`` that rises from 0 to 1
over ``ramp_time`` with zero slope and curvature at both ends, so that the trajectory starts
gently from rest (paper §2.2: "slowly increasing velocity, i.e., small initial acceleration").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numba import njit

from .. import _validate as check
from ..trajectories import Sine, reference_scalar

TRAJECTORY_KINDS = {"sine": 0, "smooth_sine": 1}


@dataclass(frozen=True)
class Trajectory:
    """A nominal trajectory of one axis (SI: position in m or rad, ``omega`` in rad/s, times
    in s): ``sine`` or ``smooth_sine`` (``rfpt.trajectories.Sine``, whose packed form the loop
    evaluates; every other kind, and n joints: ``rfpt.trajectories``).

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

    @property
    def n_joints(self) -> int:
        """One axis."""
        return 1

    def reference(self) -> Sine:
        """The same trajectory as an ``rfpt.trajectories.Sine``."""
        return Sine(self.amplitude, self.omega, self.phase, self.offset,
                    smooth=self.kind == "smooth_sine", ramp_time=self.ramp_time)

    def pack(self) -> np.ndarray:
        """Flat array for the compiled loop (``rfpt.trajectories.reference_at``)."""
        return self.reference().pack()

    def sample(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_N, dq_N, ddq_N)`` at times ``t`` [s], each of shape ``(len(t), 1)`` (the
        interface of every ``rfpt.trajectories`` reference)."""
        return self.reference().sample(t)

    def evaluate(self, t: Any) -> tuple[Any, Any, Any]:
        """``(q_N, dq_N, ddq_N)`` at times ``t`` [s]: arrays for an array of times, numbers
        for one time (what ``Controller.step`` takes)."""
        q, dq, ddq = self.reference().sample(t)
        if np.ndim(t) == 0:
            return float(q[0, 0]), float(dq[0, 0]), float(ddq[0, 0])
        return q[:, 0], dq[:, 0], ddq[:, 0]


@njit(cache=True, error_model="numpy")
def nominal(p: np.ndarray, t: float) -> tuple[float, float, float]:
    """Nominal position, velocity and acceleration of the first joint of a packed trajectory
    at time ``t`` (``rfpt.trajectories.reference_scalar``)."""
    return reference_scalar(p, t)
