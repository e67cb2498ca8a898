"""n-joint RFPT control: the SISO cycle per joint, the deformation across joints.

One control cycle at ``t_k`` for ``n`` joints (docs/robots.md §1):

1. per joint: sample ``q_j``, eq. 32a/32b on the sampled angles, the feedback treatment of the
   SISO controller (``exact_delay``, ``double_compartment``, ``double_compartment_aligned``;
   docs/conventions.md §3.3-3.5), the prescription eq. 14 (any order, one Lambda per joint);
2. the deformation of the desired acceleration vector, either
   ``projection`` (docs/robots.md §1, eqs. 2.7-2.10)::

       h = f(x_{k-1}) - x^d,  e = h / |h|,  B~ = B_c sigma(A_c |h|),
       x_k = (1 + B~) x_{k-1} + B~ K_c e        (x_k = x_{k-1} where |h| < h_limit)

   or ``componentwise``: eq. 15 on each joint separately (the SISO ``deformation`` block);
3. the torque from the approximate model ``tau = H~(q) x_k + n~(q, dq)``: the closed-form
   benchmark arm (compiled), one SISO model per joint, or -- ``external`` -- any Python
   model (e.g. Pinocchio's RNEA) applied by :class:`JointController` to the deformed
   acceleration the compiled step returns.

Faults, per joint as in the SISO controller: a non-finite sample of joint ``j`` is replaced by
the linear extrapolation of its last two for up to ``MAX_SUBSTITUTED`` cycles, with joint
``j``'s deformation held (the whole vector in the ``projection`` form, whose ``h`` mixes the
joints); beyond that (or before the first valid sample) every joint holds its last torque and
the controller restarts from a quiet past at the next complete sample.  A cycle whose result
is not finite is rolled back and the last torques held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numba import njit

from .._layout import Layout
from .._validate import ConfigError, choice, integer, number, sign
from ..blocks import (
    MAX_ORDER,
    deformation,
    desired_acceleration_at,
    discretize_compartments,
    double_compartment_update,
    integrate_error_at,
    prescription_gains,
)
from ..controllers._common import (
    DERIVATIVES_BACKWARD,
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    FAULT_REASONS,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    HISTORY,
    MAX_SUBSTITUTED,
    estimate_derivatives_at,
    push_position_at,
)
from ..controllers._guards import (
    G_GROWTH_CYCLES,
    G_GROWTH_FLOOR,
    G_MAX_DEFORMATION,
    G_MAX_ERROR,
    G_MAX_JUMP,
    G_MAX_SATURATED,
    G_REARM_CYCLES,
    G_U_LIMIT,
    N_GUARDS,
    Guards,
    deformation_out_of_bounds,
    growth_count,
    implausible_jump,
    saturation_count,
    tracking_error_trips,
)
from ..controllers._rfpt import MAX_MODEL_PARAMS, MODEL_PARAMETERS, MODELS, check_model
from ..plants import inverse_model_at
from ._arm2 import N_ARM2, Arm2Parameters, arm2_inverse_dynamics

MAX_JOINTS = 16
"""Largest number of joints of the compiled controller."""

VARIANTS = {"exact_delay": 0, "double_compartment": 1, "double_compartment_aligned": 2}
DEFORMATIONS = {"projection": 0, "componentwise": 1}
SIGMOIDS = {"tanh": 0, "rational": 1}
MODEL_EXTERNAL = 0
MODEL_ARM2 = 1
MODEL_SISO = 2
MODEL_KINDS = {"external": MODEL_EXTERNAL, "arm2": MODEL_ARM2, "siso": MODEL_SISO}

# --- parameter layout: a global block, then one block per joint ----------------------------
P = Layout(("n_joints", 1), ("variant", 1), ("order", 1), ("deformation", 1), ("sigmoid", 1),
           ("k_c", 1), ("b_c", 1), ("a_c", 1), ("dt", 1), ("h_limit", 1),
           ("filter_position", 1), ("filter_velocity", 1), ("adaptive", 1), ("model_kind", 1),
           ("model", N_ARM2), ("filter_qv", 6), ("filter_acc", 6), ("guards", N_GUARDS))
(P_N, P_VARIANT, P_ORDER, P_DEFORMATION, P_SIGMOID, P_K_C, P_B_C, P_A_C, P_DT, P_H_LIMIT,
 P_FILTER_POSITION, P_FILTER_VELOCITY, P_ADAPTIVE, P_MODEL_KIND, P_MODEL, P_FILTER_QV,
 P_FILTER_ACC, P_GUARDS) = P.offsets(*P.fields)
PJ = Layout(("gains", MAX_ORDER), ("siso_model_kind", 1), ("siso_model", MAX_MODEL_PARAMS))
"""Per-joint parameters, at ``P.end + j * PJ.size``."""
PJ_GAINS, PJ_SISO_KIND, PJ_SISO_MODEL = PJ.offsets("gains", "siso_model_kind", "siso_model")

# --- state layout: global diagnostics and flags, then one block per joint ------------------
S = Layout(("fault", 1), ("h_norm", 1), ("started", 1), ("substituted", 1), ("fallback", 1),
           ("growth", 1), ("deviation", 1), ("saturated", 1), ("error_hold", 1))
(S_FAULT, S_H_NORM, S_STARTED, S_SUBSTITUTED, S_FALLBACK, S_GROWTH, S_DEVIATION,
 S_SATURATED, S_ERROR_HOLD) = S.offsets(*S.fields)
"""``fallback``: cycles since a divergence guard switched the adaptation off (0: on);
``growth``: consecutive cycles of growing ``max_j |ddq_def_j - ddq_des_j|`` (``deviation``);
``saturated``: consecutive cycles with some ``|tau_j| >= guards.u_limit``;
``error_hold``: 1 while the tracking-error guard waits after a re-arm (docs/guards.md)."""
SJ = Layout(("q_used", 1), ("dq_raw", 1), ("dq_used", 1), ("ddq_raw", 1), ("ddq_real_used", 1),
            ("ddq_des", 1), ("ddq_def", 1), ("ddq_def_used", 1), ("fault", 1), ("q_in", 1),
            ("hist", HISTORY), ("integrals", MAX_ORDER - 2), ("f_q", 2), ("f_dq", 2),
            ("f_qn", 2), ("f_dqn", 2), ("f_def", 2), ("f_real", 2), ("def_prev", 1),
            ("u_last", 1), ("missed", 1))
"""Per-joint state, at ``S.end + j * SJ.size``; its first 9 entries are the SISO controller's
diagnostics in the same order (``rfpt.controllers`` ``DIAGNOSTIC_NAMES``)."""
(J_Q_USED, J_DQ_RAW, J_DQ_USED, J_DDQ_RAW, J_DDQ_REAL_USED, J_DDQ_DES, J_DDQ_DEF,
 J_DDQ_DEF_USED, J_FAULT, J_Q_IN, J_HIST, J_INTEGRALS, J_F_Q, J_F_DQ, J_F_QN, J_F_DQN, J_F_DEF,
 J_F_REAL, J_DEF_PREV, J_U_LAST, J_MISSED) = SJ.offsets(*SJ.fields)
JOINT_DIAGNOSTICS = SJ.fields[:9]
P_JOINTS = P.end
S_JOINTS = S.end
PJ_SIZE = PJ.size
SJ_SIZE = SJ.size


def n_params(n_joints: int) -> int:
    """Length of the parameter array for ``n_joints`` joints."""
    return P.end + n_joints * PJ.size


def n_core(n_joints: int) -> int:
    """State entries of one cycle (the state array holds twice this: the rollback copy)."""
    return S.end + n_joints * SJ.size


def n_state(n_joints: int) -> int:
    """Length of the state array for ``n_joints`` joints."""
    return 2 * n_core(n_joints)


def _per_joint(path: str, value: object, n: int) -> list[float]:
    """A number for every joint or one list of ``n`` numbers."""
    if isinstance(value, list | tuple | np.ndarray):
        if len(value) != n:
            raise ConfigError(path, f"a number or a list of {n} numbers (one per joint)", value)
        return [number(f"{path}[{i}]", v, gt=0.0) for i, v in enumerate(value)]
    return [number(path, value, gt=0.0)] * n


@dataclass(frozen=True)
class JointRFPTConfig:
    """Parameters of the n-joint RFPT controller (defaults: the benchmark run, docs/robots.md §3).

    Attributes
    ----------
    n_joints : int
        Number of joints, 1..``MAX_JOINTS``.
    variant : {"exact_delay", "double_compartment", "double_compartment_aligned"}
        Feedback treatment per joint, as in :class:`rfpt.RFPTConfig`.
    deformation : {"projection", "componentwise"}
        The MIMO deformation (docs/robots.md §1) or eq. 15 per joint.
    sigmoid : {"tanh", "rational"}
        sigma of the projection form: ``tanh`` or ``x / (1 + |x|)``.
    lambda_ : float or list of float
        Prescription parameter Lambda [1/s] (eq. 14), one for all joints or one per joint.
    order : int
        Prescription order (eq. 7).
    k_c, b_c, a_c : float
        Deformation parameters [rad/s^2], +-1, [s^2/rad].
    h_limit : float
        Projection form: below this ``|h|`` [rad/s^2] the deformation is held.
    dt, tau : float
        Control period and compartment time constant [s].
    tau_acc : float or None
        Time constant of the compartments on the acceleration pair; ``None``: ``tau``.
    filter_position, filter_velocity : bool
        Which signals the compartments filter for the error rule.
    adaptive : bool
        ``False``: plain computed torque with the same model (the CTC baseline).
    model : {"arm2", "siso", "external"}
        The approximate model: the closed-form benchmark arm (``arm``), one SISO model per
        joint (``siso_model``, ``siso_params``), or a Python model applied outside the
        compiled step (``external``; :class:`JointController` takes it).
    arm : Arm2Parameters
        The arm model's parameters (``model = "arm2"``); default: the approximate arm.
    siso_model : str
        ``model = "siso"``: a model of :class:`rfpt.RFPTConfig` (``affine``,
        ``van_der_pol``), the same for every joint, with ``siso_params`` (dict).
    guards : rfpt.controllers.Guards
        The SISO runtime guards (docs/guards.md), over the joints: ``max_jump`` per joint
        (an implausible sample is bridged like a NaN), ``max_deformation`` on every joint's
        ``|ddq_def - ddq_des|``, the growth rule on their maximum, ``max_error`` on the largest
        ``|e_j|``, ``u_limit`` on the largest ``|tau_j|``; a divergence fault switches the
        whole controller to computed torque (all off by default).
    """

    n_joints: int = 2
    variant: Literal["exact_delay", "double_compartment", "double_compartment_aligned"] = \
        "double_compartment"
    deformation: Literal["projection", "componentwise"] = "projection"
    sigmoid: Literal["tanh", "rational"] = "tanh"
    lambda_: float | tuple[float, ...] = 16.0
    order: int = 3
    k_c: float = 1.0e5
    b_c: float = -1.0
    a_c: float = 0.9e-5
    h_limit: float = 1.0e-12
    dt: float = 1.0e-3
    tau: float = 1.0e-3
    tau_acc: float | None = None
    filter_position: bool = True
    filter_velocity: bool = True
    adaptive: bool = True
    model: Literal["arm2", "siso", "external"] = "arm2"
    arm: Arm2Parameters = field(default_factory=Arm2Parameters.approximate)
    siso_model: str = "affine"
    siso_params: dict = field(default_factory=lambda: {"a_m": 1.0, "b_m": 0.0})
    guards: Guards = field(default_factory=Guards)

    def __post_init__(self) -> None:
        integer("controller.n_joints", self.n_joints, ge=1, le=MAX_JOINTS)
        choice("controller.variant", self.variant, VARIANTS)
        choice("controller.deformation", self.deformation, DEFORMATIONS)
        choice("controller.sigmoid", self.sigmoid, SIGMOIDS)
        choice("controller.model", self.model, MODEL_KINDS)
        _per_joint("controller.lambda_", self.lambda_, self.n_joints)
        integer("controller.order", self.order, ge=1, le=MAX_ORDER)
        for name in ("k_c", "a_c", "h_limit", "dt", "tau"):
            number(f"controller.{name}", getattr(self, name), gt=0.0)
        if self.tau_acc is not None:
            number("controller.tau_acc", self.tau_acc, gt=0.0)
        sign("controller.b_c", self.b_c)
        if self.model == "arm2" and self.n_joints != 2:
            raise ConfigError("controller.n_joints", "2 for model 'arm2'", self.n_joints)
        if not isinstance(self.arm, Arm2Parameters):
            raise ConfigError("controller.arm", "an Arm2Parameters", self.arm)
        if not isinstance(self.guards, Guards):
            raise ConfigError("controller.guards", "a Guards", self.guards)
        if self.model == "external" and math.isfinite(self.guards.u_limit):
            raise ConfigError("controller.guards.u_limit", "inf with model 'external' (the "
                              "torques are computed outside the compiled step)",
                              self.guards.u_limit)
        if self.model == "siso":
            try:
                check_model(self.siso_model, self.siso_params)
            except ValueError as err:
                raise ConfigError("controller.siso_model", f"a valid model ({err})",
                                  self.siso_model) from None

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step reads (layouts ``P`` and ``PJ``)."""
        n = self.n_joints
        p = np.zeros(n_params(n))
        p[P_N] = n
        p[P_VARIANT] = VARIANTS[self.variant]
        p[P_ORDER] = self.order
        p[P_DEFORMATION] = DEFORMATIONS[self.deformation]
        p[P_SIGMOID] = SIGMOIDS[self.sigmoid]
        p[P_K_C] = self.k_c
        p[P_B_C] = self.b_c
        p[P_A_C] = self.a_c
        p[P_DT] = self.dt
        p[P_H_LIMIT] = self.h_limit
        p[P_FILTER_POSITION] = float(self.filter_position)
        p[P_FILTER_VELOCITY] = float(self.filter_velocity)
        p[P_ADAPTIVE] = float(self.adaptive)
        p[P_MODEL_KIND] = MODEL_KINDS[self.model]
        p[P.slice("model")] = self.arm.pack()
        p[P.slice("filter_qv")] = _filter_coefficients(self.tau, self.dt)
        tau_acc = self.tau if self.tau_acc is None else self.tau_acc
        p[P.slice("filter_acc")] = _filter_coefficients(tau_acc, self.dt)
        p[P.slice("guards")] = self.guards.pack()
        lambdas = _per_joint("controller.lambda_", self.lambda_, n)
        for j in range(n):
            o = P_JOINTS + j * PJ_SIZE
            p[o + PJ_GAINS:o + PJ_GAINS + self.order] = prescription_gains(lambdas[j],
                                                                           self.order)
            if self.model == "siso":
                p[o + PJ_SISO_KIND] = MODELS[self.siso_model]
                for i, name in enumerate(MODEL_PARAMETERS[self.siso_model]):
                    p[o + PJ_SISO_MODEL + i] = self.siso_params[name]
        return p


def _filter_coefficients(tau: float, dt: float) -> list[float]:
    c = discretize_compartments(tau, dt, 2, "exact")
    return [c.phi[0, 0], c.phi[1, 0], c.phi[1, 1], c.gamma[0], c.gamma[1], 1.0 / tau]


@njit(cache=True, error_model="numpy", inline="always")
def _filt(p: np.ndarray, off: int, s: np.ndarray, soff: int, u: float) -> float:
    return double_compartment_update(p[off], p[off + 1], p[off + 2], p[off + 3], p[off + 4],
                                     p[off + 5], s, soff, u)


@njit(cache=True, error_model="numpy", inline="always")
def _rest(p: np.ndarray, off: int, s: np.ndarray, soff: int, u0: float) -> None:
    """A double compartment at rest under a constant input ``u0`` (S_1 = S_2 = tau u0)."""
    tau = 1.0 / p[off + 5]
    s[soff] = tau * u0
    s[soff + 1] = tau * u0


@njit(cache=True, error_model="numpy", inline="always")
def sigmoid(kind: int, z: float) -> float:
    """sigma of eq. 2.9 (docs/robots.md §1): ``tanh z`` or ``z / (1 + |z|)``."""
    if kind == 0:
        return math.tanh(z)
    return z / (1.0 + abs(z))


@njit(cache=True, error_model="numpy", inline="always")
def projection_deformation(p: np.ndarray, s: np.ndarray, n: int) -> float:
    """The MIMO deformation, docs/robots.md §1 eqs. 2.7-2.10, on the per-joint pair
    (``ddq_def_used``, ``ddq_real_used``) and ``ddq_des`` of the state; writes ``ddq_def``
    per joint and returns ``|h|`` [rad/s^2].

    ``h = f(x_{k-1}) - x^d`` (2.7), ``e = h/|h|`` (2.8), ``B~ = B_c sigma(A_c |h|)`` (2.9),
    ``x_k = (1 + B~) x_{k-1} + B~ K_c e`` (2.10); ``x_k = x_{k-1}`` where ``|h| < h_limit``.
    """
    norm2 = 0.0
    for j in range(n):
        o = S_JOINTS + j * SJ_SIZE
        hj = s[o + J_DDQ_REAL_USED] - s[o + J_DDQ_DES]
        norm2 += hj * hj
    norm = math.sqrt(norm2)
    if not norm >= p[P_H_LIMIT]:
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            s[o + J_DDQ_DEF] = s[o + J_DDQ_DEF_USED]
        return norm
    b = p[P_B_C] * sigmoid(int(p[P_SIGMOID]), p[P_A_C] * norm)
    kc_over_norm = p[P_K_C] / norm
    for j in range(n):
        o = S_JOINTS + j * SJ_SIZE
        hj = s[o + J_DDQ_REAL_USED] - s[o + J_DDQ_DES]
        s[o + J_DDQ_DEF] = (1.0 + b) * s[o + J_DDQ_DEF_USED] + b * kc_over_norm * hj
    return norm


@njit(cache=True, error_model="numpy", inline="always")
def model_torques(p: np.ndarray, s: np.ndarray, n: int, tau: np.ndarray) -> None:
    """``tau = H~(q) ddq_def + n~(q, dq)`` of the approximate model on the used ``q``, ``dq``
    (``external``: ``tau = ddq_def``, the caller applies its model)."""
    kind = int(p[P_MODEL_KIND])
    if kind == MODEL_ARM2:
        o1 = S_JOINTS
        o2 = S_JOINTS + SJ_SIZE
        t1, t2 = arm2_inverse_dynamics(p, P_MODEL, s[o2 + J_Q_USED], s[o1 + J_DQ_USED],
                                       s[o2 + J_DQ_USED], s[o1 + J_DDQ_DEF], s[o2 + J_DDQ_DEF])
        tau[0] = t1
        tau[1] = t2
    elif kind == MODEL_SISO:
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            pj = P_JOINTS + j * PJ_SIZE
            tau[j] = inverse_model_at(int(p[pj + PJ_SISO_KIND]), p, pj + PJ_SISO_MODEL,
                                      s[o + J_DDQ_DEF], s[o + J_DQ_USED], s[o + J_Q_USED])
    else:
        for j in range(n):
            tau[j] = s[S_JOINTS + j * SJ_SIZE + J_DDQ_DEF]


@njit(cache=True, error_model="numpy", inline="always")
def _divergence_guards(p: np.ndarray, s: np.ndarray, n: int, max_abs_e: float) -> int:
    """The SISO divergence guards over the joints (docs/guards.md): a joint's deformation
    beyond ``max_deformation``, the largest deviation growing for ``growth_cycles`` cycles
    above ``growth_floor``, the largest error beyond ``max_error`` (unless on hold after a
    re-arm, until it is back within the bound); returns the fault code."""
    deviation = 0.0
    out_of_bounds = False
    for j in range(n):
        o = S_JOINTS + j * SJ_SIZE
        d = abs(s[o + J_DDQ_DEF] - s[o + J_DDQ_DES])
        if not d <= deviation:
            deviation = d
        if deformation_out_of_bounds(s[o + J_DDQ_DEF], s[o + J_DDQ_DES],
                                     p[P_GUARDS + G_MAX_DEFORMATION]):
            out_of_bounds = True
    s[S_GROWTH] = growth_count(deviation, s[S_DEVIATION], s[S_GROWTH],
                               p[P_GUARDS + G_GROWTH_FLOOR])
    s[S_DEVIATION] = deviation
    trips = tracking_error_trips(max_abs_e, p[P_GUARDS + G_MAX_ERROR], s[S_ERROR_HOLD])
    if max_abs_e <= p[P_GUARDS + G_MAX_ERROR]:  # back within the bound: the guard re-arms
        s[S_ERROR_HOLD] = 0.0
    if out_of_bounds:
        return FAULT_DEFORMATION_BOUND
    if s[S_GROWTH] >= p[P_GUARDS + G_GROWTH_CYCLES]:
        return FAULT_DEFORMATION_DIVERGING
    if trips:
        return FAULT_TRACKING_ERROR
    return FAULT_NONE


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loops
def joint_rfpt_step(p: np.ndarray, s: np.ndarray, q: np.ndarray, q_nom: np.ndarray,
                    dq_nom: np.ndarray, ddq_nom: np.ndarray, tau: np.ndarray) -> int:
    """One n-joint RFPT cycle (module docstring); writes the torques into ``tau`` and returns
    the cycle's fault code.

    Parameters
    ----------
    p : ndarray
        From :meth:`JointRFPTConfig.pack`.
    s : ndarray
        ``n_state(n)`` zeros at the start; updated in place (diagnostics per joint).
    q : ndarray, shape (n,)
        Sampled joint angles [rad].
    q_nom, dq_nom, ddq_nom : ndarray, shape (n,)
        Nominal trajectory and its derivatives at this instant.
    tau : ndarray, shape (n,)
        Output: torques [N m] (``model = "external"``: the deformed accelerations).
    """
    n = int(p[P_N])
    core = S_JOINTS + n * SJ_SIZE
    started = s[S_STARTED] != 0.0
    fault = FAULT_NONE
    substituted = False
    lost = False
    for j in range(n):  # measurement front-end per joint (SISO rules)
        o = S_JOINTS + j * SJ_SIZE
        qj = q[j]
        s[o + J_FAULT] = FAULT_NONE
        finite = math.isfinite(qj)
        if finite and not (started and implausible_jump(qj, s[o + J_HIST], s[o + J_HIST + 1],
                                                        p[P_GUARDS + G_MAX_JUMP])):
            s[o + J_MISSED] = 0.0
            s[o + J_Q_IN] = qj
        else:
            s[o + J_MISSED] += 1.0
            if not started or s[o + J_MISSED] > MAX_SUBSTITUTED:
                lost = True
            s[o + J_Q_IN] = 2.0 * s[o + J_HIST] - s[o + J_HIST + 1]
            jf = FAULT_NONFINITE_MEASUREMENT if not finite else FAULT_IMPLAUSIBLE_MEASUREMENT
            s[o + J_FAULT] = jf
            substituted = True
            fault = jf
    if lost:
        s[S_STARTED] = 0.0
        s[S_FAULT] = FAULT_MEASUREMENT_LOST
        for j in range(n):
            tau[j] = s[S_JOINTS + j * SJ_SIZE + J_U_LAST]
        return FAULT_MEASUREMENT_LOST

    variant = int(p[P_VARIANT])
    dt = p[P_DT]
    order = int(p[P_ORDER])
    filtered = variant != 0
    aligned = variant == 2
    filter_q = filtered and p[P_FILTER_POSITION] != 0.0
    filter_dq = filtered and p[P_FILTER_VELOCITY] != 0.0
    first = not started
    if first:  # quiet past (docs/conventions.md §3.5)
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            for i in range(HISTORY):
                s[o + J_HIST + i] = s[o + J_Q_IN]
            _rest(p, P_FILTER_QV, s, o + J_F_Q, s[o + J_Q_IN])
            _rest(p, P_FILTER_QV, s, o + J_F_QN, q_nom[j])
            _rest(p, P_FILTER_QV, s, o + J_F_DQN, dq_nom[j])
    for i in range(core):  # the pre-cycle state, to roll back a non-finite cycle
        s[core + i] = s[i]

    max_abs_e = 0.0
    for j in range(n):  # error rule and prescription per joint
        o = S_JOINTS + j * SJ_SIZE
        pj = P_JOINTS + j * PJ_SIZE
        qm = s[o + J_Q_IN]
        push_position_at(s, o + J_HIST, qm)
        dq_raw, ddq_raw = estimate_derivatives_at(s, o + J_HIST, dt, DERIVATIVES_BACKWARD,
                                                  0.0, 0.0)
        q_used = _filt(p, P_FILTER_QV, s, o + J_F_Q, qm) if filter_q else qm
        dq_used = _filt(p, P_FILTER_QV, s, o + J_F_DQ, dq_raw) if filter_dq else dq_raw
        q_ref = q_nom[j]
        dq_ref = dq_nom[j]
        if aligned:
            if filter_q:
                q_ref = _filt(p, P_FILTER_QV, s, o + J_F_QN, q_nom[j])
            if filter_dq:
                dq_ref = _filt(p, P_FILTER_QV, s, o + J_F_DQN, dq_nom[j])
        e = q_ref - q_used
        de = dq_ref - dq_used
        if not abs(e) <= max_abs_e:
            max_abs_e = abs(e)
        integrate_error_at(s, o + J_INTEGRALS, e, dt, max(order - 2, 0))
        s[o + J_Q_USED] = q_used
        s[o + J_DQ_RAW] = dq_raw
        s[o + J_DQ_USED] = dq_used
        s[o + J_DDQ_RAW] = ddq_raw
        s[o + J_DDQ_DES] = desired_acceleration_at(ddq_nom[j], de, e, s, o + J_INTEGRALS, p,
                                                   pj + PJ_GAINS, order)

    projection = int(p[P_DEFORMATION]) == 0
    fallback = s[S_FALLBACK] != 0.0
    if first or p[P_ADAPTIVE] == 0.0 or fallback:
        # initial condition of the deformation; plain CTC; the fallback after a divergence
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            if fallback and filtered:  # keep the pair's filters current for a re-arm
                _filt(p, P_FILTER_ACC, s, o + J_F_DEF, s[o + J_DEF_PREV])
                _filt(p, P_FILTER_ACC, s, o + J_F_REAL, s[o + J_DDQ_RAW])
            s[o + J_DDQ_DEF] = s[o + J_DDQ_DES]
            s[o + J_DDQ_DEF_USED] = s[o + J_DDQ_DES]
            s[o + J_DDQ_REAL_USED] = s[o + J_DDQ_RAW]
        if fallback:
            fault = FAULT_ADAPTATION_OFF
            s[S_FALLBACK] += 1.0
            rearm = p[P_GUARDS + G_REARM_CYCLES]
            if rearm > 0.0 and s[S_FALLBACK] > rearm:  # adaptation back on next cycle
                s[S_FALLBACK] = 0.0
                s[S_GROWTH] = 0.0
                s[S_SATURATED] = 0.0
                # the fallback's own tracking error must not trip the re-armed deformation
                s[S_ERROR_HOLD] = 1.0
    else:
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            hold = s[o + J_FAULT] != FAULT_NONE or (projection and substituted)
            if hold:  # a substitute tells nothing about the realized acceleration
                s[o + J_DDQ_DEF] = s[o + J_DEF_PREV]
                continue
            if filtered:
                s[o + J_DDQ_DEF_USED] = _filt(p, P_FILTER_ACC, s, o + J_F_DEF,
                                              s[o + J_DEF_PREV])
                s[o + J_DDQ_REAL_USED] = _filt(p, P_FILTER_ACC, s, o + J_F_REAL,
                                               s[o + J_DDQ_RAW])
            else:
                s[o + J_DDQ_DEF_USED] = s[o + J_DEF_PREV]
                s[o + J_DDQ_REAL_USED] = s[o + J_DDQ_RAW]
            if not projection:  # eq. 15 per joint
                s[o + J_DDQ_DEF] = deformation(s[o + J_DDQ_DEF_USED], s[o + J_DDQ_REAL_USED],
                                               s[o + J_DDQ_DES], p[P_K_C], p[P_B_C],
                                               p[P_A_C])
        if projection and not substituted:
            s[S_H_NORM] = projection_deformation(p, s, n)
        if not substituted:  # divergence guards (off: infinite bounds never trip)
            guard_fault = _divergence_guards(p, s, n, max_abs_e)
            if guard_fault != FAULT_NONE:  # computed torque from this cycle on
                fault = guard_fault
                s[S_FALLBACK] = 1.0
                for j in range(n):
                    o = S_JOINTS + j * SJ_SIZE
                    s[o + J_DDQ_DEF] = s[o + J_DDQ_DES]

    model_torques(p, s, n, tau)
    max_abs_tau = 0.0
    for j in range(n):
        if not abs(tau[j]) <= max_abs_tau:
            max_abs_tau = abs(tau[j])
    s[S_SATURATED] = saturation_count(max_abs_tau, p[P_GUARDS + G_U_LIMIT], s[S_SATURATED])
    if s[S_SATURATED] > p[P_GUARDS + G_MAX_SATURATED] and s[S_FALLBACK] == 0.0 \
            and p[P_ADAPTIVE] != 0.0:
        s[S_FALLBACK] = 1.0
        fault = FAULT_SATURATED
        for j in range(n):
            o = S_JOINTS + j * SJ_SIZE
            s[o + J_DDQ_DEF] = s[o + J_DDQ_DES]
        model_torques(p, s, n, tau)
    ok = True
    for j in range(n):
        if not (math.isfinite(tau[j]) and math.isfinite(s[S_JOINTS + j * SJ_SIZE
                                                            + J_DDQ_DEF])):
            ok = False
    if not ok:
        for i in range(core):
            s[i] = s[core + i]
        s[S_FAULT] = FAULT_NONFINITE_OUTPUT
        for j in range(n):
            tau[j] = s[S_JOINTS + j * SJ_SIZE + J_U_LAST]
        return FAULT_NONFINITE_OUTPUT
    s[S_STARTED] = 1.0
    s[S_SUBSTITUTED] = 1.0 if substituted else 0.0
    for j in range(n):
        o = S_JOINTS + j * SJ_SIZE
        s[o + J_DEF_PREV] = s[o + J_DDQ_DEF]
        s[o + J_U_LAST] = tau[j]
    s[S_FAULT] = fault
    return fault


class JointController:
    """The n-joint RFPT controller for a real-time loop: ``tau = ctrl.step(q, q_N, dq_N,
    ddq_N)`` with vectors.

    Parameters
    ----------
    config : JointRFPTConfig
        The controller.
    model : object, optional
        For ``config.model = "external"``: an approximate robot model with
        ``inverse_dynamics(q, dq, ddq) -> tau`` (e.g. :class:`rfpt.robots.PinocchioModel`),
        evaluated on the used ``q`` and the eq. 32a ``dq``.

    Examples
    --------
    >>> import numpy as np
    >>> from rfpt.robots import JointController, JointRFPTConfig
    >>> ctrl = JointController(JointRFPTConfig())
    >>> tau = ctrl.step(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    """

    def __init__(self, config: JointRFPTConfig, model: object | None = None) -> None:
        if not isinstance(config, JointRFPTConfig):
            raise TypeError(f"config must be a JointRFPTConfig, got {type(config).__name__}")
        if config.model == "external":
            if model is None or not hasattr(model, "inverse_dynamics"):
                raise ConfigError("controller.model", "given a model with inverse_dynamics "
                                  "for model 'external'", model)
            nm = getattr(model, "n_joints", config.n_joints)
            if nm != config.n_joints:
                raise ConfigError("model.n_joints", f"{config.n_joints} (the controller's "
                                  "n_joints)", nm)
        self.config = config
        self.model = model
        self.n = config.n_joints
        self._p = config.pack()
        self._s = np.zeros(n_state(self.n))
        self._out = np.zeros(self.n)
        self._tau_last = np.zeros(self.n)

    def reset(self) -> None:
        """Forget every past sample."""
        self._s[:] = 0.0
        self._tau_last[:] = 0.0

    def _vec(self, name: str, v: object) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        if a.shape != (self.n,):
            raise ConfigError(name, f"a vector of {self.n} joint values", v)
        return a

    def step(self, q: np.ndarray, q_nominal: np.ndarray, dq_nominal: np.ndarray,
             ddq_nominal: np.ndarray) -> np.ndarray:
        """One control cycle: sampled angles [rad] and the nominal trajectory sample in,
        torques [N m] out (a new array)."""
        fault = joint_rfpt_step(self._p, self._s, self._vec("q", q),
                                self._vec("q_nominal", q_nominal),
                                self._vec("dq_nominal", dq_nominal),
                                self._vec("ddq_nominal", ddq_nominal), self._out)
        if self.model is None:
            return self._out.copy()
        if fault in (FAULT_MEASUREMENT_LOST, FAULT_NONFINITE_OUTPUT):
            return self._tau_last.copy()
        d = self.joint_diagnostics
        tau = np.asarray(self.model.inverse_dynamics(d["q_used"], d["dq_used"], d["ddq_def"]),
                         dtype=float)
        if np.all(np.isfinite(tau)):
            self._tau_last = tau.copy()
        return self._tau_last.copy()

    @property
    def fault(self) -> tuple[int, str] | None:
        """``(code, reason)`` of the latest cycle's fault, or ``None``."""
        code = int(self._s[S_FAULT])
        return None if code == FAULT_NONE else (code, FAULT_REASONS.get(code, str(code)))

    @property
    def joint_diagnostics(self) -> dict[str, np.ndarray]:
        """Per-joint signals of the latest cycle (``q_used``, ``ddq_des``, ``ddq_def``, ...)."""
        idx = S_JOINTS + np.arange(self.n) * SJ_SIZE
        return {name: self._s[idx + SJ.offset(name)].copy() for name in JOINT_DIAGNOSTICS}

    @property
    def h_norm(self) -> float:
        """``|h|`` of the latest projection-form deformation [rad/s^2]."""
        return float(self._s[S_H_NORM])
