"""The one place that drives a scenario's per-step controller offline (replay, identify's
checks): ``rfpt.Controller``, one controller for 1..n joints."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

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
    """The per-step controller of a scenario (``rfpt.experiments.Scenario`` of any joint
    count), ready to step from its initial state: ``rfpt.Controller`` on vectors of
    ``n_joints``, told the applied inputs when the controller has anti-windup."""
    from ..controllers import Controller
    from ..sim._loop import applied_command_at

    cfg = scenario.controller
    n = scenario.n_joints
    ctrl = Controller(cfg)
    actuator = scenario.actuator.pack()
    anti_windup = bool(getattr(cfg, "anti_windup", False))
    timed = scenario.timing.controller_dt == "measured" and type(cfg).__name__ in (
        "RFPTConfig", "CTCConfig")
    st = Stepper(n, None, np.zeros(n), np.full(n, np.nan), np.full(n, np.nan), [0],
                 np.zeros(n, dtype=int), timed, type(cfg).__name__)

    def step(q, qn, dqn, ddqn, spacing):
        args = (q, qn, dqn, ddqn) if n > 1 else (q[0], qn[0], dqn[0], ddqn[0])
        st.u[:] = ctrl.step(*args, spacing=spacing if timed and spacing is not None else None)
        if anti_windup:
            applied = [applied_command_at(actuator, 0, float(v), False, 0.0) for v in st.u]
            ctrl.applied(applied if n > 1 else applied[0])
        d = ctrl.joint_diagnostics
        st.ddq_des[:] = d["ddq_des"]
        st.ddq_def[:] = d["ddq_def"]
        f = ctrl.fault
        st.fault[0] = 0 if f is None else int(f.code)
        st.joint_fault[:] = d["fault"]

    st.step = step
    return st


def load_any_scenario(path: str) -> Any:
    """A scenario (any joint count) from a file or a shipped name."""
    from ..experiments import load_scenario

    return load_scenario(path)


def scenario_reference(scenario: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """The scenario's own reference ``(q_N, dq_N, ddq_N)``, each ``(len(t), n)``, at the
    instants ``t`` [s] from its start."""
    return scenario.trajectory.sample(t)


def scenario_dt(scenario: Any) -> float:
    """The scenario controller's period [s]."""
    return float(scenario.controller.dt)
