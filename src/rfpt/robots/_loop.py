"""Robot runs through the one closed loop: the closed-form arm compiled, MuJoCo and Pinocchio
plants called in Python from the same compiled loop.

The loop is ``rfpt.sim._kernel.closed_loop`` (docs/architecture.md, "Sampled-data loop"):
at each control instant ``t_k = k dt`` every joint angle is sampled (seeded Gaussian noise per
joint, optional encoder quantization), the controller computes the torques, and the plant
integrates over the period with the torques held (zero-order hold): classical RK4 with
``n_sub`` sub-steps for the closed-form arm and Pinocchio's ABA, MuJoCo's own integrator for
MuJoCo.  Errors ``e = q_N - q`` on the true angles at the control instants, per joint; the
steady state is the second half of the run.  A run whose error leaves ``max_error`` [rad] or
turns non-finite stops (``diverged``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._validate import ConfigError, integer, number
from ..controllers import Controller, JointPIDConfig, RFPTConfig, SlotineLiConfig
from ..plants._arm2 import Arm2Parameters
from ..plants._robot_plants import Arm2Plant, PinocchioPlant
from ..sim import Actuator, Plant, Sensor, SimulationResult, arm2_plant, simulate
from ..sim._loop import (
    M_DIVERGED,
    N_JOINT_METRICS,
    N_LOG_BASE,
    N_METRICS,
)
from ..sim._steppers import RobotStepper, robot_plant
from ..trajectories import Cosine

LOG_FIELDS = ("q", "tau", "ddq_des", "ddq_def")
"""Per-cycle series of a ``RobotRun``: each an (n_cycles, n_joints) array."""
_DDQ_DES = N_LOG_BASE + 5  # the diagnostics' ddq_des and ddq_def columns (DIAGNOSTIC_NAMES)
_DDQ_DEF = N_LOG_BASE + 6


@dataclass(frozen=True)
class CosineTrajectory:
    """``q_N(t) = q0 + A (1 - cos 2 pi f t)`` per joint (the benchmark's, docs/robots.md §3):
    starts from rest.  ``amplitude`` [rad] per joint, ``frequency`` [Hz], ``offset`` [rad]."""

    amplitude: tuple[float, ...] = (math.radians(30.0), math.radians(45.0))
    frequency: float = 1.0
    offset: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for i, a in enumerate(self.amplitude):
            number(f"trajectory.amplitude[{i}]", a)
        number("trajectory.frequency", self.frequency, gt=0.0)
        if self.offset is not None and len(self.offset) != len(self.amplitude):
            raise ConfigError("trajectory.offset", f"{len(self.amplitude)} numbers (one per "
                              "joint, as trajectory.amplitude)", self.offset)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.amplitude)

    def reference(self) -> Cosine:
        """The same trajectory as an ``rfpt.trajectories.Cosine``."""
        return Cosine(list(self.amplitude), self.frequency,
                      None if self.offset is None else list(self.offset))

    def pack(self) -> np.ndarray:
        """The packed trajectory the compiled loop evaluates."""
        return self.reference().pack()

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_N, dq_N, ddq_N)``, each of shape ``(len(t), n_joints)``."""
        a = np.asarray(self.amplitude, dtype=float)
        w = 2.0 * math.pi * self.frequency
        q0 = np.zeros_like(a) if self.offset is None else np.asarray(self.offset, dtype=float)
        wt = w * np.asarray(t, dtype=float)[:, None]
        return q0 + a * (1.0 - np.cos(wt)), a * w * np.sin(wt), a * w * w * np.cos(wt)


RobotRun = SimulationResult
"""The result of a robot run: the one result type (``rfpt.SimulationResult``, per-joint
columns of shape ``(N, n)``, ``max_error`` / ``steady_state_max_error`` per joint)."""


def _sensor(sigma: float, encoder_counts: int) -> Sensor:
    counts = integer("sensor.encoder_counts", encoder_counts, ge=0)
    return Sensor(noise_sigma=number("noise.sigma", sigma, ge=0.0),
                  quantum=2.0 * math.pi / counts if counts else 0.0)


def _check_joints(controller: object, n_plant: int, trajectory: CosineTrajectory) -> None:
    n = getattr(controller, "n_joints", None)
    if n != n_plant:
        raise ConfigError("controller.n_joints", f"{n_plant} (the plant's joints)", n)
    if trajectory.n_joints != n_plant:
        raise ConfigError("trajectory.amplitude", f"{n_plant} values (the plant's joints)",
                          list(trajectory.amplitude))


def _run(plant: Plant, controller: object, trajectory: CosineTrajectory, duration: float,
         n_sub: int, sensor: Sensor, seed: int | None, max_error: float) -> SimulationResult:
    if sensor.noise_sigma and seed is None:
        raise ConfigError("noise.seed", "an integer when noise.sigma > 0", seed)
    _controller_kind(controller)
    start = time.perf_counter()
    res = simulate(plant, controller, trajectory, duration, sensor=sensor, actuator=Actuator(),
                   seed=int(seed or 0), substeps=n_sub, error_bound=float(max_error))
    res.meta["seconds"] = time.perf_counter() - start
    return res


def _controller_kind(controller: object) -> tuple[int, int]:
    from ..controllers import controller_kind

    if not isinstance(controller, RFPTConfig | JointPIDConfig | SlotineLiConfig):
        raise TypeError(f"unknown robot controller config {type(controller).__name__}")
    return controller_kind(controller)


def simulate_arm2(controller: RFPTConfig | JointPIDConfig | SlotineLiConfig,
                  duration: float = 10.0, *, plant: Arm2Parameters | None = None,
                  trajectory: CosineTrajectory | None = None, dt: float = 1e-3, n_sub: int = 4,
                  noise_sigma: float = 0.0, seed: int | None = None, encoder_counts: int = 0,
                  max_error: float = 10.0) -> SimulationResult:
    """Run a controller on the closed-form benchmark arm (compiled, the one loop).

    Defaults: the benchmark run of docs/robots.md §3 (exact arm, 10 s, 1 ms, RK4 x 4).
    """
    plant = plant if plant is not None else Arm2Parameters()
    trajectory = trajectory if trajectory is not None else CosineTrajectory()
    _check_joints(controller, 2, trajectory)
    if abs(number("dt", dt, gt=0.0) - float(controller.dt)) > 1e-15:
        raise ConfigError("dt", f"the controller's dt {controller.dt!r}", dt)
    return _run(arm2_plant(plant), controller, trajectory, duration,
                integer("n_sub", n_sub, ge=1), _sensor(noise_sigma, encoder_counts), seed,
                max_error)


def simulate_robot(controller: RFPTConfig | JointPIDConfig | SlotineLiConfig,
                   plant: object, *, model: object | None = None,
                   trajectory: CosineTrajectory, duration: float, noise_sigma: float = 0.0,
                   seed: int | None = None, encoder_counts: int = 0, max_error: float = 10.0,
                   q0: np.ndarray | None = None) -> SimulationResult:
    """Run a controller on a Python-level plant (``rfpt.robots.MujocoPlant``,
    ``PinocchioPlant``): the one compiled loop, the plant stepped in Python; a robot ``model``
    (e.g. Pinocchio's) for a controller whose model is ``"none"``, called from the compiled
    controller in Python.
    """
    n = plant.n_joints
    if isinstance(controller, RFPTConfig) and isinstance(controller.model, str) \
            and controller.model in ("none", "external"):
        if model is None:
            raise ConfigError("model", "a robot model for controller.model 'none'", model)
        controller = Controller(controller, model).config
    if model is not None and getattr(model, "n_joints", n) != n:
        raise ConfigError("model.n_joints", f"{n} (the plant's joints)", model.n_joints)
    _check_joints(controller, n, trajectory)
    q_start = trajectory.sample(np.zeros(1))[0][0] if q0 is None else q0
    return _run(robot_plant(plant, q_start), controller, trajectory, duration, 1,
                _sensor(noise_sigma, encoder_counts), seed, max_error)


def simulate_arm2_batch(controllers: list, duration: float = 10.0, *,
                        plant: Arm2Parameters | None = None,
                        trajectory: CosineTrajectory | None = None, dt: float = 1e-3,
                        n_sub: int = 4, noise_sigma: float = 0.0,
                        seeds: list[int | None] | None = None,
                        max_error: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Many runs of the closed-form arm at once (the batch engine): one run per controller
    config and seed, in parallel.

    Returns ``(metrics, diverged)``: ``metrics[r] = [max_error, steady_state_max_error]`` per
    joint [rad] (shape (R, 2, 2)), ``diverged[r]`` bool; bit-equal to ``simulate_arm2``
    run by run (tested).
    """
    from ..sim._batch import RunSpec, simulate_batch

    plant = plant if plant is not None else Arm2Parameters()
    trajectory = trajectory if trajectory is not None else CosineTrajectory()
    if not controllers:
        raise ConfigError("controllers", "a non-empty list", controllers)
    seeds = [None] * len(controllers) if seeds is None else list(seeds)
    if len(seeds) != len(controllers):
        raise ConfigError("seeds", f"{len(controllers)} seeds (one per controller)", seeds)
    for c in controllers:
        _check_joints(c, 2, trajectory)
    number("duration", duration, gt=0.0)
    if noise_sigma and any(s is None for s in seeds):
        raise ConfigError("noise.seed", "an integer when noise.sigma > 0", seeds)
    p = arm2_plant(plant)
    specs = [RunSpec(p, c, trajectory, Sensor(noise_sigma), Actuator(), duration,
                     int(s or 0), n_sub, max_error) for c, s in zip(controllers, seeds,
                                                                    strict=True)]
    res = simulate_batch(specs)
    per_joint = res.metrics_array[:, N_METRICS:N_METRICS + 2 * N_JOINT_METRICS].reshape(
        -1, 2, N_JOINT_METRICS)
    metrics = np.stack([per_joint[:, :, 0], per_joint[:, :, 1]], axis=1)
    return metrics, res.metrics_array[:, M_DIVERGED].astype(bool)


__all__ = ["Arm2Plant", "CosineTrajectory", "PinocchioPlant", "RobotRun", "RobotStepper",
           "simulate_arm2", "simulate_arm2_batch", "simulate_robot"]
