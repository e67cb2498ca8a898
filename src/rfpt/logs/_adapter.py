"""The one place that drives a scenario's per-step controller offline (replay, identify's
checks): one-axis scenarios through :class:`rfpt.Controller`, robot scenarios through
:class:`rfpt.robots.JointController`.  When the per-step API becomes one controller for
1..n joints, only :func:`controller_stepper` changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._log import LogError

StepFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float | None], None]


@dataclass
class Stepper:
    """A scenario's controller, stepped cycle by cycle with vectors of ``n_joints``.

    ``step(q, q_nom, dq_nom, ddq_nom, spacing)`` runs one cycle; the cycle's command, desired
    and deformed accelerations and fault code are then in ``u``, ``ddq_des``, ``ddq_def``
    (arrays of ``n_joints``) and ``fault`` (int).  ``timed``: the controller takes the
    measured spacing of each sample (``timing.controller_dt = "measured"``).
    """

    n_joints: int
    step: StepFn
    u: np.ndarray
    ddq_des: np.ndarray
    ddq_def: np.ndarray
    fault: list[int]
    joint_fault: np.ndarray
    timed: bool
    kind: str


def controller_stepper(scenario: Any) -> Stepper:
    """The per-step controller of a scenario (one-axis ``rfpt.experiments.Scenario`` or
    ``rfpt.robots.RobotScenario``), ready to step from its initial state.

    Raises
    ------
    rfpt.logs.LogError
        A robot controller the per-step API does not drive yet (PID, Slotine-Li).
    """
    from ..robots._scenario import RobotScenario

    if isinstance(scenario, RobotScenario):
        return _robot_stepper(scenario)
    return _siso_stepper(scenario)


def _siso_stepper(scenario: Any) -> Stepper:
    from ..controllers import Controller
    from ..sim._loop import applied_command

    cfg = scenario.controller
    ctrl = Controller(cfg)
    actuator = scenario.actuator.pack()
    anti_windup = bool(getattr(cfg, "anti_windup", False))
    timed = scenario.timing.controller_dt == "measured" and type(cfg).__name__ in (
        "RFPTConfig", "CTCConfig")
    st = Stepper(1, None, np.zeros(1), np.full(1, np.nan), np.full(1, np.nan), [0],
                 np.zeros(1, dtype=int), timed, type(cfg).__name__)

    def step(q, qn, dqn, ddqn, spacing):
        u = ctrl.step(q[0], qn[0], dqn[0], ddqn[0],
                      spacing=spacing if timed and spacing is not None else None)
        if anti_windup:
            ctrl.applied(applied_command(actuator, u, False, 0.0))
        d = ctrl.diagnostics
        st.u[0] = u
        st.ddq_des[0] = d.get("ddq_des", np.nan)
        st.ddq_def[0] = d.get("ddq_def", np.nan)
        f = ctrl.fault
        st.fault[0] = 0 if f is None else int(f.code)
        st.joint_fault[0] = st.fault[0]

    st.step = step
    return st


def _robot_stepper(scenario: Any) -> Stepper:
    from ..robots import JointController, JointRFPTConfig
    from ..robots._arm2 import Arm2Parameters

    plant = scenario.build_plant()
    model = scenario.build_model()
    n = 2 if isinstance(plant, Arm2Parameters) else plant.n_joints
    cfg = scenario.build_controller(model, n)
    if not isinstance(cfg, JointRFPTConfig):
        raise LogError(f"replay: controller.kind {scenario.controller.get('kind')!r} has no "
                       "per-step robot API yet (rfpt.robots.JointController runs RFPT and CTC)")
    ctrl = JointController(cfg, model if cfg.model == "external" else None)
    st = Stepper(n, None, np.zeros(n), np.full(n, np.nan), np.full(n, np.nan), [0],
                 np.zeros(n, dtype=int), False, "JointRFPTConfig" if cfg.adaptive else "CTC")

    def step(q, qn, dqn, ddqn, spacing):
        st.u[:] = ctrl.step(q, qn, dqn, ddqn)
        d = ctrl.joint_diagnostics
        st.ddq_des[:] = d["ddq_des"]
        st.ddq_def[:] = d["ddq_def"]
        f = ctrl.fault
        st.fault[0] = 0 if f is None else int(f[0])
        st.joint_fault[:] = d["fault"]

    st.step = step
    return st


def load_any_scenario(path: str) -> Any:
    """A one-axis or robot scenario from a file or a shipped name."""
    from ..robots._scenario import is_robot_scenario, load_robot_scenario

    if is_robot_scenario(path):
        return load_robot_scenario(path)
    from ..experiments import load_scenario

    return load_scenario(path)


def scenario_reference(scenario: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """The scenario's own reference ``(q_N, dq_N, ddq_N)``, each ``(len(t), n)``, at the
    instants ``t`` [s] from its start."""
    from ..robots._scenario import RobotScenario

    if isinstance(scenario, RobotScenario):
        return scenario.trajectory.sample(t)
    q, dq, ddq = scenario.trajectory.evaluate(t)
    return q[:, None], dq[:, None], ddq[:, None]


def scenario_dt(scenario: Any) -> float:
    """The scenario controller's period [s]."""
    from ..robots._scenario import RobotScenario

    if isinstance(scenario, RobotScenario):
        return float(scenario.controller.get("dt", 1e-3))
    return float(scenario.controller.dt)
