"""The RFPT controller's configuration for 1..n joints.

One configuration serves a single axis (``n_joints = 1``: the paper's controller) and a robot
(``n_joints = n``): the per-joint stages of docs/robots.md §1 run on each joint, the deformation
is eq. 15 per joint (``componentwise``; with one joint exactly the paper's) or the MIMO
``projection`` form.  The compiled cycle (``rfpt.controllers._rfpt``) reads the packed
parameters and its state from flat float64 arrays whose layouts are
``rfpt.controllers._rfpt_layout`` (every name of it is importable from here too).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._validate import ConfigError, boolean, choice, integer, number, sign
from ..blocks import MAX_ORDER, discretize_compartments, prescription_gains
from ..plants._arm2 import Arm2Parameters
from ..plants._model import Model, is_table_model
from ..plants._pymodel import key_of
from ._common import DERIVATIVE_SOURCES
from ._guards import GLOBAL_GUARDS, JOINT_GUARDS, Guards
from ._rfpt_layout import *  # noqa: F403 - the layouts, importable from here too
from ._rfpt_layout import (
    DEFORMATIONS,
    JOINT_MODELS,
    MAX_DELAY_SAMPLES,
    MAX_JOINTS,
    MODEL_ARM2,
    MODEL_JOINTS,
    MODEL_NONE,
    MODEL_PARAMETERS,
    MODEL_PYTHON,
    MODEL_TABLE,
    MODEL_USER,
    P_A_C,
    P_ADAPTIVE,
    P_ANTI_WINDUP,
    P_B_C,
    P_DEFORMATION,
    P_DELAY,
    P_DERIVATIVES,
    P_DT,
    P_FILTER_POSITION,
    P_FILTER_VELOCITY,
    P_GUARDS,
    P_H_LIMIT,
    P_JOINTS,
    P_K_C,
    P_MODEL_KIND,
    P_MODEL_REF,
    P_MODEL_SIZE,
    P_N,
    P_ORDER,
    P_SIGMOID,
    P_VARIANT,
    PJ_FILTER_ACC,
    PJ_FILTER_QV,
    PJ_GAINS,
    PJ_GUARDS,
    PJ_LOWPASS_ACC,
    PJ_LOWPASS_QV,
    PJ_MODEL,
    PJ_MODEL_KIND,
    PJ_SIZE,
    SIGMOIDS,
    VARIANTS,
    Variant,
    model_offset,
    n_params,
)


def _per_joint(path: str, value: object, n: int, **rule: Any) -> list[float]:
    """A number for every joint, or a sequence of ``n`` numbers (one per joint)."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        values = list(value)
        if len(values) != n:
            raise ConfigError(path, f"a number or {n} numbers (one per joint)", value)
        return [number(f"{path}[{i}]", v, **rule) for i, v in enumerate(values)]
    return [number(path, value, **rule)] * n


def _joint_count(value: object) -> int | None:
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        return len(value)
    return None


def model_joints(model: object) -> int | None:
    """Joint count a model fixes (``None``: any)."""
    if model == "arm2" or isinstance(model, Arm2Parameters):
        return 2
    if isinstance(model, Model):
        return model.n_joints
    if isinstance(model, str):
        return None
    n = getattr(model, "n_joints", None)
    return int(n) if isinstance(n, int | np.integer) else None


def model_kind_of(model: object) -> int:
    """The ``MODEL_*`` kind of a configured model."""
    if isinstance(model, Model):
        return MODEL_USER if model.compiled else MODEL_PYTHON
    if model == "arm2" or isinstance(model, Arm2Parameters):
        return MODEL_ARM2
    if isinstance(model, str):
        return MODEL_NONE if model in ("none", "external") else MODEL_JOINTS
    if is_table_model(model):
        return MODEL_TABLE
    return MODEL_PYTHON


def check_model(model: object, model_params: object, n: int = 1,
                path: str = "model") -> None:
    """Validate an approximate model and its parameters (errors name the field)."""
    if isinstance(model, Model | Arm2Parameters) or is_table_model(model) or \
            model in ("arm2", "none", "external"):
        return
    if not isinstance(model, str):
        if not callable(getattr(model, "inverse_dynamics", None)):
            raise ConfigError(path, "one of " + ", ".join(repr(m) for m in (
                *JOINT_MODELS, "arm2", "none")) + ", an rfpt.Model, or a robot model with "
                "inverse_dynamics(q, dq, ddq)", model)
        return
    choice(path, model, (*JOINT_MODELS, "arm2", "none"))
    for j, table in enumerate(_model_tables(model_params, n)):
        names = MODEL_PARAMETERS[model]
        where = "model_params" if n == 1 or isinstance(model_params, dict) \
            else f"model_params[{j}]"
        if not isinstance(table, dict) or set(table) != set(names):
            keys = sorted(table) if isinstance(table, dict) else table
            raise ConfigError(where, f"a table with exactly the keys {list(names)} for model "
                              f"{model!r}", keys)
        for name in names:
            number(f"{where}.{name}", table[name])


def _model_tables(model_params: object, n: int) -> list[Any]:
    """One parameter table per joint: the same table for all, or a sequence of ``n``."""
    if isinstance(model_params, Sequence) and not isinstance(model_params, str):
        if len(model_params) != n:
            raise ConfigError("model_params", f"a table or {n} tables (one per joint)",
                              model_params)
        return list(model_params)
    return [model_params] * n


@dataclass(frozen=True)
class RFPTConfig:
    """Parameters of the RFPT controller for one axis or ``n`` joints (paper §2, §4;
    docs/robots.md §1; defaults: the van der Pol case).

    Attributes
    ----------
    variant : {"exact_delay", "double_compartment", "double_compartment_aligned", \
"lowpass_delay"}
        Feedback treatment, the same on every joint (see ``rfpt.controllers._rfpt``).
    lambda_ : float or sequence of float
        Prescription parameter Lambda [1/s] (eq. 14), > 0; one for all joints or one each.
    order : int
        Order of the kinematic prescription (eq. 7); 3 is the paper's PID-type rule.
    k_c, b_c, a_c : float
        Deformation parameters of eq. 15: ``k_c`` [acceleration units], ``b_c = +-1``,
        ``a_c`` [1 / acceleration units].
    dt : float
        Control period [s].
    tau : float or sequence of float
        Time constant [s] of the compartments on position and velocity (eq. 22); in
        ``lowpass_delay`` the time constant of their first-order low-passes; one for all
        joints or one each.
    tau_acc : float, sequence of float or None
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
        Which signals the compartments filter for the error rule (docs/conventions.md
        §3.10); the van der Pol case filters both (§4), the motor only the velocity (§4.2).
    derivatives : {"backward_difference", "measured"}
        Velocity/acceleration from eq. 32 on the sampled position, or given each cycle.
    model : {"van_der_pol", "affine", "arm2", "none"}, Arm2Parameters, Model or robot model
        The approximate inverse model Psi~: ``"van_der_pol"`` (eq. 31 inverted) or
        ``"affine"`` (eq. 33) on every joint with ``model_params``; ``"arm2"`` (the
        closed-form benchmark arm with ``arm``; an ``Arm2Parameters`` is the same with those
        parameters); a user's ``rfpt.Model`` (``rfpt.Model.from_function``); a robot model
        object with ``inverse_dynamics(q, dq, ddq) -> tau`` (e.g.
        ``rfpt.robots.PinocchioModel``), called from the compiled cycle in Python; or
        ``"none"``: the cycle outputs the deformed accelerations.
    model_params : dict or sequence of dict
        Parameters of a built-in one-axis model: ``k, a, b1, b2, m`` or ``a_m, b_m``; one
        table for all joints or one per joint.
    arm : Arm2Parameters
        ``model = "arm2"``: the arm model's parameters (default: the approximate arm).
    guards : Guards
        Runtime guards (plausibility, divergence detection); all off by default.
    anti_windup : bool
        Saturation-aware deformation (``rfpt_applied``): when the input the actuator applied
        differs from the output (clipped, or forced by a fault), the next deformation starts
        from the acceleration the model maps the applied input to, so that ``q_def`` does not
        run to the false fixed point ``-K_c`` under a long saturation.  Off by default: the
        paper's controller, whose healthy runs saturate at the start on the motor
        (docs/guards.md).
    n_joints : int or None
        Number of joints, 1..``MAX_JOINTS``; ``None``: the model's (``arm2``: 2, a robot
        model's ``n_joints``), else the length of a per-joint field, else 1.
    deformation : {"componentwise", "projection"}
        Eq. 15 on each joint (with one joint: the paper's controller) or the MIMO
        projection form (docs/robots.md §1).
    sigmoid : {"tanh", "rational"}
        sigma of the projection form: ``tanh`` or ``x / (1 + |x|)``.
    h_limit : float
        Projection form: below this ``|h|`` [acceleration units] the deformation is held.
    adaptive : bool
        ``False``: plain computed torque with the same model and blocks (the CTC baseline).
    """

    variant: Variant = "double_compartment"
    lambda_: float | Sequence[float] = 16.0
    order: int = 3
    k_c: float = 1.0e5
    b_c: float = -1.0
    a_c: float = 0.9e-5
    dt: float = 1.0e-3
    tau: float | Sequence[float] = 1.0e-3
    tau_acc: float | Sequence[float] | None = None
    delay_samples: int = 1
    discretization: Literal["exact", "euler"] = "exact"
    filter_position: bool = True
    filter_velocity: bool = True
    derivatives: Literal["backward_difference", "measured"] = "backward_difference"
    model: Literal["van_der_pol", "affine", "arm2", "none"] | Arm2Parameters | Model | object = (
        "van_der_pol")
    model_params: Any = field(default_factory=lambda: {"k": 100.0, "a": 1.0, "b1": 1.0,
                                                        "b2": 2.0, "m": 1.0})
    arm: Arm2Parameters = field(default_factory=Arm2Parameters.approximate)
    guards: Guards = field(default_factory=Guards)
    anti_windup: bool = False
    n_joints: int | None = None
    deformation: Literal["componentwise", "projection"] = "componentwise"
    sigmoid: Literal["tanh", "rational"] = "tanh"
    h_limit: float = 1.0e-12
    adaptive: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.guards, Guards):
            raise ConfigError("guards", "a Guards", type(self.guards).__name__)
        if not isinstance(self.arm, Arm2Parameters):
            raise ConfigError("arm", "an Arm2Parameters", self.arm)
        object.__setattr__(self, "n_joints", self._infer_joints())
        n = self.n_joints
        choice("variant", self.variant, VARIANTS)
        choice("deformation", self.deformation, DEFORMATIONS)
        choice("sigmoid", self.sigmoid, SIGMOIDS)
        integer("order", self.order, ge=1, le=MAX_ORDER)
        for name in ("k_c", "a_c", "dt", "h_limit"):
            number(name, getattr(self, name), gt=0.0)
        for name in ("lambda_", "tau"):
            _per_joint(name, getattr(self, name), n, gt=0.0)
        if self.tau_acc is not None:
            _per_joint("tau_acc", self.tau_acc, n, gt=0.0)
        for lam in _per_joint("lambda_", self.lambda_, n, gt=0.0):
            prescription_gains(lam, self.order)  # finite gains (eq. 7), or a one-line error
        integer("delay_samples", self.delay_samples, ge=0, le=MAX_DELAY_SAMPLES)
        sign("b_c", self.b_c)
        choice("discretization", self.discretization, ("exact", "euler"))
        choice("derivatives", self.derivatives, DERIVATIVE_SOURCES)
        check_model(self.model, self.model_params, n)
        for name in ("anti_windup", "filter_position", "filter_velocity", "adaptive"):
            boolean(name, getattr(self, name))
        self.guards.check_joints(n)

    def _infer_joints(self) -> int:
        fixed = model_joints(self.model)
        given = self.n_joints
        if given is not None:
            integer("n_joints", given, ge=1, le=MAX_JOINTS)
            if fixed is not None and fixed != given:
                raise ConfigError("n_joints", f"{fixed} (the joints of model "
                                  f"{_model_name(self.model)!r})", given)
            return int(given)
        if fixed is not None:
            return fixed
        for name in ("lambda_", "tau", "tau_acc"):
            count = _joint_count(getattr(self, name))
            if count is not None:
                return integer("n_joints", count, ge=1, le=MAX_JOINTS)
        return 1

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step reads (layouts ``PARAMS``,
        ``JOINT_PARAMS``, then the vector model's parameters)."""
        return pack_rfpt(self)


def _model_name(model: object) -> str:
    return model if isinstance(model, str) else getattr(model, "name", type(model).__name__)


def _filter_coefficients(tau: float, dt: float, method: str) -> list[float]:
    c = discretize_compartments(tau, dt, 2, method)  # type: ignore[arg-type]
    return [c.phi[0, 0], c.phi[1, 0], c.phi[1, 1], c.gamma[0], c.gamma[1], 1.0 / tau]


def _lowpass_coefficients(tau: float, dt: float, method: str) -> list[float]:
    """One compartment (eq. 22a with output ``S_1 / tau``): the first-order low-pass."""
    c = discretize_compartments(tau, dt, 1, method)  # type: ignore[arg-type]
    return [c.phi[0, 0], c.gamma[0], 1.0 / tau]


def vector_model_params(cfg: RFPTConfig) -> np.ndarray:
    """The parameters of the configured vector model (after the joint blocks)."""
    model = cfg.model
    if isinstance(model, Arm2Parameters):
        return model.pack()
    if model == "arm2":
        return cfg.arm.pack()
    if isinstance(model, Model):
        return np.asarray(model.params, dtype=float)
    if is_table_model(model):
        return np.array(getattr(model, "table", model).data, dtype=float)
    return np.zeros(0)


def pack_rfpt(cfg: RFPTConfig) -> np.ndarray:
    """Flat parameter array of an ``RFPTConfig`` (module docstring)."""
    n = cfg.n_joints
    mp = vector_model_params(cfg)
    p = np.zeros(n_params(n, mp.size))
    p[P_N] = n
    p[P_VARIANT] = VARIANTS[cfg.variant]
    p[P_ORDER] = cfg.order
    p[P_DEFORMATION] = DEFORMATIONS[cfg.deformation]
    p[P_SIGMOID] = SIGMOIDS[cfg.sigmoid]
    p[P_K_C] = cfg.k_c
    p[P_B_C] = cfg.b_c
    p[P_A_C] = cfg.a_c
    p[P_H_LIMIT] = cfg.h_limit
    p[P_DT] = cfg.dt
    p[P_FILTER_POSITION] = float(cfg.filter_position)
    p[P_FILTER_VELOCITY] = float(cfg.filter_velocity)
    p[P_DERIVATIVES] = DERIVATIVE_SOURCES[cfg.derivatives]
    p[P_ADAPTIVE] = float(cfg.adaptive)
    p[P_ANTI_WINDUP] = float(cfg.anti_windup)
    p[P_DELAY] = cfg.delay_samples
    p[P_MODEL_KIND] = model_kind_of(cfg.model)
    p[P_MODEL_SIZE] = mp.size
    if p[P_MODEL_KIND] == MODEL_PYTHON:
        p[P_MODEL_REF] = key_of(cfg.model)
    p[P_GUARDS:P_GUARDS + GLOBAL_GUARDS.size] = cfg.guards.pack_global()
    lambdas = _per_joint("lambda_", cfg.lambda_, n, gt=0.0)
    taus = _per_joint("tau", cfg.tau, n, gt=0.0)
    taus_acc = taus if cfg.tau_acc is None else _per_joint("tau_acc", cfg.tau_acc, n, gt=0.0)
    joint_kind = JOINT_MODELS.get(cfg.model) if isinstance(cfg.model, str) else None
    tables = _model_tables(cfg.model_params, n) if joint_kind is not None else []
    for j in range(n):
        o = P_JOINTS + j * PJ_SIZE
        p[o + PJ_GAINS:o + PJ_GAINS + cfg.order] = prescription_gains(lambdas[j], cfg.order)
        p[o + PJ_FILTER_QV:o + PJ_FILTER_QV + 6] = _filter_coefficients(taus[j], cfg.dt,
                                                                      cfg.discretization)
        p[o + PJ_FILTER_ACC:o + PJ_FILTER_ACC + 6] = _filter_coefficients(
            taus_acc[j], cfg.dt, cfg.discretization)
        p[o + PJ_LOWPASS_QV:o + PJ_LOWPASS_QV + 3] = _lowpass_coefficients(
            taus[j], cfg.dt, cfg.discretization)
        p[o + PJ_LOWPASS_ACC:o + PJ_LOWPASS_ACC + 3] = _lowpass_coefficients(
            taus_acc[j], cfg.dt, cfg.discretization)
        if joint_kind is not None:
            p[o + PJ_MODEL_KIND] = joint_kind
            for i, name in enumerate(MODEL_PARAMETERS[cfg.model]):
                p[o + PJ_MODEL + i] = tables[j][name]
        p[o + PJ_GUARDS:o + PJ_GUARDS + JOINT_GUARDS.size] = cfg.guards.pack_joint(j, n)
    m0 = model_offset(n)
    p[m0:m0 + mp.size] = mp
    return p





@dataclass(frozen=True)
class JointRFPTConfig(RFPTConfig):
    """``RFPTConfig`` with the robot defaults of docs/robots.md §3: two joints, the
    closed-form benchmark arm as the model, the projection-form deformation.  The same
    controller; only the defaults differ."""

    n_joints: int | None = 2
    model: Literal["van_der_pol", "affine", "arm2", "none"] | Arm2Parameters | Model | object = (
        "arm2")
    deformation: Literal["componentwise", "projection"] = "projection"


__all__ = ["MAX_JOINTS", "JointRFPTConfig", "RFPTConfig"]
