"""The RFPT controller's flat layouts for 1..n joints: the codes of its options and the
packed parameters and state that the compiled cycle (``rfpt.controllers._rfpt``) reads
(docs/architecture.md); declared once, and the C structs of firmware/include/rfpt.h follow them.

Parameters: a global block (``PARAMS``), one block per joint (``JOINT_PARAMS``), then the
vector model's parameters (``model_size`` entries).  State: one block per joint
(``JOINT_STATE``; its first ``N_DIAG`` entries are that joint's diagnostics, so joint 0's are at
``s[0:N_DIAG]`` as every controller's are), the global block (``STATE``), the delay lines of
``lowpass_delay`` per joint (``DELAYS``), four scratch vectors for model calls, and the
rollback copy.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._layout import Layout
from ..blocks import MAX_ORDER
from ..plants import MODEL_AFFINE, MODEL_VAN_DER_POL
from ..plants._rigid_body_layout import work_size
from ._common import DIAGNOSTICS, HISTORY, N_DIAG
from ._guards import GLOBAL_GUARDS, JOINT_GUARDS

_IMPORTED = frozenset(globals())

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
DEFORMATION_COMPONENTWISE = 0
DEFORMATION_PROJECTION = 1
DEFORMATIONS = {"componentwise": DEFORMATION_COMPONENTWISE,
                "projection": DEFORMATION_PROJECTION}
"""Eq. 15 on each joint, or the MIMO projection form (docs/robots.md §1, eqs. 2.7-2.10)."""
SIGMOID_TANH = 0
SIGMOID_RATIONAL = 1
SIGMOIDS = {"tanh": SIGMOID_TANH, "rational": SIGMOID_RATIONAL}

MAX_JOINTS = 64
"""Most joints of one controller (C: the compile-time ``RFPT_MAX_JOINTS``)."""
MAX_DELAY_SAMPLES = 16
"""Longest exact delay line of the ``lowpass_delay`` variant [samples]."""

# --- approximate models ---------------------------------------------------------------------
MODEL_JOINTS = 0
"""Each joint its own built-in one-axis model (``JOINT_MODELS``; the paper's eq. 31 or 33)."""
MODEL_ARM2 = 1
"""The closed-form benchmark arm (two joints, docs/robots.md §3)."""
MODEL_USER = 2
"""A user's compiled model, called through the cycle's ``model_fn`` argument."""
MODEL_PYTHON = 3
"""A model called in Python from the compiled cycle (a ``rfpt.Model`` numba cannot
compile, or a robot model object with ``inverse_dynamics``, e.g. Pinocchio)."""
MODEL_NONE = 4
"""No model: the cycle outputs the deformed accelerations (the caller applies its model)."""
MODEL_TABLE = 5
"""A rigid-body table (``rfpt.plants._rigid_body``): its packed data are the vector model's
parameters, the compiled RNEA its inverse, CRBA and Cholesky its forward dynamics."""
MODEL_KINDS = {"joints": MODEL_JOINTS, "arm2": MODEL_ARM2, "user": MODEL_USER,
               "python": MODEL_PYTHON, "none": MODEL_NONE, "table": MODEL_TABLE}

JOINT_MODELS = {"van_der_pol": MODEL_VAN_DER_POL, "affine": MODEL_AFFINE}
"""The built-in one-axis models (their parameters per joint, ``MAX_MODEL_PARAMS`` entries)."""
MODELS = JOINT_MODELS
MODEL_PARAMETERS = {"van_der_pol": ("k", "a", "b1", "b2", "m"), "affine": ("a_m", "b_m")}
MAX_MODEL_PARAMS = 5
MODEL_INVERSION_ITERATIONS = 20
"""Most secant (one joint) or Newton (n joints) steps solving a model's inverse for the
acceleration (``rfpt.controllers._models.model_accelerations``;
``RFPT_MODEL_INVERSION_ITERATIONS`` in rfpt.h)."""
MODEL_INVERSION_TOLERANCE = 1.0e-9
"""Its stopping rule: every joint's model input within this times ``1 + |u_j|`` of ``u_j``
(``RFPT_MODEL_INVERSION_TOLERANCE`` in rfpt.h)."""

# --- parameter layout ---------------------------------------------------------------------
PARAMS = Layout(
    ("n_joints", 1), ("variant", 1), ("order", 1), ("deformation", 1), ("sigmoid", 1),
    ("k_c", 1), ("b_c", 1), ("a_c", 1), ("h_limit", 1), ("dt", 1),
    ("filter_position", 1), ("filter_velocity", 1), ("derivatives", 1),
    ("adaptive", 1),  # 1: deform (RFPT); 0: q_def = q_des (plain computed torque)
    ("anti_windup", 1),  # 1: the applied input sets the previous q_def (rfpt_applied)
    ("delay", 1),  # delay line length [samples] of lowpass_delay
    ("spacing", 1),  # > 0: this sample's measured spacing [s], eq. 32 on unequal spacing
    ("model_kind", 1),  # MODEL_* above
    ("model_size", 1),  # entries of the vector model's parameters (after the joint blocks)
    ("model_ref", 1),  # MODEL_PYTHON: the model's key in rfpt.plants._pymodel's registry
    ("guards", GLOBAL_GUARDS.size),  # the guards over all joints (layout GG_* of _guards)
)
"""Global parameters (``rfpt_params_t`` of firmware/include/rfpt.h)."""
(P_N, P_VARIANT, P_ORDER, P_DEFORMATION, P_SIGMOID, P_K_C, P_B_C, P_A_C, P_H_LIMIT, P_DT,
 P_FILTER_POSITION, P_FILTER_VELOCITY, P_DERIVATIVES, P_ADAPTIVE, P_ANTI_WINDUP, P_DELAY,
 P_SPACING, P_MODEL_KIND, P_MODEL_SIZE, P_MODEL_REF, P_GUARDS) = PARAMS.offsets(*PARAMS.fields)
P_JOINTS = PARAMS.end

JOINT_PARAMS = Layout(
    ("gains", MAX_ORDER),  # C(n, l) Lambda^l, l = 1..order (eq. 7, 14)
    ("filter_qv", 6),  # phi00, phi10, phi11, gamma0, gamma1, 1/tau of a double compartment
    ("filter_acc", 6),  # same order, for the acceleration pair
    ("lowpass_qv", 3),  # phi, gamma, 1/tau of the first-order low-pass of lowpass_delay
    ("lowpass_acc", 3),  # same order, for the acceleration pair
    ("model_kind", 1),  # MODEL_JOINTS: the joint's built-in model (JOINT_MODELS)
    ("model", MAX_MODEL_PARAMS),
    ("guards", JOINT_GUARDS.size),  # the joint's guard bounds (layout JG_* of _guards)
)
"""Parameters of one joint, at ``P_JOINTS + j * PJ_SIZE`` (``rfpt_joint_params_t``)."""
(PJ_GAINS, PJ_FILTER_QV, PJ_FILTER_ACC, PJ_LOWPASS_QV, PJ_LOWPASS_ACC, PJ_MODEL_KIND, PJ_MODEL,
 PJ_GUARDS) = JOINT_PARAMS.offsets(*JOINT_PARAMS.fields)
PJ_SIZE = JOINT_PARAMS.size

# --- state layout ---------------------------------------------------------------------------
JOINT_STATE = Layout(
    *((name, 1) for name in DIAGNOSTICS.fields),  # the joint's diagnostics of the cycle
    ("hist", HISTORY),  # positions, newest first
    ("u_last", 1),  # last valid output
    ("def_prev", 1),  # q_def of the previous cycle
    ("integrals", MAX_ORDER - 2),  # int e, int int e, ...
    ("f_q", 2), ("f_dq", 2), ("f_qn", 2), ("f_dqn", 2), ("f_def", 2), ("f_real", 2),  # [S1, S2]
    ("missed", 1),  # consecutive non-finite (or implausible) samples
    ("e_last", 1),  # e = q_ref - q_used of the latest cycle (a bumpless update keeps q_des)
    ("de_last", 1),  # de = dq_ref - dq_used of the latest cycle
    ("q_in", 1), ("dq_in", 1), ("ddq_in", 1),  # the cycle's sample, or its substitute
    ("sample_fault", 1),  # the joint's front-end fault of the cycle (substituted sample)
    ("qn_hist", 2),  # the nominal q_N of the cycle and of the previous one (or substitutes)
    ("dqn_in", 1), ("ddqn_in", 1),  # the cycle's nominal dq_N, ddq_N (or the last plausible)
    ("nominal_missed", 1),  # consecutive non-finite (or implausible) nominal samples
)
"""State of one joint, at ``j * SJ_SIZE`` (``rfpt_joint_state_t``)."""
(SJ_HIST, SJ_U_LAST, SJ_DEF_PREV, SJ_INTEGRALS, SJ_F_Q, SJ_F_DQ, SJ_F_QN, SJ_F_DQN, SJ_F_DEF,
 SJ_F_REAL, SJ_MISSED, SJ_E_LAST, SJ_DE_LAST, SJ_Q_IN, SJ_DQ_IN, SJ_DDQ_IN,
 SJ_SAMPLE_FAULT, SJ_QN_HIST, SJ_DQN_IN, SJ_DDQN_IN,
 SJ_NOMINAL_MISSED) = JOINT_STATE.offsets(*JOINT_STATE.fields[N_DIAG:])
SJ_SIZE = JOINT_STATE.size

STATE = Layout(
    ("started", 1),
    ("fallback", 1),  # > 0: a divergence fault switched the adaptation off (cycles since)
    ("growth", 1),  # consecutive cycles of growing max_j |q_def_j - q_des_j|
    ("deviation", 1),  # max_j |q_def_j - q_des_j| of the previous cycle
    ("saturated", 1),  # consecutive saturated cycles (some |u_j| >= its u_limit)
    ("error_hold", 1),  # 1: tracking-error guard suspended since a re-arm, until |e| is back in
    ("substituted", 1),  # 1: some joint's sample was substituted in the latest cycle
    ("h_norm", 1),  # |h| of the latest projection-form deformation
    ("fault", 1),  # fault code of the cycle (FAULT_NONE when healthy)
    ("hist_dt", HISTORY - 1),  # spacings t_0 - t_1, t_1 - t_2, t_2 - t_3 of the history [s]
)
"""The global state after the joint blocks, at ``n * SJ_SIZE`` (``rfpt_global_state_t``)."""
(G_STARTED, G_FALLBACK, G_GROWTH, G_DEVIATION, G_SATURATED, G_ERROR_HOLD, G_SUBSTITUTED,
 G_H_NORM, G_FAULT, G_HIST_DT) = STATE.offsets(*STATE.fields)
G_SIZE = STATE.size

DELAYS = Layout(("delay_q", MAX_DELAY_SAMPLES + 1), ("delay_dq", MAX_DELAY_SAMPLES + 1),
                ("delay_def", MAX_DELAY_SAMPLES + 1), ("delay_real", MAX_DELAY_SAMPLES + 1))
"""The delay lines of ``lowpass_delay`` of one joint (Python only)."""
DL_Q, DL_DQ, DL_DEF, DL_REAL = DELAYS.offsets(*DELAYS.fields)
DL_SIZE = DELAYS.size
N_SCRATCH = 4
"""Contiguous vectors (accelerations, velocities, positions, inputs) for a model call; the
workspace of a numerical model inverse (``4 n + n^2`` entries) follows them."""


def scratch_size(n: int) -> int:
    """Entries of the scratch region for ``n`` joints: the model-call vectors and the
    inverse's workspace (``_models.model_accelerations``)."""
    return (N_SCRATCH + 4) * n + n * n


def global_offset(n: int) -> int:
    """Offset of the global state block for ``n`` joints."""
    return n * SJ_SIZE


def delays_offset(n: int) -> int:
    """Offset of the delay lines for ``n`` joints."""
    return n * SJ_SIZE + G_SIZE


def scratch_offset(n: int) -> int:
    """Offset of the model-call scratch vectors for ``n`` joints."""
    return n * (SJ_SIZE + DL_SIZE) + G_SIZE


def backup_offset(n: int) -> int:
    """Offset of the rollback copy for ``n`` joints (it copies ``[0, scratch_offset(n))``)."""
    return scratch_offset(n) + scratch_size(n)


def model_work_offset(n: int) -> int:
    """Offset of the table model's scratch (``model_work_size(n)`` entries; Python only)."""
    return backup_offset(n) + scratch_offset(n)


def model_work_size(n: int) -> int:
    """Entries of the table model's scratch for ``n`` joints (``MODEL_TABLE``: the compiled
    RNEA's and forward dynamics' ``work_size(n)`` of ``rfpt.plants._rigid_body_layout``)."""
    return work_size(n)


def n_state(n: int) -> int:
    """Length of the state array for ``n`` joints."""
    return model_work_offset(n) + model_work_size(n)


def n_params(n: int, model_size: int = 0) -> int:
    """Length of the parameter array for ``n`` joints and ``model_size`` model entries."""
    return P_JOINTS + n * PJ_SIZE + model_size


def model_offset(n: int) -> int:
    """Offset of the vector model's parameters for ``n`` joints."""
    return P_JOINTS + n * PJ_SIZE



def rfpt_initial_state(n: int = 1) -> np.ndarray:
    """A fresh controller state for ``n`` joints: not started; filters and history are set at
    the first sample."""
    return np.zeros(n_state(n))


FIRMWARE_FIELDS = PARAMS.fields
"""Global parameter fields the C firmware implements (``rfpt_params_t``)."""
FIRMWARE_JOINT_FIELDS = JOINT_PARAMS.fields[:JOINT_PARAMS.fields.index("lowpass_qv")] + [
    "model_kind", "model", "guards"]
"""Per-joint parameter fields of ``rfpt_joint_params_t`` (the low-passes of ``lowpass_delay``
are Python only)."""

__all__ = sorted(name for name in globals() if name not in _IMPORTED and not name.startswith("_"))
"""Every name this module defines (``rfpt.controllers._rfpt_config`` re-exports them)."""
