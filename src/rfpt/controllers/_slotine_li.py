"""The n-joint baselines: independent-joint PID and the Slotine-Li adaptive controller.

PID: the one-axis PID step on every joint with its own gains and state (the dispatch runs
every one-axis baseline joint by joint).  Slotine-Li (docs/robots.md §3; Slotine & Li,
*Applied Nonlinear Control*, 1991, §9.2): with ``q~ = q - q_N``, ``s = dq~ + Lambda_s q~``,
``dq_r = dq_N - Lambda_s q~`` and ``ddq_r = ddq_N - Lambda_s dq~``::

    tau = Y(q, dq, dq_r, ddq_r) a^ - K_D s,       da^/dt = -Gamma Y^T s

integrated once per control period (explicit Euler).  ``dq`` is the eq. 32a estimate on the
sampled angles, as for every other controller of the benchmark; the table form can low-pass
it, ``v_f += (1 - exp(-dt / tau_v)) (v - v_f)`` (``velocity_filter_tau``): sensor noise in
``dq`` enters both ``Y`` (through ``ddq_r = ddq_N - Lambda_s dq~``) and ``s``, so ``Y^T s``
has a mean of order ``Lambda_s sigma_v^2`` that drifts the inertia estimates upwards; the
filter shrinks ``sigma_v``.  The table form's law can also leak towards the initial
estimate, ``da^/dt = -Gamma Y^T s - sigma (a^ - a0)`` (``leakage``).  Two forms of ``Y a^``:

* the closed-form benchmark arm (``model = None``): its lumped parameters
  ``a^ = (a1, a2, a3, a4)`` (docs/robots.md §3), friction not in the regressor;
* any rigid-body table (``model`` a ``RigidBodyTable``, ``RigidBodyModel`` or
  ``PinocchioModel``): ``a^`` the table's dynamic parameters (10 per body, then armature,
  viscous and Coulomb friction per joint; ``rfpt.plants._regressor``) starting from the
  model's; the columns of the groups in ``adapt`` adapt, the others stay at the model's
  values.  Projection: every adapted mass is kept at or above ``mass_floor`` times its
  initial value (after each Euler step, the estimate is clipped to that bound: the
  projection onto a box, which keeps the Lyapunov argument for a diagonal ``Gamma``).  A
  non-finite sample or result holds the previous torques and leaves ``a^`` unchanged.

The configurations here; the compiled cycle and its layouts: ``rfpt.controllers._slotine_li_step``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import ConfigError, number
from ..plants._arm2 import Arm2Parameters, arm2_mass_matrix
from ..plants._regressor import (
    BODY_PARAMETERS,
    JOINT_PARAMETERS,
    REGRESSOR_JOINT,
    adaptation_scales,
    n_parameters,
    parameter_names,
    parameter_vector,
    regressor_work_size,
)
from ..plants._rigid_body import RigidBodyModel, RigidBodyTable, table_from_pinocchio
from ._joints import JointsConfig
from ._pid import PIDConfig
from ._slotine_li_step import (
    SL_DT,
    SL_FORM,
    SL_FORM_ARM2,
    SL_FORM_TABLE,
    SL_LAMBDA,
    SLP,
    SLS,
    SLS_A,
    SLT_DT,
    SLT_LEAKAGE,
    SLT_N,
    SLT_P,
    SLT_TABLE_SIZE,
    SLT_VGAIN,
    table_form_offsets,
    table_state_offsets,
)

ADAPT_GROUPS = ("inertia", "armature", "damping", "coulomb")
"""Parameter groups of the table form: the 10 inertial parameters of every body, and each
joint's armature, viscous and Coulomb friction."""


@dataclass(frozen=True)
class JointPIDConfig(JointsConfig):
    """Independent PID per joint (``joints``: one ``rfpt.controllers.PIDConfig`` each)."""

    joints: tuple[PIDConfig, ...]

    def __post_init__(self) -> None:
        if not self.joints or not all(isinstance(j, PIDConfig) for j in self.joints):
            raise ConfigError("controller.joints", "a non-empty list of PIDConfig", self.joints)
        super().__post_init__()

    @classmethod
    def pole_placement(cls, lambda_: float, inertias: np.ndarray, dt: float = 1e-3
                       ) -> JointPIDConfig:
        """Each joint's loop ``H~_jj q'' = u`` at a triple pole ``-lambda_`` (the same
        closed-loop bandwidth as the eq. 14 prescription): ``K_p = 3 Lambda^2 H~_jj``,
        ``K_i = Lambda^3 H~_jj``, ``K_d = 3 Lambda H~_jj``."""
        return cls(tuple(PIDConfig.pole_placement(lambda_, float(m), 0.0, 0.0, dt=dt)
                         for m in inertias))


def _table_of(model: Any, path: str = "controller.model") -> RigidBodyTable:
    """The rigid-body table of a model: a table, a ``RigidBodyModel``, or a Pinocchio robot
    model (``PinocchioModel``: its Pinocchio model with the URDF damping)."""
    if isinstance(model, RigidBodyTable):
        return model
    if isinstance(model, RigidBodyModel):
        return model.table
    pin_model = getattr(model, "model", None)
    if pin_model is not None and hasattr(pin_model, "njoints"):
        return table_from_pinocchio(pin_model, field=path)
    raise ConfigError(path, "None (the closed-form benchmark arm), a RigidBodyTable, a "
                      "RigidBodyModel or a PinocchioModel", type(model).__name__)


def _values(path: str, value: Any, count: int, what: str, **rule: Any) -> tuple[float, ...]:
    """One number for all, or ``count`` numbers."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
        values = list(value)
        if len(values) != count:
            raise ConfigError(path, f"a number or {count} numbers ({what})", value)
        return tuple(number(f"{path}[{i}]", v, **rule) for i, v in enumerate(values))
    return (number(path, value, **rule),) * count


def joint_gammas(gamma: float | Sequence[float], n: int,
                 path: str = "controller.gamma") -> np.ndarray:
    """One adaptation speed [1/s^2] per parameter of an ``n``-joint table from one number or
    one per joint: body ``j``'s ``BODY_PARAMETERS`` entries and joint ``j``'s
    ``JOINT_PARAMETERS`` entries take ``gamma[j]`` (layout of ``rfpt.plants._regressor``)."""
    g = np.array(_values(path, gamma, n, "one per joint", ge=0.0))
    return np.concatenate([np.repeat(g, BODY_PARAMETERS), np.repeat(g, JOINT_PARAMETERS)])


def velocity_filter_gain(tau: float, dt: float) -> float:
    """The gain ``1 - exp(-dt / tau)`` of the velocity low-pass ``v_f += gain (v - v_f)``
    (the exact discretization of ``tau dv_f/dt = v - v_f`` for ``v`` held over a period;
    1 for ``tau = 0``: no filter)."""
    return 1.0 if tau == 0.0 else -math.expm1(-dt / tau)


@dataclass(frozen=True)
class SlotineLiConfig:
    """Parameters of the Slotine-Li adaptive controller (module docstring).

    Attributes
    ----------
    lambda_s : float or sequence of float
        ``Lambda_s`` [1/s] of the sliding variable; the closed-form arm takes one, a table one
        or one per joint.
    k_d : float, sequence of float or None
        ``K_D`` [N m s/rad], diagonal: one per joint (or one for all); ``None``: 0.
    gamma : float or sequence of float
        Adaptation gains ``Gamma`` (diagonal): one for all, or one per parameter (4 for the
        closed-form arm, ``n_parameters`` for a table; ``rfpt.plants._regressor``).
    dt : float
        Control period [s].
    initial : Arm2Parameters
        Closed-form arm: the model whose lumped parameters start ``a^`` (the approximate arm).
    model : RigidBodyTable, RigidBodyModel, PinocchioModel or None
        ``None``: the closed-form benchmark arm; otherwise the approximate model whose table
        starts ``a^`` (stored as its ``RigidBodyTable``).
    adapt : sequence of str
        Table form: the parameter groups that adapt (``ADAPT_GROUPS``); the others keep the
        model's values.
    mass_floor : float
        Table form: every adapted mass stays at or above this share (0..1) of its initial
        value (projection, module docstring).
    leakage : float
        Table form: ``sigma`` [1/s] of the sigma-modification ``da^/dt = -Gamma Y^T s -
        sigma (a^ - a0)`` (0: the plain law; > 0 keeps ``a^`` bounded under noise).
    velocity_filter_tau : float
        Table form: time constant [s] of a first-order low-pass on the eq. 32a velocity
        (exact discretization, module docstring); 0: none.
    """

    lambda_s: float | Sequence[float] = 16.0
    k_d: float | Sequence[float] | None = None
    gamma: float | Sequence[float] = 0.5
    dt: float = 1e-3
    initial: Arm2Parameters = field(default_factory=Arm2Parameters.approximate)
    model: Any = None
    adapt: Sequence[str] = ("inertia", "damping")
    mass_floor: float = 0.1
    leakage: float = 0.0
    velocity_filter_tau: float = 0.0

    def __post_init__(self) -> None:
        number("controller.dt", self.dt, gt=0.0)
        if self.model is not None:
            object.__setattr__(self, "model", _table_of(self.model))
        n = self.n_joints
        if self.model is None:
            number("controller.lambda_s", self.lambda_s, gt=0.0)
        else:
            _values("controller.lambda_s", self.lambda_s, n, "one per joint", gt=0.0)
        if self.k_d is not None:
            _values("controller.k_d", self.k_d, n, f"one per joint of the {self._robot()}",
                    ge=0.0)
        _values("controller.gamma", self.gamma, self.n_parameters,
                f"one per parameter of the {self._robot()}", ge=0.0)
        if not isinstance(self.initial, Arm2Parameters):
            raise ConfigError("controller.initial", "an Arm2Parameters", self.initial)
        if isinstance(self.adapt, str) or not isinstance(self.adapt, Sequence) or any(
                a not in ADAPT_GROUPS for a in self.adapt):
            raise ConfigError("controller.adapt", "a list of groups out of " + ", ".join(
                ADAPT_GROUPS), self.adapt)
        number("controller.mass_floor", self.mass_floor, ge=0.0, le=1.0)
        number("controller.leakage", self.leakage, ge=0.0, unit="1/s")
        number("controller.velocity_filter_tau", self.velocity_filter_tau, ge=0.0, unit="s")

    def _robot(self) -> str:
        return "closed-form arm" if self.model is None else f"{self.n_joints}-joint table"

    @property
    def n_joints(self) -> int:
        """Number of joints (2 for the closed-form arm, the table's otherwise)."""
        return 2 if self.model is None else self.model.n_joints

    @property
    def n_parameters(self) -> int:
        """Entries of the estimate ``a^`` (4 lumped parameters, or the table's 13 per joint)."""
        return 4 if self.model is None else n_parameters(self.n_joints)

    def parameter_names(self) -> list[str]:
        """Names of the entries of ``a^``."""
        if self.model is None:
            return ["a1", "a2", "a3", "a4"]
        return parameter_names(self.model)

    def initial_estimate(self) -> np.ndarray:
        """``a^`` before the first cycle: the initial model's parameters."""
        if self.model is None:
            return self.initial.lumped()
        return parameter_vector(self.model)

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """``a^`` in a controller state (``rfpt.Controller.state``; before the first cycle:
        zeros)."""
        if self.model is None:
            return np.asarray(state[SLS_A:SLS_A + 4], dtype=float).copy()
        a = table_state_offsets(self.n_joints, self.n_parameters)[0]
        return np.asarray(state[a:a + self.n_parameters], dtype=float).copy()

    @classmethod
    def same_bandwidth(cls, lambda_: float | Sequence[float], gamma: float | Sequence[float],
                       initial: Arm2Parameters | None = None, dt: float = 1e-3, *,
                       model: Any = None, q0: Any = None, reference: Any = None,
                       **options: Any) -> SlotineLiConfig:
        """Gains at the bandwidth of the eq. 14 prescription with ``Lambda`` (one number; on a
        table one or one per joint): ``Lambda_s = Lambda`` and ``K_D = 2 Lambda diag(H~(q0))``
        (the model's inertia matrix at ``q0``, zeros by default) so that, with the model
        right, each joint's error ``H~_jj (dq~' + Lambda q~)' = -K_D s`` has its poles at
        ``-Lambda`` (once) and ``-2 Lambda``.

        ``Gamma = gamma I`` on the closed-form arm (``model = None``, the model ``initial``).
        On a table ``model`` with ``reference = (q, dq, ddq)`` (arrays ``(k, n)``, samples of
        the reference), ``Gamma = diag(gamma_k adaptation_scales(...)_k)``: every parameter's
        adaptation loop at the speed ``gamma`` [1/s^2] (``adaptation_scales``); ``gamma`` one
        number, or one per joint (``joint_gammas``: body ``j``'s 10 parameters and joint
        ``j``'s friction take ``gamma[j]``); without a reference ``gamma`` is taken as it is
        (one, or one per parameter).  ``options``:
        further fields (``adapt``, ``mass_floor``, ``leakage``, ``velocity_filter_tau``)."""
        if model is None:
            lam = number("controller.lambda", lambda_, gt=0.0)
            initial = initial if initial is not None else Arm2Parameters.approximate()
            p = np.concatenate([initial.lumped(), [0.0]])
            q2 = 0.0 if q0 is None else float(np.asarray(q0, dtype=float)[1])
            h11, _, h22 = arm2_mass_matrix(p, 0, q2)
            g = gamma if isinstance(gamma, Sequence | np.ndarray) else (gamma,) * 4
            return cls(lambda_s=lam, k_d=(2 * lam * h11, 2 * lam * h22), gamma=tuple(g),
                       dt=dt, initial=initial, **options)
        table = _table_of(model)
        n = table.n_joints
        lam = np.array(_values("controller.lambda", lambda_, n, "one per joint", gt=0.0))
        h = RigidBodyModel(table).mass_matrix(np.zeros(n) if q0 is None else q0)
        if reference is not None:
            gamma = tuple(joint_gammas(gamma, n) * adaptation_scales(table, *reference))
        return cls(lambda_s=tuple(float(v) for v in lam),
                   k_d=tuple(float(v) for v in 2.0 * lam * np.diag(h)), gamma=gamma, dt=dt,
                   model=table, **options)

    def pack(self) -> np.ndarray:
        """Flat parameters (layout ``SLP``, or ``SLT`` and ``table_form_offsets``)."""
        n = self.n_joints
        kd = np.zeros(n) if self.k_d is None else np.array(_values(
            "controller.k_d", self.k_d, n, "one per joint"))
        gamma = np.array(_values("controller.gamma", self.gamma, self.n_parameters, ""))
        if self.model is None:
            p = np.zeros(SLP.size)
            p[SL_FORM] = SL_FORM_ARM2
            p[SL_LAMBDA] = self.lambda_s
            p[SLP.slice("k_d")] = kd
            p[SLP.slice("gamma")] = gamma
            p[SL_DT] = self.dt
            p[SLP.slice("a0")] = self.initial.lumped()
            return p
        m = self.n_parameters
        table = self.model.data
        lam, kd0, g0, a0, lo0, t0 = table_form_offsets(n, m)
        p = np.zeros(t0 + table.size)
        p[SL_FORM] = SL_FORM_TABLE
        p[SLT_N] = n
        p[SLT_P] = m
        p[SLT_DT] = self.dt
        p[SLT_TABLE_SIZE] = table.size
        p[SLT_LEAKAGE] = self.leakage
        p[SLT_VGAIN] = velocity_filter_gain(self.velocity_filter_tau, self.dt)
        p[lam:lam + n] = _values("controller.lambda_s", self.lambda_s, n, "")
        p[kd0:kd0 + n] = kd
        p[g0:g0 + m] = gamma * self._adapted()
        a = self.initial_estimate()
        p[a0:a0 + m] = a
        lower = np.full(m, -np.inf)
        if "inertia" in self.adapt:
            masses = np.arange(n) * BODY_PARAMETERS
            lower[masses] = self.mass_floor * a[masses]
        p[lo0:lo0 + m] = lower
        p[t0:] = table
        return p

    def _adapted(self) -> np.ndarray:
        """1 for the columns of the adapted groups, 0 for the others (table form)."""
        n = self.n_joints
        mask = np.zeros(self.n_parameters)
        if "inertia" in self.adapt:
            mask[:n * BODY_PARAMETERS] = 1.0
        for k, name in enumerate(REGRESSOR_JOINT.fields):
            if name in self.adapt:
                mask[n * BODY_PARAMETERS + k::JOINT_PARAMETERS] = 1.0
        return mask

    def _state_size(self) -> int:
        """Length of the state array."""
        if self.model is None:
            return SLS.end
        n = self.n_joints
        return table_state_offsets(n, self.n_parameters)[-1] + regressor_work_size(n)
