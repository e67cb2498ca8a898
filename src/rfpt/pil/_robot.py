"""Processor in the loop for robot scenarios: the one controller of ``firmware/src/rfpt.c`` on
n joints on the target (built from the scenario's ``rfpt_config.h``), the robot plant on the
host, one frame for all joints a cycle.

The host loop is the Python robot loop of the scenario (``rfpt.robots.RobotScenario.
simulate``) cycle for cycle, with the controller step replaced by the exchange with the target:

- the closed-form arm (``plant.kind = "arm2"``): the one loop's sampling (``measure`` with
  the scenario's seeded noise, one draw per joint and cycle), the torques held over the
  period and the compiled RK4 with ``n_sub`` sub-steps, starting at rest at 0;
- a MuJoCo or Pinocchio plant: the steps of ``simulate_robot`` (the plant reset to the
  nominal start, ``y = q + sigma noise``, floored to encoder counts), the plant's own
  ``step``.

The target runs the controller with its built-in closed-form arm model only, so the
scenario's ``[model]`` must be ``arm2`` and its controller ``rfpt`` or ``ctc``.
A lost answer holds the previous torques (zero-order hold), as a drive would.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as v
from . import _protocol as proto
from ._session import (
    LOCKSTEP_TIMEOUT_S,
    HostLink,
    LinkFaults,
    LinkStats,
    TargetSilent,
    link_fields,
    run_cycles,
)

MAX_ERROR_RAD = 10.0
"""A run whose tracking error leaves this bound [rad] stops (the robot loops' ``max_error``)."""


def robot_controller_config(scenario):
    """The scenario's n-joint controller config, refused in one line when the target cannot
    run it: the firmware runs the RFPT step (or its CTC mode); the image built from the
    scenario alone has the closed-form arm model (a Pinocchio model is the user's C hook)."""
    from ..controllers import RFPTConfig
    from ..export._scenario import controller_of

    try:
        ctrl = controller_of(scenario)
    except v.ConfigError:
        ctrl = None
    if not isinstance(ctrl, RFPTConfig):
        raise v.ConfigError("controller.kind", "'rfpt' or 'ctc' for rfpt pil (the "
                            "firmware runs the RFPT step and its CTC mode)",
                            type(scenario.controller).__name__)
    if ctrl.model != "arm2":
        raise v.ConfigError("controller.model.kind", "'arm2' for rfpt pil (the target image "
                            "has the closed-form arm model only, no Pinocchio or MuJoCo model)",
                            getattr(ctrl.model, "name", type(ctrl.model).__name__))
    if ctrl.n_joints > proto.MAX_JOINTS:
        raise v.ConfigError("model", f"at most {proto.MAX_JOINTS} joints (the link's frame)",
                            ctrl.n_joints)
    return ctrl


class RobotHostPlant:
    """The robot plant of a scenario, stepped by the host as the scenario's Python loop does
    (module docstring): ``sample`` at each control instant, ``step`` over a period."""

    def __init__(self, scenario, config, n_cycles: int) -> None:
        from ..plants._arm2 import arm2_rk4
        from ..plants._dispatch import PLANT_ARM2
        from ..sim._loop import SENSOR_QUANTUM, measure
        from ._plant import loop_noise

        self.sigma = float(scenario.sensor.noise_sigma)
        plant = scenario.plant
        self.compiled = plant.kind == PLANT_ARM2
        self.n_joints = int(plant.n_joints)
        if self.n_joints != config.n_joints:
            raise v.ConfigError("plant", f"a robot of {config.n_joints} joints (the model's)",
                                self.n_joints)
        # the one loop's sensor draws: one standard normal per joint and cycle, in joint order
        self.noise = loop_noise(int(scenario.seed), n_cycles * self.n_joints).reshape(
            n_cycles, self.n_joints)
        self.sensor = scenario.sensor.pack()
        self.quantum = float(self.sensor[SENSOR_QUANTUM])
        self._measure = measure
        self.qn, self.dqn, self.ddqn = scenario.trajectory.sample(
            np.arange(n_cycles) * config.dt)
        if self.compiled:
            self._rk4 = arm2_rk4
            self.p = np.asarray(plant.params, dtype=float)
            self.x = np.array(plant.x0, dtype=float)
            self.h = config.dt / int(scenario.substeps)
            self.n_sub = int(scenario.substeps)
        else:
            self.plant = plant.impl.stepper.plant  # the robot plant behind the loop's stepper
            self.plant.reset(np.asarray(plant.x0[:self.n_joints]))
        self.unstable = False

    @property
    def q(self) -> np.ndarray:
        """True joint angles [rad]."""
        return self.x[:2].copy() if self.compiled else np.asarray(self.plant.q, dtype=float)

    def sample(self, k: int) -> np.ndarray:
        """The measured joint angles of cycle ``k`` [rad]."""
        if self.compiled:
            return np.array([self._measure(self.sensor, self.x[j], self.noise[k, j])
                             for j in range(2)])
        y = self.plant.q + self.sigma * self.noise[k]
        if self.quantum > 0.0:
            y = np.floor(y / self.quantum) * self.quantum
        return y

    def step(self, tau: np.ndarray) -> None:
        """One control period under the held torques ``tau`` [N m]."""
        if self.compiled:
            self._rk4(self.p, self.x, float(tau[0]), float(tau[1]), self.h, self.n_sub)
        else:
            self.plant.step(tau)
            self.unstable = bool(getattr(self.plant, "unstable", False))


@dataclass
class RobotPilRun:
    """Result of one PIL/HIL run of a robot scenario."""

    mode: str
    name: str
    t: np.ndarray
    q_nominal: np.ndarray
    q: np.ndarray
    """True joint angles at the control instants [rad], (N, n)."""
    tau: np.ndarray
    """Torques applied over each period [N m] (held when an answer was lost), (N, n)."""
    fault: np.ndarray
    """The target's fault code per joint and cycle (0 for a lost answer), (N, n)."""
    n_planned: int
    stats: LinkStats
    info: proto.Info
    rtt_us: np.ndarray
    target_cycles: np.ndarray
    stopped: str = ""
    diverged: bool = False
    reference: Any = None
    """The scenario's Python robot loop (``rfpt.robots.RobotRun``), same seed."""
    updates: list = field(default_factory=list)
    loop_seconds: float = 0.0
    """Wall time of the cycles (the loop alone) [s]."""

    @property
    def cycles(self) -> int:
        return int(self.t.size)

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """``(max |q_N - q|, the same over the second half of the planned run)`` per joint
        [rad], as the robot loops compute them."""
        e = np.abs(self.q_nominal - self.q)
        half = self.n_planned // 2
        mx = e.max(axis=0) if e.size else np.zeros(self.q.shape[1])
        ss = e[half:].max(axis=0) if e[half:].size else np.zeros(self.q.shape[1])
        return mx, ss

    def deviation(self) -> tuple[float, float]:
        """``(max |q_PIL - q_ref|, that / max |q_ref|)`` over every joint and cycle."""
        if self.reference is None or not self.cycles:
            return math.nan, math.nan
        n = min(self.cycles, self.reference.q.shape[0])
        q_ref = self.reference.q[:n]
        dev = float(np.max(np.abs(self.q[:n] - q_ref)))
        scale = float(np.max(np.abs(q_ref)))
        return dev, dev / scale if scale > 0 else dev

    def torque_comparison(self) -> dict[str, Any]:
        """Torques against the reference run: max deviation [N m] and whether every one is
        bit-equal."""
        if self.reference is None or not self.cycles:
            return {}
        n = min(self.cycles, self.reference.tau.shape[0])
        a, b = self.tau[:n], self.reference.tau[:n]
        return {"max_abs_torque_deviation_vs_simulation": float(np.max(np.abs(a - b))),
                "torques_bit_equal": bool(a.shape == b.shape and np.array_equal(
                    a.view(np.int64), b.view(np.int64)) and n == self.reference.tau.shape[0])}

    def metrics(self) -> dict[str, Any]:
        """The robot run's metrics (those of ``rfpt run ROBOT.toml``)."""
        mx, ss = self.errors()
        return {"max_error": mx.tolist(), "steady_state_max_error": ss.tolist(),
                "diverged": self.diverged, "n_cycles": self.cycles,
                "n_faults": int(np.count_nonzero(self.fault.any(axis=1)))
                if self.fault.size else 0}

    def summary(self) -> dict[str, Any]:
        """The content of ``pil.json``."""
        dev, rel = self.deviation()
        out: dict[str, Any] = {
            "mode": self.mode, "cycles": self.cycles, "n_joints": int(self.q.shape[1]),
            **link_fields(self.stats, self.info, self.rtt_us, self.target_cycles, dev, rel),
            **self.torque_comparison(),
            "loop_seconds": self.loop_seconds,
            "cycles_per_second": self.cycles / self.loop_seconds if self.loop_seconds > 0
            else math.nan,
            "stopped": self.stopped,
            "metrics": self.metrics(),
            "reference": "the scenario's Python robot loop (rfpt.robots), same seed",
        }
        if self.reference is not None:
            r = self.reference
            out["reference_metrics"] = {
                "max_error": r.max_error.tolist(),
                "steady_state_max_error": r.steady_state_max_error.tolist(),
                "diverged": bool(r.diverged), "n_cycles": int(r.t.size)}
        if self.updates:
            out["parameter_updates"] = list(self.updates)
        return out


def run_robot_loop(scenario, link: HostLink, info: proto.Info, *, cycles: int | None = None,
                   timeout: float = LOCKSTEP_TIMEOUT_S, faults: LinkFaults | None = None,
                   mode: str = "pil-lockstep", reference: bool = True) -> RobotPilRun:
    """Close the loop of a robot scenario over ``link`` in lockstep (module docstring).

    Parameters
    ----------
    scenario : rfpt.robots.RobotScenario
        The plant side (and the controller the target was built from).
    link : HostLink
        A link whose ``HostLink.hello`` has returned ``info``.
    cycles : int, optional
        Default: the scenario's ``round(duration / dt)``.
    timeout : float
        How long to wait for an answer [s] before the cycle counts as lost.
    faults : LinkFaults, optional
        Host-side injection on the frames sent.
    """
    config = robot_controller_config(scenario)
    dt = float(config.dt)
    n = run_cycles(info, dt, config.n_joints, scenario.duration, cycles, timeout, "robot")
    faults = faults or LinkFaults()
    actions = faults.schedule(n)
    rng = np.random.default_rng(faults.seed + 1)
    plant = RobotHostPlant(scenario, config, n)
    nj = config.n_joints
    q_log = np.full((n, nj), np.nan)
    tau_log = np.full((n, nj), np.nan)
    fault_log = np.zeros((n, nj), dtype=np.int64)
    tau = np.zeros(nj)
    ticks: list[int] = []
    stopped, diverged, done = "", False, 0
    loop_start = time.perf_counter()
    for k in range(n):
        q = plant.q
        e = np.abs(plant.qn[k] - q)
        if not e.max() <= MAX_ERROR_RAD:  # also catches NaN, as the robot loops do
            diverged = True
            stopped = f"cycle {k}: diverged (|e| = {e.max():g} rad); the plant was stopped"
            break
        y = plant.sample(k)
        joints = tuple(proto.JointSample(float(y[j]), float(plant.qn[k, j]),
                                         float(plant.dqn[k, j]), float(plant.ddqn[k, j]))
                       for j in range(nj))
        try:
            reply, _ = link.exchange(proto.Cycle(k, k * dt, dt, joints), int(actions[k]),
                                     None, rng, faults, timeout)
        except TargetSilent as exc:
            stopped = f"cycle {k}: {exc}; the plant was stopped (torques 0)"
            break
        if reply is not None:
            ticks.append(reply.cycles)
            tau = np.array(reply.u, dtype=float)
            fault_log[k] = reply.fault
        q_log[k] = q
        tau_log[k] = tau
        done = k + 1
        plant.step(tau)
        if plant.unstable:  # MuJoCo reset a blown-up state
            diverged = True
            stopped = f"cycle {k}: the plant's simulation became unstable"
            break
    loop_seconds = time.perf_counter() - loop_start
    link.drain(0.05)
    stats = link.finish()
    t = np.arange(done) * dt
    run = RobotPilRun(mode, scenario.name, t, plant.qn[:done], q_log[:done], tau_log[:done],
                      fault_log[:done], n, stats, info, np.asarray(link.rtt_s) * 1e6,
                      np.asarray(ticks, dtype=float), stopped, diverged,
                      loop_seconds=loop_seconds)
    if reference:
        run.reference = scenario.simulate(duration=n * dt)
    return run


def write_robot_outputs(run: RobotPilRun, out) -> dict:
    """``pil.json``, ``metrics.json``, the time series (CSV) and a figure in ``out``."""
    from pathlib import Path

    from .._output import atomic_path, inside, write_json
    from ._api import _json_safe

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"pil": out / "pil.json", "metrics": out / "metrics.json",
             "series": inside(out, f"{run.name}.csv"), "figure": inside(out, f"{run.name}.png")}
    write_json(paths["pil"], _json_safe(run.summary()), indent=2)
    write_json(paths["metrics"], _json_safe(
        {"scenario": run.name, "mode": run.mode, **run.metrics()}), indent=2)
    nj = run.q.shape[1]
    header = ",".join(["t"] + [f"{name}_{j + 1}" for name in ("q_nominal", "q", "tau", "fault")
                               for j in range(nj)])
    with atomic_path(paths["series"]) as tmp:
        np.savetxt(tmp, np.hstack([run.t[:, None], run.q_nominal, run.q, run.tau,
                                   run.fault.astype(float)]),
                   delimiter=",", header=header, comments="")
    from .._output import save_figure
    from ..io.plots import plot_joints

    fig = plot_joints(run.t, run.q_nominal, run.q, run.tau, title=f"{run.name} ({run.mode})",
                      input_label="tau [N m]")
    save_figure(fig, paths["figure"], dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return paths
