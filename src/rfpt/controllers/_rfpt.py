"""RFPT adaptive computed-torque control (paper §2, Fig. 1) for one axis or n joints.

One control cycle at ``t_k`` (docs/conventions.md §3.3, docs/robots.md §1), per joint ``j``:

1. sample the position ``q_j``; estimate velocity and acceleration (eq. 32a/32b);
2. form the position and velocity the error rule uses: raw (``exact_delay``), or through a
   double compartment each (``double_compartment``, eq. 22/29); in
   ``double_compartment_aligned`` the nominal ``q_N`` and ``dq_N`` pass through identical
   compartments too, so that the rule compares time-aligned signals (docs/conventions.md §5); in
   ``lowpass_delay`` (the "formerly used" treatment, paper §1, §3) each of these signals goes
   through a separate first-order low-pass (one compartment, eq. 22a, output ``S_1 / tau``)
   followed by an exact delay line of ``delay_samples`` whole samples;
3. desired acceleration from the kinematic prescription (eq. 14);
4. the pair (previous deformed acceleration, realized acceleration answering it) is taken raw
   and one cycle old (``exact_delay``), through identical double compartments, or (in
   ``lowpass_delay``) through identical first-order low-passes (``tau_acc``) each followed by
   the same exact delay line;

then, over the joints,

5. the deformation: eq. 15 on each joint (``componentwise``; with one joint the paper's
   controller), or the MIMO ``projection`` form (docs/robots.md §1, eqs. 2.7-2.10)::

       h = f(x_{k-1}) - x^d,  e = h / |h|,  B~ = B_c sigma(A_c |h|),
       x_k = (1 + B~) x_{k-1} + B~ K_c e        (x_k = x_{k-1} where |h| < h_limit)

   initialized with ``q_def(0) = q_des(0)``;
6. control inputs from the approximate model, ``Q = Psi~(q_def, dq, q)`` (eq. 3b): a built-in
   one-axis model per joint, the closed-form arm, a user's model (vectors in, vectors out) or
   none (``rfpt.controllers._models``).

A non-finite measurement never reaches the output.  For up to ``MAX_SUBSTITUTED``
consecutive cycles a joint's missing sample is replaced by the linear extrapolation of its last
two (``2 q_{k-1} - q_{k-2}``; with measured derivatives, the last valid ones), so the eq. 32
history keeps its time grid; that joint's deformation is held (the whole vector in the
``projection`` form, whose ``h`` mixes the joints; a substitute tells nothing about the
realized acceleration), and the cycle is flagged ``FAULT_NONFINITE_MEASUREMENT``.  Beyond that
(or before any valid sample) every joint holds its last valid output (0 before the first one),
``FAULT_MEASUREMENT_LOST`` is flagged and the controller restarts at the next complete sample,
each joint's eq. 32 history seeded with its last velocity estimate (``restart_history``;
the quiet past at the very first start).  A cycle whose result is not finite is rolled back,
the last valid outputs held and ``FAULT_NONFINITE_OUTPUT`` flagged.  A timed step's spacing
outside its band, a joint's non-finite nominal and a nominal jump beyond ``max_jump`` are
bridged the same way (``rfpt.controllers._guards``; the nominal by ``accept_nominal``).

The cycle's fault is in the global state (``G_FAULT``) and in every joint's diagnostics, except
that a joint's own substituted sample shows in its diagnostics alone when the cycle's fault is
only that substitution.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._pointers import copy_within
from ..blocks import MAX_ORDER
from ..plants._dispatch import inverse_model_at
from ._common import (
    D_DDQ_DEF,
    D_DDQ_DES,
    D_DDQ_RAW,
    D_DQ_RAW,
    D_DQ_USED,
    D_FAULT,
    D_Q_USED,
    DERIVATIVES_MEASURED,
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_IMPLAUSIBLE_SPACING,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    MAX_SUBSTITUTED,
    measurement_is_finite,
)
from ._guards import (
    GG_GROWTH_CYCLES,
    GG_GROWTH_FLOOR,
    GG_MAX_SATURATED,
    GG_REARM_CYCLES,
    JG_MAX_DEFORMATION,
    JG_MAX_ERROR,
    JG_MAX_JUMP,
    JG_U_LIMIT,
    deformation_out_of_bounds,
    growth_count,
    implausible_jump,
    is_saturated,
    is_substitution,
    plausible_spacing,
    saturation_count,
    tracking_error_trips,
)
from ._models import model_accelerations, model_inputs
from ._rfpt_deformation import _joint_deformation, projection_deformation
from ._rfpt_feedback import _joint_feedback, _quiet_past, accept_nominal
from ._rfpt_layout import (
    DEFORMATION_PROJECTION,
    DL_SIZE,
    G_DEVIATION,
    G_ERROR_HOLD,
    G_FALLBACK,
    G_FAULT,
    G_GROWTH,
    G_H_NORM,
    G_HIST_DT,
    G_SATURATED,
    G_SIZE,
    G_STARTED,
    G_SUBSTITUTED,
    MODEL_JOINTS,
    P_ADAPTIVE,
    P_ANTI_WINDUP,
    P_DEFORMATION,
    P_DERIVATIVES,
    P_DT,
    P_GUARDS,
    P_JOINTS,
    P_MODEL_KIND,
    P_N,
    P_SPACING,
    P_VARIANT,
    PJ_GUARDS,
    PJ_MODEL,
    PJ_MODEL_KIND,
    PJ_SIZE,
    SJ_DDQ_IN,
    SJ_DDQN_IN,
    SJ_DEF_PREV,
    SJ_DQ_IN,
    SJ_DQN_IN,
    SJ_HIST,
    SJ_MISSED,
    SJ_Q_IN,
    SJ_QN_HIST,
    SJ_SAMPLE_FAULT,
    SJ_SIZE,
    SJ_U_LAST,
    VARIANT_LOWPASS_DELAY,
)


@njit(cache=True, error_model="numpy", inline="always")
def _front_end(p: np.ndarray, s: np.ndarray, n: int, g0: int, q: np.ndarray, dq: np.ndarray,
               ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
               spacing_ok: bool) -> tuple[int, bool, bool]:
    """Stage 1 per joint: accept the sample or substitute it, and the nominal likewise
    (module docstring; ``rfpt.controllers._guards``); returns ``(fault, substituted,
    lost)``."""
    source = int(p[P_DERIVATIVES])
    started = s[g0 + G_STARTED] != 0.0
    fault = FAULT_NONE
    substituted = False
    lost = False
    for j in range(n):
        o = j * SJ_SIZE
        nominal, nominal_lost = accept_nominal(p, s, j, started, q_nom[j], dq_nom[j],
                                               ddq_nom[j])
        if nominal != FAULT_NONE:
            lost = lost or nominal_lost
            substituted = True
            fault = nominal
        finite = measurement_is_finite(source, q[j], dq[j], ddq[j])
        if finite and spacing_ok and not (started and implausible_jump(
                q[j], s[o + SJ_HIST], s[o + SJ_HIST + 1],
                p[P_JOINTS + j * PJ_SIZE + PJ_GUARDS + JG_MAX_JUMP])):
            s[o + SJ_MISSED] = 0.0
            s[o + SJ_Q_IN] = q[j]
            s[o + SJ_DQ_IN] = dq[j]
            s[o + SJ_DDQ_IN] = ddq[j]
            s[o + SJ_SAMPLE_FAULT] = nominal
        else:
            s[o + SJ_MISSED] += 1.0
            if not started or s[o + SJ_MISSED] > MAX_SUBSTITUTED:
                lost = True
            s[o + SJ_Q_IN] = 2.0 * s[o + SJ_HIST] - s[o + SJ_HIST + 1]
            s[o + SJ_DQ_IN] = s[o + D_DQ_RAW]
            s[o + SJ_DDQ_IN] = s[o + D_DDQ_RAW]
            jf = FAULT_NONFINITE_MEASUREMENT if not finite else \
                FAULT_IMPLAUSIBLE_SPACING if not spacing_ok else FAULT_IMPLAUSIBLE_MEASUREMENT
            s[o + SJ_SAMPLE_FAULT] = jf
            substituted = True
            fault = jf
    return fault, substituted, lost


@njit(cache=True, error_model="numpy")
def _deviations(p: np.ndarray, s: np.ndarray, n: int) -> tuple[float, bool]:
    """``max_j |q_def_j - q_des_j|`` (NaN if one is) and whether a joint's deviation is beyond
    its ``max_deformation`` (the projection form's pass; componentwise: in the cycle's loop)."""
    deviation = 0.0
    out_of_bounds = False
    for j in range(n):
        o = j * SJ_SIZE
        d = abs(s[o + D_DDQ_DEF] - s[o + D_DDQ_DES])
        if not d <= deviation:
            deviation = d
        if deformation_out_of_bounds(s[o + D_DDQ_DEF], s[o + D_DDQ_DES],
                                     p[P_JOINTS + j * PJ_SIZE + PJ_GUARDS + JG_MAX_DEFORMATION]):
            out_of_bounds = True
    return deviation, out_of_bounds


@njit(cache=True, error_model="numpy", inline="always")
def _guard_fault(p: np.ndarray, s: np.ndarray, g0: int, deviation: float, out_of_bounds: bool,
                 trips: bool, within: bool) -> int:
    """The divergence guards over the joints (docs/guards.md): a joint's deformation beyond
    its ``max_deformation``, the largest deviation growing for ``growth_cycles`` cycles above
    ``growth_floor``, a joint's error beyond its ``max_error`` (unless on hold after a re-arm,
    until every error is back within its bound); returns the fault code."""
    s[g0 + G_GROWTH] = growth_count(deviation, s[g0 + G_DEVIATION], s[g0 + G_GROWTH],
                                    p[P_GUARDS + GG_GROWTH_FLOOR])
    s[g0 + G_DEVIATION] = deviation
    if within:  # back within the bound: the guard re-arms
        s[g0 + G_ERROR_HOLD] = 0.0
    if out_of_bounds:
        return FAULT_DEFORMATION_BOUND
    if s[g0 + G_GROWTH] >= p[P_GUARDS + GG_GROWTH_CYCLES]:
        return FAULT_DEFORMATION_DIVERGING
    if trips:
        return FAULT_TRACKING_ERROR
    return FAULT_NONE


@njit(cache=True, error_model="numpy")
def _fallback(p: np.ndarray, s: np.ndarray, n: int, g0: int) -> None:
    """Computed torque from this cycle on: every joint's ``q_def = q_des``."""
    s[g0 + G_FALLBACK] = 1.0
    for j in range(n):
        o = j * SJ_SIZE
        s[o + D_DDQ_DEF] = s[o + D_DDQ_DES]


@njit(cache=True, error_model="numpy")
def _fallback_tick(p: np.ndarray, s: np.ndarray, g0: int) -> None:
    """A cycle in the fallback: count it; after ``rearm_cycles`` the adaptation is back on
    next cycle (the tracking-error guard then waits until ``|e|`` is back within its bound:
    the fallback's own error must not trip the re-armed deformation)."""
    s[g0 + G_FALLBACK] += 1.0
    rearm = p[P_GUARDS + GG_REARM_CYCLES]
    if rearm > 0.0 and s[g0 + G_FALLBACK] > rearm:
        s[g0 + G_FALLBACK] = 0.0
        s[g0 + G_GROWTH] = 0.0
        s[g0 + G_SATURATED] = 0.0
        s[g0 + G_ERROR_HOLD] = 1.0


@njit(cache=True, error_model="numpy")
def _inputs_again(p: np.ndarray, s: np.ndarray, n: int, u: np.ndarray,
                  model_fn) -> tuple[bool, bool]:
    """The model inputs of every joint after a change of the deformed accelerations (the
    fallback, the projection form, a vector model); returns ``(saturated, finite)``."""
    model_inputs(p, s, n, u, model_fn)
    saturated = False
    finite = True
    for j in range(n):
        if is_saturated(u[j], p[P_JOINTS + j * PJ_SIZE + PJ_GUARDS + JG_U_LIMIT]):
            saturated = True
        if not (math.isfinite(u[j]) and math.isfinite(s[j * SJ_SIZE + D_DDQ_DEF])):
            finite = False
    return saturated, finite


@njit(cache=True, error_model="numpy", inline="always")
def _commit(s: np.ndarray, n: int, g0: int, fault: int, substituted: bool,
            u: np.ndarray) -> None:
    s[g0 + G_STARTED] = 1.0
    s[g0 + G_SUBSTITUTED] = 1.0 if substituted else 0.0
    s[g0 + G_FAULT] = fault
    substitution = is_substitution(fault)
    for j in range(n):
        o = j * SJ_SIZE
        s[o + SJ_DEF_PREV] = s[o + D_DDQ_DEF]
        s[o + SJ_U_LAST] = u[j]
        s[o + D_FAULT] = s[o + SJ_SAMPLE_FAULT] if substitution else fault


@njit(cache=True, error_model="numpy", inline="always")
def _hold(s: np.ndarray, n: int, g0: int, fault: int, u: np.ndarray) -> int:
    """Every joint holds its last valid output; the cycle's fault is ``fault``."""
    s[g0 + G_FAULT] = fault
    for j in range(n):
        o = j * SJ_SIZE
        s[o + D_FAULT] = fault
        u[j] = s[o + SJ_U_LAST]
    return fault


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def rfpt_step(p: np.ndarray, s: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
              q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray, u: np.ndarray,
              model_fn) -> int:
    """One cycle of RFPT control (module docstring): the inputs into ``u``; returns the fault.

    Parameters
    ----------
    p : ndarray
        From ``RFPTConfig.pack``.
    s : ndarray
        ``rfpt_initial_state(n)`` at the start; updated in place (diagnostics per joint).
    q : ndarray, shape (n,)
        Sampled positions at this control instant.
    dq, ddq : ndarray, shape (n,)
        Measured velocities and accelerations; read only with ``derivatives = "measured"``.
    q_nom, dq_nom, ddq_nom : ndarray, shape (n,)
        Nominal trajectory and its derivatives at this instant.
    u : ndarray, shape (n,)
        Output: the control inputs (model ``"none"``: the deformed accelerations).
    model_fn : first-class function
        A user's compiled model or a table's (``rfpt.plants._model.MODEL_FUNCTION``),
        called for ``MODEL_USER`` and ``MODEL_TABLE``; any other kind ignores it.

    Notes
    -----
    The stages of every joint run in one pass over the joints (a pass costs a few ns per
    cycle even for one joint); the rare events -- a divergence fault, the saturation guard,
    the projection form's and a vector model's second pass -- in passes of their own.
    """
    n = int(p[P_N])
    g0 = n * SJ_SIZE
    timed = p[P_SPACING] > 0.0 and int(p[P_DERIVATIVES]) != DERIVATIVES_MEASURED
    spacing_ok = not timed or plausible_spacing(p[P_SPACING], p[P_DT])
    fault, substituted, lost = _front_end(p, s, n, g0, q, dq, ddq, q_nom, dq_nom, ddq_nom,
                                          spacing_ok)
    if lost:
        s[g0 + G_STARTED] = 0.0
        return _hold(s, n, g0, FAULT_MEASUREMENT_LOST, u)
    first = s[g0 + G_STARTED] == 0.0
    if first:
        _quiet_past(p, s, n, g0, q_nom, dq_nom)
    # keep the pre-cycle state to roll back if the result is not finite (no allocation; the
    # delay lines only where the variant has them)
    lowpass = int(p[P_VARIANT]) == VARIANT_LOWPASS_DELAY
    n_backup = g0 + G_SIZE + (n * DL_SIZE if lowpass else 0)
    b0 = g0 + G_SIZE + n * DL_SIZE + 8 * n + n * n  # backup_offset(n)
    copy_within(s, b0, 0, n_backup)
    if timed:
        # measured instants: eq. 32a on the unequal spacing, eq. 32b per nominal cycle (the
        # error integral keeps the nominal dt too: integrating over the measured spacing made
        # the jittered motor loop worse; docs/conventions.md §3.11)
        s[g0 + G_HIST_DT + 2] = s[g0 + G_HIST_DT + 1]
        s[g0 + G_HIST_DT + 1] = s[g0 + G_HIST_DT]
        s[g0 + G_HIST_DT] = p[P_SPACING] if spacing_ok else p[P_DT]  # substitutes: on dt
    fallback = s[g0 + G_FALLBACK] != 0.0
    ctc = first or p[P_ADAPTIVE] == 0.0 or fallback
    projection = int(p[P_DEFORMATION]) == DEFORMATION_PROJECTION
    guarded = not (ctc or substituted)  # the divergence guards watch the deformation
    later = projection and guarded  # the projection form deforms after the pass
    joint_models = int(p[P_MODEL_KIND]) == MODEL_JOINTS and not later
    hold = s[g0 + G_ERROR_HOLD]
    deviation = 0.0
    out_of_bounds = False
    trips = False
    within = True
    saturated = False
    finite = True
    for j in range(n):  # stages 1-6 of every joint, in one pass
        o = j * SJ_SIZE
        pg = P_JOINTS + j * PJ_SIZE + PJ_GUARDS
        e = _joint_feedback(p, s, j, g0, timed, s[o + SJ_QN_HIST], s[o + SJ_DQN_IN],
                            s[o + SJ_DDQN_IN])  # the nominal or its substitute
        _joint_deformation(p, s, j, g0, ctc, fallback,
                           s[o + SJ_SAMPLE_FAULT] != FAULT_NONE or (projection and substituted),
                           projection)
        if guarded:
            if not projection:
                d = abs(s[o + D_DDQ_DEF] - s[o + D_DDQ_DES])
                if not d <= deviation:
                    deviation = d
                if deformation_out_of_bounds(s[o + D_DDQ_DEF], s[o + D_DDQ_DES],
                                             p[pg + JG_MAX_DEFORMATION]):
                    out_of_bounds = True
            if tracking_error_trips(e, p[pg + JG_MAX_ERROR], hold):
                trips = True
            if not abs(e) <= p[pg + JG_MAX_ERROR]:
                within = False
        if joint_models:  # stage 6 for a one-axis model per joint (the paper's case)
            pj = P_JOINTS + j * PJ_SIZE
            u[j] = inverse_model_at(int(p[pj + PJ_MODEL_KIND]), p, pj + PJ_MODEL,
                                    s[o + D_DDQ_DEF], s[o + D_DQ_USED], s[o + D_Q_USED])
            if is_saturated(u[j], p[pg + JG_U_LIMIT]):
                saturated = True
            if not (math.isfinite(u[j]) and math.isfinite(s[o + D_DDQ_DEF])):
                finite = False
    if later:  # the MIMO deformation mixes the joints
        s[g0 + G_H_NORM] = projection_deformation(p, s, n)
        deviation, out_of_bounds = _deviations(p, s, n)
    if not joint_models:  # a vector model, or the projection form: every joint at once
        saturated, finite = _inputs_again(p, s, n, u, model_fn)
    if fallback:
        fault = FAULT_ADAPTATION_OFF
        _fallback_tick(p, s, g0)
    if guarded:  # (off: infinite bounds never trip)
        guard_fault = _guard_fault(p, s, g0, deviation, out_of_bounds, trips, within)
        if guard_fault != FAULT_NONE:  # computed torque from this cycle on
            fault = guard_fault
            _fallback(p, s, n, g0)
            saturated, finite = _inputs_again(p, s, n, u, model_fn)
    s[g0 + G_SATURATED] = saturation_count(saturated, s[g0 + G_SATURATED])
    if s[g0 + G_SATURATED] > p[P_GUARDS + GG_MAX_SATURATED] and s[g0 + G_FALLBACK] == 0.0 \
            and p[P_ADAPTIVE] != 0.0:
        fault = FAULT_SATURATED  # the saturation guard trips: computed torque, inputs again
        _fallback(p, s, n, g0)
        saturated, finite = _inputs_again(p, s, n, u, model_fn)
    if not finite:
        copy_within(s, 0, b0, n_backup)
        return _hold(s, n, g0, FAULT_NONFINITE_OUTPUT, u)
    _commit(s, n, g0, fault, substituted, u)
    return fault


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def rfpt_applied(p: np.ndarray, s: np.ndarray, u_applied: np.ndarray, model_fn,
                 controller_fn) -> None:
    """Tell the controller the inputs the actuators applied after its latest cycle.

    Saturation-aware deformation (RFPT anti-windup): when ``anti_windup`` is on and the applied
    inputs differ from the cycle's outputs, the previous deformed accelerations of the next
    cycle are the approximate model's accelerations for what was applied
    (``rfpt.controllers._models.model_accelerations``) -- the realized accelerations then
    answer what was applied, and the iteration (eq. 15) does not integrate the part of
    ``q_def`` the actuator never delivered (which parks it at ``-K_c`` under a long
    saturation).  Equal or non-finite inputs, a controller not started, or ``anti_windup`` off
    change nothing (healthy unsaturated runs are bit-identical with it on and off).
    """
    n = int(p[P_N])
    g0 = n * SJ_SIZE
    if p[P_ANTI_WINDUP] == 0.0 or s[g0 + G_STARTED] == 0.0:
        return
    same = True
    for j in range(n):
        if not math.isfinite(u_applied[j]):
            return
        if u_applied[j] != s[j * SJ_SIZE + SJ_U_LAST]:
            same = False
    if same:
        return
    x0 = g0 + G_SIZE + n * DL_SIZE
    for j in range(n):  # at the velocity and position the cycle used
        o = j * SJ_SIZE
        s[x0 + j] = s[o + SJ_DEF_PREV]  # where a numerical inverse starts
        s[x0 + n + j] = s[o + D_DQ_USED]
        s[x0 + 2 * n + j] = s[o + D_Q_USED]
        s[x0 + 3 * n + j] = u_applied[j]
    if model_accelerations(p, s, n, model_fn, controller_fn):
        for j in range(n):
            s[j * SJ_SIZE + SJ_DEF_PREV] = s[x0 + j]


__all__ = ["MAX_ORDER", "rfpt_applied", "rfpt_step"]
