"""The controllers of the comparison, their tunable parameters and their starting points.

Every controller gets the approximate model, control period, actuator and sensor of the
plant's base scenario, and the same closed-loop bandwidth, ``Lambda`` of the paper's
kinematic prescription (eq. 14), wherever the law has one; the bandwidth is *not* tuned (with
a free bandwidth and no effort penalty every search ran to the upper bound of its bandwidth,
see docs/comparison.md).  The remaining parameters are tuned (``._tuning``) from these
starting points:

- ``ctc``: ``Lambda`` (eq. 14 is a triple pole at ``-Lambda``); nothing left to tune;
- ``pid``: ``K_p, K_i, K_d`` put the triple pole ``-Lambda`` on the approximate model
  linearized at ``q = 0`` (``pole_placement``); tuned: the
  derivative filter, from ``T_f = T_d / 10`` (Åström & Hägglund 2006, §3.3);
- ``adrc``: ``omega_c = Lambda``, ``b0 = 1 / m~``; tuned: ``omega_o`` from ``5 omega_c``
  within Gao's (2003) rule ``3..10 omega_c`` (the observer bandwidth acts as a loop
  bandwidth: left free, it ran to any bound given);
- ``smc``: ``lambda = Lambda`` and ``K = Lambda phi``, so that inside the boundary layer the
  error obeys ``(d/dt + Lambda)^2 e = 0`` (``K / phi`` is a bandwidth too: left free, it ran
  to its bound); tuned: ``phi``, from 3 standard deviations of the noise that eq. 32a and
  the surface put on ``s``;
- ``rfpt_*``: ``Lambda`` and ``K_c`` of the paper; tuned: ``A_c K_c`` and ``tau`` (not for
  ``exact_delay``) from the paper's values.

The ``*_paper`` entries are never tuned: the paper's RFPT as published.
"""

from __future__ import annotations

import dataclasses
import math

from ..blocks import VELOCITY_NOISE_GAIN
from ..controllers import ADRCConfig, CTCConfig, Guards, PIDConfig, RFPTConfig, SMCConfig
from ..experiments import load_scenario
from ..experiments._scenario import Scenario, shipped_scenarios
from ..sim import Sensor, Trajectory
from ._entries import Entry, PlantContext, Tunable, _span, rfpt_entries

CONTROLLER_NAMES = (
    "pid", "ctc", "adrc", "smc", "rfpt_exact_delay", "rfpt_lowpass_delay",
    "rfpt_double_compartment", "rfpt_double_compartment_aligned", "rfpt_exact_delay_paper",
    "rfpt_double_compartment_paper",
)


def roster(ctx: PlantContext) -> list[Entry]:
    """The controllers compared on ``ctx``'s plant, in report order (a robot:
    ``rfpt.compare._robots.robot_roster``, without the controllers it leaves out)."""
    if ctx.n_joints > 1:
        from ._robots import robot_roster

        return robot_roster(ctx)[0]
    # the paper's controllers, tuned over tau and A_c: without the scenario's guards, which
    # are calibrated for its own variant and tau (docs/guards.md); the baselines have none
    base = dataclasses.replace(ctx.rfpt, guards=Guards())
    lam = float(base.lambda_)
    mass, damping, stiffness = ctx.linear_model()
    lim = ctx.limits()
    model = {"model": base.model, "model_params": dict(base.model_params)}
    pid0 = PIDConfig.pole_placement(lam, mass, damping, stiffness, dt=ctx.dt)
    t_f0 = pid0.k_d / pid0.k_p / 10.0 if pid0.k_p > 0 else ctx.dt
    sigma = max(ctx.position_noise(), 1e-9)
    sigma_s = math.hypot(VELOCITY_NOISE_GAIN * sigma / ctx.dt, lam * sigma)
    phi0 = 3.0 * sigma_s

    def pid(v: dict[str, float]) -> PIDConfig:
        return PIDConfig(k_p=pid0.k_p, k_i=pid0.k_i, k_d=pid0.k_d, dt=ctx.dt,
                         derivative_filter_tau=v["derivative_filter_tau"], **lim)

    def ctc(v: dict[str, float]) -> CTCConfig:
        return CTCConfig(lambda_=lam, order=base.order, dt=ctx.dt,
                         derivatives=base.derivatives, **model)

    def adrc(v: dict[str, float]) -> ADRCConfig:
        return ADRCConfig(b0=1.0 / mass, omega_c=lam, omega_o=v["omega_o"], dt=ctx.dt, **lim)

    def smc(v: dict[str, float]) -> SMCConfig:
        return SMCConfig(lambda_=lam, k=lam * v["phi"], phi=v["phi"], dt=ctx.dt,
                         derivatives=base.derivatives, **model, **lim)

    entries = [
        Entry("pid", (_span("derivative_filter_tau", t_f0),), pid,
              "PID on the measured position, filtered derivative, back-calculation"),
        Entry("ctc", (), ctc, "computed torque, approximate model, no adaptation"),
        Entry("adrc", (Tunable("omega_o", 5.0 * lam, 3.0 * lam, 10.0 * lam),), adrc,
              "linear ADRC, b0 = 1/m~"),
        Entry("smc", (_span("phi", phi0),),
              smc, "sliding mode, boundary layer, approximate model"),
    ] + rfpt_entries(base, float(base.tau), "the paper's",
                     remarks={"lowpass_delay": " (formerly used)",
                              "double_compartment": " (the paper's)"})
    assert tuple(e.name for e in entries) == CONTROLLER_NAMES
    return entries


def _plant_scenarios(plant: str) -> list[str]:
    prefix = {"vdp": "vdp_", "motor": "motor_"}[plant]
    return [n for n in shipped_scenarios() if n.startswith(prefix)]


def plant_context(plant: str) -> PlantContext:
    """The comparison context of ``plant``: ``"vdp"`` or ``"motor"`` (from the shipped
    scenarios), or the path of an RFPT scenario file (its plant, sensor, actuator, model and
    trajectory; e.g. a user plant).

    Raises
    ------
    ValueError
        For an unknown plant, or when no shipped scenario of the plant exists (the DC motor
        plant lands separately).
    """
    from pathlib import Path

    if plant in ("vdp", "motor"):
        scenarios = [load_scenario(n) for n in _plant_scenarios(plant)]
    elif Path(plant).suffix == ".toml" and Path(plant).is_file():
        scenarios = [load_scenario(plant)]  # a user's RFPT scenario (e.g. a user plant)
    elif plant in shipped_scenarios():
        scenarios = [load_scenario(plant)]  # a shipped scenario by name (e.g. a robot's)
    else:
        raise ValueError(f"--plant must be 'vdp', 'motor', a shipped scenario's name or an "
                         f"RFPT scenario file (.toml), got {plant!r}")
    if len(scenarios) == 1 and scenarios[0].n_joints > 1:
        if not isinstance(scenarios[0].controller, RFPTConfig):
            raise ValueError(f"--plant {plant}: controller.kind must be 'rfpt' (the roster "
                             f"starts from the scenario's RFPT), got "
                             f"{type(scenarios[0].controller).__name__}")
        from ._robots import robot_context

        return robot_context(scenarios[0], plant)
    rfpt = [s for s in scenarios if isinstance(s.controller, RFPTConfig)]
    if not rfpt:
        raise ValueError(f"--plant {plant}: no shipped '{plant}_*' RFPT scenario found (the "
                         f"DC motor plant and its scenarios have not landed in this build)")

    def noisy(s: Scenario) -> bool:
        return s.sensor.noise_sigma > 0 or s.sensor.quantum > 0

    dc = [s for s in rfpt if s.controller.variant == "double_compartment" and noisy(s)]
    base = (dc or [s for s in rfpt if noisy(s)] or rfpt)[0]
    noisy_sensor = base.sensor if noisy(base) else next(
        (s.sensor for s in scenarios if noisy(s)), Sensor())
    trajectories: dict[str, Trajectory] = {}
    for s in scenarios:
        if s.trajectory not in trajectories.values():
            trajectories[s.trajectory.kind if s.trajectory.kind not in trajectories
                         else f"{s.trajectory.kind}_{len(trajectories)}"] = s.trajectory
    ref = base.trajectory
    amp = abs(ref.amplitude) * 2.0 / 3.0
    training = Trajectory(kind="smooth_sine", amplitude=amp, omega=0.7 * ref.omega,
                          offset=ref.offset, ramp_time=1.0)
    trajectories["unseen"] = Trajectory(kind="smooth_sine", amplitude=amp,
                                        omega=1.5 * ref.omega, offset=ref.offset,
                                        ramp_time=0.5)
    return PlantContext(plant, base, trajectories, training, noisy_sensor)
