"""The plant side of the loop on the host: the one place where PIL touches the simulation.

Everything the host needs from the simulator goes through ``HostPlant``: sample the plant,
advance it over an interval with the input held (zero-order hold), and the sensor noise stream
of the compiled closed loop (so that a lockstep PIL run sees the very samples
``rfpt.simulate`` sees).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..plants import plant_derivative, rk4_steps
from ..sim import measure, nominal, saturate


@njit(cache=True)
def _loop_noise(seed: int, n: int) -> np.ndarray:  # pragma: no cover - compiled
    np.random.seed(seed)  # noqa: NPY002 -- the compiled loop's generator, seeded per run
    out = np.empty(n)
    for i in range(n):
        out[i] = np.random.standard_normal()  # noqa: NPY002
    return out


def loop_noise(seed: int, n: int) -> np.ndarray:
    """The standard normal draws of the compiled closed loop's sensor for ``seed``: one per
    cycle, in order (the loop seeds numba's generator with the run's seed)."""
    return _loop_noise(int(seed), int(n))


class HostPlant:
    """A scenario's plant, sensor, actuator and trajectory, stepped by the PIL host.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        Plant, sensor, actuator, trajectory, sub-steps and seed.
    n_cycles : int
        Cycles of the run (length of the noise stream).
    """

    def __init__(self, scenario, n_cycles: int) -> None:
        self.kind = int(scenario.plant.kind)
        self.params = np.asarray(scenario.plant.params, dtype=float)
        self.x = np.array(scenario.plant.x0, dtype=float)
        # a user plant (compiled or Python rhs, stepper, FMU) is stepped through its own
        # Plant.derivative / Plant.advance (Python, the compiled loop's RK4 arithmetic)
        self.user = scenario.plant if scenario.plant.impl is not None else None
        if self.user is not None:
            self.x = self.user.reset()
        self.dx = np.empty(self.x.shape[0])
        self.dt = float(scenario.controller.dt)
        self.n_sub = int(scenario.substeps)
        self.h = self.dt / self.n_sub
        self.traj = scenario.trajectory.pack()
        self.sensor = scenario.sensor.pack()
        self.actuator = scenario.actuator.pack()
        self.noise = loop_noise(scenario.seed, n_cycles)
        self.u_applied = 0.0
        self._warm_up()

    def _warm_up(self) -> None:
        """Call every compiled function once on a scratch state, so that loading them does not
        delay the first cycle (a lockstep deadline, or a real-time tick)."""
        x, dx = self.x.copy(), self.dx.copy()
        measure(self.sensor, 0.0, 0.0)
        nominal(self.traj, 0.0)
        saturate(self.actuator, 0.0)
        if self.user is None:
            plant_derivative(self.kind, self.params, x, 0.0, 0.0, dx)
            rk4_steps(self.kind, self.params, x, 0.0, 0.0, self.h, 1)

    def sample(self, k: int, t: float) -> tuple[float, float, float, float]:
        """Cycle ``k`` at instant ``t`` [s]: ``(y, q, dq, ddq)``, the sensor's sample of the
        position (noise and quantization) and the true position, velocity and acceleration."""
        if self.user is None:
            plant_derivative(self.kind, self.params, self.x, self.u_applied, t, self.dx)
        else:
            self.dx[:] = self.user.derivative(t, self.x, self.u_applied)
        y = measure(self.sensor, self.x[0], self.noise[k])
        return y, float(self.x[0]), float(self.x[1]), float(self.dx[1])

    def nominal(self, t: float) -> tuple[float, float, float]:
        """Nominal position, velocity and acceleration at ``t`` [s]."""
        qn, dqn, ddqn = nominal(self.traj, t)
        return float(qn), float(dqn), float(ddqn)

    def actuate(self, u: float) -> float:
        """The input the plant receives for command ``u`` (limits, PWM of eq. 34)."""
        return float(saturate(self.actuator, u))

    def period(self, t: float) -> None:
        """Advance one control period from ``t`` with the applied input held: ``n_sub`` RK4
        sub-steps of ``dt / n_sub``, exactly as the compiled loop's fixed cycle."""
        if self.user is None:
            rk4_steps(self.kind, self.params, self.x, self.u_applied, t, self.h, self.n_sub)
        else:
            self.x = self.user.advance(self.x, self.u_applied, t, self.dt, self.n_sub)

    def advance(self, t0: float, t1: float) -> None:
        """Advance from ``t0`` to ``t1`` [s] with the applied input held: equal RK4 sub-steps
        no longer than ``dt / n_sub`` (the pieces of a period split by an event)."""
        length = t1 - t0
        if length <= 0.0:
            return
        m = max(int(math.ceil(length / self.h - 1e-9)), 1)
        if self.user is None:
            rk4_steps(self.kind, self.params, self.x, self.u_applied, t0, length / m, m)
        else:
            self.x = self.user.advance(self.x, self.u_applied, t0, length, m)
