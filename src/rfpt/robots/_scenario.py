"""Robot scenarios: a TOML file with ``kind = "robot"`` (docs/robots.md "Scenarios").

Tables: ``[plant]`` (``kind = "arm2" | "mujoco" | "pinocchio"``), ``[model]`` (the controller's
approximate model: ``kind = "arm2" | "pinocchio"``), ``[controller]`` (``kind = "rfpt" |
"ctc" | "pid" | "slotine_li"``), ``[trajectory]`` (``kind = "cosine"``), ``[sensor]``.  Files
named in ``plant.path`` / ``plant.urdf`` / ``model.urdf`` are looked up next to the scenario,
then among the shipped robot files (``arm2.urdf``, ``arm2.xml``, ``arm6.urdf``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError, choice, file_stem, fits_in_memory, integer, number, read_toml
from ..controllers import JointPIDConfig, SlotineLiConfig
from ..controllers._guards import Guards
from ..controllers._rfpt_config import DEFORMATIONS, SIGMOIDS, VARIANTS, JointRFPTConfig
from ..plants._arm2 import Arm2Model, Arm2Parameters
from ..sim._simulate import max_noise_sigma
from ._assets import ASSETS, asset_path
from ._loop import CosineTrajectory, PinocchioPlant, RobotRun, simulate_arm2, simulate_robot

SCENARIO_DIR = Path(__file__).parent / "scenarios"
ARM_FIELDS = ("m1", "l1", "lc1", "i1", "me", "lce", "ie", "delta_e", "fv")


def is_robot_scenario(path: str | Path) -> bool:
    """Whether ``path`` (a file or a shipped robot scenario's name) is a robot scenario."""
    p = _resolve_scenario(path, missing_ok=True)
    if p is None:
        return False
    try:
        return read_toml(p, "scenario").get("kind") == "robot"
    except (ValueError, OSError):  # the scenario reader reports it
        return False


def shipped_robot_scenarios() -> list[str]:
    """Names of the shipped robot scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def _resolve_scenario(path: str | Path, missing_ok: bool = False) -> Path | None:
    p = Path(path)
    if p.exists():
        return p
    shipped = SCENARIO_DIR / f"{p.name.removesuffix('.toml')}.toml"
    if shipped.exists():
        return shipped
    if missing_ok:
        return None
    raise FileNotFoundError(f"scenario file not found: {str(path)!r} (shipped robot "
                            f"scenarios: {', '.join(shipped_robot_scenarios())})")


def _table(doc: dict, name: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise ConfigError(name, "a table", t)
    return t


def _unknown(table: dict, allowed: tuple[str, ...], path: str) -> None:
    for k in table:
        if k not in allowed:
            raise ConfigError(f"{path}.{k}", "a known field (" + ", ".join(allowed) + ")",
                              table[k])


def _file(path: str, value: Any, base: Path) -> Path:
    if not isinstance(value, str):
        raise ConfigError(path, "a file name", value)
    p = Path(value)
    if not p.is_absolute() and (base / p).exists():
        return base / p
    if p.exists():
        return p
    if value in ASSETS:
        return asset_path(value)
    raise ConfigError(path, "an existing file or a shipped robot file (" + ", ".join(ASSETS)
                      + ")", value)


def _arm(table: dict, path: str, default: Arm2Parameters) -> Arm2Parameters:
    values = {}
    for k in ARM_FIELDS:
        if k in table:
            v = number(f"{path}.{k}", table[k])
            values[k] = math.radians(v) if k == "delta_e" else v  # delta_e in degrees
    return Arm2Parameters(**{**default.__dict__, **values})


@dataclass
class RobotScenario:
    """A robot scenario read from TOML (module docstring); :meth:`simulate` runs it."""

    name: str
    description: str
    duration: float
    plant: dict
    model: dict
    controller: dict
    trajectory: CosineTrajectory
    sensor: dict
    base: Path

    # --- builders ---------------------------------------------------------------------------
    def build_plant(self) -> object:
        """The simulated robot (``Arm2Parameters`` for the compiled loop, or a plant object)."""
        t = self.plant
        kind = choice("plant.kind", t.get("kind", "arm2"), ("arm2", "mujoco", "pinocchio"))
        dt = number("controller.dt", self.controller.get("dt", 1e-3), gt=0.0)
        n_sub = integer("plant.n_sub", t.get("n_sub", 4), ge=1)
        if kind == "arm2":
            _unknown(t, ("kind", "n_sub", *ARM_FIELDS), "plant")
            return _arm(t, "plant", Arm2Parameters())
        if kind == "mujoco":
            from ._mujoco import MujocoPlant

            _unknown(t, ("kind", "n_sub", "path", "integrator", "damping", "frictionloss",
                         "armature", "torque_limit", "gravity"), "plant")
            return MujocoPlant(_file("plant.path", t.get("path"), self.base), dt=dt, n_sub=n_sub,
                               integrator=t.get("integrator", "RK4"), damping=t.get("damping"),
                               frictionloss=t.get("frictionloss"), armature=t.get("armature"),
                               torque_limit=t.get("torque_limit", math.inf),
                               gravity=t.get("gravity"))
        from ._pinocchio import PinocchioModel

        _unknown(t, ("kind", "n_sub", "urdf", "perturbations", "gravity"), "plant")
        return PinocchioPlant(PinocchioModel(_file("plant.urdf", t.get("urdf"), self.base),
                                             t.get("perturbations", []), t.get("gravity"),
                                             field="plant"), dt=dt, n_sub=n_sub)

    def build_model(self) -> object:
        """The controller's approximate model (``Arm2Model`` or ``PinocchioModel``)."""
        t = self.model
        kind = choice("model.kind", t.get("kind", "arm2"), ("arm2", "pinocchio"))
        if kind == "arm2":
            _unknown(t, ("kind", *ARM_FIELDS), "model")
            return Arm2Model(_arm(t, "model", Arm2Parameters.approximate()))
        from ._pinocchio import PinocchioModel

        _unknown(t, ("kind", "urdf", "perturbations", "gravity"), "model")
        perts = t.get("perturbations", [])
        if not isinstance(perts, list):
            raise ConfigError("model.perturbations", "a list of tables", perts)
        return PinocchioModel(_file("model.urdf", t.get("urdf"), self.base), perts,
                              t.get("gravity"), field="model")

    def build_controller(self, model: object, n_joints: int) -> object:
        """The controller config for ``model`` and ``n_joints`` joints."""
        t = self.controller
        kind = choice("controller.kind", t.get("kind", "rfpt"),
                      ("rfpt", "ctc", "pid", "slotine_li"))
        dt = number("controller.dt", t.get("dt", 1e-3), gt=0.0)
        lam = t.get("lambda", 16.0)
        if kind in ("rfpt", "ctc"):
            _unknown(t, ("kind", "variant", "deformation", "sigmoid", "lambda", "order", "k_c",
                         "b_c", "a_c", "h_limit", "dt", "tau", "tau_acc", "filter_position",
                         "filter_velocity", "guards"), "controller")
            arm = isinstance(model, Arm2Model)
            g = t.get("guards", {})
            if not isinstance(g, dict):
                raise ConfigError("controller.guards", "a table", g)
            _unknown(g, tuple(Guards.__dataclass_fields__), "controller.guards")
            return JointRFPTConfig(
                n_joints=n_joints, variant=choice("controller.variant",
                                                  t.get("variant", "double_compartment"),
                                                  VARIANTS),
                deformation=choice("controller.deformation", t.get("deformation",
                                                                   "projection"), DEFORMATIONS),
                sigmoid=choice("controller.sigmoid", t.get("sigmoid", "tanh"), SIGMOIDS),
                lambda_=tuple(lam) if isinstance(lam, list) else lam,
                order=t.get("order", 3), k_c=t.get("k_c", 1e5), b_c=t.get("b_c", -1.0),
                a_c=t.get("a_c", 0.9e-5), h_limit=t.get("h_limit", 1e-12), dt=dt,
                tau=t.get("tau", 1e-3), tau_acc=t.get("tau_acc"),
                filter_position=t.get("filter_position", True),
                filter_velocity=t.get("filter_velocity", True), adaptive=kind == "rfpt",
                model="arm2" if arm else model,
                arm=model.params if arm else Arm2Parameters.approximate(), guards=Guards(**g))
        if kind == "pid":
            _unknown(t, ("kind", "lambda", "dt"), "controller")
            q0 = self.trajectory.sample(np.zeros(1))[0][0]
            inertia = np.diag(model.mass_matrix(q0))
            return JointPIDConfig.pole_placement(number("controller.lambda", lam, gt=0.0),
                                                 inertia, dt=dt)
        _unknown(t, ("kind", "lambda", "dt", "gamma"), "controller")
        if not isinstance(model, Arm2Model):
            raise ConfigError("model.kind", "'arm2' for controller.kind 'slotine_li' (its "
                              "regressor is the benchmark arm's)", self.model.get("kind"))
        return SlotineLiConfig.same_bandwidth(number("controller.lambda", lam, gt=0.0),
                                              number("controller.gamma", t.get("gamma", 3.0),
                                                     ge=0.0), model.params, dt)

    @property
    def seed(self) -> int:
        """The sensor noise seed of the scenario (``sensor.seed``, default 0)."""
        return integer("sensor.seed", self.sensor.get("seed", 0), ge=0)

    def validate(self) -> None:
        """Build plant, model and controller once (every field checked, nothing run).

        Raises
        ------
        ValueError
            One line naming the field (``rfpt._validate.ConfigError``).
        """
        self._build()

    def _build(self) -> tuple[object, object, object]:
        plant = self.build_plant()
        model = self.build_model()
        n = 2 if isinstance(plant, Arm2Parameters) else plant.n_joints
        nm = model.n_joints
        if nm != n:
            raise ConfigError("model.urdf", f"a robot of {n} joints (the plant's)",
                              self.model.get("urdf", self.model.get("kind")))
        ctrl = self.build_controller(model, n)
        s = self.sensor
        _unknown(s, ("noise_sigma", "seed", "encoder_counts"), "sensor")
        dt = number("controller.dt", self.controller.get("dt", 1e-3), gt=0.0)
        number("sensor.noise_sigma", s.get("noise_sigma", 0.0), ge=0.0, le=max_noise_sigma(dt))
        integer("sensor.encoder_counts", s.get("encoder_counts", 0), ge=0)
        return plant, model, ctrl

    def simulate(self, *, seed: int | None = None, noise_sigma: float | None = None,
                 duration: float | None = None) -> RobotRun:
        """Run the scenario (the compiled loop when plant and model are both ``arm2``)."""
        plant, model, ctrl = self._build()
        s = self.sensor
        sigma = s.get("noise_sigma", 0.0) if noise_sigma is None else noise_sigma
        seed = s.get("seed", 0) if seed is None else seed
        counts = s.get("encoder_counts", 0)
        duration = self.duration if duration is None else duration
        if isinstance(plant, Arm2Parameters):
            return simulate_arm2(ctrl, duration, plant=plant, trajectory=self.trajectory,
                                 dt=ctrl.dt, n_sub=self.plant.get("n_sub", 4),
                                 noise_sigma=sigma, seed=seed, encoder_counts=counts)
        return simulate_robot(ctrl, plant, model=model, trajectory=self.trajectory,
                              duration=duration, noise_sigma=sigma, seed=seed,
                              encoder_counts=counts)

    def true_mass_matrix(self):
        """``H(q)`` of the simulated robot (for the convergence analysis)."""
        plant = self.build_plant()
        if isinstance(plant, Arm2Parameters):
            return Arm2Model(plant).mass_matrix
        if isinstance(plant, PinocchioPlant):
            return plant.model.mass_matrix
        return plant.mass_matrix


def robot_scenario_from_dict(doc: dict, base: Path = Path(".")) -> RobotScenario:
    """Validate a parsed robot scenario (module docstring)."""
    if doc.get("kind") != "robot":
        raise ConfigError("kind", "'robot' in a robot scenario", doc.get("kind"))
    _unknown(doc, ("kind", "name", "description", "duration", "plant", "model", "controller",
                   "trajectory", "sensor"), "scenario")
    tr = _table(doc, "trajectory")
    _unknown(tr, ("kind", "amplitude", "frequency", "offset"), "trajectory")
    choice("trajectory.kind", tr.get("kind", "cosine"), ("cosine",))
    amp = tr.get("amplitude", [30.0, 45.0])
    if not isinstance(amp, list) or not amp:
        raise ConfigError("trajectory.amplitude", "a list of angles [deg], one per joint", amp)
    off = tr.get("offset")
    if off is not None and not isinstance(off, list):
        raise ConfigError("trajectory.offset", "a list of angles [deg], one per joint", off)
    traj = CosineTrajectory(
        amplitude=tuple(math.radians(number(f"trajectory.amplitude[{i}]", a))
                        for i, a in enumerate(amp)),
        frequency=tr.get("frequency", 1.0),
        offset=None if off is None else tuple(
            math.radians(number(f"trajectory.offset[{i}]", a)) for i, a in enumerate(off)))
    duration = number("duration", doc.get("duration", 10.0), gt=0.0)
    ct = _table(doc, "controller")
    dt = number("controller.dt", ct.get("dt", 1e-3), gt=0.0)
    n_cycles = int(round(duration / dt))
    fits_in_memory("duration", duration, n_cycles * (1 + 8 * len(amp)) * 8.0,
                   f"the time series of its {n_cycles} cycles")
    return RobotScenario(
        name=file_stem("name", doc.get("name", "robot")),
        description=str(doc.get("description", "")), duration=duration,
        plant=_table(doc, "plant"), model=_table(doc, "model"),
        controller=_table(doc, "controller"), trajectory=traj, sensor=_table(doc, "sensor"),
        base=base)


def load_robot_scenario(path: str | Path) -> RobotScenario:
    """Read a robot scenario TOML file, or a shipped one by name."""
    p = _resolve_scenario(path)
    return robot_scenario_from_dict(read_toml(p, "scenario", ConfigError), p.parent)
