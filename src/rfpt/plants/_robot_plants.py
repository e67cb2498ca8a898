"""Robot plants stepped in Python: the closed-form arm (compiled RK4) and Pinocchio's forward
dynamics (ABA, RK4), each advancing one control period under held torques (``step(tau)``,
``q``, ``dq``, ``reset(q0, dq0)``; the MuJoCo plant, ``rfpt.plants._mujoco.MujocoPlant``, has
the same interface)."""

from __future__ import annotations

import numpy as np

from .._validate import integer, number
from ._arm2 import Arm2Parameters, arm2_rk4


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

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s]."""
        return self.x[2:].copy()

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


__all__ = ["Arm2Plant", "PinocchioPlant"]
