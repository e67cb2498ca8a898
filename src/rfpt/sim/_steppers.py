"""Robot plants as plants of the one loop: a Python-level robot plant (``step(tau)``, ``q``,
``dq``, ``reset(q0, dq0)``: ``MujocoPlant``, ``PinocchioPlant``, ``Arm2Plant``) becomes a
stepper whose state is ``[q, dq]``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._plant import Plant


class RobotStepper:
    """A Python-level robot plant (``step(tau)`` over its control period, ``q``, ``dq``,
    ``reset(q0, dq0)``) as a stepper of the one loop: its state is ``[q, dq]``."""

    def __init__(self, plant: object) -> None:
        self.plant = plant
        self.n = int(plant.n_joints)

    def reset(self, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Back to ``x0 = [q0, dq0]``; returns the state it starts from."""
        self.plant.reset(x0[:self.n], x0[self.n:])
        return self._state()

    def _state(self) -> np.ndarray:
        if getattr(self.plant, "unstable", False):  # MuJoCo reset a blown-up state
            return np.full(2 * self.n, np.nan)
        return np.concatenate([np.asarray(self.plant.q, dtype=float),
                               np.asarray(self.plant.dq, dtype=float)])

    def advance(self, t: float, length: float, u: np.ndarray) -> np.ndarray:
        """One control period under the held torques ``u``."""
        self.plant.step(np.asarray(u, dtype=float))
        return self._state()


def robot_plant(plant: object, q0: np.ndarray | None = None) -> Plant:
    """A Python-level robot plant (``MujocoPlant``, ``PinocchioPlant``, ``Arm2Plant``) as a
    plant of the one loop (a stepper whose state is ``[q, dq]``), starting at rest at ``q0``."""
    n = int(plant.n_joints)
    q_start = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
    return Plant.from_stepper(RobotStepper(plant), x0=np.concatenate([q_start, np.zeros(n)]),
                              name=type(plant).__name__, n_joints=n)


def mujoco_plant_of(plant: Any) -> Any:
    """The ``MujocoPlant`` a loop plant steps (``robot_plant``), or None."""
    return stepped_mujoco_plant(getattr(plant, "impl", None))


def stepped_mujoco_plant(impl: Any) -> Any:
    """The ``MujocoPlant`` behind a loop plant's implementation ``impl`` (a ``RobotStepper``),
    or None."""
    from ..plants._mujoco import MujocoPlant

    robot = getattr(getattr(impl, "stepper", None), "plant", None)
    return robot if isinstance(robot, MujocoPlant) else None


__all__ = ["RobotStepper", "mujoco_plant_of", "robot_plant", "stepped_mujoco_plant"]
