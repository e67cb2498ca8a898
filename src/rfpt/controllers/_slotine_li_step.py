"""The compiled Slotine-Li cycle (the law: ``rfpt.controllers._slotine_li``) and the layouts
of its parameters and state: the closed-form benchmark arm's four lumped parameters, or a
rigid-body table's dynamic parameters through the two-velocity regressor
(``rfpt.plants._regressor``).  ``SlotineLiConfig.pack`` fills the parameters."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._layout import Layout
from .._trig import sincos
from ..blocks import backward_velocity
from ..plants._regressor import regressor_products_into
from ._common import (
    D_DDQ_DES,
    D_DQ_RAW,
    D_DQ_USED,
    D_FAULT,
    D_Q_USED,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    HISTORY,
    N_DIAG,
    push_position_at,
)

SL_FORM_ARM2 = 0
"""The closed-form benchmark arm's four lumped parameters."""
SL_FORM_TABLE = 1
"""A rigid-body table's dynamic parameters (``rfpt.plants._regressor``)."""
SLP = Layout(("form", 1), ("lambda_s", 1), ("k_d", 2), ("gamma", 4), ("dt", 1), ("a0", 4))
"""Parameters of the closed-form arm."""
SL_FORM, SL_LAMBDA, SL_KD, SL_GAMMA, SL_DT, SL_A0 = SLP.offsets(*SLP.fields)
SLS = Layout(("a_hat", 4), ("hist", 2 * HISTORY), ("started", 1), start=2 * N_DIAG)
"""Slotine-Li state of the closed-form arm after the two joints' diagnostics blocks."""
SLS_A, SLS_HIST, SLS_STARTED = SLS.offsets(*SLS.fields)
SLT = Layout(("form", 1), ("n_joints", 1), ("n_parameters", 1), ("dt", 1), ("table_size", 1),
             ("leakage", 1), ("velocity_gain", 1))
"""Parameters of the table form, then ``lambda_s`` and ``k_d`` (``n`` each), ``gamma``, the
initial estimate ``a0`` and the projection's lower bounds (``n_parameters`` each), then the
table (``table_size``): ``table_form_offsets``."""
SLT_N, SLT_P, SLT_DT, SLT_TABLE_SIZE, SLT_LEAKAGE, SLT_VGAIN = SLT.offsets(
    "n_joints", "n_parameters", "dt", "table_size", "leakage", "velocity_gain")
SLT_SIZE = SLT.size


@njit(cache=True, error_model="numpy", inline="always")
def table_form_offsets(n: int, m: int) -> tuple[int, int, int, int, int, int]:
    """Offsets of ``lambda_s, k_d, gamma, a0, lower, table`` in the table form's parameters
    (``n`` joints, ``m`` parameters)."""
    lam = SLT_SIZE
    return lam, lam + n, lam + 2 * n, lam + 2 * n + m, lam + 2 * n + 2 * m, lam + 2 * n + 3 * m


@njit(cache=True, error_model="numpy", inline="always")
def table_state_offsets(n: int, m: int) -> tuple[int, int, int, int, int, int, int]:
    """Offsets of the table form's state after the ``n`` diagnostics blocks: the estimate
    ``a^`` (``m``), the positions (``HISTORY`` per joint), ``started``, the last torques, five
    vectors of ``n`` (``dq``, ``dq_r``, ``ddq_r``, ``s``, ``tau``), ``Y^T s`` (``m``) and the
    regressor's scratch."""
    a = n * N_DIAG
    hist = a + m
    started = hist + n * HISTORY
    u_last = started + 1
    vec = u_last + n
    yts = vec + 5 * n
    return a, hist, started, u_last, vec, yts, yts + m


@njit(cache=True, error_model="numpy", inline="always")
def slotine_li_regressor(q2: float, dq1: float, dq2: float, dqr1: float, dqr2: float,
                         ddqr1: float, ddqr2: float) -> tuple[float, float, float, float,
                                                              float, float, float, float]:
    """``Y(q, dq, dq_r, ddq_r)`` of the benchmark arm (docs/robots.md §3), row-major 2x4:
    ``Y a = H(q) ddq_r + C(q, dq) dq_r`` with ``C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]``."""
    sn, c = sincos(q2)
    y13 = 2.0 * c * ddqr1 + c * ddqr2 - sn * dq2 * dqr1 - sn * (dq1 + dq2) * dqr2
    y14 = 2.0 * sn * ddqr1 + sn * ddqr2 + c * dq2 * dqr1 + c * (dq1 + dq2) * dqr2
    y23 = c * ddqr1 + sn * dq1 * dqr1
    y24 = sn * ddqr1 - c * dq1 * dqr1
    return ddqr1, ddqr2, y13, y14, 0.0, ddqr1 + ddqr2, y23, y24


@njit(cache=True, error_model="numpy")
def slotine_li_step(p: np.ndarray, s: np.ndarray, q: np.ndarray, q_nom: np.ndarray,
                    dq_nom: np.ndarray, ddq_nom: np.ndarray, tau: np.ndarray) -> int:
    """One Slotine-Li cycle (module docstring); torques into ``tau``; returns the fault code."""
    if p[SL_FORM] == SL_FORM_TABLE:
        return _table_step(p, s, q, q_nom, dq_nom, ddq_nom, tau)
    dt = p[SL_DT]
    if s[SLS_STARTED] == 0.0:
        for i in range(4):
            s[SLS_A + i] = p[SL_A0 + i]
        for j in range(2):
            for i in range(HISTORY):
                s[SLS_HIST + j * HISTORY + i] = q[j]
        s[SLS_STARTED] = 1.0
    lam = p[SL_LAMBDA]
    push_position_at(s, SLS_HIST, q[0])
    push_position_at(s, SLS_HIST + HISTORY, q[1])
    o1 = SLS_HIST
    o2 = SLS_HIST + HISTORY
    dq1 = backward_velocity(s[o1], s[o1 + 1], s[o1 + 2], dt)
    dq2 = backward_velocity(s[o2], s[o2 + 1], s[o2 + 2], dt)
    e1 = q[0] - q_nom[0]
    e2 = q[1] - q_nom[1]
    de1 = dq1 - dq_nom[0]
    de2 = dq2 - dq_nom[1]
    s1 = de1 + lam * e1
    s2 = de2 + lam * e2
    dqr1 = dq_nom[0] - lam * e1
    dqr2 = dq_nom[1] - lam * e2
    ddqr1 = ddq_nom[0] - lam * de1
    ddqr2 = ddq_nom[1] - lam * de2
    y11, y12, y13, y14, y21, y22, y23, y24 = slotine_li_regressor(q[1], dq1, dq2, dqr1, dqr2,
                                                                  ddqr1, ddqr2)
    a = s[SLS_A:SLS_A + 4]
    tau[0] = y11 * a[0] + y12 * a[1] + y13 * a[2] + y14 * a[3] - p[SL_KD] * s1
    tau[1] = y21 * a[0] + y22 * a[1] + y23 * a[2] + y24 * a[3] - p[SL_KD + 1] * s2
    a[0] -= dt * p[SL_GAMMA] * (y11 * s1 + y21 * s2)
    a[1] -= dt * p[SL_GAMMA + 1] * (y12 * s1 + y22 * s2)
    a[2] -= dt * p[SL_GAMMA + 2] * (y13 * s1 + y23 * s2)
    a[3] -= dt * p[SL_GAMMA + 3] * (y14 * s1 + y24 * s2)
    _diagnostics(s, 0, q[0], dq1, ddqr1, FAULT_NONE)
    _diagnostics(s, 1, q[1], dq2, ddqr2, FAULT_NONE)
    return FAULT_NONE


@njit(cache=True, error_model="numpy")
def _table_step(p: np.ndarray, s: np.ndarray, q: np.ndarray, q_nom: np.ndarray,
                dq_nom: np.ndarray, ddq_nom: np.ndarray, tau: np.ndarray) -> int:
    """One cycle of the table form (module docstring): ``Y a^`` and ``Y^T s`` in one pass of
    the two-velocity regressor (``regressor_products_into``), the scratch in the state."""
    n = int(p[SLT_N])
    m = int(p[SLT_P])
    dt = p[SLT_DT]
    leak = p[SLT_LEAKAGE]
    vgain = p[SLT_VGAIN]
    lam0, kd0, g0, a00, lo0, t0 = table_form_offsets(n, m)
    sa, sh, st, su, sv, sy, sw = table_state_offsets(n, m)
    finite = True
    for j in range(n):
        if not math.isfinite(q[j]):
            finite = False
    if not finite:  # hold the previous torques (0 before the first sample), a^ unchanged
        for j in range(n):
            tau[j] = s[su + j]
            _diagnostics(s, j, q[j], math.nan, math.nan, FAULT_NONFINITE_MEASUREMENT)
        return FAULT_NONFINITE_MEASUREMENT
    if s[st] == 0.0:
        for k in range(m):
            s[sa + k] = p[a00 + k]
        for j in range(n):
            for i in range(HISTORY):
                s[sh + j * HISTORY + i] = q[j]
        s[st] = 1.0
    dq = s[sv:sv + n]
    dq_r = s[sv + n:sv + 2 * n]
    ddq_r = s[sv + 2 * n:sv + 3 * n]
    sl = s[sv + 3 * n:sv + 4 * n]
    tq = s[sv + 4 * n:sv + 5 * n]
    for j in range(n):
        o = sh + j * HISTORY
        push_position_at(s, o, q[j])
        v = backward_velocity(s[o], s[o + 1], s[o + 2], dt)
        if vgain < 1.0:  # the low-pass from the previous cycle's velocity (0 at the start)
            v = dq[j] + vgain * (v - dq[j])
        lam = p[lam0 + j]
        e = q[j] - q_nom[j]
        de = v - dq_nom[j]
        dq[j] = v
        sl[j] = de + lam * e
        dq_r[j] = dq_nom[j] - lam * e
        ddq_r[j] = ddq_nom[j] - lam * de
    regressor_products_into(p[t0:t0 + int(p[SLT_TABLE_SIZE])], s[sa:sa + m], q, dq, dq_r,
                            ddq_r, sl, tq, s[sy:sy + m], s[sw:])
    ok = True
    for j in range(n):
        tq[j] -= p[kd0 + j] * sl[j]
        ok = ok and math.isfinite(tq[j])
    for k in range(m):
        ok = ok and math.isfinite(s[sy + k])
    if not ok:
        for j in range(n):
            tau[j] = s[su + j]
            _diagnostics(s, j, q[j], dq[j], ddq_r[j], FAULT_NONFINITE_OUTPUT)
        return FAULT_NONFINITE_OUTPUT
    for k in range(m):
        g = p[g0 + k]
        if g != 0.0:
            a = s[sa + k] - dt * (g * s[sy + k] + leak * (s[sa + k] - p[a00 + k]))
            s[sa + k] = a if a >= p[lo0 + k] else p[lo0 + k]
    for j in range(n):
        tau[j] = tq[j]
        s[su + j] = tq[j]
        _diagnostics(s, j, q[j], dq[j], ddq_r[j], FAULT_NONE)
    return FAULT_NONE


@njit(cache=True, error_model="numpy", inline="always")
def _diagnostics(s: np.ndarray, j: int, q: float, dq: float, ddq_r: float,
                 fault: int) -> None:
    """Joint ``j``'s diagnostics block: the sample, the eq. 32a velocity, the reference
    acceleration as the desired one, the fault (the rest NaN)."""
    d = j * N_DIAG
    for i in range(N_DIAG):
        s[d + i] = np.nan
    s[d + D_Q_USED] = q
    s[d + D_DQ_RAW] = dq
    s[d + D_DQ_USED] = dq
    s[d + D_DDQ_DES] = ddq_r
    s[d + D_FAULT] = fault
