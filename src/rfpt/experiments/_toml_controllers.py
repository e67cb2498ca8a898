"""The ``[controller]`` table of a scenario: one builder per ``kind``, in a registry, for any
number of joints (the plant's).

Kinds: ``rfpt``, ``ctc``, ``pid``, ``adrc``, ``smc``, ``slotine_li``.  Per-joint fields
(``lambda``, ``tau``, ``tau_acc``, the PID gains, the guards' bounds) take one number for every
joint or a list of one per joint.  ``[controller.model]`` is the approximate model:
``van_der_pol`` / ``affine`` (one-axis models, on every joint), ``python`` (a user's
``rfpt.Model``), ``arm2`` (the closed-form benchmark arm), ``pinocchio`` (a URDF, perturbed;
``engine = "compiled"``, the default: its rigid-body table's compiled RNEA in the cycle;
``"pinocchio"``: ``pinocchio.rnea`` called from the cycle in Python).
A builder is ``builder(table, ctx) -> config``; ``register_controller_builder`` adds a kind.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .. import _validate as check
from ..blocks import prescription_gains
from ..controllers import (
    ADRCConfig,
    CTCConfig,
    Guards,
    JointPIDConfig,
    JointsConfig,
    PIDConfig,
    RFPTConfig,
    SMCConfig,
)
from ..controllers._guards import JOINT_BOUNDS
from ..plants._model import Model
from ._toml import BuildContext, ControllerBuilder, ScenarioError, Table
from ._toml_plants import ENGINES, arm_parameters, robot_file, user_code_allowed, user_params

CONTROLLERS: dict[str, ControllerBuilder] = {}
MODEL_PARAMS = {"van_der_pol": ("k", "a", "b1", "b2", "m"), "affine": ("a_m", "b_m")}
MODEL_KINDS = (*MODEL_PARAMS, "python", "arm2", "pinocchio")


def register_controller_builder(name: str, builder: ControllerBuilder) -> None:
    """Make ``[controller] kind = name`` build a config with ``builder(table, ctx)``."""
    CONTROLLERS[name] = builder


# --- the approximate model -------------------------------------------------------------------
def _user_model(m: Table, ctx: BuildContext) -> Model | None:
    """``[controller.model] kind = "python"``: ``function = "module:inverse"`` (``"file.py:
    name"`` against the scenario file), ``[controller.model.params]``, ``compiled`` (default:
    when numba can), ``name``; ``None`` in the first pass (nothing imported)."""
    from ..plants._load import check_reference, load_object

    params = user_params(m)
    name = m.string("name", "")
    compiled = m.raw("compiled", None)
    if compiled is not None:
        compiled = m.boolean("compiled")
    ref = m.string("function")
    m.done()
    if not user_code_allowed():
        check_reference("controller.model.function", ref)
        return None
    func = load_object("controller.model.function", ref)
    return Model.from_function(func, params=params, name=name or None, compiled=compiled,
                               path="controller.model", n_joints=ctx.n_joints)


def _joints_of(kind: str, n_model: int, ctx: BuildContext) -> None:
    if n_model != ctx.n_joints:
        raise ScenarioError(f"controller.model: a {kind} model of {n_model} joints for a plant "
                            f"of {ctx.n_joints} joints")


def read_model(t: Table, ctx: BuildContext) -> dict[str, Any]:
    """``[controller.model]`` as the config fields ``model``, ``model_params`` (and ``arm``);
    the model object with ``mass_matrix(q)`` (robot models) goes to
    ``ctx.extras["model_dynamics"]``."""
    m = t.table("model")
    kind = m.choice("kind", MODEL_KINDS)
    if kind == "python":
        model = _user_model(m, ctx)
        if model is None:  # the first pass: a stand-in with the plant's joints
            return {"model": "none"} if ctx.n_joints > 1 else \
                {"model": "van_der_pol", "model_params": dict.fromkeys(MODEL_PARAMS[
                    "van_der_pol"], 1.0)}
        return {"model": model}
    if kind == "arm2":
        from ..plants._arm2 import Arm2Model, Arm2Parameters

        _joints_of("arm2", 2, ctx)
        arm = arm_parameters(m, Arm2Parameters.approximate())
        m.done()
        ctx.extras["model_dynamics"] = Arm2Model(arm)
        return {"model": "arm2", "arm": arm}
    if kind == "pinocchio":
        from ..plants._pinocchio import PinocchioModel

        perts = m.raw("perturbations", [])
        if not isinstance(perts, list):
            raise check.ConfigError("controller.model.perturbations", "a list of tables", perts)
        engine = m.choice("engine", ENGINES, "compiled")
        model = PinocchioModel(robot_file(m, "urdf", ctx), perts, m.raw("gravity", None),
                               lock=m.raw("lock", ()), field="controller.model")
        m.done()
        _joints_of("pinocchio", model.n_joints, ctx)
        ctx.extras["model_dynamics"] = model
        ctx.extras["pinocchio_model"] = model
        if engine == "compiled":  # the same equation (RNEA + D dq) as the table's RNEA
            from ..plants._rigid_body_model import RigidBodyModel
            from ..plants._rigid_body_pinocchio import table_of_model

            return {"model": RigidBodyModel(table_of_model(model, field="controller.model"))}
        return {"model": model}
    positive = ("m",) if kind == "van_der_pol" else ()  # the mass of eq. 31
    params = {n: m.number(n, min=0.0 if n in positive else None, min_exclusive=True)
              for n in MODEL_PARAMS[kind]}
    m.done()
    return {"model": kind, "model_params": params}


# --- the builders ----------------------------------------------------------------------------
def _prescription(t: Table, ctx: BuildContext) -> dict[str, Any]:
    out = {
        "lambda_": t.numbers("lambda", ctx.n_joints, min=0.0, min_exclusive=True),
        "order": t.integer("order", 3, min=1, max=5),
        "derivatives": t.choice("derivatives", ("backward_difference", "measured"),
                                "backward_difference"),
    }
    lams = out["lambda_"] if isinstance(out["lambda_"], tuple) else (out["lambda_"],)
    for lam in lams:  # the gains C(n, l) lambda^l of eq. 7 must be finite (not lambda = 1e300)
        try:
            prescription_gains(lam, out["order"])
        except ValueError as exc:
            raise ScenarioError(f"{t._name('lambda')}: {exc}") from None
    return out


def _guards(t: Table, n: int) -> Guards:
    """``[controller.guards]``: the runtime guards (all off when the table is absent); the
    bounds of ``JOINT_BOUNDS`` per joint or one for all."""
    g = t.table("guards", required=False)
    bounds = {}
    for name in ("max_jump", "max_deformation", "growth_floor", "max_error", "u_limit"):
        if name in JOINT_BOUNDS:
            bounds[name] = g.numbers(name, n, math.inf, min=0.0, min_exclusive=True,
                                     allow_inf=True)
        else:
            bounds[name] = g.number(name, math.inf, min=0.0, min_exclusive=True,
                                    allow_inf=True)
    out = Guards(growth_cycles=g.integer("growth_cycles", 3, min=1, max=10**6),
                 max_saturated_cycles=g.integer("max_saturated_cycles", 100, min=1,
                                                max=10**9),
                 rearm_cycles=g.integer("rearm_cycles", 0, min=0, max=10**9), **bounds)
    g.done()
    return out


def _build_rfpt(t: Table, ctx: BuildContext) -> RFPTConfig:
    n = ctx.n_joints
    kw = _prescription(t, ctx)
    model = read_model(t, ctx)
    tau_acc = t.raw("tau_acc", None)
    if tau_acc is not None:
        tau_acc = t.numbers("tau_acc", n, min=0.0, min_exclusive=True)
    with check.raising(ScenarioError):
        return RFPTConfig(
            variant=t.choice("variant", ("exact_delay", "double_compartment",
                                         "double_compartment_aligned", "lowpass_delay")),
            dt=ctx.dt,
            delay_samples=t.integer("delay_samples", 1, min=0, max=16),
            k_c=t.number("k_c", min=0.0, min_exclusive=True),
            b_c=t.sign("b_c"),
            a_c=t.number("a_c", min=0.0, min_exclusive=True),
            tau=t.numbers("tau", n, min=0.0, min_exclusive=True),
            tau_acc=tau_acc,
            discretization=t.choice("discretization", ("exact", "euler"), "exact"),
            filter_position=t.boolean("filter_position", True),
            filter_velocity=t.boolean("filter_velocity", True),
            guards=_guards(t, n),
            anti_windup=t.boolean("anti_windup", False),
            n_joints=n,
            deformation=t.choice("deformation", ("componentwise", "projection"),
                                 "componentwise" if n == 1 else "projection"),
            sigmoid=t.choice("sigmoid", ("tanh", "rational"), "tanh"),
            h_limit=t.number("h_limit", 1e-12, min=0.0, min_exclusive=True),
            **model, **kw)


def _build_ctc(t: Table, ctx: BuildContext) -> CTCConfig:
    kw = _prescription(t, ctx)
    model = read_model(t, ctx)
    with check.raising(ScenarioError):
        return CTCConfig(dt=ctx.dt, n_joints=ctx.n_joints, **model, **kw)


def _limits(t: Table) -> dict[str, float]:
    u_min = t.number("u_min", -math.inf, allow_inf=True)
    u_max = t.number("u_max", math.inf, allow_inf=True)
    if not u_min < u_max:
        raise ScenarioError(f"{t._name('u_max')}: must be > u_min ({u_min!r}), got {u_max!r}")
    return {"u_min": u_min, "u_max": u_max}


def _joint_values(t: Table, keys: tuple[str, ...], n: int, **bounds: Any) -> list[dict]:
    """Per-joint keyword sets of ``keys`` (each a number or a list of ``n``)."""
    vals = {k: t.numbers(k, n, **bounds) for k in keys}
    return [{k: (v[j] if isinstance(v, tuple) else v) for k, v in vals.items()}
            for j in range(n)]


def _per_joint(configs: list[Any]) -> Any:
    return configs[0] if len(configs) == 1 else JointsConfig(tuple(configs))


def _build_pid(t: Table, ctx: BuildContext) -> PIDConfig | JointsConfig:
    """Gains ``k_p``, ``k_i``, ``k_d`` (per joint), or ``lambda`` with a robot
    ``[controller.model]``: each joint's triple pole at ``-lambda`` on the model's inertia at
    the reference's start (``JointPIDConfig.pole_placement``)."""
    n = ctx.n_joints
    if t.has("lambda") and not t.has("k_p"):
        lam = t.number("lambda", min=0.0, min_exclusive=True)
        if not t.has("model"):
            raise ScenarioError("controller.lambda: PID pole placement needs the model's "
                                "inertia ([controller.model] of kind arm2 or pinocchio)")
        read_model(t, ctx)
        dyn = ctx.extras.get("model_dynamics")
        if dyn is None:
            raise ScenarioError("controller.model.kind: PID pole placement needs a robot "
                                "model (arm2 or pinocchio)")
        q0 = np.zeros(n) if ctx.q_start is None else ctx.q_start
        return JointPIDConfig.pole_placement(lam, np.diag(dyn.mass_matrix(q0)), dt=ctx.dt)
    tt = t.raw("tracking_time", None)
    common = dict(
        derivative_filter_tau=t.number("derivative_filter_tau", 0.0, min=0.0),
        anti_windup=t.choice("anti_windup", ("back_calculation", "clamping", "none"),
                             "back_calculation"),
        tracking_time=None if tt is None else t.number("tracking_time", min=0.0,
                                                       min_exclusive=True),
        derivative_on=t.choice("derivative_on", ("error", "measurement"), "error"),
        **_limits(t))
    return _per_joint([PIDConfig(dt=ctx.dt, **g, **common)
                       for g in _joint_values(t, ("k_p", "k_i", "k_d"), n, min=0.0)])


def _build_adrc(t: Table, ctx: BuildContext) -> ADRCConfig | JointsConfig:
    rows = _joint_values(t, ("b0",), ctx.n_joints)
    if any(r["b0"] == 0.0 for r in rows):
        raise ScenarioError(f"{t._name('b0')}: must be nonzero, got {t.raw('b0')!r}")
    gains = _joint_values(t, ("omega_c", "omega_o"), ctx.n_joints, min=0.0,
                          min_exclusive=True)
    limits = _limits(t)
    return _per_joint([ADRCConfig(dt=ctx.dt, **r, **g, **limits)
                       for r, g in zip(rows, gains, strict=True)])


def _build_smc(t: Table, ctx: BuildContext) -> SMCConfig | JointsConfig:
    model = read_model(t, ctx)
    if not isinstance(model["model"], str | Model) or model["model"] in ("arm2", "none"):
        raise ScenarioError("controller.model.kind: SMC runs joint by joint on a one-axis "
                            "model (van_der_pol, affine or python with one joint)")
    common = dict(
        phi=t.number("phi", min=0.0, min_exclusive=True),
        switching=t.choice("switching", ("boundary_layer", "super_twisting"), "boundary_layer"),
        k1=t.number("k1", 15.0, min=0.0), k2=t.number("k2", 110.0, min=0.0),
        velocity_filter_tau=t.number("velocity_filter_tau", 0.0, min=0.0),
        derivatives=t.choice("derivatives", ("backward_difference", "measured"),
                             "backward_difference"), **_limits(t))
    lam = t.numbers("lambda", ctx.n_joints, min=0.0, min_exclusive=True)
    ks = t.numbers("k", ctx.n_joints, min=0.0)
    return _per_joint([SMCConfig(dt=ctx.dt, **model, **common,
                                 lambda_=lam[j] if isinstance(lam, tuple) else lam,
                                 k=ks[j] if isinstance(ks, tuple) else ks)
                       for j in range(ctx.n_joints)])


SLOTINE_LI_SAMPLES = 200
"""Reference samples over the run that set the table form's adaptation scales
(``rfpt.plants._regressor.adaptation_scales``)."""


def _build_slotine_li(t: Table, ctx: BuildContext) -> Any:
    """``[controller.model] kind = "arm2"`` (the default on a 2-joint plant): the closed-form
    arm's four lumped parameters, ``lambda`` and ``gamma`` one number each.
    ``kind = "pinocchio"`` (any URDF robot): the rigid-body table's parameters (10 per body,
    friction per joint) from the model, gains per joint (a number or one per joint):
    ``lambda`` [1/s], ``k_d`` [N m s/rad] (default ``2 lambda H~_jj`` at the reference's
    start), ``gamma`` [1/s^2] (default 10; scaled per parameter along the reference,
    ``SlotineLiConfig.same_bandwidth``), and ``adapt``, ``mass_floor``, ``leakage``,
    ``velocity_filter_tau``."""
    from ..controllers import SlotineLiConfig
    from ..controllers._slotine_li import ADAPT_GROUPS, joint_gammas

    n = ctx.n_joints
    if not t.has("model"):
        if n != 2:
            raise ScenarioError(f"controller.model: controller.kind 'slotine_li' on a plant "
                                f"of {n} joints needs [controller.model] kind = 'pinocchio' "
                                "(the robot whose regressor it adapts)")
        return SlotineLiConfig.same_bandwidth(t.number("lambda", min=0.0, min_exclusive=True),
                                              t.number("gamma", 3.0, min=0.0), None, ctx.dt)
    model = read_model(t, ctx)
    if "pinocchio_model" in ctx.extras:  # the regressor is Pinocchio's, whatever the engine
        model["model"] = ctx.extras["pinocchio_model"]
    if model["model"] == "arm2":
        return SlotineLiConfig.same_bandwidth(t.number("lambda", min=0.0, min_exclusive=True),
                                              t.number("gamma", 3.0, min=0.0),
                                              model.get("arm"), ctx.dt)
    if isinstance(model["model"], str | Model):
        raise ScenarioError(f"controller.model.kind: 'arm2' or 'pinocchio' for controller.kind "
                            f"'slotine_li' (its regressor is a rigid-body robot's), got "
                            f"{t.data['model'].get('kind')!r}")
    lam = t.numbers("lambda", n, min=0.0, min_exclusive=True)
    gamma = t.numbers("gamma", n, 10.0, min=0.0)
    k_d = t.numbers("k_d", n, min=0.0) if t.has("k_d") else None
    adapt = t.raw("adapt", ["inertia", "damping"])
    if not isinstance(adapt, list) or any(a not in ADAPT_GROUPS for a in adapt):
        raise ScenarioError(f"{t._name('adapt')}: must be a list of groups out of "
                            f"{', '.join(ADAPT_GROUPS)}, got {adapt!r}")
    options = {"mass_floor": t.number("mass_floor", 0.1, min=0.0, max=1.0),
               "leakage": t.number("leakage", 0.0, min=0.0),
               "velocity_filter_tau": t.number("velocity_filter_tau", 0.0, min=0.0),
               "adapt": tuple(adapt)}
    reference = None  # without the reference (a builder called on its own): Gamma = gamma
    if "reference" in ctx.extras:
        trajectory, duration = ctx.extras["reference"]
        reference = trajectory.sample(np.linspace(0.0, duration, SLOTINE_LI_SAMPLES))
    else:
        gamma = tuple(joint_gammas(gamma, n))
    with check.raising(ScenarioError):
        cfg = SlotineLiConfig.same_bandwidth(
            lam, gamma, dt=ctx.dt, model=model["model"], reference=reference,
            q0=np.zeros(n) if ctx.q_start is None else ctx.q_start, **options)
        return cfg if k_d is None else dataclasses.replace(cfg, k_d=k_d)


for _name, _builder in (("rfpt", _build_rfpt), ("ctc", _build_ctc), ("pid", _build_pid),
                        ("adrc", _build_adrc), ("smc", _build_smc),
                        ("slotine_li", _build_slotine_li)):
    register_controller_builder(_name, _builder)
