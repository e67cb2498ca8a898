"""The model behind the tuning page: slider settings -> scenario -> run -> plot data.

Nothing here imports Panel or Bokeh, so the redraw path is testable and measurable without a
server: ``TuningSession`` turns a ``Settings`` into a validated scenario (through
``rfpt.Scenario.with_overrides``), runs the compiled closed loop, evaluates ``G'`` along
the run (eq. 21) and the compartment filter's frequency response (eq. 29, exact ZOH), and
writes the settings back as a scenario TOML that ``rfpt run`` accepts.  A robot scenario
(``n`` joints) runs the same way; its curves are ``(N, n)`` and its metrics come per joint
(``PlotData.joint``, ``PlotData.joint_metrics``), which the page shows one joint at a time.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .. import _validate as v
from ..experiments import Scenario, scenario_from_dict

#: Variants of the RFPT controller the page offers (``controller.variant``).
VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned", "lowpass_delay")

#: The approximate model's inertia-like parameter, per model kind (the "model mismatch" slider
#: scales it: for the van der Pol model ``F' = m~/m``, docs/conventions.md §2.2).
MODEL_INERTIA = {"van_der_pol": "m", "affine": "a_m"}

#: Points per plotted curve (the run is logged every ``ceil(n_cycles / MAX_POINTS)`` cycles;
#: the metrics use every cycle).
MAX_POINTS = 1000

#: Points of the Bode plot, log-spaced from 0.1 rad/s to the Nyquist frequency.
BODE_POINTS = 200


@dataclass(frozen=True)
class Settings:
    """What the sliders set.

    Attributes
    ----------
    lambda_ : float
        Λ of the kinematic prescription, eq. 14 [1/s].
    log10_k_c : float
        ``log10`` of K_c of the deformation, eq. 15 [acceleration units].
    a_c_k_c : float
        The product A_c·K_c (eq. 15; the paper uses 0.9 for van der Pol) [dimensionless].
    tau : float
        Compartment time constant, eq. 22 [s].
    noise_sigma : float
        Standard deviation of the position noise [m or rad].
    mismatch : float
        Factor on the approximate model's inertia (``m`` or ``a_m``) relative to the scenario's
        [dimensionless]; 1 is the scenario as loaded.
    variant : str
        One of ``VARIANTS``.
    """

    lambda_: float
    log10_k_c: float
    a_c_k_c: float
    tau: float
    noise_sigma: float
    mismatch: float
    variant: str

    def __post_init__(self) -> None:
        v.number("settings.lambda", self.lambda_, gt=0.0)
        v.number("settings.log10_k_c", self.log10_k_c)
        v.number("settings.a_c_k_c", self.a_c_k_c, gt=0.0)
        v.number("settings.tau", self.tau, gt=0.0)
        v.number("settings.noise_sigma", self.noise_sigma, ge=0.0)
        v.number("settings.mismatch", self.mismatch, gt=0.0)
        v.choice("settings.variant", self.variant, VARIANTS)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a plain dictionary."""
        return asdict(self)


#: The per-joint curves of ``PlotData`` (``(N,)`` for one axis, ``(N, n)`` for n joints).
JOINT_CURVES = ("error", "u", "ddq_des", "ddq_def")


@dataclass
class PlotData:
    """One run, ready to draw: curves decimated to at most ``MAX_POINTS`` points.

    ``error``, ``u``, ``ddq_des`` and ``ddq_def`` are ``(N,)`` for one axis and ``(N, n)``
    for a robot of ``n`` joints; ``metrics`` are the run's (for a robot each metric its worst
    joint's) and ``joint_metrics`` every joint's (one entry for one axis).
    """

    t: np.ndarray
    error: np.ndarray
    u: np.ndarray
    ddq_des: np.ndarray
    ddq_def: np.ndarray
    g_prime: np.ndarray
    omega: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    metrics: dict[str, Any]
    #: share of the plotted cycles with ``|G'| >= 1``; NaN when ``G'`` is not available (a
    #: plant with more than two states or a robot: no response slope from the run)
    share_g_ge_1: float
    compute_ms: float
    joint_metrics: list[dict[str, Any]]
    joint_names: list[str]

    @property
    def n_joints(self) -> int:
        """Joints of the run (1: one axis)."""
        return len(self.joint_names)

    def joint(self, j: int) -> dict[str, np.ndarray]:
        """Joint ``j``'s curves (``JOINT_CURVES``), each ``(N,)``."""
        j = v.integer("joint", j, ge=0, le=self.n_joints - 1)
        return {k: (a if a.ndim == 1 else a[:, j]) for k in JOINT_CURVES
                for a in (getattr(self, k),)}


def _check_rfpt(scenario: Scenario) -> None:
    if scenario.source.get("controller", {}).get("kind") != "rfpt":
        kind = scenario.source.get("controller", {}).get("kind")
        raise v.ConfigError("controller.kind", "'rfpt' for the tuning page", kind)


class TuningSession:
    """Slider settings to plot data for one base scenario.

    Parameters
    ----------
    scenario : Scenario
        An RFPT scenario (``controller.kind = "rfpt"``), e.g. from ``rfpt.load_scenario``.
    max_points : int
        Points per plotted curve.

    Examples
    --------
    >>> import rfpt
    >>> from rfpt.app import TuningSession
    >>> s = TuningSession(rfpt.load_scenario("vdp_double_compartment_noisy"))
    >>> data = s.run(s.defaults)                                 # doctest: +SKIP
    """

    def __init__(self, scenario: Scenario, max_points: int = MAX_POINTS) -> None:
        _check_rfpt(scenario)
        self.base = scenario
        self.max_points = v.integer("max_points", max_points, ge=2)
        #: joints of the scenario's plant (1: one axis) and their labels on the page
        self.n_joints = int(getattr(scenario, "n_joints", 1))
        self.joint_names = joint_labels(scenario, self.n_joints)
        c = scenario.controller
        model = scenario.source["controller"]["model"]
        self.inertia_key = MODEL_INERTIA.get(model.get("kind"))
        self.inertia = float(model[self.inertia_key]) if self.inertia_key else math.nan
        self.defaults = Settings(
            lambda_=float(c.lambda_), log10_k_c=math.log10(float(c.k_c)),
            a_c_k_c=float(c.a_c) * float(c.k_c), tau=float(c.tau),
            noise_sigma=float(scenario.sensor.noise_sigma), mismatch=1.0,
            variant=str(c.variant))

    def overrides(self, settings: Settings) -> dict[str, Any]:
        """Dotted-path overrides of the base scenario (``rfpt.Scenario.with_overrides``)."""
        k_c = 10.0 ** settings.log10_k_c
        out: dict[str, Any] = {
            "controller.variant": settings.variant,
            "controller.lambda": settings.lambda_,
            "controller.k_c": k_c,
            "controller.a_c": settings.a_c_k_c / k_c,
            "controller.tau": settings.tau,
            "sensor.noise_sigma": settings.noise_sigma,
        }
        if self.inertia_key is not None and settings.mismatch != 1.0:
            out[f"controller.model.{self.inertia_key}"] = self.inertia * settings.mismatch
        return out

    def scenario(self, settings: Settings) -> Scenario:
        """The base scenario with the settings applied, validated."""
        return self.base.with_overrides(self.overrides(settings))

    def document(self, settings: Settings) -> dict[str, Any]:
        """The scenario document (the parsed TOML) with the settings applied."""
        return self.scenario(settings).source

    def toml(self, settings: Settings) -> str:
        """The settings as a scenario TOML file that ``rfpt run`` accepts."""
        import tomli_w

        doc = self.document(settings)
        mark = "(tuned in rfpt app)"
        text = str(doc.get("description", ""))
        doc["description"] = text if text.endswith(mark) else f"{text} {mark}".strip()
        scenario_from_dict(doc)  # what we write must load
        return tomli_w.dumps(_toml_safe(doc))

    def run(self, settings: Settings, seed: int | None = None) -> PlotData:
        """Simulate the settings and evaluate what the page plots.

        ``G'`` (eq. 21) is evaluated at the logged cycles with the response slope ``F'`` of
        ``rfpt.analysis.response_slope_along_run`` (eq. 16); the Bode plot is the
        two-compartment chain (eq. 29, ``n = 2``) at the controller's ``tau``, ``dt`` and
        ``discretization``.
        """
        from .. import analysis as an
        from ..sim import SimulationResult, simulate

        t0 = time.perf_counter()
        sc = self.scenario(settings)
        n_cycles = int(round(sc.duration / sc.controller.dt))
        every = max(1, math.ceil(n_cycles / self.max_points))
        r: SimulationResult = simulate(
            sc.plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
            actuator=sc.actuator, seed=sc.seed if seed is None else seed,
            substeps=sc.substeps, timing=sc.timing, faults=sc.faults, log_every=every)
        try:
            slope = an.response_slope_along_run(r, sc.plant, sc.controller, sc.actuator)
            g = an.g_prime_along_run(r, sc.controller, slope)  # NaN at cycle 0 (no pair yet)
        except ValueError:  # a plant with more than two states: no F' from the run
            g = np.full(r.t.shape, np.nan)
        c = sc.controller
        tf = an.compartment_discrete_transfer_function(float(c.tau), float(c.dt), 2,
                                                       str(c.discretization))
        omega = np.logspace(-1.0, math.log10(math.pi / float(c.dt)), BODE_POINTS)
        fr = an.frequency_response(tf, omega)
        with np.errstate(divide="ignore"):
            mag_db = 20.0 * np.log10(fr.magnitude)
        metrics = r.metrics().to_dict()
        joints = ([m.to_dict() for m in r.joint_metrics()] if self.n_joints > 1
                  else [metrics])
        return PlotData(
            t=r.t, error=r.error, u=r.u_applied, ddq_des=r.ddq_des, ddq_def=r.ddq_def,
            g_prime=g, omega=omega, magnitude_db=mag_db, phase_deg=np.degrees(fr.phase),
            metrics=metrics,
            share_g_ge_1=an.share_abs_ge_1(g) if np.isfinite(g).any() else math.nan,
            compute_ms=(time.perf_counter() - t0) * 1e3, joint_metrics=joints,
            joint_names=list(self.joint_names))

    def with_settings(self, settings: Settings, **changes: Any) -> Settings:
        """A copy of ``settings`` with fields changed (validated)."""
        return replace(settings, **changes)


def joint_labels(scenario: Scenario, n: int) -> list[str]:
    """Labels of a scenario's joints: the URDF's joint names when the plant or the
    controller's model reads a URDF (its movable joints in file order, as Pinocchio and
    MuJoCo number them), else ``joint 1`` .. ``joint n``."""
    if n > 1:
        for section in (scenario.source.get("plant", {}),
                        scenario.source.get("controller", {}).get("model", {})):
            if not isinstance(section, dict):
                continue
            for key in ("urdf", "path"):
                urdf = section.get(key)
                if isinstance(urdf, str) and urdf.endswith(".urdf"):
                    names = _urdf_joint_names(scenario, urdf)
                    if len(names) == n:
                        return names
    return [f"joint {j + 1}" for j in range(n)] if n > 1 else ["q"]


def _urdf_joint_names(scenario: Scenario, urdf: str) -> list[str]:
    import xml.etree.ElementTree as ET

    from ..experiments._toml_plants import find_robot_file

    try:
        path = find_robot_file("plant.urdf", urdf, scenario.base_dir)
        root = ET.parse(path).getroot()
    except (ValueError, OSError, ET.ParseError):
        return []
    return [str(el.get("name")) for el in root.iter("joint")
            if el.get("type") not in ("fixed", "floating", "planar")]


def _toml_safe(obj: Any) -> Any:
    """numpy scalars -> Python numbers, recursively (tomli_w writes only Python types)."""
    if isinstance(obj, dict):
        return {k: _toml_safe(x) for k, x in obj.items()}
    if isinstance(obj, list | tuple):
        return [_toml_safe(x) for x in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
