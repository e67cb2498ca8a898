"""The RFPT cycle's feedback side per joint (stages 1-4 of ``rfpt.controllers._rfpt``): the
eq. 32 history and its restart, the feedback treatments of the measured signals
(``exact_delay``, ``double_compartment`` / ``_aligned``: eq. 22/29, ``lowpass_delay``: eq. 22a
and an exact delay line) with their rest states, eq. 14, and the (deformed, realized)
acceleration pair as the deformation sees it."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..blocks import (
    compartment_chain_step,
    delay_line_step,
    desired_acceleration_at,
    double_compartment_update,
    integrate_error_at,
)
from ._common import (
    D_DDQ_DES,
    D_DDQ_RAW,
    D_DQ_RAW,
    D_DQ_USED,
    D_Q_USED,
    FAULT_NONE,
    HISTORY,
    MAX_SUBSTITUTED,
    estimate_derivatives_at,
    estimate_derivatives_timed_at,
    push_position_at,
)
from ._guards import JG_MAX_JUMP, nominal_fault
from ._rfpt_layout import (
    DL_DEF,
    DL_DQ,
    DL_Q,
    DL_REAL,
    DL_SIZE,
    G_HIST_DT,
    G_SIZE,
    P_DELAY,
    P_DERIVATIVES,
    P_DT,
    P_FILTER_POSITION,
    P_FILTER_VELOCITY,
    P_JOINTS,
    P_ORDER,
    P_VARIANT,
    PJ_FILTER_ACC,
    PJ_FILTER_QV,
    PJ_GAINS,
    PJ_GUARDS,
    PJ_LOWPASS_ACC,
    PJ_LOWPASS_QV,
    PJ_SIZE,
    SJ_DDQ_IN,
    SJ_DDQN_IN,
    SJ_DE_LAST,
    SJ_DQ_IN,
    SJ_DQN_IN,
    SJ_E_LAST,
    SJ_F_DEF,
    SJ_F_DQ,
    SJ_F_DQN,
    SJ_F_Q,
    SJ_F_QN,
    SJ_F_REAL,
    SJ_HIST,
    SJ_INTEGRALS,
    SJ_NOMINAL_MISSED,
    SJ_Q_IN,
    SJ_QN_HIST,
    SJ_SIZE,
    VARIANT_DOUBLE_COMPARTMENT_ALIGNED,
    VARIANT_EXACT_DELAY,
    VARIANT_LOWPASS_DELAY,
)

__all__ = ["accept_nominal", "feed_pair", "restart_history", "seed_nominal"]


@njit(cache=True, error_model="numpy", inline="always")
def _filt(p: np.ndarray, off: int, s: np.ndarray, soff: int, u: float) -> float:
    return double_compartment_update(p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4],
                                     p[off + 5], s, soff, u)


@njit(cache=True, error_model="numpy")
def _rest(p: np.ndarray, off: int, s: np.ndarray, soff: int, u0: float) -> None:
    """Put a double compartment at rest under a constant input ``u0`` (S_1 = S_2 = tau u0)."""
    tau = 1.0 / p[off + 5]
    s[soff] = tau * u0
    s[soff + 1] = tau * u0


@njit(cache=True, error_model="numpy")
def _lowpass_delay(p: np.ndarray, off: int, s: np.ndarray, soff: int, doff: int,
                   u: float) -> float:
    """First-order low-pass (one compartment at ``s[soff]``) then the exact delay line."""
    y = compartment_chain_step(p[off:off + 1].reshape((1, 1)), p[off + 1:off + 2], p[off + 2],
                               s[soff:soff + 1], u)
    n = int(p[P_DELAY])
    return delay_line_step(s[doff:doff + n + 1], y)


@njit(cache=True, error_model="numpy")
def _lowpass_delay_rest(p: np.ndarray, off: int, s: np.ndarray, soff: int, doff: int,
                        u0: float) -> None:
    """Low-pass at rest under ``u0`` (``S_1 = tau u0``), its delay line filled with ``u0``."""
    s[soff] = u0 / p[off + 2]
    n = int(p[P_DELAY])
    s[doff:doff + n] = u0
    s[doff + n] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def restart_history(q: float, dq_last: float, dt: float, i: int) -> float:
    """Entry ``i`` of a restarted history before ``q`` is pushed: ``q - (i + 1) dt dq_last``,
    the motion at the last velocity estimate, so that eq. 32 gives ``dq_last`` and no
    acceleration on the first cycle (a gentle restart after a measurement loss; the quiet past
    of docs/conventions.md §3.5 when ``dq_last = 0``)."""
    return q - float(i + 1) * dt * dq_last


@njit(cache=True, error_model="numpy", inline="always")
def seed_nominal(s: np.ndarray, o: int, dt: float, q_nom: float, dq_nom: float,
                 ddq_nom: float) -> None:
    """The nominal's state of the joint at ``o`` at a (re)start: the cycle's nominal, its
    history the motion at its velocity (``q_N - dt dq_N`` one cycle back)."""
    s[o + SJ_QN_HIST] = q_nom
    s[o + SJ_QN_HIST + 1] = q_nom - dt * dq_nom
    s[o + SJ_DQN_IN] = dq_nom
    s[o + SJ_DDQN_IN] = ddq_nom
    s[o + SJ_NOMINAL_MISSED] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def accept_nominal(p: np.ndarray, s: np.ndarray, j: int, started: bool, q_nom: float,
                   dq_nom: float, ddq_nom: float) -> tuple[int, bool]:
    """Joint ``j``'s nominal of the cycle into its state (``SJ_QN_HIST[0]``, ``SJ_DQN_IN``,
    ``SJ_DDQN_IN``, which the error rule reads), or its substitute when it is not plausible
    (``rfpt.controllers._guards.nominal_fault``): ``q_N`` the linear extrapolation of the
    last two, ``dq_N`` and ``ddq_N`` the last plausible ones.  Before the start (or at a
    restart) a plausible nominal seeds the history with the motion at its velocity,
    ``q_N - dt dq_N``.  Returns ``(fault, lost)``: the nominal's fault code, and whether it
    cannot be bridged (before the start, or more than ``MAX_SUBSTITUTED`` cycles in a
    row)."""
    o = j * SJ_SIZE
    h = o + SJ_QN_HIST
    fault = nominal_fault(q_nom, dq_nom, ddq_nom, s[h], s[h + 1],
                          p[P_JOINTS + j * PJ_SIZE + PJ_GUARDS + JG_MAX_JUMP], started)
    if fault == FAULT_NONE:
        if started:
            s[h + 1] = s[h]
            s[h] = q_nom
            s[o + SJ_DQN_IN] = dq_nom
            s[o + SJ_DDQN_IN] = ddq_nom
            s[o + SJ_NOMINAL_MISSED] = 0.0
        else:
            seed_nominal(s, o, p[P_DT], q_nom, dq_nom, ddq_nom)
        return fault, False
    s[o + SJ_NOMINAL_MISSED] += 1.0
    extrapolated = 2.0 * s[h] - s[h + 1]
    s[h + 1] = s[h]
    s[h] = extrapolated
    return fault, not started or s[o + SJ_NOMINAL_MISSED] > MAX_SUBSTITUTED


@njit(cache=True, error_model="numpy", inline="always")
def feed_pair(p: np.ndarray, pj: int, s: np.ndarray, o: int, d0: int, variant: int,
              def_in: float, real_in: float) -> tuple[float, float]:
    """Joint ``j``'s (previous deformed, realized) acceleration pair as the deformation sees
    it: through identical compartments, low-pass + delay lines, or raw (one cycle old);
    ``pj``, ``o``, ``d0``: the joint's parameter, state and delay-line offsets."""
    if variant == VARIANT_LOWPASS_DELAY:
        return (_lowpass_delay(p, pj + PJ_LOWPASS_ACC, s, o + SJ_F_DEF, d0 + DL_DEF, def_in),
                _lowpass_delay(p, pj + PJ_LOWPASS_ACC, s, o + SJ_F_REAL, d0 + DL_REAL,
                               real_in))
    if variant != VARIANT_EXACT_DELAY:
        return (_filt(p, pj + PJ_FILTER_ACC, s, o + SJ_F_DEF, def_in),
                _filt(p, pj + PJ_FILTER_ACC, s, o + SJ_F_REAL, real_in))
    return def_in, real_in


@njit(cache=True, error_model="numpy")
def _quiet_past(p: np.ndarray, s: np.ndarray, n: int, g0: int, q_nom: np.ndarray,
                dq_nom: np.ndarray) -> None:
    """The first cycle (or the restart after a loss): history, position compartments at rest
    (docs/conventions.md §3.5), the history seeded with the last velocity estimate."""
    dt = p[P_DT]
    lowpass = int(p[P_VARIANT]) == VARIANT_LOWPASS_DELAY
    d_start = g0 + G_SIZE
    for j in range(n):
        o = j * SJ_SIZE
        pj = P_JOINTS + j * PJ_SIZE
        d0 = d_start + j * DL_SIZE
        qj = s[o + SJ_Q_IN]
        for i in range(HISTORY):
            s[o + SJ_HIST + i] = restart_history(qj, s[o + D_DQ_RAW], dt, i)
        _rest(p, pj + PJ_FILTER_QV, s, o + SJ_F_Q, qj)
        _rest(p, pj + PJ_FILTER_QV, s, o + SJ_F_QN, q_nom[j])
        _rest(p, pj + PJ_FILTER_QV, s, o + SJ_F_DQN, dq_nom[j])
        if lowpass:  # quiet past: position at rest at q(0), the others at 0
            _lowpass_delay_rest(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_Q, d0 + DL_Q, qj)
            _lowpass_delay_rest(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_DQ, d0 + DL_DQ, 0.0)
            _lowpass_delay_rest(p, pj + PJ_LOWPASS_ACC, s, o + SJ_F_DEF, d0 + DL_DEF, 0.0)
            _lowpass_delay_rest(p, pj + PJ_LOWPASS_ACC, s, o + SJ_F_REAL, d0 + DL_REAL, 0.0)
    for i in range(HISTORY - 1):
        s[g0 + G_HIST_DT + i] = dt


@njit(cache=True, error_model="numpy", inline="always")
def _joint_feedback(p: np.ndarray, s: np.ndarray, j: int, g0: int, timed: bool,
                    q_nom: float, dq_nom: float, ddq_nom: float) -> float:
    """Stages 1-3 of joint ``j``: eq. 32, the feedback treatment, eq. 14 (the diagnostics
    and the errors into the state); returns the error ``e``."""
    variant = int(p[P_VARIANT])
    source = int(p[P_DERIVATIVES])
    dt = p[P_DT]
    order = int(p[P_ORDER])
    filtered = variant != VARIANT_EXACT_DELAY
    filter_q = filtered and p[P_FILTER_POSITION] != 0.0
    filter_dq = filtered and p[P_FILTER_VELOCITY] != 0.0
    o = j * SJ_SIZE
    pj = P_JOINTS + j * PJ_SIZE
    qm = s[o + SJ_Q_IN]
    push_position_at(s, o + SJ_HIST, qm)
    if timed:
        dq_raw, ddq_raw = estimate_derivatives_timed_at(s, o + SJ_HIST, g0 + G_HIST_DT, dt)
    else:
        dq_raw, ddq_raw = estimate_derivatives_at(s, o + SJ_HIST, dt, source,
                                                  s[o + SJ_DQ_IN], s[o + SJ_DDQ_IN])
    if variant == VARIANT_LOWPASS_DELAY:
        d0 = g0 + G_SIZE + j * DL_SIZE
        q_used = _lowpass_delay(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_Q, d0 + DL_Q, qm) \
            if filter_q else qm
        dq_used = _lowpass_delay(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_DQ, d0 + DL_DQ,
                                 dq_raw) if filter_dq else dq_raw
    else:
        q_used = _filt(p, pj + PJ_FILTER_QV, s, o + SJ_F_Q, qm) if filter_q else qm
        dq_used = _filt(p, pj + PJ_FILTER_QV, s, o + SJ_F_DQ, dq_raw) if filter_dq \
            else dq_raw
    q_ref = q_nom
    dq_ref = dq_nom
    if variant == VARIANT_DOUBLE_COMPARTMENT_ALIGNED:
        if filter_q:
            q_ref = _filt(p, pj + PJ_FILTER_QV, s, o + SJ_F_QN, q_nom)
        if filter_dq:
            dq_ref = _filt(p, pj + PJ_FILTER_QV, s, o + SJ_F_DQN, dq_nom)
    e = q_ref - q_used
    de = dq_ref - dq_used
    integrate_error_at(s, o + SJ_INTEGRALS, e, dt, max(order - 2, 0))
    s[o + D_DDQ_DES] = desired_acceleration_at(ddq_nom, de, e, s, o + SJ_INTEGRALS, p,
                                               pj + PJ_GAINS, order)
    s[o + D_Q_USED] = q_used
    s[o + D_DQ_RAW] = dq_raw
    s[o + D_DQ_USED] = dq_used
    s[o + D_DDQ_RAW] = ddq_raw
    s[o + SJ_E_LAST] = e
    s[o + SJ_DE_LAST] = de
    return e
