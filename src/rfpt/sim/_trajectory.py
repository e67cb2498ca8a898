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
TRAJ_COSINE = 2
TRAJECTORY_KINDS = {"sine": TRAJ_SINE, "smooth_sine": TRAJ_SMOOTH_SINE}

# layout of the packed trajectory
T_KIND, T_AMPLITUDE, T_OMEGA, T_PHASE, T_OFFSET, T_RAMP = range(6)
N_TRAJECTORY = 6
# the n-joint cosine: kind, n, frequency [Hz], then n amplitudes and n offsets
TC_N, TC_FREQUENCY, TC_AMPLITUDES = 1, 2, 3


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


@njit(cache=True, error_model="numpy", inline="always")
def reference_into(p: np.ndarray, t: float, q: np.ndarray, dq: np.ndarray,
                   ddq: np.ndarray) -> None:
    """The nominal trajectory of every joint at time ``t`` into ``q``, ``dq``, ``ddq``: one
    axis (``sine``, ``smooth_sine``: :func:`nominal`) or the n-joint ``cosine``
    ``q0 + A (1 - cos 2 pi f t)`` per joint (docs/robots.md §3)."""
    if int(p[T_KIND]) == TRAJ_COSINE:
        n = int(p[TC_N])
        w = 2.0 * math.pi * p[TC_FREQUENCY]
        wt = w * t
        c = math.cos(wt)
        sn = math.sin(wt)
        for j in range(n):
            a = p[TC_AMPLITUDES + j]
            q[j] = p[TC_AMPLITUDES + n + j] + a * (1.0 - c)
            dq[j] = a * w * sn
            ddq[j] = a * w * w * c
        return
    q0, dq0, ddq0 = nominal(p, t)
    q[0] = q0
    dq[0] = dq0
    ddq[0] = ddq0


def pack_cosine(amplitude: np.ndarray, frequency: float, offset: np.ndarray) -> np.ndarray:
    """The packed n-joint cosine trajectory (layout ``TC_*``)."""
    a = np.asarray(amplitude, dtype=float)
    return np.concatenate([[TRAJ_COSINE, a.size, frequency], a,
                           np.asarray(offset, dtype=float)])


@njit(cache=True, error_model="numpy")
def sample_reference(p: np.ndarray, t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray,
                                                                     np.ndarray]:
    """:func:`reference_into` at every ``t``: arrays of shape ``(len(t), n)``."""
    q = np.empty((t.shape[0], n))
    dq = np.empty((t.shape[0], n))
    ddq = np.empty((t.shape[0], n))
    for i in range(t.shape[0]):
        reference_into(p, t[i], q[i], dq[i], ddq[i])
    return q, dq, ddq
