"""n-joint closed loops: a compiled one for the closed-form arm, a Python one for MuJoCo and
Pinocchio plants.

Both are sampled-data loops like the SISO one (docs/architecture.md, "Sampled-data loop"): at
each control instant ``t_k = k dt`` every joint angle is sampled (seeded Gaussian noise per
joint, optional encoder quantization by the SISO ``measure``), the controller computes the
torques, and the plant integrates over the period with the torques held (zero-order hold):
classical RK4 with ``n_sub`` sub-steps for the closed-form arm and Pinocchio's ABA, MuJoCo's own
integrator for MuJoCo.  Errors ``e = q_N - q`` on the true angles at the control instants, per
joint; the steady state is the second half of the run.  A run whose error leaves
``max_error`` [rad] or turns non-finite stops (``diverged``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from .._validate import ConfigError, integer, number
from ..sim._loop import N_SENSOR, SENSOR_NOISE_SIGMA, SENSOR_QUANTUM, measure
from ._arm2 import Arm2Parameters, arm2_rk4
from ._baselines import JointPIDConfig, SlotineLiConfig, joint_pid_step, slotine_li_step
from ._controller import (
    J_DDQ_DEF,
    J_DDQ_DES,
    J_DQ_USED,
    J_Q_USED,
    MODEL_EXTERNAL,
    S_JOINTS,
    SJ_SIZE,
    JointRFPTConfig,
    joint_rfpt_step,
    n_state,
)

CTRL_RFPT = 0
CTRL_PID = 1
CTRL_SLOTINE_LI = 2
LOG_FIELDS = ("q", "tau", "ddq_des", "ddq_def")
"""Per-cycle log of the loops: each an (n_cycles, n_joints) array."""
L_Q, L_TAU, L_DDQ_DES, L_DDQ_DEF = range(4)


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

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_N, dq_N, ddq_N)``, each of shape ``(len(t), n_joints)``."""
        a = np.asarray(self.amplitude, dtype=float)
        w = 2.0 * math.pi * self.frequency
        q0 = np.zeros_like(a) if self.offset is None else np.asarray(self.offset, dtype=float)
        wt = w * np.asarray(t, dtype=float)[:, None]
        return q0 + a * (1.0 - np.cos(wt)), a * w * np.sin(wt), a * w * w * np.cos(wt)


def controller_kind(config: object) -> int:
    """The loop's controller kind of a config."""
    if isinstance(config, JointRFPTConfig):
        return CTRL_RFPT
    if isinstance(config, JointPIDConfig):
        return CTRL_PID
    if isinstance(config, SlotineLiConfig):
        return CTRL_SLOTINE_LI
    raise TypeError(f"unknown robot controller config {type(config).__name__}")


def controller_arrays(config: object) -> tuple[int, np.ndarray, np.ndarray]:
    """``(kind, parameters, zero state)`` of a robot controller config."""
    kind = controller_kind(config)
    size = n_state(config.n_joints) if kind == CTRL_RFPT else config.state_size()
    return kind, config.pack(), np.zeros(size)


@njit(cache=True, error_model="numpy")
def robot_controller_step(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray,
                          q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
                          tau: np.ndarray) -> None:
    """One cycle of the robot controller of ``kind``; torques into ``tau``."""
    if kind == CTRL_RFPT:
        joint_rfpt_step(p, s, q, q_nom, dq_nom, ddq_nom, tau)
    elif kind == CTRL_PID:
        joint_pid_step(p, s, q, q_nom, tau)
    else:
        slotine_li_step(p, s, q, q_nom, dq_nom, ddq_nom, tau)


@njit(cache=True, error_model="numpy", inline="always")
def _log_accelerations(kind: int, s: np.ndarray, n: int, log: np.ndarray, k: int) -> None:
    for j in range(n):
        if kind == CTRL_RFPT:
            log[k, L_DDQ_DES, j] = s[S_JOINTS + j * SJ_SIZE + J_DDQ_DES]
            log[k, L_DDQ_DEF, j] = s[S_JOINTS + j * SJ_SIZE + J_DDQ_DEF]
        else:
            log[k, L_DDQ_DES, j] = np.nan
            log[k, L_DDQ_DEF, j] = np.nan


@njit(cache=True, error_model="numpy")
def arm2_closed_loop(plant: np.ndarray, x: np.ndarray, kind: int, cp: np.ndarray,
                     cs: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
                     noise: np.ndarray, sensor: np.ndarray, dt: float, n_sub: int,
                     max_error: float, log: np.ndarray, metrics: np.ndarray) -> int:
    """The compiled loop of the closed-form arm (module docstring); returns the cycles run.

    ``x = [q1, q2, dq1, dq2]`` (updated), ``noise`` standard normal of shape (N, 2), ``log``
    (N, 4, 2) (``LOG_FIELDS``), ``metrics`` (2, 2): max error and steady-state max error per
    joint [rad].
    """
    n_cycles = q_nom.shape[0]
    half = n_cycles // 2
    y = np.empty(2)
    tau = np.zeros(2)
    h = dt / n_sub
    metrics[:, :] = 0.0
    for k in range(n_cycles):
        bad = False
        for j in range(2):
            e = abs(q_nom[k, j] - x[j])
            if not (e <= max_error):
                bad = True
            if e > metrics[0, j]:
                metrics[0, j] = e
            if k >= half and e > metrics[1, j]:
                metrics[1, j] = e
            y[j] = measure(sensor, x[j], noise[k, j])
            log[k, L_Q, j] = x[j]
        if bad:
            return k
        robot_controller_step(kind, cp, cs, y, q_nom[k], dq_nom[k], ddq_nom[k], tau)
        log[k, L_TAU, 0] = tau[0]
        log[k, L_TAU, 1] = tau[1]
        _log_accelerations(kind, cs, 2, log, k)
        arm2_rk4(plant, x, tau[0], tau[1], h, n_sub)
    return n_cycles


@dataclass
class RobotRun:
    """Result of an n-joint run.

    Attributes
    ----------
    t : ndarray (N,)
        Control instants [s].
    q_nominal, q, tau, ddq_des, ddq_def : ndarray (N, n)
        Nominal and true angles [rad], torques [N m], desired and deformed accelerations
        [rad/s^2] (NaN for PID and Slotine-Li).
    max_error, steady_state_max_error : ndarray (n,)
        ``max |q_N - q|`` over the run and over its second half [rad].
    diverged : bool
        The run stopped early (error beyond ``max_error`` or non-finite).
    seconds : float
        Wall-clock time of the loop [s].
    """

    t: np.ndarray
    q_nominal: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    ddq_des: np.ndarray
    ddq_def: np.ndarray
    max_error: np.ndarray
    steady_state_max_error: np.ndarray
    diverged: bool
    seconds: float = field(default=0.0)


def _noise(seed: int | None, sigma: float, n_cycles: int, n: int) -> np.ndarray:
    if sigma == 0.0:
        return np.zeros((n_cycles, n))
    if seed is None:
        raise ConfigError("noise.seed", "an integer when noise.sigma > 0", seed)
    return np.random.default_rng(integer("noise.seed", seed, ge=0)).standard_normal(
        (n_cycles, n))


def _sensor(sigma: float, encoder_counts: int) -> np.ndarray:
    sensor = np.zeros(N_SENSOR)
    sensor[SENSOR_NOISE_SIGMA] = number("noise.sigma", sigma, ge=0.0)
    counts = integer("sensor.encoder_counts", encoder_counts, ge=0)
    sensor[SENSOR_QUANTUM] = 2.0 * math.pi / counts if counts else 0.0
    return sensor


def _check_joints(controller: object, n_plant: int, trajectory: CosineTrajectory) -> None:
    if controller.n_joints != n_plant:
        raise ConfigError("controller.n_joints", f"{n_plant} (the plant's joints)",
                          controller.n_joints)
    if trajectory.n_joints != n_plant:
        raise ConfigError("trajectory.amplitude", f"{n_plant} values (the plant's joints)",
                          list(trajectory.amplitude))


def simulate_arm2(controller: JointRFPTConfig | JointPIDConfig | SlotineLiConfig,
                  duration: float = 10.0, *, plant: Arm2Parameters | None = None,
                  trajectory: CosineTrajectory | None = None, dt: float = 1e-3, n_sub: int = 4,
                  noise_sigma: float = 0.0, seed: int | None = None, encoder_counts: int = 0,
                  max_error: float = 10.0) -> RobotRun:
    """Run a controller on the closed-form benchmark arm (compiled loop, module docstring).

    Defaults: the benchmark run of docs/robots.md §3 (exact arm, 10 s, 1 ms, RK4 x 4).
    """
    plant = plant if plant is not None else Arm2Parameters()
    trajectory = trajectory if trajectory is not None else CosineTrajectory()
    _check_joints(controller, 2, trajectory)
    if isinstance(controller, JointRFPTConfig) and controller.model == "external":
        raise ConfigError("controller.model", "'arm2' or 'siso' in the compiled loop",
                          controller.model)
    number("duration", duration, gt=0.0)
    n_cycles = int(round(duration / number("dt", dt, gt=0.0)))
    t = np.arange(n_cycles) * dt
    qn, dqn, ddqn = trajectory.sample(t)
    kind, cp, cs = controller_arrays(controller)
    log = np.full((n_cycles, 4, 2), np.nan)
    metrics = np.zeros((2, 2))
    x = np.zeros(4)
    start = time.perf_counter()
    done = arm2_closed_loop(plant.pack(), x, kind, cp, cs, qn, dqn, ddqn,
                            _noise(seed, noise_sigma, n_cycles, 2),
                            _sensor(noise_sigma, encoder_counts), dt,
                            integer("n_sub", n_sub, ge=1), max_error, log, metrics)
    seconds = time.perf_counter() - start
    return RobotRun(t=t[:done], q_nominal=qn[:done], q=log[:done, L_Q], tau=log[:done, L_TAU],
                    ddq_des=log[:done, L_DDQ_DES], ddq_def=log[:done, L_DDQ_DEF],
                    max_error=metrics[0].copy(), steady_state_max_error=metrics[1].copy(),
                    diverged=done < n_cycles, seconds=seconds)


class Arm2Plant:
    """The closed-form arm as a Python-level plant (compiled RK4, ``n_sub`` sub-steps)."""

    n_joints = 2

    def __init__(self, params: Arm2Parameters | None = None, dt: float = 1e-3,
                 n_sub: int = 4) -> None:
        self.p = (params if params is not None else Arm2Parameters()).pack()
        self.dt = number("plant.dt", dt, gt=0.0)
        self.n_sub = integer("plant.n_sub", n_sub, ge=1)
        self.x = np.zeros(4)

    @property
    def q(self) -> np.ndarray:
        """Joint angles [rad]."""
        return self.x[:2].copy()

    def reset(self, q0: np.ndarray | None = None, dq0: np.ndarray | None = None) -> None:
        """Back to ``(q0, dq0)`` (zeros by default)."""
        self.x[:] = 0.0
        if q0 is not None:
            self.x[:2] = q0
        if dq0 is not None:
            self.x[2:] = dq0

    def step(self, tau: np.ndarray) -> None:
        """One control period under the held torques ``tau`` [N m]."""
        arm2_rk4(self.p, self.x, float(tau[0]), float(tau[1]), self.dt / self.n_sub,
                 self.n_sub)


class PinocchioPlant:
    """Pinocchio's forward dynamics (ABA) as a plant: RK4 with ``n_sub`` sub-steps, the torque
    held over the control period ``dt`` [s]."""

    def __init__(self, model: object, dt: float = 1e-3, n_sub: int = 4) -> None:
        self.model = model
        self.n_joints = model.n_joints
        self.dt = number("plant.dt", dt, gt=0.0)
        self.n_sub = integer("plant.n_sub", n_sub, ge=1)
        self.q = np.zeros(self.n_joints)
        self.dq = np.zeros(self.n_joints)

    def reset(self, q0: np.ndarray | None = None, dq0: np.ndarray | None = None) -> None:
        """Back to ``(q0, dq0)`` (zeros by default)."""
        self.q = np.zeros(self.n_joints) if q0 is None else np.array(q0, dtype=float)
        self.dq = np.zeros(self.n_joints) if dq0 is None else np.array(dq0, dtype=float)

    def step(self, tau: np.ndarray) -> None:
        """One control period under the held torques ``tau`` [N m]."""
        f = self.model.forward_dynamics
        h = self.dt / self.n_sub
        q, v = self.q, self.dq
        for _ in range(self.n_sub):
            a1 = f(q, v, tau)
            v2 = v + 0.5 * h * a1
            a2 = f(q + 0.5 * h * v, v2, tau)
            v3 = v + 0.5 * h * a2
            a3 = f(q + 0.5 * h * v2, v3, tau)
            v4 = v + h * a3
            a4 = f(q + h * v3, v4, tau)
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.q, self.dq = q, v


def simulate_robot(controller: JointRFPTConfig | JointPIDConfig | SlotineLiConfig,
                   plant: object, *, model: object | None = None,
                   trajectory: CosineTrajectory, duration: float, noise_sigma: float = 0.0,
                   seed: int | None = None, encoder_counts: int = 0, max_error: float = 10.0,
                   q0: np.ndarray | None = None) -> RobotRun:
    """Run a controller on a Python-level plant (:class:`~rfpt.robots.MujocoPlant`,
    :class:`PinocchioPlant`): the compiled controller step, the approximate ``model``'s
    inverse dynamics for ``controller.model = "external"``, the plant stepped in Python.
    """
    n = plant.n_joints
    _check_joints(controller, n, trajectory)
    if model is not None and getattr(model, "n_joints", n) != n:
        raise ConfigError("model.n_joints", f"{n} (the plant's joints)", model.n_joints)
    external = isinstance(controller, JointRFPTConfig) and controller.model == "external"
    if external and model is None:
        raise ConfigError("model", "a robot model for controller.model 'external'", model)
    dt = plant.dt
    n_cycles = int(round(number("duration", duration, gt=0.0) / dt))
    t = np.arange(n_cycles) * dt
    qn, dqn, ddqn = trajectory.sample(t)
    if q0 is None:
        q0 = qn[0]
    kind, cp, cs = controller_arrays(controller)
    noise = _noise(seed, noise_sigma, n_cycles, n)
    sensor = _sensor(noise_sigma, encoder_counts)
    quantum = sensor[SENSOR_QUANTUM]
    log = np.full((n_cycles, 4, n), np.nan)
    end = S_JOINTS + n * SJ_SIZE  # strided views of the live controller state (no copies)
    q_used, dq_used, ddq_def, ddq_des = (cs[S_JOINTS + o:end:SJ_SIZE] for o in (
        J_Q_USED, J_DQ_USED, J_DDQ_DEF, J_DDQ_DES))
    tau = np.zeros(n)
    tau_last = np.zeros(n)
    err = np.zeros((2, n))
    plant.reset(q0)
    half = n_cycles // 2
    inverse = model.inverse_dynamics if external else None
    step = robot_controller_step
    check_unstable = hasattr(plant, "unstable")
    done = n_cycles
    start = time.perf_counter()
    for k in range(n_cycles):
        q = plant.q
        e = np.abs(qn[k] - q)
        if not e.max() <= max_error:  # also catches NaN
            done = k
            break
        np.maximum(err[0], e, out=err[0])
        if k >= half:
            np.maximum(err[1], e, out=err[1])
        y = q + noise_sigma * noise[k]
        if quantum > 0.0:
            y = np.floor(y / quantum) * quantum
        log[k, L_Q] = q
        step(kind, cp, cs, y, qn[k], dqn[k], ddqn[k], tau)
        if external:
            u = inverse(q_used, dq_used, ddq_def)
            if np.isfinite(u.sum()):
                tau_last = u
            u = tau_last
        else:
            u = tau
        if kind == CTRL_RFPT:
            log[k, L_DDQ_DES] = ddq_des
            log[k, L_DDQ_DEF] = ddq_def
        log[k, L_TAU] = u
        plant.step(u)
        if check_unstable and plant.unstable:  # MuJoCo reset a blown-up state
            done = k + 1
            break
    seconds = time.perf_counter() - start
    return RobotRun(t=t[:done], q_nominal=qn[:done], q=log[:done, L_Q], tau=log[:done, L_TAU],
                    ddq_des=log[:done, L_DDQ_DES], ddq_def=log[:done, L_DDQ_DEF],
                    max_error=err[0].copy(), steady_state_max_error=err[1].copy(),
                    diverged=done < n_cycles, seconds=seconds)



@njit(cache=True, error_model="numpy", parallel=True)
def arm2_batch_loop(plant: np.ndarray, kind: int, cps: np.ndarray, state_size: int,
                    q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
                    noise: np.ndarray, sensor: np.ndarray, dt: float, n_sub: int,
                    max_error: float, metrics: np.ndarray, done: np.ndarray) -> None:
    """:func:`arm2_closed_loop` for every row of ``cps`` (parameter rows of one controller
    kind) with its own ``noise[r]``, in parallel (``prange``), without logs; ``metrics[r]``
    and the cycles run ``done[r]`` per row."""
    n_cycles = q_nom.shape[0]
    for r in prange(cps.shape[0]):
        x = np.zeros(4)
        cs = np.zeros(state_size)
        log = np.empty((1, 4, 2))
        y = np.empty(2)
        tau = np.zeros(2)
        h = dt / n_sub
        half = n_cycles // 2
        m = metrics[r]
        m[:, :] = 0.0
        done[r] = n_cycles
        for k in range(n_cycles):
            bad = False
            for j in range(2):
                e = abs(q_nom[k, j] - x[j])
                if not (e <= max_error):
                    bad = True
                if e > m[0, j]:
                    m[0, j] = e
                if k >= half and e > m[1, j]:
                    m[1, j] = e
                y[j] = measure(sensor, x[j], noise[r, k, j])
            if bad:
                done[r] = k
                break
            robot_controller_step(kind, cps[r], cs, y, q_nom[k], dq_nom[k], ddq_nom[k], tau)
            _log_accelerations(kind, cs, 2, log, 0)
            arm2_rk4(plant, x, tau[0], tau[1], h, n_sub)


def simulate_arm2_batch(controllers: list, duration: float = 10.0, *,
                        plant: Arm2Parameters | None = None,
                        trajectory: CosineTrajectory | None = None, dt: float = 1e-3,
                        n_sub: int = 4, noise_sigma: float = 0.0,
                        seeds: list[int | None] | None = None,
                        max_error: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """Many runs of the closed-form arm at once (the batch engine for robots): one run per
    controller config (all of one kind and joint count) and seed, in parallel.

    Returns ``(metrics, diverged)``: ``metrics[r] = [max_error, steady_state_max_error]`` per
    joint [rad] (shape (R, 2, 2)), ``diverged[r]`` bool; bit-equal to :func:`simulate_arm2`
    run by run (tested).
    """
    plant = plant if plant is not None else Arm2Parameters()
    trajectory = trajectory if trajectory is not None else CosineTrajectory()
    if not controllers:
        raise ConfigError("controllers", "a non-empty list", controllers)
    seeds = [None] * len(controllers) if seeds is None else list(seeds)
    if len(seeds) != len(controllers):
        raise ConfigError("seeds", f"{len(controllers)} seeds (one per controller)", seeds)
    kinds = {controller_kind(c) for c in controllers}
    if len(kinds) != 1:
        raise ConfigError("controllers", "configs of one controller kind", controllers)
    for c in controllers:
        _check_joints(c, 2, trajectory)
    number("duration", duration, gt=0.0)
    n_cycles = int(round(duration / number("dt", dt, gt=0.0)))
    qn, dqn, ddqn = trajectory.sample(np.arange(n_cycles) * dt)
    arrays = [controller_arrays(c) for c in controllers]
    sizes = {a[1].size for a in arrays}
    if len(sizes) != 1:
        raise ConfigError("controllers", "configs with one parameter layout", controllers)
    cps = np.stack([a[1] for a in arrays])
    noise = np.stack([_noise(s, noise_sigma, n_cycles, 2) for s in seeds])
    metrics = np.zeros((len(controllers), 2, 2))
    done = np.zeros(len(controllers), dtype=np.int64)
    arm2_batch_loop(plant.pack(), kinds.pop(), cps, arrays[0][2].size, qn, dqn, ddqn, noise,
                    _sensor(noise_sigma, 0), dt, integer("n_sub", n_sub, ge=1), max_error,
                    metrics, done)
    return metrics, done < n_cycles


__all__ = ["MODEL_EXTERNAL", "Arm2Plant", "CosineTrajectory", "PinocchioPlant", "RobotRun",
           "simulate_arm2", "simulate_arm2_batch", "simulate_robot"]
