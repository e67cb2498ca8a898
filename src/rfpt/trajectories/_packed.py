"""The packed trajectory the compiled loop evaluates, and its evaluator.

One flat float64 array per trajectory: a header (``kind``, ``n_joints``), then the kind's data.

``sine`` / ``smooth_sine`` (kind 0 / 1)
    one block ``SINE`` per joint at ``HEADER.end + j * SINE.size``:
    ``q = offset + A sin(omega t + phase)``, for ``smooth_sine`` times the quintic ramp
    ``r(s) = s^3 (10 - 15 s + 6 s^2)``, ``s = clip(t / ramp_time, 0, 1)`` (docs/trajectories.md);
    the arithmetic is the one-axis ``rfpt.Trajectory``'s, so one joint gives its values bit for bit.
``cosine`` (kind 2)
    one block ``COSINE`` per joint: ``q = offset + A (1 - cos omega t)`` (docs/robots.md §3).
``ppoly`` (kind 3: the ``waypoints``, ``path``, ``spline`` and ``samples`` kinds)
    the ``PPOLY`` block (``n_intervals`` m, ``order`` k = degree + 1), then the ``m + 1``
    breakpoints, then the coefficients ``c[i, j, r]`` (interval i, joint j, power ``k - 1 - r``,
    highest first as in scipy's ``PPoly``), each joint's polynomial in ``t - x[i]``.
    Before ``x[0]`` the first position is held at rest, from ``x[m]`` on the last one.
``python`` (kind 4)
    header only: a Python callable the loop calls itself; the evaluator writes NaN.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._layout import Layout

KIND_SINE = 0
KIND_SMOOTH_SINE = 1
KIND_COSINE = 2
KIND_PPOLY = 3
KIND_PYTHON = 4
KIND_CODES = {"sine": KIND_SINE, "smooth_sine": KIND_SMOOTH_SINE, "cosine": KIND_COSINE,
              "ppoly": KIND_PPOLY, "python": KIND_PYTHON}
"""The packed array's kind codes (``waypoints``, ``path``, ``spline``, ``samples`` pack as
``ppoly``)."""

HEADER = Layout(("kind", 1), ("n_joints", 1))
H_KIND, H_N_JOINTS = HEADER.offsets(*HEADER.fields)
SINE = Layout(("amplitude", 1), ("omega", 1), ("phase", 1), ("offset", 1), ("ramp_time", 1))
"""Per joint, at ``HEADER.end + j * SINE.size``."""
S_AMPLITUDE, S_OMEGA, S_PHASE, S_OFFSET, S_RAMP = SINE.offsets(*SINE.fields)
COSINE = Layout(("amplitude", 1), ("omega", 1), ("offset", 1))
"""Per joint, at ``HEADER.end + j * COSINE.size``; ``omega = 2 pi f``."""
C_AMPLITUDE, C_OMEGA, C_OFFSET = COSINE.offsets(*COSINE.fields)
PPOLY = Layout(("n_intervals", 1), ("order", 1), start=HEADER.end)
"""Then ``n_intervals + 1`` breakpoints at ``PPOLY.end``, then the coefficients."""
P_N_INTERVALS, P_ORDER = PPOLY.offsets(*PPOLY.fields)
P_BREAKPOINTS = PPOLY.end
_JOINTS = HEADER.end
_SINE_SIZE = SINE.size
_COSINE_SIZE = COSINE.size


def pack_blocks(kind: int, blocks: np.ndarray) -> np.ndarray:
    """Header + one row of ``blocks`` (shape ``(n_joints, block size)``) per joint."""
    n = blocks.shape[0]
    return np.concatenate([np.array([kind, n], dtype=float), blocks.ravel()])


def pack_ppoly(breakpoints: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """The packed ``ppoly`` of breakpoints ``(m + 1,)`` and coefficients ``(k, m, n)``."""
    k, m, n = coefficients.shape
    head = np.array([KIND_PPOLY, n, m, k], dtype=float)
    return np.concatenate([head, breakpoints, coefficients.transpose(1, 2, 0).ravel()])


def pack_python(n_joints: int) -> np.ndarray:
    """The header of a Python-callable trajectory."""
    return np.array([KIND_PYTHON, n_joints], dtype=float)


@njit(cache=True, error_model="numpy", inline="always")
def _sine_joint(p: np.ndarray, o: int, t: float, smooth: bool) -> tuple[float, float, float]:
    # the expressions and their order are those of rfpt.sim's nominal(): bit-identical values
    a = p[o + S_AMPLITUDE]
    w = p[o + S_OMEGA]
    th = w * t + p[o + S_PHASE]
    sn = math.sin(th)
    cs = math.cos(th)
    if smooth:
        big_t = p[o + S_RAMP]
        s = min(max(t / big_t, 0.0), 1.0)
        r = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        dr = 30.0 * s * s * (1.0 - s) * (1.0 - s) / big_t
        ddr = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (big_t * big_t)
        q = p[o + S_OFFSET] + a * r * sn
        dq = a * (dr * sn + r * w * cs)
        ddq = a * (ddr * sn + 2.0 * dr * w * cs - r * w * w * sn)
        return q, dq, ddq
    return p[o + S_OFFSET] + a * sn, a * w * cs, -a * w * w * sn


@njit(cache=True, error_model="numpy", inline="always")
def _cosine_joint(p: np.ndarray, o: int, t: float) -> tuple[float, float, float]:
    # the expressions of rfpt.robots' CosineTrajectory.sample, in its order
    a = p[o + C_AMPLITUDE]
    w = p[o + C_OMEGA]
    wt = w * t
    return p[o + C_OFFSET] + a * (1.0 - math.cos(wt)), a * w * math.sin(wt), \
        a * w * w * math.cos(wt)


@njit(cache=True, error_model="numpy", inline="always")
def _ppoly_locate(p: np.ndarray, t: float) -> tuple[int, float, bool]:
    """``(interval, t - x[interval], held)``: binary search; before the first breakpoint the
    start, from the last one on the end, both held at rest (NaN ``t``: NaN offset)."""
    m = int(p[P_N_INTERVALS])
    x0 = P_BREAKPOINTS
    if t < p[x0]:
        return 0, 0.0, True
    if t >= p[x0 + m]:
        return m - 1, p[x0 + m] - p[x0 + m - 1], True
    lo = 0
    hi = m
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if p[x0 + mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo, t - p[x0 + lo], False


@njit(cache=True, error_model="numpy", inline="always")
def _ppoly_joint(p: np.ndarray, base: int, k: int, h: float) -> tuple[float, float, float]:
    """Value, first and second derivative at offset ``h`` of the polynomial whose ``k``
    coefficients (highest power first) start at ``p[base]``: Horner's scheme for all three."""
    v = p[base]
    d1 = 0.0
    d2 = 0.0
    for r in range(1, k):
        d2 = d2 * h + d1
        d1 = d1 * h + v
        v = v * h + p[base + r]
    return v, d1, 2.0 * d2


@njit(cache=True, error_model="numpy", inline="always")
def _not_compiled(p: np.ndarray) -> tuple[float, float, float]:
    # NaN from a loaded value: a loop storing the NaN constant made every other kind of
    # reference_at 60 % slower (measured; LLVM rewrites such loops)
    nan = p[H_KIND] * np.nan
    return nan, nan, nan


@njit(cache=True, error_model="numpy", inline="always")
def reference_at(traj_p: np.ndarray, t: float, q: np.ndarray, dq: np.ndarray,
                 ddq: np.ndarray) -> None:
    """The reference of a packed trajectory at time ``t`` [s] for every joint: positions into
    ``q``, velocities into ``dq``, accelerations into ``ddq`` (each at least ``n_joints``
    long).  A Python-callable trajectory (kind ``python``) writes NaN: the loop calls it."""
    kind = int(traj_p[H_KIND])
    n = int(traj_p[H_N_JOINTS])
    if kind == KIND_SINE or kind == KIND_SMOOTH_SINE:
        smooth = kind == KIND_SMOOTH_SINE
        for j in range(n):
            qj, dqj, ddqj = _sine_joint(traj_p, _JOINTS + j * _SINE_SIZE, t, smooth)
            q[j] = qj
            dq[j] = dqj
            ddq[j] = ddqj
    elif kind == KIND_PPOLY:
        k = int(traj_p[P_ORDER])
        i, h, held = _ppoly_locate(traj_p, t)
        row = P_BREAKPOINTS + int(traj_p[P_N_INTERVALS]) + 1 + i * n * k
        for j in range(n):
            qj, dqj, ddqj = _ppoly_joint(traj_p, row + j * k, k, h)
            q[j] = qj
            dq[j] = 0.0 if held else dqj
            ddq[j] = 0.0 if held else ddqj
    elif kind == KIND_COSINE:
        for j in range(n):
            qj, dqj, ddqj = _cosine_joint(traj_p, _JOINTS + j * _COSINE_SIZE, t)
            q[j] = qj
            dq[j] = dqj
            ddq[j] = ddqj
    else:  # python: the loop calls the function; NaN marks an evaluation it should not make
        for j in range(n):
            qj, dqj, ddqj = _not_compiled(traj_p)
            q[j] = qj
            dq[j] = dqj
            ddq[j] = ddqj


@njit(cache=True, error_model="numpy", inline="always")
def reference_scalar(traj_p: np.ndarray, t: float) -> tuple[float, float, float]:
    """``(q, dq, ddq)`` of the first joint at time ``t`` [s]: the one-axis fast path (for
    ``sine`` / ``smooth_sine`` the values of ``rfpt.Trajectory`` bit for bit)."""
    kind = int(traj_p[H_KIND])
    if kind == KIND_SINE or kind == KIND_SMOOTH_SINE:
        return _sine_joint(traj_p, _JOINTS, t, kind == KIND_SMOOTH_SINE)
    if kind == KIND_PPOLY:
        n = int(traj_p[H_N_JOINTS])
        k = int(traj_p[P_ORDER])
        i, h, held = _ppoly_locate(traj_p, t)
        qj, dqj, ddqj = _ppoly_joint(
            traj_p, P_BREAKPOINTS + int(traj_p[P_N_INTERVALS]) + 1 + i * n * k, k, h)
        if held:
            return qj, 0.0, 0.0
        return qj, dqj, ddqj
    if kind == KIND_COSINE:
        return _cosine_joint(traj_p, _JOINTS, t)
    return _not_compiled(traj_p)


@njit(cache=True, error_model="numpy")
def reference_sample(traj_p: np.ndarray, t: np.ndarray, q: np.ndarray, dq: np.ndarray,
                     ddq: np.ndarray) -> None:
    """``reference_at`` at every ``t[i]`` into row ``i`` of ``q``, ``dq``, ``ddq``."""
    for i in range(t.shape[0]):
        reference_at(traj_p, t[i], q[i], dq[i], ddq[i])
