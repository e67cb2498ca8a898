"""What the comparison's entries are made of: the plant context every controller shares, a
tunable parameter and a roster entry (used by the one-axis and the robot rosters alike)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..controllers import RFPTConfig
from ..experiments._scenario import Scenario
from ..sim import Sensor, Trajectory


@dataclass(frozen=True)
class PlantContext:
    """What every controller of the comparison shares on one plant.

    Attributes
    ----------
    plant_name : str
        ``"vdp"``, ``"motor"`` or the scenario given.
    base : Scenario
        The shipped RFPT scenario the plant, sensor, actuator, duration and paper values come
        from.
    trajectories : dict
        Evaluation trajectories by name: the shipped ones plus ``"unseen"``.
    training : Trajectory
        The trajectory the tuning uses (never evaluated).
    noisy_sensor : Sensor
        The sensor of the noisy runs (noise-free runs use an ideal sensor).
    """

    plant_name: str
    base: Scenario
    trajectories: dict[str, Trajectory]
    training: Trajectory
    noisy_sensor: Sensor

    @property
    def rfpt(self) -> RFPTConfig:
        return self.base.controller

    @property
    def n_joints(self) -> int:
        """Joints of the plant (``> 1``: a robot, ``rfpt.compare._robots``)."""
        return int(self.base.n_joints)

    @property
    def error_bound(self) -> float:
        """Error bound of every run: a robot scenario's own (``simulation.error_bound``), the
        loop's default for one axis."""
        from ..sim._batch import DEFAULT_ERROR_BOUND

        return float(self.base.error_bound) if self.n_joints > 1 else DEFAULT_ERROR_BOUND

    @property
    def dt(self) -> float:
        return float(self.rfpt.dt)

    def linear_model(self) -> tuple[float, float, float]:
        """``(mass, damping, stiffness)`` of the approximate model linearized at ``q = 0``:
        in closed form for the built-in models; for a user's one-axis ``rfpt.Model`` the
        central differences ``du/d(ddq)``, ``du/d(dq)``, ``du/dq`` of its inverse at rest."""
        model = self.rfpt.model
        mp = self.rfpt.model_params
        if model == "van_der_pol":
            return mp["m"], mp["b2"] - mp["b1"] * mp["a"] ** 2, mp["k"]
        if model == "affine":
            return mp["a_m"], 0.0, 0.0
        impl, p = getattr(model, "impl", None), getattr(model, "params", None)
        if impl is None or getattr(model, "n_joints", 1) != 1:
            raise ValueError(f"compare: the PID/ADRC/SMC baselines are set from the one-axis "
                             f"model's linearization; controller.model {model!r} has none")
        h = 1.0e-6

        def slope(i: int) -> float:
            up, down = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            up[i], down[i] = h, -h
            return (impl(*up, p) - impl(*down, p)) / (2.0 * h)

        mass, damping, stiffness = slope(0), slope(1), slope(2)
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(f"compare: the user model's du/d(ddq) at rest must be a finite "
                             f"number > 0 (its mass), got {mass!r}")
        return mass, damping, stiffness

    def position_noise(self) -> float:
        """Standard deviation of the position measurement error [position units]."""
        s = self.noisy_sensor
        return math.hypot(s.noise_sigma, s.quantum / math.sqrt(12.0))

    def limits(self) -> dict[str, float]:
        return {"u_min": self.base.actuator.u_min, "u_max": self.base.actuator.u_max}


@dataclass(frozen=True)
class Tunable:
    """One tunable parameter, searched in log space within ``[low, high]``."""

    name: str
    start: float
    low: float
    high: float


@dataclass(frozen=True)
class Entry:
    """A controller of the comparison: how to build it from its tunable parameter values."""

    name: str
    tunables: tuple[Tunable, ...]
    build: Callable[[dict[str, float]], Any]
    description: str

    def start(self) -> dict[str, float]:
        return {t.name: t.start for t in self.tunables}


def _span(name: str, start: float, factor: float = 20.0) -> Tunable:
    return Tunable(name, start, start / factor, start * factor)


def rfpt_entries(base: RFPTConfig, tau0: float, values: str, *, reset_tau_acc: bool = False,
                 remarks: dict[str, str] | None = None) -> list[Entry]:
    """The RFPT part of a roster, from the scenario's ``base``: the four variants with
    ``A_c K_c`` tuned (and ``tau`` from ``tau0`` for the three that filter; with
    ``reset_tau_acc`` their ``tau_acc`` then follows ``tau``), and ``exact_delay`` and
    ``double_compartment`` at ``base``'s own values (``values``: whose they are, e.g. "the
    paper's").  ``remarks``: words added to a variant's description."""
    remarks = remarks or {}

    def rfpt(variant: str, tuned_tau: bool) -> Callable[[dict[str, float]], RFPTConfig]:
        def build(v: dict[str, float]) -> RFPTConfig:
            kw: dict[str, Any] = {"variant": variant, "a_c": v["ac_kc"] / base.k_c}
            if tuned_tau:
                kw["tau"] = v["tau"]
                if reset_tau_acc:
                    kw["tau_acc"] = None
            return dataclasses.replace(base, **kw)
        return build

    def fixed(variant: str) -> Callable[[dict[str, float]], RFPTConfig]:
        return lambda v: dataclasses.replace(base, variant=variant)

    rf = (_span("ac_kc", base.a_c * base.k_c, 4.0),)
    tau = _span("tau", tau0, 8.0)
    described = {"exact_delay": "RFPT, raw signals, one-cycle-old pair",
                 "lowpass_delay": "RFPT, first-order low-pass + exact delay",
                 "double_compartment": "RFPT, double compartment",
                 "double_compartment_aligned": "RFPT, double compartment, nominal filtered alike"}
    entries = [Entry(f"rfpt_{v}", rf if v == "exact_delay" else (*rf, tau),
                     rfpt(v, v != "exact_delay"), text + remarks.get(v, ""))
               for v, text in described.items()]
    return entries + [
        Entry("rfpt_exact_delay_paper", (), fixed("exact_delay"),
              f"RFPT exact delay, {values} values (not tuned)"),
        Entry("rfpt_double_compartment_paper", (), fixed("double_compartment"),
              f"RFPT double compartment, {values} values (not tuned)")]
