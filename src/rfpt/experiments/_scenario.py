"""Scenarios as data: a TOML file -> a validated ``Scenario``.

A scenario names the plant and its true parameters, the controller with its gains, filters and
approximate model, the nominal trajectory, the sensor, the actuator, the duration and the seed.
One schema serves one axis and robots: a robot is a scenario whose plant has ``n`` joints
(``[plant] kind = "arm2" | "mujoco" | "pinocchio"``, or a user plant with ``n_joints``), with
per-joint fields as lists (docs/scenarios.md).
Every field is checked; an unknown key, a value of the wrong type or out of range raises a
``ScenarioError`` (a ``ValueError``) whose one-line message names the field (dotted path)
and the value.  Plants and controllers are looked up in registries, so further kinds plug in
with ``register_plant`` and ``register_controller_builder`` (``rfpt.experiments``).  The
robot files of earlier releases (``kind = "robot"``, a top-level ``[model]``,
``plant.n_sub``, ``sensor.seed``, ``sensor.encoder_counts``) are read as the same scenario.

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

import copy
import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as check
from ..sim import Actuator, Plant, Sensor, SimulationResult, Timing, Trajectory, simulate
from ..sim._faults import FAULT_KINDS, Faults, InjectedFault
from ..sim._plant_outputs import check_relative_degree
from ..sim._sensor_actuator import max_noise_sigma
from ..sim._simulate import log_bytes
from ._toml import BuildContext, ScenarioError, Table
from ._toml_controllers import CONTROLLERS
from ._toml_plants import _LOAD_USER_CODE, PLANTS, ROBOT_PLANTS, names_user_code

MAX_CYCLES = float(2**53)
"""Most control cycles a run may have: cycle numbers are float64 in the fault schedule
(``rfpt.sim._faults``), exact up to 2**53."""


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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: everything one closed-loop run needs.

    ``source`` keeps the TOML document it came from (for provenance and overrides).
    """

    name: str
    plant: Plant
    controller: Any
    trajectory: Any
    sensor: Sensor
    actuator: Actuator
    duration: float
    seed: int
    substeps: int = 4
    description: str = ""
    timing: Timing = field(default_factory=Timing)
    faults: Faults = field(default_factory=Faults)
    source: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    error_bound: float = 1.0e6
    base_dir: Path | None = field(default=None, repr=False, compare=False)
    dynamics: tuple[Any, Any] = field(default=(None, None), repr=False, compare=False)
    """(plant, model) rigid-body dynamics of a robot scenario (``mass_matrix(q)``), or None."""
    path: Path | None = field(default=None, repr=False, compare=False)
    """The TOML file it was read from (``load_scenario``; its text keeps the comments that
    ``source`` lost), or None."""

    @property
    def n_joints(self) -> int:
        """The plant's joints (1: one axis)."""
        return int(self.plant.n_joints)

    def simulate(self, seed: int | None = None,
                 injected: dict[int, float] | None = None,
                 error_bound: float | None = None, duration: float | None = None
                 ) -> SimulationResult:
        """Run the scenario (with its own seed unless ``seed`` is given) and its faults.

        ``error_bound``: a tracking error beyond it stops the run as diverged (default the
        scenario's ``simulation.error_bound``); ``duration`` [s]: another run length.
        """
        start = time.perf_counter()
        result = simulate(self.plant, self.controller, self.trajectory,
                          self.duration if duration is None else duration,
                          sensor=self.sensor, actuator=self.actuator,
                          seed=self.seed if seed is None else seed, substeps=self.substeps,
                          injected=injected, timing=self.timing, faults=self.faults,
                          error_bound=self.error_bound if error_bound is None else error_bound)
        result.meta["scenario"] = self.name
        result.meta.setdefault("seconds", time.perf_counter() - start)
        return result

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted-path fields replaced, e.g. ``{"controller.tau": 2e-3}``."""
        return scenario_from_dict(apply_overrides(self.source, overrides), self.base_dir)

    def mass_matrices(self) -> tuple[Any, Any]:
        """``(H, H~)``: the plant's and the model's joint-space inertia ``q -> (n, n)`` of a
        robot scenario (the convergence analysis of docs/robots.md §2)."""
        plant, model = self.dynamics
        if plant is None or model is None:
            raise ScenarioError(f"plant.kind: the mass matrices need a robot plant (arm2, "
                                f"mujoco, pinocchio) and a robot model ([controller.model] "
                                f"arm2 or pinocchio); scenario {self.name!r} has none")
        return plant.mass_matrix, model.mass_matrix


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Copy of a scenario document with dotted-path keys set (tables are created as needed; a
    number indexes a list: ``plant.perturbations.0.payload.mass``)."""
    out = copy.deepcopy(dict(doc))
    for path, value in overrides.items():
        parts = path.split(".")
        node: Any = out
        for p in parts[:-1]:
            if isinstance(node, list):
                node = _list_entry(node, p, path)
                continue
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            elif not isinstance(nxt, dict | list):
                raise ScenarioError(f"{path}: {p!r} is not a table")
            node = nxt
        if isinstance(node, list):
            node[_list_index(node, parts[-1], path)] = value
        else:
            node[parts[-1]] = value
    return out


def _list_index(node: list, part: str, path: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise ScenarioError(f"{path}: {part!r} is not an index of the list (0..{len(node) - 1})")
    return int(part)


def _list_entry(node: list, part: str, path: str) -> Any:
    entry = node[_list_index(node, part, path)]
    if not isinstance(entry, dict | list):
        raise ScenarioError(f"{path}: entry {part} is not a table")
    return entry


LEGACY_ROBOT_KEYS = ("kind", "name", "description", "duration", "plant", "model", "controller",
                     "trajectory", "sensor")


def translate_legacy(doc: Mapping[str, Any]) -> Mapping[str, Any]:
    """A robot file of earlier releases (``kind = "robot"``) as a scenario document of the
    one schema: ``[model]`` becomes ``[controller.model]``, ``plant.n_sub`` becomes
    ``simulation.substeps``, ``sensor.seed`` the scenario's ``seed``, ``sensor.encoder_counts``
    ``sensor.counts_per_revolution``; the benchmark's defaults (10 s, the exact arm, the
    approximate model) are filled in.  Any other document is returned as it is."""
    if not isinstance(doc, Mapping) or doc.get("kind") != "robot":
        return doc
    for key in doc:
        if key not in LEGACY_ROBOT_KEYS:
            raise ScenarioError(f"{key}: unknown key of a kind = 'robot' scenario (value "
                                f"{doc[key]!r})")
    out: dict[str, Any] = copy.deepcopy({k: v for k, v in doc.items() if k != "kind"})
    out.setdefault("duration", 10.0)
    plant = out.setdefault("plant", {"kind": "arm2"})
    controller = out.setdefault("controller", {})
    if isinstance(plant, dict):
        plant.setdefault("kind", "arm2")
        if "n_sub" in plant:
            out["simulation"] = {"substeps": plant.pop("n_sub")}
    if isinstance(controller, dict):
        controller.setdefault("kind", "rfpt")
        controller.setdefault("dt", 1e-3)
        defaults = {"variant": "double_compartment", "lambda": 16.0, "k_c": 1e5, "b_c": -1.0,
                    "a_c": 0.9e-5, "tau": 1e-3} if controller["kind"] in ("rfpt", "ctc") \
            else {}
        if controller["kind"] == "ctc":
            defaults = {"lambda": 16.0}
            for k in ("variant", "deformation", "sigmoid", "k_c", "b_c", "a_c", "h_limit",
                      "tau", "tau_acc", "filter_position", "filter_velocity", "guards"):
                controller.pop(k, None)  # plain computed torque has none of these
        for k, v in defaults.items():
            controller.setdefault(k, v)
        model = out.pop("model", {"kind": "arm2"})
        if isinstance(model, dict):
            model.setdefault("kind", "arm2")
        controller["model"] = model
    sensor = out.get("sensor")
    if isinstance(sensor, dict):
        if "seed" in sensor:
            out["seed"] = sensor.pop("seed")
        counts = sensor.pop("encoder_counts", 0)
        if counts:
            sensor["counts_per_revolution"] = counts
    out.setdefault("trajectory", {"kind": "cosine", "amplitude": [30.0, 45.0]})
    return out


def scenario_from_dict(doc: Mapping[str, Any], base_dir: str | Path | None = None
                       ) -> Scenario:
    """Validate a scenario document (the parsed TOML) into a ``Scenario``.

    ``base_dir``: the folder relative files are looked up in first (the scenario file's).  A
    document that names user code (a Python plant, model or reference, an FMU:
    ``names_user_code``) is validated twice: first with stand-ins for that code, so that a bad
    field anywhere is reported before any of it is imported or run, then for real.
    """
    doc = translate_legacy(doc)
    base = None if base_dir is None else Path(base_dir)
    if names_user_code(doc):
        token = _LOAD_USER_CODE.set(False)
        try:
            _read_scenario(doc, base)
        finally:
            _LOAD_USER_CODE.reset(token)
    return _read_scenario(doc, base)


def _read_scenario(doc: Mapping[str, Any], base_dir: Path | None) -> Scenario:
    top = Table(doc, "")
    name = top._checked(check.file_stem, "name", "scenario")
    description = top.string("description", "")
    duration = top.number("duration", min=0.0, min_exclusive=True)
    seed = top.integer("seed", 0, min=0, max=2**32 - 1)
    pt, ct = top.table("plant"), top.table("controller")
    pkind = pt.choice("kind", PLANTS)
    ckind = ct.choice("kind", CONTROLLERS)
    dt = ct.number("dt", min=0.0, min_exclusive=True)
    _check_duration(duration, dt)
    sim = top.table("simulation", required=False)
    ctx = BuildContext(dt=dt, substeps=sim.integer("substeps", 4, min=1, max=1000),
                       base_dir=base_dir)

    plant = PLANTS[pkind](pt, ctx)
    pt.done()
    n = ctx.n_joints = int(plant.n_joints)
    n_cycles = int(round(duration / dt))
    check.fits_in_memory("duration", duration, log_bytes(n_cycles, 1, n),
                         f"the time series of its {n_cycles} cycles", error=ScenarioError)
    tt = top.table("trajectory")
    trajectory = _read_trajectory(tt, n, base_dir, _path_inverse_dynamics(tt, ct, ctx))
    with check.raising(ScenarioError):  # the input acts on the output's acceleration
        check_relative_degree(plant, trajectory, duration, dt)
    ctx.extras["reference"] = (trajectory, duration)  # for gains set along it (slotine_li)
    ctx.q_start = np.atleast_1d(np.asarray(trajectory.sample(np.zeros(1))[0],
                                           dtype=float)).reshape(-1)[:n]
    if pkind in ROBOT_PLANTS and "initial" not in pt.data:  # at rest at the reference's start
        x0 = np.array(plant.x0, dtype=float)
        x0[plant.output_indices[:, 0]] = ctx.q_start
        plant = dataclasses.replace(plant, x0=x0)
    controller = CONTROLLERS[ckind](ct, ctx)
    ct.done()

    sensor = _read_sensor(top.table("sensor", required=False), dt)
    actuator = _read_actuator(top.table("actuator", required=False), plant, pkind)
    timing = _read_timing(top.table("timing", required=False), dt)
    substeps = ctx.substeps
    fastest = plant.info.get("fastest_time_constant")
    if fastest is not None and dt / substeps > fastest:
        raise ScenarioError(
            f"simulation.substeps: the RK4 sub-step dt/substeps = {dt / substeps:.3g} s is "
            f"longer than the plant's {plant.info.get('fastest_time_constant_name', '')} "
            f"{fastest:.3g} s; use at least {math.ceil(dt / fastest)} sub-steps (or "
            f"plant.inductance = 0: quasi-static current), got {substeps!r}")
    error_bound = sim.number("error_bound", 1.0e6 if n == 1 else 10.0, min=0.0,
                             min_exclusive=True, allow_inf=True)
    sim.done()
    faults = _read_faults(top.table("faults", required=False), dt, n_cycles, sensor, actuator,
                          n)
    top.done()
    return Scenario(name=name, plant=plant, controller=controller, trajectory=trajectory,
                    sensor=sensor, actuator=actuator, duration=duration, seed=seed,
                    substeps=substeps, description=description, timing=timing,
                    faults=faults, source=copy.deepcopy(dict(doc)), error_bound=error_bound,
                    base_dir=base_dir,
                    dynamics=(ctx.plant_dynamics, ctx.extras.get("model_dynamics")))


def _check_duration(duration: float, dt: float) -> None:
    if duration < dt:
        raise ScenarioError(f"duration: must be at least one control period ({dt:g} s), got "
                            f"{duration!r}")
    if not duration / dt <= MAX_CYCLES:
        raise ScenarioError(f"duration: must be at most {MAX_CYCLES:.3g} control periods "
                            f"({MAX_CYCLES * dt:.3g} s), got {duration!r}")


def _path_inverse_dynamics(tt: Table, ct: Table, ctx: BuildContext) -> Any:
    """The inverse dynamics ``tau(q, dq, ddq)`` toppra's torque constraint uses for a ``path``
    with ``max_torque`` (None for any other trajectory): the controller's robot model
    (``[controller.model]`` of kind ``pinocchio`` or ``arm2``, the model the user has, built
    as the controller gets it), else the plant's own (a ``pinocchio`` or ``arm2`` plant)."""
    if tt.raw("kind", None) != "path" or "max_torque" not in tt.data:
        return None
    from ._toml_controllers import read_model

    table = ct.data.get("model")
    if isinstance(table, Mapping) and table.get("kind") in ("pinocchio", "arm2"):
        probe = BuildContext(dt=ctx.dt, substeps=ctx.substeps, base_dir=ctx.base_dir,
                             n_joints=ctx.n_joints)
        read_model(Table(ct.data, "controller"), probe)
        return probe.extras["model_dynamics"].inverse_dynamics
    dynamics = getattr(ctx.plant_dynamics, "inverse_dynamics", None)
    if dynamics is None:
        raise ScenarioError(f"trajectory.max_torque: toppra's torque limit needs a robot model "
                            f"([controller.model] kind = 'pinocchio' or 'arm2', or a pinocchio "
                            f"or arm2 plant), got {tt.data['max_torque']!r}")
    return dynamics


def _read_trajectory(tt: Table, n: int, base_dir: Path | None,
                     inverse_dynamics: Any = None) -> Any:
    """``[trajectory]``: ``sine`` / ``smooth_sine`` of one axis as ``rfpt.Trajectory``, every
    other kind (and any n) by ``rfpt.trajectories.trajectory_from_table`` (``inverse_dynamics``:
    a ``path``'s torque limit, ``_path_inverse_dynamics``)."""
    from ..trajectories import Cosine, trajectory_from_table
    from ._toml_plants import user_code_allowed

    kind = tt.raw("kind", None)
    scalar = all(not isinstance(v, list | tuple) for v in tt.data.values())
    if kind in ("sine", "smooth_sine") and n == 1 and scalar:
        traj = {"kind": tt.choice("kind", ("sine", "smooth_sine")),
                "amplitude": tt.number("amplitude"), "omega": tt.number("omega"),
                "phase": tt.number("phase", 0.0), "offset": tt.number("offset", 0.0),
                "ramp_time": tt.number("ramp_time", 1.0, min=0.0, min_exclusive=True)}
        tt.done()
        with check.raising(ScenarioError):  # its peaks finite (names the field)
            return Trajectory(**traj)
    tt.used.update(tt.data)
    if kind == "python" and not user_code_allowed():  # the first pass: nothing imported
        from ..plants._load import check_reference

        check_reference("trajectory.function", tt.data.get("function"))
        return Cosine([0.0] * n)
    with check.raising(ScenarioError):
        return trajectory_from_table(tt.data, "trajectory", base_dir, n_joints=n,
                                     inverse_dynamics=inverse_dynamics)


def _read_sensor(st: Table, dt: float) -> Sensor:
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
    st.done()
    return Sensor(noise_sigma=noise_sigma, quantum=quantum)


def _read_actuator(at: Table, plant: Plant, pkind: str) -> Actuator:
    u_min = at.number("u_min", -math.inf, allow_inf=True)
    u_max = at.number("u_max", math.inf, allow_inf=True)
    if not u_min < u_max:
        raise ScenarioError(f"actuator.u_max: must be > actuator.u_min ({u_min!r}), got "
                            f"{u_max!r}")
    pwm_max = at.number("pwm_max", 0.0, min=0.0)
    polarity = at.sign("polarity", 1.0)
    dead_band = at.number("dead_band", 0.0, min=0.0, max=pwm_max)
    at.done()
    plant_pwm = plant.info.get("pwm_max")
    if plant_pwm is not None and pwm_max != plant_pwm:
        raise ScenarioError(f"actuator.pwm_max: the {pkind} plant takes a PWM duty of full "
                            f"scale {plant_pwm:g} (plant.pwm_max), got {pwm_max!r}")
    return Actuator(u_min, u_max, pwm_max=pwm_max, polarity=polarity, dead_band=dead_band)


def _read_timing(tm: Table, dt: float) -> Timing:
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
    return timing


def _read_faults(ft: Table, dt: float, n_steps: int, sensor: Sensor,
                 actuator: Actuator, n_joints: int = 1) -> Faults:
    """``[faults]``: ``enabled``, ``seed`` and a list of ``[[faults.events]]`` tables (each
    on ``joint`` 0..n-1, default 0)."""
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
        joint = et.integer("joint", 0, min=0, max=n_joints - 1)
        et.done()
        with check.raising(ScenarioError, prefix=f"faults.events[{i}]."):
            events.append(InjectedFault(kind, start, duration, value, count, joint=joint))
    ft.done()
    faults = Faults(tuple(events), seed=seed, enabled=enabled)
    with check.raising(ScenarioError):  # resolve against the run (encoder quantum, actuator
        faults.schedule(dt, n_steps, sensor.quantum, actuator.pack())  # limits, spike windows)
    return faults



SCENARIO_DIR = Path(__file__).parent / "scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the scenario files shipped with rfpt (usable with ``load_scenario``)."""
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
    sc = scenario_from_dict(resolve_paths(doc, p.parent), p.parent)
    return dataclasses.replace(sc, path=p.resolve())
