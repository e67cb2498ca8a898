"""Scenarios as data: a TOML file -> a validated :class:`Scenario`.

A scenario names the plant and its true parameters, the controller with its gains, filters and
approximate model, the nominal trajectory, the sensor, the actuator, the duration and the seed.
Every field is checked; an unknown key, a value of the wrong type or out of range raises a
:class:`ScenarioError` (a ``ValueError``) whose one-line message names the field (dotted path)
and the value.  Plants and controllers are looked up in registries, so further kinds plug in
with :func:`register_plant` and :func:`register_controller_builder`.

Example (the paper's van der Pol case, §4.1)::

    name = "vdp_double_compartment_noisy"
    duration = 20.0              # s
    seed = 1

    [plant]
    kind = "van_der_pol"
    k = 150.0                    # N/m   (Table 1, exact)
    a = 1.2                      # m
    b1 = 1.5                     # N s/m^3
    b2 = 2.5                     # N s/m
    m = 1.5                      # kg

    [controller]
    kind = "rfpt"
    variant = "double_compartment"
    dt = 0.001                   # s
    lambda = 16.0                # 1/s
    k_c = 1.0e5
    b_c = -1
    a_c = 9.0e-6
    tau = 0.001                  # s, compartment time constant

    [controller.model]           # the approximate model (Table 1, approximate)
    kind = "van_der_pol"
    k = 100.0
    a = 1.0
    b1 = 1.0
    b2 = 2.0
    m = 1.0

    [trajectory]
    kind = "sine"
    amplitude = 1.5              # m
    omega = 10.0                 # rad/s

    [sensor]
    noise_sigma = 5.0e-4         # m
"""

from __future__ import annotations

import contextvars
import copy
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import _validate as check
from ..blocks import prescription_gains
from ..controllers import ADRCConfig, CTCConfig, Guards, PIDConfig, RFPTConfig, SMCConfig
from ..plants import KG_CM, RPM, MotorDatasheet, derive_motor_parameters, torsional_stiffness
from ..plants._model import Model
from ..sim import Actuator, Plant, Sensor, SimulationResult, Timing, Trajectory, simulate
from ..sim import dc_motor_plant as _motor_plant
from ..sim import van_der_pol_plant as _vdp_plant
from ..sim._faults import FAULT_KINDS, Faults, InjectedFault
from ..sim._simulate import log_bytes, max_noise_sigma


class ScenarioError(check.FieldError):
    """A scenario field is missing, unknown, of the wrong type or out of range (a
    ``ValueError``; ``.path`` is the dotted field)."""


_MISSING = object()
MAX_CYCLES = float(2**53)
"""Most control cycles a run may have: cycle numbers are float64 in the fault schedule
(:mod:`rfpt.sim._faults`), exact up to 2**53."""


class Table:
    """A TOML table being read: hands out fields by name, remembers which were read.

    Every access checks its field with :mod:`rfpt._validate` and names the field's dotted path
    in its error message (a :class:`ScenarioError`); :meth:`done` rejects the keys nobody asked
    for.
    """

    def __init__(self, data: Any, path: str) -> None:
        with check.raising(ScenarioError):
            self.data = check.mapping(path or "scenario", data)
        self.path = path
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        if not (isinstance(key, str) and key.replace("_", "a").isalnum() and key.isascii()):
            key = repr(key)  # a key with spaces, newlines or odd characters, quoted
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str, required: bool = True) -> Table:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise ScenarioError(f"{self._name(key)}: missing table [{self._name(key)}]")
            return Table({}, self._name(key))
        return Table(self.data[key], self._name(key))

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise ScenarioError(f"{self._name(key)}: missing (required)")
            return default
        return self.data[key]

    def _checked(self, fn: Callable[..., Any], key: str, default: Any, *args: Any,
                 **kwargs: Any) -> Any:
        """``fn(dotted path, value, ...)`` of :mod:`rfpt._validate`, raising ScenarioError."""
        v = self.raw(key, default)
        with check.raising(ScenarioError):
            return fn(self._name(key), v, *args, **kwargs)

    def number(self, key: str, default: Any = _MISSING, *, min: float | None = None,
               max: float | None = None, min_exclusive: bool = False,
               allow_inf: bool = False) -> float:
        """A real number (finite unless ``allow_inf``) in ``[min, max]`` (``(min, max]`` with
        ``min_exclusive``)."""
        return self._checked(check.number, key, default, gt=min if min_exclusive else None,
                             ge=None if min_exclusive else min, le=max, finite=not allow_inf)

    def integer(self, key: str, default: Any = _MISSING, *, min: int | None = None,
                max: int | None = None) -> int:
        """A whole number in ``[min, max]``."""
        return self._checked(check.integer, key, default, ge=min, le=max)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        """``true`` or ``false``."""
        return self._checked(check.boolean, key, default)

    def choice(self, key: str, choices: Any, default: Any = _MISSING) -> str:
        """One of the strings ``choices``."""
        return self._checked(check.choice, key, default, choices)

    def string(self, key: str, default: Any = _MISSING) -> str:
        """A string."""
        return self._checked(check.string, key, default)

    def sign(self, key: str, default: Any = _MISSING) -> float:
        """+1 or -1."""
        return self._checked(check.sign, key, default)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            k = unknown[0]
            raise ScenarioError(f"{self._name(k)}: unknown key (value {self.data[k]!r})")


# --- registries ------------------------------------------------------------------------------
PlantBuilder = Callable[[Table], Plant]
ControllerBuilder = Callable[[Table, float], Any]
PLANTS: dict[str, PlantBuilder] = {}
CONTROLLERS: dict[str, ControllerBuilder] = {}
MODEL_PARAMS = {"van_der_pol": ("k", "a", "b1", "b2", "m"), "affine": ("a_m", "b_m")}


def register_plant(name: str, builder: PlantBuilder) -> None:
    """Make ``[plant] kind = name`` build a plant with ``builder(table)``."""
    PLANTS[name] = builder


def register_controller_builder(name: str, builder: ControllerBuilder) -> None:
    """Make ``[controller] kind = name`` build a config with ``builder(table, dt)``."""
    CONTROLLERS[name] = builder


def _build_van_der_pol(t: Table) -> Plant:
    params = {n: t.number(n) for n in ("k", "a", "b1", "b2")}
    params["m"] = t.number("m", min=0.0, min_exclusive=True)
    init = t.table("initial", required=False)
    q0 = init.number("q", 0.0)
    dq0 = init.number("dq", 0.0)
    init.done()
    return _vdp_plant(**params, q0=q0, dq0=dq0)


register_plant("van_der_pol", _build_van_der_pol)


def _build_dc_motor(t: Table) -> Plant:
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
    init = t.table("initial", required=False)
    q0 = init.number("q", 0.0)
    dq0 = init.number("dq", 0.0)
    init.done()
    return _motor_plant(params, q0=q0, dq0=dq0)


register_plant("dc_motor", _build_dc_motor)


_LOAD_USER_CODE: contextvars.ContextVar[bool] = contextvars.ContextVar("rfpt_load_user_code",
                                                                        default=True)
"""False while ``scenario_from_dict`` checks a document before it imports any user code
(its first pass): the builders of user plants and models then check their fields and return a
stand-in."""


def user_code_allowed() -> bool:
    """Whether a builder may import user code (a Python module, an FMU) now; ``False`` in the
    first pass of ``scenario_from_dict``, which validates everything else first."""
    return _LOAD_USER_CODE.get()


def names_user_code(doc: Any) -> bool:
    """Whether a scenario document names code to run: ``[plant] kind = "python"`` or
    ``"fmu"``, or ``[controller.model] kind = "python"``."""
    if not isinstance(doc, Mapping):
        return False
    plant, controller = doc.get("plant"), doc.get("controller")
    model = controller.get("model") if isinstance(controller, Mapping) else None
    return (isinstance(plant, Mapping) and plant.get("kind") in ("python", "fmu")) or \
        (isinstance(model, Mapping) and model.get("kind") == "python")


def _stand_in_plant() -> Plant:
    """What a user plant's builder returns in the first pass (nothing of it is used)."""
    return _vdp_plant()


def _user_params(t: Table) -> dict[str, float]:
    """``[plant.params]``: name -> number (their order is the order of ``p``)."""
    pt = t.table("params", required=False)
    out = {}
    for k in list(pt.data):
        out[str(k)] = pt.number(k)
    pt.done()
    return out


def _build_python(t: Table) -> Plant:
    """``[plant] kind = "python"``: ``function = "module:rhs"`` (a right-hand side) or
    ``stepper = "module:Class"`` (a simulator object made with no arguments), ``x0``,
    ``[plant.params]``; ``compiled`` (default: when numba can)."""
    from ..plants._load import check_reference, load_object
    from ..plants._user import check_x0

    params = _user_params(t)
    x0 = t.raw("x0")
    name = t.string("name", "")
    if t.has("function") == t.has("stepper"):
        raise ScenarioError("plant.function: give either plant.function (a right-hand side) "
                            "or plant.stepper (a simulator class), got "
                            f"{'both' if t.has('function') else 'neither'}")
    if t.has("function"):
        compiled = t.raw("compiled", None)
        if compiled is not None:
            compiled = t.boolean("compiled")
        ref = t.string("function")
        if not user_code_allowed():
            check_reference("plant.function", ref)
            check_x0(x0)
            return _stand_in_plant()
        func = load_object("plant.function", ref)
        return Plant.from_function(func, x0=x0, params=params, name=name, compiled=compiled)
    ref = t.string("stepper")
    if not user_code_allowed():
        check_reference("plant.stepper", ref)
        check_x0(x0)
        return _stand_in_plant()
    cls = load_object("plant.stepper", ref)
    try:
        stepper = cls()
    except Exception as exc:  # noqa: BLE001 -- the user's class: one line
        raise ScenarioError(f"plant.stepper: {ref!r} could not be made with no arguments "
                            f"({type(exc).__name__}: {exc})") from None
    return Plant.from_stepper(stepper, x0=x0, params=params, name=name)


register_plant("python", _build_python)


def _build_fmu(t: Table) -> Plant:
    """``[plant] kind = "fmu"``: ``path``, ``inputs``, ``outputs``, ``[plant.params]``."""
    params = _user_params(t)
    path, inputs, outputs = t.string("path"), t.raw("inputs"), t.raw("outputs")
    name = t.string("name", "")
    if not user_code_allowed():  # an FMU's binary runs when it is opened: not yet
        if not Path(path).is_file():
            raise check.ConfigError("plant.path", "an existing .fmu file", path)
        return _stand_in_plant()
    return Plant.from_fmu(path, inputs=inputs, outputs=outputs, parameters=params, name=name)


register_plant("fmu", _build_fmu)


def resolve_paths(doc: dict[str, Any], base_dir: Path | None) -> dict[str, Any]:
    """Make the user-code references of a scenario document absolute against ``base_dir``
    (the scenario file's folder): ``plant.path`` (an FMU) and the file part of
    ``plant.function`` / ``plant.stepper`` / ``controller.model.function``
    (``"file.py:name"``).  Returns ``doc``."""
    if base_dir is None:
        return doc
    plant = doc.get("plant")
    if not isinstance(plant, dict):
        return doc
    path = plant.get("path")
    if isinstance(path, str) and plant.get("kind") == "fmu" and not Path(path).is_absolute():
        plant["path"] = str((base_dir / path).resolve())
    refs = [(plant, key) for key in ("function", "stepper")]
    controller = doc.get("controller")
    model = controller.get("model") if isinstance(controller, dict) else None
    if isinstance(model, dict):
        refs.append((model, "function"))
    for table, key in refs:
        ref = table.get(key)
        if isinstance(ref, str) and ":" in ref:
            module, _, name = ref.rpartition(":")
            if module.endswith(".py") and not Path(module).is_absolute():
                table[key] = f"{(base_dir / module).resolve()}:{name}"
    return doc


def _user_model(m: Table) -> Model | None:
    """``[controller.model] kind = "python"``: ``function = "module:inverse"`` (``"file.py:
    name"`` against the scenario file), ``[controller.model.params]``, ``compiled`` (default:
    when numba can), ``name``; ``None`` in the first pass (nothing imported)."""
    from ..plants._load import check_reference, load_object

    params = _user_params(m)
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
                               path="controller.model")


def _model(t: Table) -> tuple[str | Model, dict[str, float]]:
    m = t.table("model")
    kind = m.choice("kind", (*MODEL_PARAMS, "python"))
    if kind == "python":
        model = _user_model(m)
        if model is None:  # the first pass: a stand-in built-in model
            return "van_der_pol", dict.fromkeys(MODEL_PARAMS["van_der_pol"], 1.0)
        return model, {}
    positive = ("m",) if kind == "van_der_pol" else ()  # the mass of eq. 31
    params = {n: m.number(n, min=0.0 if n in positive else None, min_exclusive=True)
              for n in MODEL_PARAMS[kind]}
    m.done()
    return kind, params


def _common_prescription(t: Table) -> dict[str, Any]:
    out = {
        "lambda_": t.number("lambda", min=0.0, min_exclusive=True),
        "order": t.integer("order", 3, min=1, max=5),
        "derivatives": t.choice("derivatives", ("backward_difference", "measured"),
                                "backward_difference"),
    }
    try:  # the gains C(n, l) lambda^l of eq. 7 must be finite (lambda = 1e300 is not)
        prescription_gains(out["lambda_"], out["order"])
    except ValueError as exc:
        raise ScenarioError(f"{t._name('lambda')}: {exc}") from None
    return out


def _guards(t: Table) -> Guards:
    """``[controller.guards]``: the runtime guards (all off when the table is absent)."""
    g = t.table("guards", required=False)
    bounds = {n: g.number(n, math.inf, min=0.0, min_exclusive=True, allow_inf=True)
              for n in ("max_jump", "max_deformation", "growth_floor", "max_error", "u_limit")}
    out = Guards(growth_cycles=g.integer("growth_cycles", 3, min=1, max=10**6),
                 max_saturated_cycles=g.integer("max_saturated_cycles", 100, min=1,
                                                max=10**9),
                 rearm_cycles=g.integer("rearm_cycles", 0, min=0, max=10**9), **bounds)
    g.done()
    return out


def _build_rfpt(t: Table, dt: float) -> RFPTConfig:
    kw = _common_prescription(t)
    kind, params = _model(t)
    tau_acc = t.raw("tau_acc", None)
    if tau_acc is not None:
        tau_acc = t.number("tau_acc", min=0.0, min_exclusive=True)
    b_c = t.sign("b_c")
    return RFPTConfig(
        variant=t.choice("variant", ("exact_delay", "double_compartment",
                                     "double_compartment_aligned", "lowpass_delay")),
        dt=dt,
        delay_samples=t.integer("delay_samples", 1, min=0, max=16),
        k_c=t.number("k_c", min=0.0, min_exclusive=True),
        b_c=b_c,
        a_c=t.number("a_c", min=0.0, min_exclusive=True),
        tau=t.number("tau", min=0.0, min_exclusive=True),
        tau_acc=tau_acc,
        discretization=t.choice("discretization", ("exact", "euler"), "exact"),
        filter_position=t.boolean("filter_position", True),
        filter_velocity=t.boolean("filter_velocity", True),
        guards=_guards(t),
        anti_windup=t.boolean("anti_windup", False),
        model=kind, model_params=params, **kw)


def _build_ctc(t: Table, dt: float) -> CTCConfig:
    kw = _common_prescription(t)
    kind, params = _model(t)
    return CTCConfig(dt=dt, model=kind, model_params=params, **kw)


def _limits(t: Table) -> dict[str, float]:
    u_min = t.number("u_min", -math.inf, allow_inf=True)
    u_max = t.number("u_max", math.inf, allow_inf=True)
    if not u_min < u_max:
        raise ScenarioError(f"{t._name('u_max')}: must be > u_min ({u_min!r}), got {u_max!r}")
    return {"u_min": u_min, "u_max": u_max}


def _build_pid(t: Table, dt: float) -> PIDConfig:
    tt = t.raw("tracking_time", None)
    return PIDConfig(
        dt=dt, k_p=t.number("k_p", min=0.0), k_i=t.number("k_i", min=0.0),
        k_d=t.number("k_d", min=0.0),
        derivative_filter_tau=t.number("derivative_filter_tau", 0.0, min=0.0),
        anti_windup=t.choice("anti_windup", ("back_calculation", "clamping", "none"),
                             "back_calculation"),
        tracking_time=None if tt is None else t.number("tracking_time", min=0.0,
                                                       min_exclusive=True),
        derivative_on=t.choice("derivative_on", ("error", "measurement"), "error"),
        **_limits(t))


def _build_adrc(t: Table, dt: float) -> ADRCConfig:
    b0 = t.number("b0")
    if b0 == 0.0:
        raise ScenarioError(f"{t._name('b0')}: must be nonzero, got {b0!r}")
    return ADRCConfig(dt=dt, b0=b0,
                      omega_c=t.number("omega_c", min=0.0, min_exclusive=True),
                      omega_o=t.number("omega_o", min=0.0, min_exclusive=True), **_limits(t))


def _build_smc(t: Table, dt: float) -> SMCConfig:
    kind, params = _model(t)
    return SMCConfig(
        dt=dt, model=kind, model_params=params,
        lambda_=t.number("lambda", min=0.0, min_exclusive=True), k=t.number("k", min=0.0),
        phi=t.number("phi", min=0.0, min_exclusive=True),
        switching=t.choice("switching", ("boundary_layer", "super_twisting"), "boundary_layer"),
        k1=t.number("k1", 15.0, min=0.0), k2=t.number("k2", 110.0, min=0.0),
        velocity_filter_tau=t.number("velocity_filter_tau", 0.0, min=0.0),
        derivatives=t.choice("derivatives", ("backward_difference", "measured"),
                             "backward_difference"),
        **_limits(t))


register_controller_builder("rfpt", _build_rfpt)
register_controller_builder("ctc", _build_ctc)
register_controller_builder("pid", _build_pid)
register_controller_builder("adrc", _build_adrc)
register_controller_builder("smc", _build_smc)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: everything one closed-loop run needs.

    ``source`` keeps the TOML document it came from (for provenance and overrides).
    """

    name: str
    plant: Plant
    controller: Any
    trajectory: Trajectory
    sensor: Sensor
    actuator: Actuator
    duration: float
    seed: int
    substeps: int = 4
    description: str = ""
    timing: Timing = field(default_factory=Timing)
    faults: Faults = field(default_factory=Faults)
    source: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def simulate(self, seed: int | None = None,
                 injected: dict[int, float] | None = None,
                 error_bound: float = 1.0e6) -> SimulationResult:
        """Run the scenario (with its own seed unless ``seed`` is given) and its faults."""
        result = simulate(self.plant, self.controller, self.trajectory, self.duration,
                          sensor=self.sensor, actuator=self.actuator,
                          seed=self.seed if seed is None else seed, substeps=self.substeps,
                          injected=injected, timing=self.timing, faults=self.faults,
                          error_bound=error_bound)
        result.meta["scenario"] = self.name
        return result

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted-path fields replaced, e.g. ``{"controller.tau": 2e-3}``."""
        return scenario_from_dict(apply_overrides(self.source, overrides))


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Copy of a scenario document with dotted-path keys set (tables are created as needed)."""
    out = copy.deepcopy(dict(doc))
    for path, value in overrides.items():
        parts = path.split(".")
        node = out
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            elif not isinstance(nxt, dict):
                raise ScenarioError(f"{path}: {p!r} is not a table")
            node = nxt
        node[parts[-1]] = value
    return out


def scenario_from_dict(doc: Mapping[str, Any]) -> Scenario:
    """Validate a scenario document (the parsed TOML) into a ``Scenario``.

    A document that names user code (a Python plant or model, an FMU: ``names_user_code``)
    is validated twice: first with stand-ins for that code, so that a bad field anywhere is
    reported before any of it is imported or run, then for real.
    """
    if names_user_code(doc):
        token = _LOAD_USER_CODE.set(False)
        try:
            _read_scenario(doc)
        finally:
            _LOAD_USER_CODE.reset(token)
    return _read_scenario(doc)


def _read_scenario(doc: Mapping[str, Any]) -> Scenario:
    top = Table(doc, "")
    name = top._checked(check.file_stem, "name", "scenario")
    description = top.string("description", "")
    duration = top.number("duration", min=0.0, min_exclusive=True)
    seed = top.integer("seed", 0, min=0, max=2**32 - 1)

    pt = top.table("plant")
    pkind = pt.choice("kind", PLANTS)
    plant = PLANTS[pkind](pt)
    pt.done()

    ct = top.table("controller")
    ckind = ct.choice("kind", CONTROLLERS)
    dt = ct.number("dt", min=0.0, min_exclusive=True)
    if duration < dt:
        raise ScenarioError(f"duration: must be at least one control period ({dt:g} s), got "
                            f"{duration!r}")
    if not duration / dt <= MAX_CYCLES:
        raise ScenarioError(f"duration: must be at most {MAX_CYCLES:.3g} control periods "
                            f"({MAX_CYCLES * dt:.3g} s), got {duration!r}")
    n_cycles = int(round(duration / dt))
    check.fits_in_memory("duration", duration, log_bytes(n_cycles),
                         f"the time series of its {n_cycles} cycles", error=ScenarioError)
    controller = CONTROLLERS[ckind](ct, dt)
    ct.done()

    tt = top.table("trajectory")
    traj = {"kind": tt.choice("kind", ("sine", "smooth_sine")),
            "amplitude": tt.number("amplitude"), "omega": tt.number("omega"),
            "phase": tt.number("phase", 0.0), "offset": tt.number("offset", 0.0),
            "ramp_time": tt.number("ramp_time", 1.0, min=0.0, min_exclusive=True)}
    tt.done()
    with check.raising(ScenarioError):  # its peaks finite (names the field)
        trajectory = Trajectory(**traj)

    st = top.table("sensor", required=False)
    quantum = st.number("quantum", 0.0, min=0.0)
    if st.has("counts_per_revolution"):  # an encoder on a rotary shaft: quantum 2 pi / counts
        counts = st.integer("counts_per_revolution", min=1)
        if st.has("quantum"):
            raise ScenarioError(f"sensor.counts_per_revolution: give either it or "
                                f"sensor.quantum, not both (got {counts!r} and {quantum!r})")
        quantum = 2.0 * math.pi / counts
    noise_sigma = st.number("noise_sigma", 0.0, min=0.0)
    if noise_sigma > max_noise_sigma(dt):
        raise ScenarioError(f"sensor.noise_sigma: must be at most {max_noise_sigma(dt):.3g} "
                            f"(eq. 32b of a noise sample must stay finite at dt = {dt:g} s), "
                            f"got {noise_sigma!r}")
    sensor = Sensor(noise_sigma=noise_sigma, quantum=quantum)
    st.done()

    at = top.table("actuator", required=False)
    u_min = at.number("u_min", -math.inf, allow_inf=True)
    u_max = at.number("u_max", math.inf, allow_inf=True)
    if not u_min < u_max:
        raise ScenarioError(f"actuator.u_max: must be > actuator.u_min ({u_min!r}), got "
                            f"{u_max!r}")
    pwm_max = at.number("pwm_max", 0.0, min=0.0)
    polarity = at.sign("polarity", 1.0)
    dead_band = at.number("dead_band", 0.0, min=0.0, max=pwm_max)
    at.done()
    actuator = Actuator(u_min, u_max, pwm_max=pwm_max, polarity=polarity, dead_band=dead_band)
    plant_pwm = plant.info.get("pwm_max")
    if plant_pwm is not None and pwm_max != plant_pwm:
        raise ScenarioError(f"actuator.pwm_max: the {pkind} plant takes a PWM duty of full "
                            f"scale {plant_pwm:g} (plant.pwm_max), got {pwm_max!r}")

    tm = top.table("timing", required=False)
    try:
        timing = Timing(
            jitter=tm.choice("jitter", ("none", "uniform", "normal"), "none"),
            jitter_scale=tm.number("jitter_scale", 0.0, min=0.0),
            jitter_model=tm.choice("jitter_model", ("timer", "free_running"), "timer"),
            controller_dt=tm.choice("controller_dt", ("nominal", "measured"), "nominal"),
            read_latency=tm.number("read_latency", 0.0, min=0.0),
            output_latency=tm.number("output_latency", 0.0, min=0.0),
            miss_probability=tm.number("miss_probability", 0.0, min=0.0),
        )
        timing.check(dt)
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(str(exc)) from None
    tm.done()

    sim = top.table("simulation", required=False)
    substeps = sim.integer("substeps", 4, min=1, max=1000)
    fastest = plant.info.get("fastest_time_constant")
    if fastest is not None and dt / substeps > fastest:
        raise ScenarioError(
            f"simulation.substeps: the RK4 sub-step dt/substeps = {dt / substeps:.3g} s is "
            f"longer than the plant's {plant.info.get('fastest_time_constant_name', '')} "
            f"{fastest:.3g} s; use at least {math.ceil(dt / fastest)} sub-steps (or "
            f"plant.inductance = 0: quasi-static current), got {substeps!r}")
    sim.done()
    faults = _read_faults(top.table("faults", required=False), dt, int(round(duration / dt)),
                          sensor, actuator)
    top.done()
    return Scenario(name=name, plant=plant, controller=controller, trajectory=trajectory,
                    sensor=sensor, actuator=actuator, duration=duration, seed=seed,
                    substeps=substeps, description=description, timing=timing,
                    faults=faults, source=copy.deepcopy(dict(doc)))


def _read_faults(ft: Table, dt: float, n_steps: int, sensor: Sensor,
                 actuator: Actuator) -> Faults:
    """``[faults]``: ``enabled``, ``seed`` and a list of ``[[faults.events]]`` tables."""
    enabled = ft.boolean("enabled", True)
    seed = ft.integer("seed", 0, min=0, max=2**32 - 1)
    events_doc = ft._checked(check.sequence, "events", [],
                             what="a list of tables ([[faults.events]])")
    events = []
    for i, doc in enumerate(events_doc):
        et = Table(doc, f"faults.events[{i}]")
        kind = et.choice("kind", FAULT_KINDS)
        start = et.number("start", min=0.0)
        duration = et.raw("duration", None)
        if duration is not None:
            duration = et.number("duration", min=0.0, min_exclusive=True)
        # nan/inf allowed: checked by kind below
        value = et._checked(check.number, "value", math.nan, finite=False, nan=True)
        count = et.integer("count", 0, min=0, max=10**6)
        et.done()
        with check.raising(ScenarioError, prefix=f"faults.events[{i}]."):
            events.append(InjectedFault(kind, start, duration, value, count))
    ft.done()
    faults = Faults(tuple(events), seed=seed, enabled=enabled)
    with check.raising(ScenarioError):  # resolve against the run (encoder quantum, actuator
        faults.schedule(dt, n_steps, sensor.quantum, actuator.pack())  # limits, spike windows)
    return faults


SCENARIO_DIR = Path(__file__).parent / "scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the scenario files shipped with rfpt (usable with :func:`load_scenario`)."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file, or a shipped scenario by name.

    Raises
    ------
    ScenarioError
        With a one-line message naming the field and the bad value.
    FileNotFoundError
        If the file does not exist and is not a shipped scenario's name.
    """
    p = Path(path)
    if not p.exists():
        shipped = SCENARIO_DIR / f"{p.name.removesuffix('.toml')}.toml"
        if shipped.exists():
            p = shipped
        else:
            raise FileNotFoundError(f"scenario file not found: {str(path)!r} (shipped: "
                                    f"{', '.join(shipped_scenarios())})")
    doc = check.read_toml(p, "scenario", ScenarioError)
    return scenario_from_dict(resolve_paths(doc, p.parent))
