"""Bumpless transitions of the RFPT controller: taking over mid-motion from another controller
(``rfpt_start_from``) and changing parameters at run time (``rfpt_rederive``), for one axis
or n joints (docs/guards.md, "Bumpless start").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..blocks import MAX_ORDER, deformation_mismatch, desired_acceleration_at
from ._common import (
    D_DDQ_DEF,
    D_DDQ_DEF_USED,
    D_DDQ_DES,
    D_DDQ_RAW,
    D_DDQ_REAL_USED,
    D_DQ_RAW,
    D_DQ_USED,
    D_FAULT,
    D_Q_USED,
    FAULT_NONE,
    HISTORY,
)
from ._models import model_accelerations
from ._rfpt_feedback import seed_nominal
from ._rfpt_layout import (
    DL_DEF,
    DL_DQ,
    DL_Q,
    DL_REAL,
    DL_SIZE,
    G_DEVIATION,
    G_ERROR_HOLD,
    G_FAULT,
    G_HIST_DT,
    G_SIZE,
    G_STARTED,
    P_A_C,
    P_B_C,
    P_DELAY,
    P_DT,
    P_FILTER_POSITION,
    P_FILTER_VELOCITY,
    P_JOINTS,
    P_K_C,
    P_N,
    P_ORDER,
    P_VARIANT,
    PJ_FILTER_ACC,
    PJ_FILTER_QV,
    PJ_GAINS,
    PJ_LOWPASS_ACC,
    PJ_LOWPASS_QV,
    PJ_SIZE,
    SJ_DE_LAST,
    SJ_DEF_PREV,
    SJ_E_LAST,
    SJ_F_DEF,
    SJ_F_DQ,
    SJ_F_DQN,
    SJ_F_Q,
    SJ_F_QN,
    SJ_F_REAL,
    SJ_HIST,
    SJ_INTEGRALS,
    SJ_SIZE,
    SJ_U_LAST,
    VARIANT_DOUBLE_COMPARTMENT_ALIGNED,
    VARIANT_EXACT_DELAY,
    VARIANT_LOWPASS_DELAY,
)


@njit(cache=True, error_model="numpy", inline="always")
def motion_history(q: float, dq: float, ddq: float, jerk: float, dt: float, i: int) -> float:
    """Entry ``i`` (newest first) of the eq. 32 history of a motion through ``q`` whose eq. 32a
    and 32b estimates are ``dq`` and ``ddq``, with third derivative ``jerk`` [units/s^3]:
    ``q - h v + h^2 ddq / 2 - h^3 jerk / 6`` at ``h = i dt``, where ``v = dq + dt^2 jerk / 3``
    (eq. 32a lags a cubic by ``dt^2 jerk / 3``; eq. 32b is exact on cubics).  Eq. 32 on it
    gives back ``dq`` and ``ddq``, and the estimates of the next cycles continue the motion
    instead of bending it to a parabola."""
    h = float(i) * dt
    v = dq + dt * dt * jerk / 3.0
    return q - h * v + 0.5 * h * h * ddq - h * h * h * jerk / 6.0


@njit(cache=True, error_model="numpy")
def _ramp(p: np.ndarray, off: int, s: np.ndarray, soff: int, u0: float, rate: float) -> float:
    """Put a double compartment in the steady state of its discrete recursion (eq. 22 as
    discretized, ``x+ = Phi x + Gamma u``) under the sampled ramp ``u_j = u0 + rate (j - k)
    dt``, just after the input ``u_k = u0``; returns its output ``S_2 / tau`` (eq. 29).

    The steady state is ``x_j = A + (j - k) B`` with ``B = D rate dt`` (``D = (I - Phi)^-1
    Gamma``, the recursion's own gain, ``tau`` each) and ``A = D u0 - (I - Phi)^-1 Phi B``:
    the lag of the discrete recursion, not the continuous ``tau`` per compartment (at ``dt =
    tau`` the exact discretization lags ``0.58 dt`` and ``1.50 dt``, not ``dt`` and
    ``2 dt``)."""
    phi00 = p[off]
    phi10 = p[off + 1]
    phi11 = p[off + 2]
    d0 = p[off + 3] / (1.0 - phi00)
    d1 = (p[off + 4] + phi10 * d0) / (1.0 - phi11)
    b0 = d0 * rate * p[P_DT]
    b1 = d1 * rate * p[P_DT]
    y0 = phi00 * b0 / (1.0 - phi00)
    y1 = (phi10 * b0 + phi11 * b1 + phi10 * y0) / (1.0 - phi11)
    s[soff] = d0 * u0 - y0
    s[soff + 1] = d1 * u0 - y1
    return s[soff + 1] * p[off + 5]


@njit(cache=True, error_model="numpy")
def _lowpass_delay_ramp(p: np.ndarray, off: int, s: np.ndarray, soff: int, doff: int,
                        u0: float, rate: float) -> float:
    """The low-pass (one compartment, eq. 22a) and delay line of ``lowpass_delay`` in the
    steady state of the sampled ramp ``u0 + rate (j - k) dt`` just after its input ``u0``
    (as ``_ramp``); returns the delay line's output of that instant."""
    phi = p[off]
    d = p[off + 1] / (1.0 - phi)
    b = d * rate * p[P_DT]
    s[soff] = d * u0 - phi * b / (1.0 - phi)
    y = s[soff] * p[off + 2]  # the low-pass output now; it rises by b / tau per cycle
    step = b * p[off + 2]
    n = int(p[P_DELAY])
    for i in range(n):  # oldest first: entry i entered n - 1 - i cycles ago
        s[doff + i] = y - float(n - 1 - i) * step
    s[doff + n] = 0.0
    return y - float(n) * step


@njit(cache=True, error_model="numpy", inline="always")
def _signal_ramps(p: np.ndarray, s: np.ndarray, j: int, n: int, q: float, dq: float,
                  rate: float, q_nom: float, dq_nom: float, ddq_nom: float
                  ) -> tuple[float, float, float, float]:
    """Joint ``j``'s position and velocity compartments (or low-passes) on their ramps;
    returns ``(q_used, dq_used, q_ref, dq_ref)`` of the instant."""
    variant = int(p[P_VARIANT])
    o = j * SJ_SIZE
    pj = P_JOINTS + j * PJ_SIZE
    d0 = n * SJ_SIZE + G_SIZE + j * DL_SIZE
    filter_q = variant != VARIANT_EXACT_DELAY and p[P_FILTER_POSITION] != 0.0
    filter_dq = variant != VARIANT_EXACT_DELAY and p[P_FILTER_VELOCITY] != 0.0
    q_used = q
    dq_used = dq
    q_ref = q_nom
    dq_ref = dq_nom
    if variant == VARIANT_LOWPASS_DELAY:
        q_lag = _lowpass_delay_ramp(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_Q, d0 + DL_Q, q, dq)
        dq_lag = _lowpass_delay_ramp(p, pj + PJ_LOWPASS_QV, s, o + SJ_F_DQ, d0 + DL_DQ, dq,
                                     rate)
    else:
        q_lag = _ramp(p, pj + PJ_FILTER_QV, s, o + SJ_F_Q, q, dq)
        dq_lag = _ramp(p, pj + PJ_FILTER_QV, s, o + SJ_F_DQ, dq, rate)
        qn_lag = _ramp(p, pj + PJ_FILTER_QV, s, o + SJ_F_QN, q_nom, dq_nom)
        dqn_lag = _ramp(p, pj + PJ_FILTER_QV, s, o + SJ_F_DQN, dq_nom, ddq_nom)
        if variant == VARIANT_DOUBLE_COMPARTMENT_ALIGNED:
            if filter_q:
                q_ref = qn_lag
            if filter_dq:
                dq_ref = dqn_lag
    if filter_q:
        q_used = q_lag
    if filter_dq:
        dq_used = dq_lag
    return q_used, dq_used, q_ref, dq_ref


@njit(cache=True, error_model="numpy", inline="always")
def _pair_ramps(p: np.ndarray, s: np.ndarray, j: int, n: int, ddq0: float, real: float,
                r_def: float) -> tuple[float, float]:
    """Joint ``j``'s (deformed, realized) pair filters on the ramp of rate ``r_def``; returns
    the pair as the next cycle's deformation will see it."""
    variant = int(p[P_VARIANT])
    dt = p[P_DT]
    o = j * SJ_SIZE
    pj = P_JOINTS + j * PJ_SIZE
    d0 = n * SJ_SIZE + G_SIZE + j * DL_SIZE
    def_next = ddq0
    real_next = real + dt * r_def
    if variant == VARIANT_LOWPASS_DELAY:
        acc = pj + PJ_LOWPASS_ACC
        def_next = _lowpass_delay_ramp(p, acc, s, o + SJ_F_DEF, d0 + DL_DEF, ddq0, r_def)
        real_next = _lowpass_delay_ramp(p, acc, s, o + SJ_F_REAL, d0 + DL_REAL, real_next,
                                        r_def)
        _lowpass_delay_ramp(p, acc, s, o + SJ_F_DEF, d0 + DL_DEF, ddq0 - dt * r_def, r_def)
        _lowpass_delay_ramp(p, acc, s, o + SJ_F_REAL, d0 + DL_REAL, real, r_def)
    elif variant != VARIANT_EXACT_DELAY:
        acc = pj + PJ_FILTER_ACC
        def_next = _ramp(p, acc, s, o + SJ_F_DEF, ddq0, r_def)
        real_next = _ramp(p, acc, s, o + SJ_F_REAL, real_next, r_def)
        _ramp(p, acc, s, o + SJ_F_DEF, ddq0 - dt * r_def, r_def)
        _ramp(p, acc, s, o + SJ_F_REAL, real, r_def)
    return def_next, real_next


@njit(cache=True, error_model="numpy")
def rfpt_start_from(p: np.ndarray, s: np.ndarray, u_now: np.ndarray, q: np.ndarray,
                    dq: np.ndarray, ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray,
                    ddq_nom: np.ndarray, u_prev: np.ndarray, model_fn, controller_fn) -> bool:
    """Bumpless start: the state of a controller that has been running and output ``u_now``
    at this instant (switching from another controller mid-motion), per joint.

    Every part of the state is put where RFPT's own run along the present motion would have
    left it (docs/guards.md, "Bumpless start"):

    - the eq. 32 history is the motion through ``q`` whose eq. 32a/32b estimates are ``dq``
      and ``ddq``, changing its acceleration at the rate ``r`` (below; ``motion_history``);
    - every compartment (low-pass and delay line of ``lowpass_delay``) is in the steady state
      of its own discrete recursion under the ramp of its input (``_ramp``,
      ``_lowpass_delay_ramp``): position at ``dq``, velocity at ``ddq``, the nominal
      ones at ``dq_nom``, ``ddq_nom``, the (deformed, realized) acceleration pair at the rate
      ``r`` of the model's acceleration of the output (below);
    - the previous deformed accelerations ``q_def`` are the ones the approximate model maps
      ``u_now`` to (eq. 3b inverted), so the output of the instant is ``u_now``;
    - the realized acceleration is ``ddq`` (an estimate of what the plant does now, e.g. eq.
      32b; NaN: assume the model is right, ``ddq = q_def``);
    - ``r`` is the rate of ``q_def`` the other controller's outputs show:
      ``(q_def - q_def(u_prev)) / dt`` with ``q_def(u_prev)`` the model's accelerations of its
      previous outputs ``u_prev`` one cycle back along the motion (NaN: unknown, ``r = 0``);
      the realized acceleration is taken to change at the same rate;
    - the tracking-error guard is suspended until ``|e|`` is back within its bound (the other
      controller's error is not RFPT's fault), as after a re-arm;
    - the first error integral (order >= 3; lower orders have none) makes the desired
      acceleration (eq. 14) ``q_real + m``, where ``m`` is the standing mismatch at which eq. 15
      advances ``q_def`` by ``r dt`` in the next cycle (``rfpt.blocks.deformation_mismatch``;
      ``m = 0`` for ``r = 0``: the fixed point).  The deformation then continues at the
      output's rate instead of starting from rest, and the next outputs differ from ``u_now``
      by about one cycle's change.

    Returns True; False, the state left not started, when a numerically inverted model does
    not reach ``u_now``.
    """
    n = int(p[P_N])
    order = int(p[P_ORDER])
    dt = p[P_DT]
    g0 = n * SJ_SIZE
    x0 = g0 + G_SIZE + n * DL_SIZE
    s[:] = 0.0
    for j in range(n):  # mid-motion: every compartment as after following its input's ramp
        rate = ddq[j] if math.isfinite(ddq[j]) else 0.0
        q_used, dq_used, q_ref, dq_ref = _signal_ramps(p, s, j, n, q[j], dq[j], rate,
                                                       q_nom[j], dq_nom[j], ddq_nom[j])
        o = j * SJ_SIZE
        s[o + D_Q_USED] = q_used
        s[o + D_DQ_USED] = dq_used
        s[o + SJ_E_LAST] = q_ref - q_used
        s[o + SJ_DE_LAST] = dq_ref - dq_used
        s[x0 + n + j] = dq_used
        s[x0 + 2 * n + j] = q_used
        s[x0 + 3 * n + j] = u_now[j]
    # a model that does not reach u_now
    if not model_accelerations(p, s, n, model_fn, controller_fn):
        s[:] = 0.0
        return False
    for j in range(n):
        s[j * SJ_SIZE + SJ_DEF_PREV] = s[x0 + j]  # ddq0, the model's acceleration of u_now
    # the rates of q_def the other controller's outputs show (one cycle back along the ramps)
    prev_known = True
    for j in range(n):
        o = j * SJ_SIZE
        rate = ddq[j] if math.isfinite(ddq[j]) else 0.0
        prev_known = prev_known and math.isfinite(u_prev[j])
        s[x0 + j] = 0.0
        s[x0 + n + j] = s[o + D_DQ_USED] - dt * rate
        s[x0 + 2 * n + j] = s[o + D_Q_USED] - dt * dq[j]
        s[x0 + 3 * n + j] = u_prev[j]
    prev_known = prev_known and model_accelerations(p, s, n, model_fn, controller_fn)
    deviation = 0.0
    for j in range(n):
        o = j * SJ_SIZE
        pj = P_JOINTS + j * PJ_SIZE
        ddq0 = s[o + SJ_DEF_PREV]
        rate = ddq[j] if math.isfinite(ddq[j]) else 0.0
        real = ddq[j] if math.isfinite(ddq[j]) else ddq0
        r_def = (ddq0 - s[x0 + j]) / dt if prev_known else 0.0
        if not math.isfinite(r_def):
            r_def = 0.0
        for i in range(HISTORY):
            s[o + SJ_HIST + i] = motion_history(q[j], dq[j], rate, r_def, dt, i)
        # the pair as the next cycle's deformation will see it, and the pair filters' state
        def_next, real_next = _pair_ramps(p, s, j, n, ddq0, real, r_def)
        # the desired acceleration at which eq. 15 advances q_def by r dt next cycle, one
        # cycle back (it changes at the realized acceleration's rate)
        m = deformation_mismatch(def_next, ddq0 + dt * r_def, p[P_K_C], p[P_B_C], p[P_A_C])
        if not math.isfinite(m):
            m = 0.0
        target = real_next + m - dt * r_def
        e = s[o + SJ_E_LAST]
        de = s[o + SJ_DE_LAST]
        ddq_des = desired_acceleration_at(ddq_nom[j], de, e, s, o + SJ_INTEGRALS, p,
                                          pj + PJ_GAINS, order)
        if order >= 3:
            s[o + SJ_INTEGRALS] = (target - ddq_des) / p[pj + PJ_GAINS + 2]
            ddq_des = desired_acceleration_at(ddq_nom[j], de, e, s, o + SJ_INTEGRALS, p,
                                              pj + PJ_GAINS, order)
        d = abs(ddq0 - ddq_des)
        if not d <= deviation:
            deviation = d
        s[o + SJ_U_LAST] = u_now[j]
        s[o + D_DQ_RAW] = dq[j]
        s[o + D_DDQ_RAW] = real
        s[o + D_DDQ_REAL_USED] = real
        s[o + D_DDQ_DES] = ddq_des
        s[o + D_DDQ_DEF] = ddq0
        s[o + D_DDQ_DEF_USED] = ddq0
        s[o + D_FAULT] = FAULT_NONE
        seed_nominal(s, o, dt, q_nom[j], dq_nom[j], ddq_nom[j])  # the nominal's jump check
    for i in range(HISTORY - 1):
        s[g0 + G_HIST_DT + i] = dt
    s[g0 + G_STARTED] = 1.0
    # the other controller's tracking error must not trip the tracking-error guard: it waits
    # until |e| is back within its bound, as after a re-arm
    s[g0 + G_ERROR_HOLD] = 1.0
    s[g0 + G_DEVIATION] = deviation
    s[g0 + G_FAULT] = FAULT_NONE
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _rescale(s: np.ndarray, soff: int, n: int, factor: float) -> None:
    for i in range(n):
        s[soff + i] *= factor


@njit(cache=True, error_model="numpy")
def rfpt_rederive(p_old: np.ndarray, p_new: np.ndarray, s: np.ndarray) -> None:
    """Carry a running state over to new parameters without a jump in the output: every
    compartment's (low-pass's) content is scaled by ``tau_new / tau_old``, so that its output
    ``S / tau`` (eq. 29) is unchanged; the integrals the new order does not use are cleared;
    and the first error integral absorbs the change of the prescription gains, so that the
    desired acceleration (eq. 14) at the latest errors is unchanged (order >= 3 in both
    blocks).  History, deformation and guard counters are kept.  Per joint; the joint count
    does not change."""
    n = int(p_new[P_N])
    order_old = int(p_old[P_ORDER])
    order_new = int(p_new[P_ORDER])
    started = s[n * SJ_SIZE + G_STARTED] != 0.0
    lowpass = int(p_new[P_VARIANT]) == VARIANT_LOWPASS_DELAY
    for j in range(n):
        o = j * SJ_SIZE
        pj = P_JOINTS + j * PJ_SIZE
        if not started:
            for i in range(max(order_new - 2, 0), MAX_ORDER - 2):
                s[o + SJ_INTEGRALS + i] = 0.0
            continue
        if lowpass:
            f_qv = p_old[pj + PJ_LOWPASS_QV + 2] / p_new[pj + PJ_LOWPASS_QV + 2]
            f_acc = p_old[pj + PJ_LOWPASS_ACC + 2] / p_new[pj + PJ_LOWPASS_ACC + 2]
            width = 1
        else:
            f_qv = p_old[pj + PJ_FILTER_QV + 5] / p_new[pj + PJ_FILTER_QV + 5]
            f_acc = p_old[pj + PJ_FILTER_ACC + 5] / p_new[pj + PJ_FILTER_ACC + 5]
            width = 2
        _rescale(s, o + SJ_F_Q, width, f_qv)
        _rescale(s, o + SJ_F_DQ, width, f_qv)
        _rescale(s, o + SJ_F_DEF, width, f_acc)
        _rescale(s, o + SJ_F_REAL, width, f_acc)
        f_qvn = p_old[pj + PJ_FILTER_QV + 5] / p_new[pj + PJ_FILTER_QV + 5]
        _rescale(s, o + SJ_F_QN, 2, f_qvn)
        _rescale(s, o + SJ_F_DQN, 2, f_qvn)
        e = s[o + SJ_E_LAST]
        de = s[o + SJ_DE_LAST]
        before = desired_acceleration_at(0.0, de, e, s, o + SJ_INTEGRALS, p_old, pj + PJ_GAINS,
                                         order_old)
        for i in range(max(order_new - 2, 0), MAX_ORDER - 2):
            s[o + SJ_INTEGRALS + i] = 0.0
        if order_old >= 3 and order_new >= 3:
            after = desired_acceleration_at(0.0, de, e, s, o + SJ_INTEGRALS, p_new,
                                            pj + PJ_GAINS, order_new)
            s[o + SJ_INTEGRALS] += (before - after) / p_new[pj + PJ_GAINS + 2]
