"""The ``[plant]`` table of a scenario: one builder per ``kind``, in a registry.

One-axis plants: ``van_der_pol``, ``dc_motor``; user plants: ``python`` (a right-hand side or
a simulator class, any number of joints), ``fmu``; robots: ``arm2`` (the closed-form benchmark
arm, compiled), ``mujoco`` (an MJCF or URDF stepped by MuJoCo), ``pinocchio`` (a URDF's forward
dynamics by Pinocchio's ABA).  A builder is ``builder(table, ctx) -> rfpt.Plant``
(``BuildContext``); ``register_plant`` adds a kind.

User code (a Python module, an FMU) is imported only in the second pass of the reader
(``user_code_allowed``): the first pass checks every field with stand-ins.
"""

from __future__ import annotations

import contextvars
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import _validate as check
from ..plants import KG_CM, RPM, MotorDatasheet, derive_motor_parameters, torsional_stiffness
from ..sim import Plant
from ..sim import dc_motor_plant as _motor_plant
from ..sim import van_der_pol_plant as _vdp_plant
from ..sim._plant_outputs import output_index
from ._toml import BuildContext, PlantBuilder, ScenarioError, Table

PLANTS: dict[str, PlantBuilder] = {}
ROBOT_PLANTS = ("arm2", "mujoco", "pinocchio")
"""Plant kinds that start at rest at the reference's start unless ``[plant.initial]`` says
otherwise (one-axis plants start at 0)."""
ARM_FIELDS = ("m1", "l1", "lc1", "i1", "me", "lce", "ie", "delta_e", "fv")
"""The benchmark arm's parameters (docs/robots.md §3); ``delta_e`` in degrees."""


def register_plant(name: str, builder: PlantBuilder) -> None:
    """Make ``[plant] kind = name`` build a plant with ``builder(table, ctx)``."""
    PLANTS[name] = builder


_LOAD_USER_CODE: contextvars.ContextVar[bool] = contextvars.ContextVar("rfpt_load_user_code",
                                                                        default=True)
"""False while ``scenario_from_dict`` checks a document before it imports any user code
(its first pass): the builders of user plants, models and references then check their fields
and return a stand-in."""


def user_code_allowed() -> bool:
    """Whether a builder may import user code (a Python module, an FMU) now; ``False`` in the
    first pass of ``scenario_from_dict``, which validates everything else first."""
    return _LOAD_USER_CODE.get()


def names_user_code(doc: Any) -> bool:
    """Whether a scenario document names code to run: ``[plant] kind = "python"`` or
    ``"fmu"``, ``[controller.model] kind = "python"`` or ``[trajectory] kind = "python"``."""
    if not isinstance(doc, Mapping):
        return False

    def kind(table: Any) -> Any:
        return table.get("kind") if isinstance(table, Mapping) else None

    controller = doc.get("controller")
    model = controller.get("model") if isinstance(controller, Mapping) else None
    return kind(doc.get("plant")) in ("python", "fmu") or kind(model) == "python" or \
        kind(doc.get("trajectory")) == "python"


def _initial(t: Table, n: int) -> tuple[Any, Any] | None:
    """``[plant.initial]``: ``q``, ``dq`` (numbers for one joint, lists of ``n`` otherwise);
    ``None`` when the table is absent."""
    if not t.has("initial"):
        t.used.add("initial")
        return None
    init = t.table("initial")
    if n == 1:
        out = init.number("q", 0.0), init.number("dq", 0.0)
    else:
        out = tuple(_vector(init, k, n) for k in ("q", "dq"))
    init.done()
    return out


def _vector(t: Table, key: str, n: int) -> list[float]:
    v = t.numbers(key, n, [0.0] * n)
    if isinstance(v, float):
        raise ScenarioError(f"{t._name(key)}: must be a list of {n} numbers (one per joint), "
                            f"got {v!r}")
    return list(v)


def _build_van_der_pol(t: Table, ctx: BuildContext) -> Plant:
    params = {n: t.number(n) for n in ("k", "a", "b1", "b2")}
    params["m"] = t.number("m", min=0.0, min_exclusive=True)
    q0, dq0 = _initial(t, 1) or (0.0, 0.0)
    return _vdp_plant(**params, q0=q0, dq0=dq0)


def _build_dc_motor(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "dc_motor"``: datasheet values, assumed values, optional spring."""
    ds = t.table("datasheet")
    sheet = MotorDatasheet(
        rated_voltage=ds.number("rated_voltage", min=0.0, min_exclusive=True),
        no_load_speed=ds.number("no_load_speed_rpm", min=0.0, min_exclusive=True) * RPM,
        no_load_current=ds.number("no_load_current", min=0.0, min_exclusive=True),
        stall_torque=ds.number("stall_torque_kg_cm", min=0.0, min_exclusive=True) * KG_CM,
        stall_current=ds.number("stall_current", min=0.0, min_exclusive=True),
        gear_ratio=ds.number("gear_ratio", min=0.0, min_exclusive=True))
    ds.done()
    if sheet.no_load_current >= sheet.stall_current:
        raise ScenarioError(f"plant.datasheet.no_load_current: must be < stall_current "
                            f"({sheet.stall_current!r}), got {sheet.no_load_current!r}")
    sp = t.table("spring", required=False)
    stiffness = torsional_stiffness(sp.number("stiffness", 0.0, min=0.0),
                                    sp.number("lever_arm", 0.0, min=0.0))
    rest = sp.number("rest_angle", 0.0)
    sp.done()
    params = derive_motor_parameters(
        sheet,
        rotor_inertia=t.number("rotor_inertia", min=0.0, min_exclusive=True),
        load_inertia=t.number("load_inertia", 0.0, min=0.0),
        inductance=t.number("inductance", 0.0, min=0.0),
        coulomb_fraction=t.number("coulomb_fraction", 0.5, min=0.0, max=1.0),
        coulomb_speed=t.number("coulomb_speed", 0.02, min=0.0, min_exclusive=True),
        spring_stiffness=stiffness, spring_rest_angle=rest,
        supply_voltage=t.number("supply_voltage", sheet.rated_voltage, min=0.0,
                                min_exclusive=True),
        pwm_max=t.number("pwm_max", 255.0, min=0.0, min_exclusive=True))
    q0, dq0 = _initial(t, 1) or (0.0, 0.0)
    return _motor_plant(params, q0=q0, dq0=dq0)


class _StandIn:
    """The stepper of a stand-in plant (never stepped)."""

    def reset(self, x0: Any, p: Any) -> Any:
        return x0

    def advance(self, t: float, length: float, u: Any) -> Any:  # pragma: no cover - unused
        raise RuntimeError("a stand-in plant does not run")


def _stand_in_plant(n: int = 1) -> Plant:
    """What a user plant's builder returns in the first pass (nothing of it is used but its
    joint count)."""
    if n == 1:
        return _vdp_plant()
    return Plant.from_stepper(_StandIn(), x0=[0.0] * (2 * n), n_joints=n, name="stand-in")


def user_params(t: Table) -> dict[str, float]:
    """``[plant.params]`` (or ``[controller.model.params]``): name -> number (their order is
    the order of ``p``)."""
    pt = t.table("params", required=False)
    out = {}
    for k in list(pt.data):
        out[str(k)] = pt.number(k)
    pt.done()
    return out


def _joint_layout(t: Table) -> tuple[int, Any]:
    """``n_joints`` (default 1) and ``outputs`` (each joint's position and velocity state
    entries) of a user plant."""
    from ..controllers import MAX_JOINTS

    n = t.integer("n_joints", 1, min=1, max=MAX_JOINTS)
    outputs = t.raw("outputs", None)
    if outputs is not None:
        with check.raising(ScenarioError):
            rows = check.sequence("plant.outputs", outputs, length=n,
                                  what=f"a list of {n} [position, velocity] index pairs")
            outputs = [tuple(check.integer(f"plant.outputs[{i}][{k}]", v, ge=0)
                             for k, v in enumerate(check.sequence(
                                 f"plant.outputs[{i}]", r, length=2,
                                 what="a [position, velocity] index pair")))
                       for i, r in enumerate(rows)]
    return n, outputs


def _output_choice(t: Table, n: int, outputs: Any, key: str) -> tuple[Any, Any]:
    """``output`` (one axis: the controlled state, an index or a name of ``states``) and
    ``states`` (the state names) of a user plant, checked for their form."""
    output = t.raw("output", None)
    states = t.raw("states", None)
    with check.raising(ScenarioError):
        if states is not None:
            names = check.sequence("plant.states", states, what="a list of state names")
            states = [check.string(f"plant.states[{i}]", v) for i, v in enumerate(names)]
        if output is None:
            return None, states
        if key != "function":
            raise check.ConfigError("plant.output", "given with plant.function (a stepper's "
                                    "outputs: plant.outputs = [[position, velocity]])", output)
        output_index(output, outputs, states, n)  # before the user's module is imported
    return output, states


def _build_python(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "python"``: ``function = "module:rhs"`` (a right-hand side) or
    ``stepper = "module:Class"`` (a simulator object made with no arguments), ``x0``,
    ``[plant.params]``, ``n_joints``, ``outputs`` (or, one axis, ``output``: a state index or
    a name of ``states``), ``states``; ``compiled`` (default: when numba can)."""
    from ..plants._load import check_reference, load_object
    from ..plants._user import check_x0

    params = user_params(t)
    x0 = t.raw("x0")
    name = t.string("name", "")
    n, outputs = _joint_layout(t)
    if t.has("function") == t.has("stepper"):
        raise ScenarioError("plant.function: give either plant.function (a right-hand side) "
                            "or plant.stepper (a simulator class), got "
                            f"{'both' if t.has('function') else 'neither'}")
    key = "function" if t.has("function") else "stepper"
    output, states = _output_choice(t, n, outputs, key)
    compiled = None
    if key == "function" and t.raw("compiled", None) is not None:
        compiled = t.boolean("compiled")
    ref = t.string(key)
    if not user_code_allowed():
        check_reference(f"plant.{key}", ref)
        check_x0(x0)
        return _stand_in_plant(n)
    obj = load_object(f"plant.{key}", ref)
    if key == "function":
        return Plant.from_function(obj, x0=x0, params=params, name=name, compiled=compiled,
                                   n_joints=n, outputs=outputs, output=output, states=states)
    try:
        stepper = obj()
    except Exception as exc:  # noqa: BLE001 -- the user's class: one line
        raise ScenarioError(f"plant.stepper: {ref!r} could not be made with no arguments "
                            f"({type(exc).__name__}: {exc})") from None
    return Plant.from_stepper(stepper, x0=x0, params=params, name=name, n_joints=n,
                              outputs=outputs)


def _build_fmu(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "fmu"``: ``path``, ``inputs``, ``outputs``, ``[plant.params]``."""
    params = user_params(t)
    path, inputs, outputs = t.string("path"), t.raw("inputs"), t.raw("outputs")
    name = t.string("name", "")
    if not user_code_allowed():  # an FMU's binary runs when it is opened: not yet
        if not Path(path).is_file():
            raise check.ConfigError("plant.path", "an existing .fmu file", path)
        return _stand_in_plant()
    return Plant.from_fmu(path, inputs=inputs, outputs=outputs, parameters=params, name=name)


# --- robots ----------------------------------------------------------------------------------
def robot_file(t: Table, key: str, ctx: BuildContext) -> Path:
    """A robot file named in ``key``: next to the scenario, as given, or a shipped robot file
    (``rfpt.robots.ASSETS``)."""
    return find_robot_file(t._name(key), t.string(key), ctx.base_dir)


def find_robot_file(path: str, value: str, base_dir: Path | None) -> Path:
    """The robot file ``value`` of field ``path``: ``package://NAME/...`` (a ROS package:
    ``example-robot-data``, ``ROS_PACKAGE_PATH``), relative to ``base_dir`` (the scenario's
    folder), as given, or a shipped robot file (``rfpt.robots.ASSETS``)."""
    from ..plants._robot_files import ASSETS, asset_path

    if value.startswith("package://"):
        from ..plants._urdf import _resolve, package_folders

        found = _resolve(value, Path.cwd(), package_folders())
        if isinstance(found, str):
            raise check.ConfigError(path, f"a file of a ROS package ({found})", value)
        return found
    p = Path(value).expanduser()
    if not p.is_absolute() and base_dir is not None and (base_dir / p).exists():
        return base_dir / p
    if p.exists():
        return p
    if value in ASSETS:
        return asset_path(value)
    raise check.ConfigError(path, "an existing file or a shipped robot file ("
                            + ", ".join(ASSETS) + ")", value)


def arm_parameters(t: Table, default: Any) -> Any:
    """The benchmark arm's parameters of a table (``ARM_FIELDS``; ``delta_e`` in degrees),
    the others from ``default``."""
    from ..plants._arm2 import Arm2Parameters

    values = {}
    for k in ARM_FIELDS:
        if t.has(k):
            v = t.number(k)
            values[k] = math.radians(v) if k == "delta_e" else v
    with check.raising(ScenarioError):
        return Arm2Parameters(**{**default.__dict__, **values})


def _names(t: Table, key: str) -> Any:
    v = t.raw(key, ())
    if isinstance(v, Mapping):
        return {str(k): t.data[key][k] for k in v}
    with check.raising(ScenarioError):
        return [check.string(f"{t._name(key)}[{i}]", s)
                for i, s in enumerate(check.sequence(t._name(key), v,
                                                     what="a list of joint names"))]


def _build_arm2(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "arm2"``: the closed-form benchmark arm (``ARM_FIELDS``; default the
    exact arm of docs/robots.md §3), compiled into the loop."""
    from ..plants._arm2 import Arm2Model, Arm2Parameters
    from ..sim import arm2_plant

    params = arm_parameters(t, Arm2Parameters())
    ctx.plant_dynamics = Arm2Model(params)
    start = _initial(t, 2)
    if start is None:
        return arm2_plant(params)
    return arm2_plant(params, q0=start[0], dq0=start[1])


def _robot(plant: Any, t: Table, ctx: BuildContext) -> Plant:
    from ..sim._steppers import robot_plant

    start = _initial(t, int(plant.n_joints))
    p = robot_plant(plant, None if start is None else start[0])
    if start is not None:
        import dataclasses

        import numpy as np

        p = dataclasses.replace(p, x0=np.concatenate([start[0], start[1]]))
    return p


def _build_mujoco(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "mujoco"``: ``path`` (MJCF or URDF), ``integrator``, ``damping``,
    ``frictionloss``, ``armature``, ``torque_limit``, ``gravity``, ``lock``."""
    from ..plants._mujoco import MujocoPlant

    path = robot_file(t, "path", ctx)
    kw = {k: t.raw(k, None) for k in ("damping", "frictionloss", "armature", "gravity")}
    plant = MujocoPlant(path, dt=ctx.dt, n_sub=ctx.substeps,
                        integrator=t.string("integrator", "RK4"),
                        torque_limit=t.raw("torque_limit", math.inf), lock=_names(t, "lock"),
                        **kw)
    ctx.plant_dynamics = plant
    return _robot(plant, t, ctx)


ENGINES = ("compiled", "pinocchio")
"""``engine`` of ``[plant]`` / ``[controller.model]`` of kind ``pinocchio``: ``compiled`` (the
default: the robot's rigid-body table in the compiled loop and its batch) or ``pinocchio``
(Pinocchio's ABA / RNEA called from Python each step; docs/robots.md)."""


def check_table_substeps(table: Any, dt: float, substeps: int) -> None:
    """Refuse RK4 sub-steps the plant's joint damping makes unstable: ``h * max eig(H^-1 D)``
    beyond RK4's bound 2.785 (``rfpt.plants._rk4_stiffness``); the message names
    ``simulation.substeps`` and the count the sub-step rule chooses."""
    from ..plants._rk4_stiffness import RK4_REAL_AXIS_BOUND, rk4_stiffness

    stiff = rk4_stiffness(table, dt)
    if not stiff.stable_at(substeps):
        raise ScenarioError(
            f"simulation.substeps: must be at least {stiff.n_sub} for this plant (its joint "
            f"damping gives h * max eig(H^-1 D) = {stiff.h_rate_at(substeps):.3g} at "
            f"{substeps} RK4 sub-steps per {dt:g} s, beyond RK4's stability bound "
            f"{RK4_REAL_AXIS_BOUND}), got {substeps!r}")


def _build_pinocchio(t: Table, ctx: BuildContext) -> Plant:
    """``[plant] kind = "pinocchio"``: ``urdf``, ``perturbations``, ``gravity``, ``lock``,
    ``engine`` (``ENGINES``); RK4 with ``simulation.substeps`` sub-steps per period on the
    forward dynamics of Pinocchio's model of the URDF (``RNEA + D dq`` inverted): by default
    its rigid-body table in the compiled loop, with ``engine = "pinocchio"`` Pinocchio's ABA
    from Python.  Sub-steps the joint damping makes unstable for RK4 are refused
    (``check_table_substeps``)."""
    from ..plants._pinocchio import PinocchioModel
    from ..plants._rigid_body_pinocchio import table_of_model
    from ..plants._robot_plants import PinocchioPlant
    from ..sim import table_plant

    engine = t.choice("engine", ENGINES, "compiled")
    model = PinocchioModel(robot_file(t, "urdf", ctx), t.raw("perturbations", []),
                           t.raw("gravity", None), lock=_names(t, "lock"), field="plant")
    ctx.plant_dynamics = model
    table = table_of_model(model, field="plant")
    check_table_substeps(table, ctx.dt, ctx.substeps)
    if engine == "pinocchio":
        return _robot(PinocchioPlant(model, dt=ctx.dt, n_sub=ctx.substeps), t, ctx)
    start = _initial(t, table.n_joints)
    plant = table_plant(table, None if start is None else start[0],
                        None if start is None else start[1], name="PinocchioPlant")
    return plant


for _name, _builder in (("van_der_pol", _build_van_der_pol), ("dc_motor", _build_dc_motor),
                        ("python", _build_python), ("fmu", _build_fmu), ("arm2", _build_arm2),
                        ("mujoco", _build_mujoco), ("pinocchio", _build_pinocchio)):
    register_plant(_name, _builder)
