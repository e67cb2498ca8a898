"""The C controller in closed loop with a simulated plant: what float rounding costs in tracking.

The golden-vector replay is open loop: the recorded inputs do not answer the C controller's
outputs, so nothing contracts the rounding that the deformation (eq. 15) accumulates.  In the
deployed loop the plant's response does (docs/conventions.md §3.8,
``G' = 1 + B_c A_c K_c F'``).  This
loop runs the Python and the C controller against the same plant, trajectory and noise sequence
and compares the tracking errors they achieve.
"""

from __future__ import annotations

import numpy as np

from ..controllers import Controller
from ..plants import PLANT_STATE_SIZE, plant_derivative, rk4_step
from ..sim import measure, nominal, saturate
from ._host import HostController


def closed_loop_errors(scenario, host: HostController | None = None,
                       seed: int | None = None) -> np.ndarray:
    """Tracking error ``e = q_N - q`` (true position) of a scenario's closed loop, per cycle.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        Plant, controller, trajectory, sensor, actuator, duration.
    host : HostController, optional
        The C controller; ``None`` runs the Python ``Controller`` instead.
    seed : int, optional
        Seed of the sensor noise (NumPy ``default_rng``; default: the scenario's).
    """
    cfg = scenario.controller
    dt = float(cfg.dt)
    n_steps = int(round(scenario.duration / dt))
    n_sub = int(scenario.substeps)
    h = dt / n_sub
    plant = scenario.plant
    user = plant.impl is not None  # a user's plant: through its own derivative and advance
    x = plant.reset() if user else np.array(plant.x0, dtype=float)
    dx = np.empty(x.shape[0] if user else PLANT_STATE_SIZE[plant.kind])
    traj = scenario.trajectory.pack()
    sensor = scenario.sensor.pack()
    actuator = scenario.actuator.pack()
    noise = np.random.default_rng(scenario.seed if seed is None else seed).standard_normal(
        n_steps)
    if host is None:
        ctrl = Controller(cfg)

        def step(y, qn, dqn, ddqn, dq, ddq):
            return ctrl.step(y, qn, dqn, ddqn, dq=dq, ddq=ddq)
    else:
        state = host.new_state()

        def step(y, qn, dqn, ddqn, dq, ddq):
            return host.step(state, y, qn, dqn, ddqn, dq, ddq)

    err = np.empty(n_steps)
    u_applied = 0.0
    for k in range(n_steps):
        t = k * dt
        if user:
            dx = plant.derivative(t, x, u_applied)
        else:
            plant_derivative(plant.kind, plant.params, x, u_applied, t, dx)
        y = measure(sensor, x[0], noise[k])
        qn, dqn, ddqn = nominal(traj, t)
        u = step(y, qn, dqn, ddqn, x[1], dx[1])
        u_applied = saturate(actuator, u)
        err[k] = qn - x[0]
        if user:
            x = plant.advance(x, u_applied, t, dt, n_sub)
            continue
        for j in range(n_sub):
            rk4_step(plant.kind, plant.params, x, u_applied, t + j * h, h)
    return err
