"""RFPT adaptive computed-torque control (paper §2, Fig. 1) with its feedback treatments.

One control cycle at ``t_k`` (docs/conventions.md §3.3):

1. sample the position ``q_k``; estimate velocity and acceleration (eq. 32a/32b);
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
5. deformation (eq. 15), initialized with ``q_def(0) = q_des(0)``;
6. control input from the approximate model, ``Q = Psi~(q_def, dq, q)`` (eq. 3b).

A non-finite measurement never reaches the output.  For up to ``MAX_SUBSTITUTED``
consecutive cycles the missing sample is replaced by the linear extrapolation of the last two
(``2 q_{k-1} - q_{k-2}``; with measured derivatives, the last valid ones), so the eq. 32
history keeps its time grid; the deformation is held (a substitute tells nothing about the
realized acceleration), and the cycle is flagged ``FAULT_NONFINITE_MEASUREMENT``.  Beyond
that (or before any valid sample) the controller holds its last valid output (0 before the
first one), flags ``FAULT_MEASUREMENT_LOST`` and restarts at the next valid sample, its eq. 32
history seeded with the last velocity estimate (:func:`restart_history`; the quiet past at the
very first start).  A cycle whose result is not finite is rolled back, the last valid output
held and ``FAULT_NONFINITE_OUTPUT`` flagged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numba import njit

from .._layout import Layout
from .._validate import ConfigError, boolean, choice, integer, number, sign
from ..blocks import (
    MAX_ORDER,
    compartment_chain_step,
    deformation,
    deformation_mismatch,
    delay_line_step,
    desired_acceleration_at,
    discretize_compartments,
    double_compartment_update,
    integrate_error_at,
    prescription_gains,
)
from ..plants import MODEL_AFFINE, MODEL_VAN_DER_POL, model_acceleration_at
from ..plants._dispatch import inverse_model_at  # rfpt:model-hook
from ..plants._model import Model, pack_model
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
    DERIVATIVE_SOURCES,
    DERIVATIVES_MEASURED,
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    HISTORY,
    MAX_SUBSTITUTED,
    N_DIAG,
    estimate_derivatives_at,
    estimate_derivatives_timed_at,
    measurement_is_finite,
    push_position_at,
)
from ._guards import (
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

Variant = Literal["exact_delay", "double_compartment", "double_compartment_aligned",
                  "lowpass_delay"]

VARIANT_EXACT_DELAY = 0
VARIANT_DOUBLE_COMPARTMENT = 1
VARIANT_DOUBLE_COMPARTMENT_ALIGNED = 2
VARIANT_LOWPASS_DELAY = 3
VARIANTS = {
    "exact_delay": VARIANT_EXACT_DELAY,
    "double_compartment": VARIANT_DOUBLE_COMPARTMENT,
    "double_compartment_aligned": VARIANT_DOUBLE_COMPARTMENT_ALIGNED,
    "lowpass_delay": VARIANT_LOWPASS_DELAY,
}
MAX_DELAY_SAMPLES = 16
"""Longest exact delay line of the ``lowpass_delay`` variant [samples]."""

MODELS = {"van_der_pol": MODEL_VAN_DER_POL, "affine": MODEL_AFFINE}
MODEL_PARAMETERS = {"van_der_pol": ("k", "a", "b1", "b2", "m"), "affine": ("a_m", "b_m")}
MAX_MODEL_PARAMS = 5
MODEL_INVERSION_ITERATIONS = 20
"""Most secant steps solving a user model's inverse for the acceleration (:func:`invert_model`;
``RFPT_MODEL_INVERSION_ITERATIONS`` in rfpt.h)."""
MODEL_INVERSION_TOLERANCE = 1.0e-9
"""Its stopping rule: the model's input at the result within this times ``1 + |u|`` of ``u``
(``RFPT_MODEL_INVERSION_TOLERANCE`` in rfpt.h)."""

# --- parameter layout (declared once: the constants, the C struct order of rfpt.h and the
# exported header all derive from it; the firmware implements the fields up to the guards) ---
PARAMS = Layout(
    ("variant", 1), ("order", 1), ("k_c", 1), ("b_c", 1), ("a_c", 1), ("dt", 1),
    ("filter_position", 1), ("filter_velocity", 1), ("derivatives", 1), ("model_kind", 1),
    ("model", MAX_MODEL_PARAMS),
    ("gains", MAX_ORDER),
    ("filter_qv", 6),  # phi00, phi10, phi11, gamma0, gamma1, 1/tau of a double compartment
    ("filter_acc", 6),  # same order, for the acceleration pair
    ("adaptive", 1),  # 1: deform (RFPT); 0: q_def = q_des (plain computed torque)
    ("guards", N_GUARDS),  # the runtime guards (layout G_* of _guards)
    ("lowpass_qv", 3),  # phi, gamma, 1/tau of the first-order low-pass of lowpass_delay
    ("lowpass_acc", 3),  # same order, for the acceleration pair
    ("delay", 1),  # delay line length [samples] of lowpass_delay
    ("anti_windup", 1),  # 1: the applied input sets the previous q_def (rfpt_applied)
    ("spacing", 1),  # > 0: this sample's measured spacing [s], eq. 32 on unequal spacing
)
"""Packed RFPT parameters; ``rfpt_params_t`` in firmware/include/rfpt.h has this field order
up to ``guards`` (:data:`FIRMWARE_FIELDS`)."""
FIRMWARE_FIELDS = PARAMS.fields[:PARAMS.fields.index("guards") + 1]
"""Parameter fields the C firmware implements (``lowpass_delay`` is Python only)."""
(P_VARIANT, P_ORDER, P_K_C, P_B_C, P_A_C, P_DT, P_FILTER_POSITION, P_FILTER_VELOCITY,
 P_DERIVATIVES, P_MODEL_KIND, P_MODEL, P_GAINS, P_FILTER_QV, P_FILTER_ACC, P_ADAPTIVE,
 P_GUARDS, P_LOWPASS_QV, P_LOWPASS_ACC, P_DELAY, P_ANTI_WINDUP, P_SPACING) = PARAMS.offsets(
    *PARAMS.fields)
N_PARAMS = PARAMS.end

# --- state layout (after the diagnostics block) -----------------------------------------------
CORE = Layout(
    ("hist", HISTORY),  # positions, newest first
    ("started", 1),
    ("u_last", 1),  # last valid output
    ("def_prev", 1),  # q_def of the previous cycle
    ("integrals", MAX_ORDER - 2),  # int e, int int e, ...
    ("f_q", 2), ("f_dq", 2), ("f_qn", 2), ("f_dqn", 2), ("f_def", 2), ("f_real", 2),  # [S1, S2]
    ("missed", 1),  # consecutive non-finite samples
    ("fallback", 1),  # > 0: a divergence fault switched the adaptation off (cycles since)
    ("growth", 1),  # consecutive cycles of growing |q_def - q_des|
    ("deviation", 1),  # |q_def - q_des| of the previous cycle
    ("saturated", 1),  # consecutive saturated cycles
    ("error_hold", 1),  # 1: tracking-error guard suspended since a re-arm, until |e| is back in
    ("e_last", 1),  # e = q_ref - q_used of the latest cycle (a bumpless gain update keeps q_des)
    ("de_last", 1),  # de = dq_ref - dq_used of the latest cycle
    ("hist_dt", HISTORY - 1),  # spacings t_0 - t_1, t_1 - t_2, t_2 - t_3 of the history [s]
    ("delay_q", MAX_DELAY_SAMPLES + 1),  # delay lines of lowpass_delay
    ("delay_dq", MAX_DELAY_SAMPLES + 1),
    ("delay_def", MAX_DELAY_SAMPLES + 1),
    ("delay_real", MAX_DELAY_SAMPLES + 1),
    start=N_DIAG,
)
"""The RFPT state after the diagnostics block; ``rfpt_core_t`` in rfpt.h has this field order
up to ``hist_dt`` (the delay lines are Python only)."""
FIRMWARE_STATE_FIELDS = CORE.fields[:CORE.fields.index("hist_dt") + 1]
"""State fields of ``rfpt_core_t``."""
(S_HIST, S_STARTED, S_U_LAST, S_DEF_PREV, S_INTEGRALS, S_F_Q, S_F_DQ, S_F_QN, S_F_DQN, S_F_DEF,
 S_F_REAL, S_MISSED, S_FALLBACK, S_GROWTH, S_DEVIATION, S_SATURATED, S_ERROR_HOLD, S_E_LAST,
 S_DE_LAST, S_HIST_DT, S_DELAY_Q, S_DELAY_DQ, S_DELAY_DEF, S_DELAY_REAL) = CORE.offsets(
    *CORE.fields)
N_CORE = CORE.end
S_BACKUP = N_CORE  # N_CORE entries: the state before the cycle, to roll back a bad cycle
N_STATE = 2 * N_CORE


@dataclass(frozen=True)
class RFPTConfig:
    """Parameters of the RFPT controller (paper §2, §4; defaults: the van der Pol case).

    Attributes
    ----------
    variant : {"exact_delay", "double_compartment", "double_compartment_aligned", \
"lowpass_delay"}
        Feedback treatment (see module docstring).
    lambda_ : float
        Prescription parameter Lambda [1/s] (eq. 14), > 0.
    order : int
        Order of the kinematic prescription (eq. 7); 3 is the paper's PID-type rule.
    k_c, b_c, a_c : float
        Deformation parameters of eq. 15: ``k_c`` [acceleration units], ``b_c = +-1``,
        ``a_c`` [1 / acceleration units].
    dt : float
        Control period [s].
    tau : float
        Time constant [s] of the compartments on position and velocity (eq. 22); in
        ``lowpass_delay`` the time constant of their first-order low-passes.
    tau_acc : float or None
        Time constant [s] of the compartments (``lowpass_delay``: of the first-order
        low-passes) on the (deformed, realized) acceleration pair; ``None``: the same as
        ``tau`` (docs/conventions.md §3.4).
    delay_samples : int
        ``lowpass_delay`` only: length of the exact delay line after each low-pass, in whole
        control periods (0..``MAX_DELAY_SAMPLES``).  The default 1 with ``tau = dt`` gives a
        low-frequency delay ``tau + dt = 2 tau``, the same as the double compartment's
        (eq. 28-29), so the two treatments differ in how they filter, not in how much they
        delay.
    discretization : {"exact", "euler"}
        Discretization of the compartments; ``"euler"`` only for contrast.
    filter_position, filter_velocity : bool
        Which signals the compartments filter for the error rule (docs/conventions.md §3.10); the
        van der Pol case filters both (§4), the motor only the velocity (§4.2).
    derivatives : {"backward_difference", "measured"}
        Velocity/acceleration from eq. 32 on the sampled position, or given each cycle.
    model : {"van_der_pol", "affine"} or Model
        The approximate inverse model Psi~ (eq. 31 inverted, or eq. 33), or a user's
        (:meth:`rfpt.Model.from_function`).
    model_params : dict
        Its parameters: ``k, a, b1, b2, m`` or ``a_m, b_m`` (not used with a ``Model``,
        which carries its own).
    guards : Guards
        Runtime guards (plausibility, divergence detection); all off by default.
    anti_windup : bool
        Saturation-aware deformation (:func:`rfpt_applied`): when the input the actuator
        applied differs from the output (clipped, or forced by a fault), the next deformation
        starts from the acceleration the model maps the applied input to, so that ``q_def``
        does not run to the false fixed point ``-K_c`` under a long saturation.  Off by
        default: the paper's controller, whose healthy runs saturate at the start on the motor
        (docs/guards.md).
    """

    variant: Variant = "double_compartment"
    lambda_: float = 16.0
    order: int = 3
    k_c: float = 1.0e5
    b_c: float = -1.0
    a_c: float = 0.9e-5
    dt: float = 1.0e-3
    tau: float = 1.0e-3
    tau_acc: float | None = None
    delay_samples: int = 1
    discretization: Literal["exact", "euler"] = "exact"
    filter_position: bool = True
    filter_velocity: bool = True
    derivatives: Literal["backward_difference", "measured"] = "backward_difference"
    model: Literal["van_der_pol", "affine"] | Model = "van_der_pol"
    model_params: dict = field(default_factory=lambda: {"k": 100.0, "a": 1.0, "b1": 1.0,
                                                         "b2": 2.0, "m": 1.0})
    guards: Guards = field(default_factory=Guards)
    anti_windup: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.guards, Guards):
            raise ValueError(f"guards must be a Guards, got {type(self.guards).__name__}")
        for name in ("lambda_", "k_c", "a_c", "dt", "tau"):
            number(name, getattr(self, name), gt=0.0)
        if self.tau_acc is not None:
            number("tau_acc", self.tau_acc, gt=0.0)
        integer("delay_samples", self.delay_samples, ge=0, le=MAX_DELAY_SAMPLES)
        sign("b_c", self.b_c)
        choice("variant", self.variant, VARIANTS)
        integer("order", self.order, ge=1, le=MAX_ORDER)
        prescription_gains(self.lambda_, self.order)  # finite gains (eq. 7), or a one-line error
        choice("discretization", self.discretization, ("exact", "euler"))
        choice("derivatives", self.derivatives, DERIVATIVE_SOURCES)
        check_model(self.model, self.model_params)
        boolean("anti_windup", self.anti_windup)

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step function reads."""
        return pack_rfpt(self)


def check_model(model: str, model_params: dict) -> None:
    """Validate an approximate model's name and parameters (errors name the field); a user
    :class:`rfpt.Model` was checked when it was made."""
    if isinstance(model, Model):
        return
    choice("model", model, MODELS)
    names = MODEL_PARAMETERS[model]
    if not isinstance(model_params, dict) or set(model_params) != set(names):
        keys = sorted(model_params) if isinstance(model_params, dict) else model_params
        raise ConfigError("model_params", f"a table with exactly the keys {list(names)} "
                          f"for model {model!r}", keys)
    for name in names:
        number(f"model_params.{name}", model_params[name])


def _filter_coefficients(tau: float, dt: float, method: str) -> list[float]:
    c = discretize_compartments(tau, dt, 2, method)  # type: ignore[arg-type]
    return [c.phi[0, 0], c.phi[1, 0], c.phi[1, 1], c.gamma[0], c.gamma[1], 1.0 / tau]


def _lowpass_coefficients(tau: float, dt: float, method: str) -> list[float]:
    """One compartment (eq. 22a with output ``S_1 / tau``): the first-order low-pass."""
    c = discretize_compartments(tau, dt, 1, method)  # type: ignore[arg-type]
    return [c.phi[0, 0], c.gamma[0], 1.0 / tau]


def pack_rfpt(cfg: RFPTConfig) -> np.ndarray:
    """Flat parameter array of an :class:`RFPTConfig` (layout ``P_*`` of this module)."""
    p = np.zeros(N_PARAMS)
    p[P_VARIANT] = VARIANTS[cfg.variant]
    p[P_ORDER] = cfg.order
    p[P_K_C] = cfg.k_c
    p[P_B_C] = cfg.b_c
    p[P_A_C] = cfg.a_c
    p[P_DT] = cfg.dt
    p[P_FILTER_POSITION] = float(cfg.filter_position)
    p[P_FILTER_VELOCITY] = float(cfg.filter_velocity)
    p[P_DERIVATIVES] = DERIVATIVE_SOURCES[cfg.derivatives]
    pack_model(p, P_MODEL_KIND, P_MODEL, cfg.model, cfg.model_params, MODELS, MODEL_PARAMETERS)
    p[P_GAINS:P_GAINS + cfg.order] = prescription_gains(cfg.lambda_, cfg.order)
    p[P_FILTER_QV:P_FILTER_QV + 6] = _filter_coefficients(cfg.tau, cfg.dt, cfg.discretization)
    tau_acc = cfg.tau if cfg.tau_acc is None else cfg.tau_acc
    p[P_FILTER_ACC:P_FILTER_ACC + 6] = _filter_coefficients(tau_acc, cfg.dt, cfg.discretization)
    p[P_ADAPTIVE] = 1.0
    p[P_LOWPASS_QV:P_LOWPASS_QV + 3] = _lowpass_coefficients(cfg.tau, cfg.dt, cfg.discretization)
    p[P_LOWPASS_ACC:P_LOWPASS_ACC + 3] = _lowpass_coefficients(tau_acc, cfg.dt,
                                                               cfg.discretization)
    p[P_DELAY] = cfg.delay_samples
    p[P_GUARDS:P_GUARDS + N_GUARDS] = cfg.guards.pack()
    p[P_ANTI_WINDUP] = float(cfg.anti_windup)
    return p


def rfpt_initial_state() -> np.ndarray:
    """A fresh controller state: not started; filters and history are set at the first sample."""
    return np.zeros(N_STATE)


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
def _feed_pair(p: np.ndarray, s: np.ndarray, variant: int, def_in: float,
               real_in: float) -> tuple[float, float]:
    """The (previous deformed, realized) acceleration pair as the deformation sees it:
    through identical compartments, low-pass + delay lines, or raw (one cycle old)."""
    if variant == VARIANT_LOWPASS_DELAY:
        return (_lowpass_delay(p, P_LOWPASS_ACC, s, S_F_DEF, S_DELAY_DEF, def_in),
                _lowpass_delay(p, P_LOWPASS_ACC, s, S_F_REAL, S_DELAY_REAL, real_in))
    if variant != VARIANT_EXACT_DELAY:
        return (_filt(p, P_FILTER_ACC, s, S_F_DEF, def_in),
                _filt(p, P_FILTER_ACC, s, S_F_REAL, real_in))
    return def_in, real_in


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def rfpt_step(p: np.ndarray, s: np.ndarray, q_meas: float, dq_meas: float, ddq_meas: float,
              q_nom: float, dq_nom: float, ddq_nom: float) -> float:
    """One cycle of RFPT control; returns the control input ``Q`` and updates ``s`` in place.

    Parameters
    ----------
    p : ndarray
        From :func:`pack_rfpt`.
    s : ndarray
        From :func:`rfpt_initial_state`; diagnostics of the cycle in ``s[:N_DIAG]``.
    q_meas : float
        Sampled position at this control instant.
    dq_meas, ddq_meas : float
        Measured velocity and acceleration; read only with ``derivatives = "measured"``.
    q_nom, dq_nom, ddq_nom : float
        Nominal trajectory and its derivatives at this instant.
    """
    variant = int(p[P_VARIANT])
    source = int(p[P_DERIVATIVES])
    fault = FAULT_NONE
    finite = measurement_is_finite(source, q_meas, dq_meas, ddq_meas)
    plausible = finite and not (s[S_STARTED] != 0.0 and implausible_jump(
        q_meas, s[S_HIST], s[S_HIST + 1], p[P_GUARDS + G_MAX_JUMP]))
    if not plausible:
        s[S_MISSED] += 1.0
        if s[S_STARTED] == 0.0 or s[S_MISSED] > MAX_SUBSTITUTED:
            s[S_STARTED] = 0.0
            s[D_FAULT] = FAULT_MEASUREMENT_LOST
            return s[S_U_LAST]
        q_meas = 2.0 * s[S_HIST] - s[S_HIST + 1]
        dq_meas = s[D_DQ_RAW]
        ddq_meas = s[D_DDQ_RAW]
        fault = FAULT_NONFINITE_MEASUREMENT if not finite else FAULT_IMPLAUSIBLE_MEASUREMENT
    else:
        s[S_MISSED] = 0.0
    dt = p[P_DT]
    order = int(p[P_ORDER])
    filtered = variant != VARIANT_EXACT_DELAY
    aligned = variant == VARIANT_DOUBLE_COMPARTMENT_ALIGNED
    lowpass = variant == VARIANT_LOWPASS_DELAY
    first = s[S_STARTED] == 0.0
    if first:
        # quiet past (docs/conventions.md §3.5): history at the first sample, position
        # filters at rest; after a measurement loss the history is seeded with the last
        # velocity estimate instead (0 at the very first start: the quiet past itself)
        for i in range(HISTORY):
            s[S_HIST + i] = restart_history(q_meas, s[D_DQ_RAW], dt, i)
        for i in range(HISTORY - 1):
            s[S_HIST_DT + i] = dt
        _rest(p, P_FILTER_QV, s, S_F_Q, q_meas)
        _rest(p, P_FILTER_QV, s, S_F_QN, q_nom)
        _rest(p, P_FILTER_QV, s, S_F_DQN, dq_nom)
        if lowpass:  # quiet past: position at rest at q(0), the others at 0
            _lowpass_delay_rest(p, P_LOWPASS_QV, s, S_F_Q, S_DELAY_Q, q_meas)
            _lowpass_delay_rest(p, P_LOWPASS_QV, s, S_F_DQ, S_DELAY_DQ, 0.0)
            _lowpass_delay_rest(p, P_LOWPASS_ACC, s, S_F_DEF, S_DELAY_DEF, 0.0)
            _lowpass_delay_rest(p, P_LOWPASS_ACC, s, S_F_REAL, S_DELAY_REAL, 0.0)
    # keep the pre-cycle state to roll back if the result is not finite (no allocation; the
    # delay lines only where the variant has them)
    n_backup = N_CORE if lowpass else S_DELAY_Q
    for i in range(n_backup):
        s[S_BACKUP + i] = s[i]
    push_position_at(s, S_HIST, q_meas)
    if p[P_SPACING] > 0.0 and source != DERIVATIVES_MEASURED:
        # measured instants: eq. 32a on the unequal spacing, eq. 32b per nominal cycle (the
        # error integral keeps the nominal dt too: integrating over the measured spacing made
        # the jittered motor loop worse; docs/conventions.md §3.11)
        s[S_HIST_DT + 2] = s[S_HIST_DT + 1]
        s[S_HIST_DT + 1] = s[S_HIST_DT]
        s[S_HIST_DT] = p[P_SPACING]
        dq_raw, ddq_raw = estimate_derivatives_timed_at(s, S_HIST, S_HIST_DT, dt)
    else:
        dq_raw, ddq_raw = estimate_derivatives_at(s, S_HIST, dt, source, dq_meas, ddq_meas)

    filter_q = filtered and p[P_FILTER_POSITION] != 0.0
    filter_dq = filtered and p[P_FILTER_VELOCITY] != 0.0
    if lowpass:
        q_used = _lowpass_delay(p, P_LOWPASS_QV, s, S_F_Q, S_DELAY_Q, q_meas) if filter_q \
            else q_meas
        dq_used = _lowpass_delay(p, P_LOWPASS_QV, s, S_F_DQ, S_DELAY_DQ, dq_raw) if filter_dq \
            else dq_raw
    else:
        q_used = _filt(p, P_FILTER_QV, s, S_F_Q, q_meas) if filter_q else q_meas
        dq_used = _filt(p, P_FILTER_QV, s, S_F_DQ, dq_raw) if filter_dq else dq_raw
    q_ref = q_nom
    dq_ref = dq_nom
    if aligned:
        if filter_q:
            q_ref = _filt(p, P_FILTER_QV, s, S_F_QN, q_nom)
        if filter_dq:
            dq_ref = _filt(p, P_FILTER_QV, s, S_F_DQN, dq_nom)

    e = q_ref - q_used
    de = dq_ref - dq_used
    integrate_error_at(s, S_INTEGRALS, e, dt, max(order - 2, 0))
    ddq_des = desired_acceleration_at(ddq_nom, de, e, s, S_INTEGRALS, p, P_GAINS, order)

    fallback = s[S_FALLBACK] != 0.0
    if first or p[P_ADAPTIVE] == 0.0 or fallback:
        # initial condition of eq. 15; plain CTC; the fallback after a divergence fault
        ddq_def = ddq_des
        def_used = ddq_des
        real_used = ddq_raw
        if fallback:
            fault = FAULT_ADAPTATION_OFF
            # keep the pair's filters current, so that a re-armed deformation starts on
            # the recent past
            _feed_pair(p, s, variant, s[S_DEF_PREV], ddq_raw)
            s[S_FALLBACK] += 1.0
            rearm = p[P_GUARDS + G_REARM_CYCLES]
            if rearm > 0.0 and s[S_FALLBACK] > rearm:  # adaptation back on next cycle
                s[S_FALLBACK] = 0.0
                s[S_GROWTH] = 0.0
                s[S_SATURATED] = 0.0
                # the fallback's own tracking error must not trip the re-armed deformation:
                # the tracking-error guard waits until |e| is back within its bound
                s[S_ERROR_HOLD] = 1.0
    elif fault != FAULT_NONE:
        # a substituted sample tells nothing about the realized acceleration: hold q_def
        ddq_def = s[S_DEF_PREV]
        def_used = s[D_DDQ_DEF_USED]
        real_used = s[D_DDQ_REAL_USED]
    else:
        def_used, real_used = _feed_pair(p, s, variant, s[S_DEF_PREV], ddq_raw)
        ddq_def = deformation(def_used, real_used, ddq_des, p[P_K_C], p[P_B_C], p[P_A_C])
        # divergence guards on the deformation (off: infinite bounds never trip)
        deviation = abs(ddq_def - ddq_des)
        s[S_GROWTH] = growth_count(deviation, s[S_DEVIATION], s[S_GROWTH],
                                   p[P_GUARDS + G_GROWTH_FLOOR])
        s[S_DEVIATION] = deviation
        if deformation_out_of_bounds(ddq_def, ddq_des, p[P_GUARDS + G_MAX_DEFORMATION]):
            fault = FAULT_DEFORMATION_BOUND
        elif s[S_GROWTH] >= p[P_GUARDS + G_GROWTH_CYCLES]:
            fault = FAULT_DEFORMATION_DIVERGING
        elif tracking_error_trips(e, p[P_GUARDS + G_MAX_ERROR], s[S_ERROR_HOLD]):
            fault = FAULT_TRACKING_ERROR
        if abs(e) <= p[P_GUARDS + G_MAX_ERROR]:
            s[S_ERROR_HOLD] = 0.0
        if fault != FAULT_NONE:  # a divergence fault: computed torque from this cycle on
            s[S_FALLBACK] = 1.0
            ddq_def = ddq_des

    u = inverse_model_at(int(p[P_MODEL_KIND]), p, P_MODEL, ddq_def, dq_used, q_used)
    s[S_SATURATED] = saturation_count(u, p[P_GUARDS + G_U_LIMIT], s[S_SATURATED])
    if s[S_SATURATED] > p[P_GUARDS + G_MAX_SATURATED] and s[S_FALLBACK] == 0.0 \
            and p[P_ADAPTIVE] != 0.0:
        s[S_FALLBACK] = 1.0
        fault = FAULT_SATURATED
        ddq_def = ddq_des
        u = inverse_model_at(int(p[P_MODEL_KIND]), p, P_MODEL, ddq_def, dq_used, q_used)
    if not (math.isfinite(u) and math.isfinite(ddq_def)):
        for i in range(n_backup):
            s[i] = s[S_BACKUP + i]
        s[D_FAULT] = FAULT_NONFINITE_OUTPUT
        return s[S_U_LAST]

    s[S_STARTED] = 1.0
    s[S_DEF_PREV] = ddq_def
    s[S_U_LAST] = u
    s[S_E_LAST] = e
    s[S_DE_LAST] = de
    s[D_Q_USED] = q_used
    s[D_DQ_RAW] = dq_raw
    s[D_DQ_USED] = dq_used
    s[D_DDQ_RAW] = ddq_raw
    s[D_DDQ_REAL_USED] = real_used
    s[D_DDQ_DES] = ddq_des
    s[D_DDQ_DEF] = ddq_def
    s[D_DDQ_DEF_USED] = def_used
    s[D_FAULT] = fault
    return u


@njit(cache=True, error_model="numpy")
def invert_model(p: np.ndarray, u: float, dq: float, q: float, ddq_at: float) -> float:
    """The acceleration a user's approximate model maps the input ``u`` to: eq. 3b
    (``Psi~(ddq, dq, q) = u``) solved for ``ddq`` by the secant method on the model's inverse,
    from ``ddq_at`` and ``ddq_at + 1``.

    Exact in one step (to rounding) for a model affine in ``ddq``, as eq. 31 and 33 are; a
    nonlinear one iterates until the model's input at the result is within
    ``MODEL_INVERSION_TOLERANCE * (1 + |u|)`` of ``u``, at most
    ``MODEL_INVERSION_ITERATIONS`` steps; NaN if it does not get there (a model flat in
    ``ddq``, or not monotonic near ``ddq_at``).  Mirrors ``model_acceleration`` of
    firmware/src/rfpt.c with a ``model_fn`` hook.
    """
    kind = int(p[P_MODEL_KIND])
    xa = ddq_at
    ua = inverse_model_at(kind, p, P_MODEL, xa, dq, q)
    xb = ddq_at + 1.0
    ub = inverse_model_at(kind, p, P_MODEL, xb, dq, q)
    for _ in range(MODEL_INVERSION_ITERATIONS):
        x = xa + (u - ua) * (xb - xa) / (ub - ua)
        ux = inverse_model_at(kind, p, P_MODEL, x, dq, q)
        if abs(ux - u) <= MODEL_INVERSION_TOLERANCE * (1.0 + abs(u)):
            return x
        xa = xb
        ua = ub
        xb = x
        ub = ux
    return math.nan


@njit(cache=True, error_model="numpy", inline="always")
def model_acceleration_of(p: np.ndarray, u: float, dq: float, q: float,
                          ddq_at: float) -> float:
    """The acceleration the approximate model maps the input ``u`` to (eq. 3b inverted): the
    closed form of a built-in model (:func:`rfpt.plants.model_acceleration_at`), or a user
    model's inverse solved numerically from ``ddq_at`` (:func:`invert_model`)."""
    kind = int(p[P_MODEL_KIND])
    if kind == MODEL_VAN_DER_POL or kind == MODEL_AFFINE:
        return model_acceleration_at(kind, p, P_MODEL, u, dq, q)
    return invert_model(p, u, dq, q, ddq_at)


@njit(cache=True, error_model="numpy", inline="always")
def applied_deformation(p: np.ndarray, s: np.ndarray, u_applied: float) -> float:
    """The deformed acceleration the applied input answers: the approximate model's
    acceleration (eq. 3b inverted, :func:`model_acceleration_of`) for ``u_applied`` at the
    velocity and position the cycle used (a user model's solved from the previous
    ``q_def``)."""
    return model_acceleration_of(p, u_applied, s[D_DQ_USED], s[D_Q_USED], s[S_DEF_PREV])


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def rfpt_applied(p: np.ndarray, s: np.ndarray, u_applied: float) -> None:
    """Tell the controller the input the actuator applied after its latest cycle.

    Saturation-aware deformation (RFPT anti-windup, issue 13 item 5): when ``anti_windup`` is
    on and ``u_applied`` differs from the cycle's output, the previous deformed acceleration
    of the next cycle is :func:`applied_deformation` -- the realized acceleration then answers
    what was applied, and the iteration (eq. 15) does not integrate the part of ``q_def`` the
    actuator never delivered (which parks it at ``-K_c`` under a long saturation).  An equal
    or non-finite ``u_applied``, a controller not started, or ``anti_windup`` off change
    nothing (healthy unsaturated runs are bit-identical with it on and off).
    """
    if p[P_ANTI_WINDUP] == 0.0 or s[S_STARTED] == 0.0 or u_applied == s[S_U_LAST] \
            or not math.isfinite(u_applied):
        return
    ddq = applied_deformation(p, s, u_applied)
    if math.isfinite(ddq):
        s[S_DEF_PREV] = ddq


@njit(cache=True, error_model="numpy")
def rfpt_start_from(p: np.ndarray, s: np.ndarray, u_now: float, q: float, dq: float,
                    ddq: float, q_nom: float, dq_nom: float, ddq_nom: float,
                    u_prev: float) -> float:
    """Bumpless start (issue 13 item 6): the state of a controller that has been running and
    output ``u_now`` at this instant (switching from another controller mid-motion).

    Every part of the state is put where RFPT's own run along the present motion would have
    left it (docs/guards.md, "Bumpless start"):

    - the eq. 32 history is the motion through ``q`` whose eq. 32a/32b estimates are ``dq``
      and ``ddq``, changing its acceleration at the rate ``r`` (below; :func:`motion_history`);
    - every compartment (low-pass and delay line of ``lowpass_delay``) is in the steady state
      of its own discrete recursion under the ramp of its input (:func:`_ramp`,
      :func:`_lowpass_delay_ramp`): position at ``dq``, velocity at ``ddq``, the nominal
      ones at ``dq_nom``, ``ddq_nom``, the (deformed, realized) acceleration pair at the rate
      ``r`` of the model's acceleration of the output (below);
    - the previous deformed acceleration ``q_def`` is the one the approximate model maps
      ``u_now`` to (:func:`applied_deformation`, eq. 3b inverted), so the output of the
      instant is ``u_now``;
    - the realized acceleration is ``ddq`` (an estimate of what the plant does now, e.g. eq.
      32b; NaN: assume the model is right, ``ddq = q_def``);
    - ``r`` is the rate of ``q_def`` the other controller's outputs show:
      ``(q_def - q_def(u_prev)) / dt`` with ``q_def(u_prev)`` the model's acceleration of its
      previous output ``u_prev`` one cycle back along the motion (NaN: unknown, ``r = 0``); the
      realized acceleration is taken to change at the same rate;
    - the tracking-error guard is suspended until ``|e|`` is back within its bound (the other
      controller's error is not RFPT's fault), as after a re-arm;
    - the first error integral (order >= 3; lower orders have none) makes the desired
      acceleration (eq. 14) ``q_real + m``, where ``m`` is the standing mismatch at which eq. 15
      advances ``q_def`` by ``r dt`` in the next cycle (:func:`rfpt.blocks.deformation_mismatch`;
      ``m = 0`` for ``r = 0``: the fixed point).  The deformation then continues at the
      output's rate instead of starting from rest, and the next outputs differ from ``u_now``
      by about one cycle's change.

    Returns ``u_now``; NaN, the state left not started, when a user model's inverse does not
    reach ``u_now`` (:func:`invert_model`).
    """
    variant = int(p[P_VARIANT])
    order = int(p[P_ORDER])
    dt = p[P_DT]
    lowpass = variant == VARIANT_LOWPASS_DELAY
    s[:] = 0.0
    real_known = math.isfinite(ddq)
    rate = ddq if real_known else 0.0
    filter_q = variant != VARIANT_EXACT_DELAY and p[P_FILTER_POSITION] != 0.0
    filter_dq = variant != VARIANT_EXACT_DELAY and p[P_FILTER_VELOCITY] != 0.0
    q_used = q
    dq_used = dq
    q_ref = q_nom
    dq_ref = dq_nom
    # mid-motion: every compartment as it is after following its input's ramp for a while
    if lowpass:
        q_lag = _lowpass_delay_ramp(p, P_LOWPASS_QV, s, S_F_Q, S_DELAY_Q, q, dq)
        dq_lag = _lowpass_delay_ramp(p, P_LOWPASS_QV, s, S_F_DQ, S_DELAY_DQ, dq, rate)
    else:
        q_lag = _ramp(p, P_FILTER_QV, s, S_F_Q, q, dq)
        dq_lag = _ramp(p, P_FILTER_QV, s, S_F_DQ, dq, rate)
        qn_lag = _ramp(p, P_FILTER_QV, s, S_F_QN, q_nom, dq_nom)
        dqn_lag = _ramp(p, P_FILTER_QV, s, S_F_DQN, dq_nom, ddq_nom)
        if variant == VARIANT_DOUBLE_COMPARTMENT_ALIGNED:
            if filter_q:
                q_ref = qn_lag
            if filter_dq:
                dq_ref = dqn_lag
    if filter_q:
        q_used = q_lag
    if filter_dq:
        dq_used = dq_lag
    s[D_Q_USED] = q_used
    s[D_DQ_USED] = dq_used
    ddq0 = applied_deformation(p, s, u_now)  # (S_DEF_PREV = 0: a user model solved from 0)
    if not math.isfinite(ddq0):  # a user model that does not reach u_now: not started
        s[:] = 0.0
        return math.nan
    real = ddq if real_known else ddq0
    # the rate of q_def the other controller's outputs show (one cycle back along the ramps)
    r_def = 0.0
    if math.isfinite(u_prev):
        ddq_prev = model_acceleration_of(p, u_prev, dq_used - dt * rate, q_used - dt * dq,
                                         0.0)
        r_def = (ddq0 - ddq_prev) / dt
        if not math.isfinite(r_def):
            r_def = 0.0
    for i in range(HISTORY):
        s[S_HIST + i] = motion_history(q, dq, rate, r_def, dt, i)
    for i in range(HISTORY - 1):
        s[S_HIST_DT + i] = dt
    # the pair as the next cycle's deformation will see it, and the pair filters' state
    def_next = ddq0
    real_next = real + dt * r_def
    if lowpass:
        def_next = _lowpass_delay_ramp(p, P_LOWPASS_ACC, s, S_F_DEF, S_DELAY_DEF, ddq0, r_def)
        real_next = _lowpass_delay_ramp(p, P_LOWPASS_ACC, s, S_F_REAL, S_DELAY_REAL,
                                        real_next, r_def)
        _lowpass_delay_ramp(p, P_LOWPASS_ACC, s, S_F_DEF, S_DELAY_DEF, ddq0 - dt * r_def, r_def)
        _lowpass_delay_ramp(p, P_LOWPASS_ACC, s, S_F_REAL, S_DELAY_REAL, real, r_def)
    elif variant != VARIANT_EXACT_DELAY:
        def_next = _ramp(p, P_FILTER_ACC, s, S_F_DEF, ddq0, r_def)
        real_next = _ramp(p, P_FILTER_ACC, s, S_F_REAL, real_next, r_def)
        _ramp(p, P_FILTER_ACC, s, S_F_DEF, ddq0 - dt * r_def, r_def)
        _ramp(p, P_FILTER_ACC, s, S_F_REAL, real, r_def)
    # the desired acceleration at which eq. 15 advances q_def by r dt next cycle, one cycle
    # back (it changes at the realized acceleration's rate)
    m = deformation_mismatch(def_next, ddq0 + dt * r_def, p[P_K_C], p[P_B_C], p[P_A_C])
    if not math.isfinite(m):
        m = 0.0
    target = real_next + m - dt * r_def
    e = q_ref - q_used
    de = dq_ref - dq_used
    ddq_des = desired_acceleration_at(ddq_nom, de, e, s, S_INTEGRALS, p, P_GAINS, order)
    if order >= 3:
        s[S_INTEGRALS] = (target - ddq_des) / p[P_GAINS + 2]
        ddq_des = desired_acceleration_at(ddq_nom, de, e, s, S_INTEGRALS, p, P_GAINS, order)
    s[S_STARTED] = 1.0
    # the other controller's tracking error must not trip the tracking-error guard: it waits
    # until |e| is back within its bound, as after a re-arm
    s[S_ERROR_HOLD] = 1.0
    s[S_U_LAST] = u_now
    s[S_DEF_PREV] = ddq0
    s[S_E_LAST] = e
    s[S_DE_LAST] = de
    s[S_DEVIATION] = abs(ddq0 - ddq_des)
    s[D_DQ_RAW] = dq
    s[D_DDQ_RAW] = real
    s[D_DDQ_REAL_USED] = real
    s[D_DDQ_DES] = ddq_des
    s[D_DDQ_DEF] = ddq0
    s[D_DDQ_DEF_USED] = ddq0
    s[D_FAULT] = FAULT_NONE
    return u_now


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
    (as :func:`_ramp`); returns the delay line's output of that instant."""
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
def _rescale(s: np.ndarray, soff: int, n: int, factor: float) -> None:
    for i in range(n):
        s[soff + i] *= factor


@njit(cache=True, error_model="numpy")
def rfpt_rederive(p_old: np.ndarray, p_new: np.ndarray, s: np.ndarray) -> None:
    """Carry a running state over to new parameters without a jump in the output (issue 13
    item 6): every compartment's (low-pass's) content is scaled by ``tau_new / tau_old``, so
    that its output ``S / tau`` (eq. 29) is unchanged; the integrals the new order does not
    use are cleared; and the first error integral absorbs the change of the prescription gains,
    so that the desired acceleration (eq. 14) at the latest errors is unchanged (order >= 3 in
    both blocks).  History, deformation and guard counters are kept."""
    order_old = int(p_old[P_ORDER])
    order_new = int(p_new[P_ORDER])
    if s[S_STARTED] == 0.0:
        for i in range(max(order_new - 2, 0), MAX_ORDER - 2):
            s[S_INTEGRALS + i] = 0.0
        return
    lowpass = int(p_new[P_VARIANT]) == VARIANT_LOWPASS_DELAY
    if lowpass:
        f_qv = p_old[P_LOWPASS_QV + 2] / p_new[P_LOWPASS_QV + 2]
        f_acc = p_old[P_LOWPASS_ACC + 2] / p_new[P_LOWPASS_ACC + 2]
        _rescale(s, S_F_Q, 1, f_qv)
        _rescale(s, S_F_DQ, 1, f_qv)
        _rescale(s, S_F_DEF, 1, f_acc)
        _rescale(s, S_F_REAL, 1, f_acc)
    else:
        f_qv = p_old[P_FILTER_QV + 5] / p_new[P_FILTER_QV + 5]
        f_acc = p_old[P_FILTER_ACC + 5] / p_new[P_FILTER_ACC + 5]
        _rescale(s, S_F_Q, 2, f_qv)
        _rescale(s, S_F_DQ, 2, f_qv)
        _rescale(s, S_F_DEF, 2, f_acc)
        _rescale(s, S_F_REAL, 2, f_acc)
    f_qvn = p_old[P_FILTER_QV + 5] / p_new[P_FILTER_QV + 5]
    _rescale(s, S_F_QN, 2, f_qvn)
    _rescale(s, S_F_DQN, 2, f_qvn)
    e = s[S_E_LAST]
    de = s[S_DE_LAST]
    before = desired_acceleration_at(0.0, de, e, s, S_INTEGRALS, p_old, P_GAINS, order_old)
    for i in range(max(order_new - 2, 0), MAX_ORDER - 2):
        s[S_INTEGRALS + i] = 0.0
    if order_old >= 3 and order_new >= 3:
        after = desired_acceleration_at(0.0, de, e, s, S_INTEGRALS, p_new, P_GAINS, order_new)
        s[S_INTEGRALS] += (before - after) / p_new[P_GAINS + 2]
