"""The RFPT deformation of the desired acceleration (stage 5 of ``rfpt.controllers._rfpt``):
eq. 15 per joint (``componentwise``) or the MIMO ``projection`` form (docs/robots.md §1,
eqs. 2.7-2.10)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..blocks import deformation
from ._common import D_DDQ_DEF, D_DDQ_DEF_USED, D_DDQ_DES, D_DDQ_RAW, D_DDQ_REAL_USED
from ._rfpt_feedback import feed_pair
from ._rfpt_layout import (
    DL_SIZE,
    G_SIZE,
    P_A_C,
    P_B_C,
    P_H_LIMIT,
    P_JOINTS,
    P_K_C,
    P_SIGMOID,
    P_VARIANT,
    PJ_SIZE,
    SIGMOID_TANH,
    SJ_DEF_PREV,
    SJ_SIZE,
)

__all__ = ["projection_deformation", "sigmoid"]


@njit(cache=True, error_model="numpy", inline="always")
def sigmoid(kind: int, z: float) -> float:
    """sigma of eq. 2.9 (docs/robots.md §1): ``tanh z`` or ``z / (1 + |z|)``."""
    if kind == SIGMOID_TANH:
        return math.tanh(z)
    return z / (1.0 + abs(z))


@njit(cache=True, error_model="numpy", inline="always")
def projection_deformation(p: np.ndarray, s: np.ndarray, n: int) -> float:
    """The MIMO deformation, docs/robots.md §1 eqs. 2.7-2.10, on the per-joint pair
    (``ddq_def_used``, ``ddq_real_used``) and ``ddq_des`` of the state; writes ``ddq_def``
    per joint and returns ``|h|``.

    ``h = f(x_{k-1}) - x^d`` (2.7), ``e = h/|h|`` (2.8), ``B~ = B_c sigma(A_c |h|)`` (2.9),
    ``x_k = (1 + B~) x_{k-1} + B~ K_c e`` (2.10); ``x_k = x_{k-1}`` where ``|h| < h_limit``.
    """
    norm2 = 0.0
    for j in range(n):
        o = j * SJ_SIZE
        hj = s[o + D_DDQ_REAL_USED] - s[o + D_DDQ_DES]
        norm2 += hj * hj
    norm = math.sqrt(norm2)
    if not norm >= p[P_H_LIMIT]:
        for j in range(n):
            o = j * SJ_SIZE
            s[o + D_DDQ_DEF] = s[o + D_DDQ_DEF_USED]
        return norm
    b = p[P_B_C] * sigmoid(int(p[P_SIGMOID]), p[P_A_C] * norm)
    kc_over_norm = p[P_K_C] / norm
    for j in range(n):
        o = j * SJ_SIZE
        hj = s[o + D_DDQ_REAL_USED] - s[o + D_DDQ_DES]
        s[o + D_DDQ_DEF] = (1.0 + b) * s[o + D_DDQ_DEF_USED] + b * kc_over_norm * hj
    return norm


@njit(cache=True, error_model="numpy", inline="always")
def _joint_deformation(p: np.ndarray, s: np.ndarray, j: int, g0: int, ctc: bool,
                       fallback: bool, held: bool, projection: bool) -> None:
    """Stages 4-5 of joint ``j``: the pair and eq. 15 (componentwise), or computed torque
    (``ctc``: first cycle, CTC, the fallback after a divergence fault; the fallback keeps the
    pair's filters current for a re-arm), or the deformation held (``held``: a substituted
    sample)."""
    o = j * SJ_SIZE
    if ctc:
        if fallback:
            feed_pair(p, P_JOINTS + j * PJ_SIZE, s, o, g0 + G_SIZE + j * DL_SIZE,
                      int(p[P_VARIANT]), s[o + SJ_DEF_PREV], s[o + D_DDQ_RAW])
        s[o + D_DDQ_DEF] = s[o + D_DDQ_DES]
        s[o + D_DDQ_DEF_USED] = s[o + D_DDQ_DES]
        s[o + D_DDQ_REAL_USED] = s[o + D_DDQ_RAW]
        return
    if held:  # a substitute tells nothing about the realized acceleration: the pair as it was
        s[o + D_DDQ_DEF] = s[o + SJ_DEF_PREV]
        return
    def_used, real_used = feed_pair(p, P_JOINTS + j * PJ_SIZE, s, o, g0 + G_SIZE + j * DL_SIZE,
                                    int(p[P_VARIANT]), s[o + SJ_DEF_PREV], s[o + D_DDQ_RAW])
    s[o + D_DDQ_DEF_USED] = def_used
    s[o + D_DDQ_REAL_USED] = real_used
    if not projection:  # eq. 15 per joint
        s[o + D_DDQ_DEF] = deformation(def_used, real_used, s[o + D_DDQ_DES], p[P_K_C],
                                       p[P_B_C], p[P_A_C])
