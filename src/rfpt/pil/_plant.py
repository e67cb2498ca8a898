"""The plant side of the loop on the host: the one place where PIL touches the simulation.

Everything the host needs from the simulator goes through ``HostPlant``, for one axis and for
robots alike (a plant of ``n`` joints): sample the plant, advance it over an interval with the
inputs held (zero-order hold), and the sensor noise stream of the compiled closed loop, so that
a lockstep PIL run sees the very samples ``rfpt.simulate`` sees.  The plant is reached through
the one loop's own functions (``rfpt.plants._loop_plants.loop_plant_derivative`` and
``loop_plant_advance``, the sensor's ``measure_at``, the actuator's ``saturate_at``, the
trajectory's ``reference_at``): built-in plants (the one-axis plants, the closed-form arm),
a user's compiled right-hand side, Python plants and steppers (FMUs, MuJoCo) take the same
path as in ``rfpt.simulate``, with the same arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..plants._loop_plants import (
    loop_plant_advance,
    loop_plant_derivative,
    loop_plant_work_rows,
)
from ..plants._user import PLANT_PYTHON, PLANT_STEPPER
from ..sim._loop import measure_at, saturate_at
from ..sim._run import plant_arguments
from ..trajectories import reference_at


@njit(cache=True)
def _loop_noise(seed: int, n: int) -> np.ndarray:  # pragma: no cover - compiled
    np.random.seed(seed)  # noqa: NPY002 -- the compiled loop's generator, seeded per run
    out = np.empty(n)
    for i in range(n):
        out[i] = np.random.standard_normal()  # noqa: NPY002
    return out


def loop_noise(seed: int, n: int) -> np.ndarray:
    """The standard normal draws of the compiled closed loop's sensor for ``seed``, in order:
    one per joint and cycle, in joint order (the loop seeds numba's generator with the run's
    seed)."""
    return _loop_noise(int(seed), int(n))


class HostPlant:
    """A scenario's plant, sensor, actuator and trajectory, stepped by the PIL host (one axis
    or ``n`` joints; every value a vector of ``n_joints``).

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        Plant, sensor, actuator, trajectory, sub-steps and seed.
    n_cycles : int
        Cycles of the run (length of the noise stream).
    """

    def __init__(self, scenario, n_cycles: int) -> None:
        plant = scenario.plant
        self.n_joints = n = int(plant.n_joints)
        self.kind = int(plant.kind)
        self.params = np.ascontiguousarray(plant.params, dtype=float)
        self.outputs = np.ascontiguousarray(plant.output_indices, dtype=np.int64)
        self.ref, self._advance_fn, self._derivative_fn = plant_arguments(
            self.kind, plant.impl, n)
        self.x = np.array(plant.x0, dtype=float)
        if self.kind in (PLANT_PYTHON, PLANT_STEPPER):  # started as the loop starts it
            plant.impl.start(self.x, self.params)
        self.dx = np.zeros(self.x.shape[0])
        nx = self.x.shape[0]
        self.work = np.empty((loop_plant_work_rows(self.kind, nx), nx))
        self.dt = float(scenario.controller.dt)
        self.n_sub = int(scenario.substeps)
        self.h = self.dt / self.n_sub
        self.traj = np.ascontiguousarray(scenario.trajectory.pack(), dtype=float)
        self.sensor = scenario.sensor.pack()
        self.actuator = scenario.actuator.pack()
        self.noise = loop_noise(scenario.seed, n_cycles * n).reshape(n_cycles, n)
        self.u_applied = np.zeros(n)
        """The inputs the plant receives (held over the period)."""
        self._warm_up()

    def _warm_up(self) -> None:
        """Call every compiled function once on a scratch state, so that loading them does not
        delay the first cycle (a lockstep deadline, or a real-time tick)."""
        if self.kind in (PLANT_PYTHON, PLANT_STEPPER):
            x = self.x  # a stepper's state lives in the stepper: nothing is advanced here
            loop_plant_derivative(self.kind, self.params, self.ref, x, self.u_applied, 0.0,
                                  self.dx.copy(), self.work, self._derivative_fn)
        else:
            x = self.x.copy()
            loop_plant_derivative(self.kind, self.params, self.ref, x, self.u_applied, 0.0,
                                  self.dx.copy(), self.work, self._derivative_fn)
            loop_plant_advance(self.kind, self.params, self.ref, x, self.u_applied, 0.0,
                               self.h, 1, self.work, self._advance_fn)
        self.nominal(0.0)
        measure_at(self.sensor, 0, 0.0, 0.0)
        saturate_at(self.actuator, 0, 0.0)

    @property
    def q(self) -> np.ndarray:
        """The true positions [rad or m]."""
        return self.x[self.outputs[:, 0]]

    def sample(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray]:
        """Cycle ``k`` at instant ``t`` [s]: ``(y, q, dq, ddq)``, the sensor's samples of the
        positions (noise and quantization) and the true positions, velocities and
        accelerations."""
        loop_plant_derivative(self.kind, self.params, self.ref, self.x, self.u_applied, t,
                              self.dx, self.work, self._derivative_fn)
        pos, vel = self.outputs[:, 0], self.outputs[:, 1]
        q = self.x[pos]
        y = np.array([measure_at(self.sensor, j, q[j], self.noise[k, j])
                      for j in range(self.n_joints)])
        return y, q, self.x[vel].copy(), self.dx[vel].copy()

    def nominal(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal positions, velocities and accelerations at ``t`` [s]."""
        q, dq, ddq = np.empty(self.n_joints), np.empty(self.n_joints), np.empty(self.n_joints)
        reference_at(self.traj, float(t), q, dq, ddq)
        return q, dq, ddq

    def actuate(self, u) -> np.ndarray:
        """The inputs the plant receives for commands ``u`` (limits, PWM of eq. 34)."""
        u = np.asarray(u, dtype=float).reshape(self.n_joints)
        return np.array([saturate_at(self.actuator, j, float(u[j]))
                         for j in range(self.n_joints)])

    def period(self, t: float) -> None:
        """Advance one control period from ``t`` with the applied inputs held: ``n_sub`` RK4
        sub-steps of ``dt / n_sub``, exactly as the compiled loop's fixed cycle."""
        loop_plant_advance(self.kind, self.params, self.ref, self.x, self.u_applied, t,
                           self.h, self.n_sub, self.work, self._advance_fn)

    def advance(self, t0: float, t1: float) -> None:
        """Advance from ``t0`` to ``t1`` [s] with the applied inputs held: equal RK4 sub-steps
        no longer than ``dt / n_sub`` (the pieces of a period split by an event)."""
        length = t1 - t0
        if length <= 0.0:
            return
        m = max(int(math.ceil(length / self.h - 1e-9)), 1)
        loop_plant_advance(self.kind, self.params, self.ref, self.x, self.u_applied, t0,
                           length / m, m, self.work, self._advance_fn)

