"""A damped pendulum driven by a torque, three ways: a compiled right-hand side (in place and
returning), and a Python class-based simulator (a "stepper").

    m l^2 q'' = u - b q' - m g l sin(q)

``q`` [rad] angle from the downward vertical, ``u`` [N m] torque.  Parameters ``p = [m, l, b,
g]``: mass [kg], length [m], viscous friction [N m s], gravity [m/s^2].

Use it from Python::

    import rfpt
    from pendulum import pendulum_rhs
    plant = rfpt.Plant.from_function(pendulum_rhs, x0=[0.0, 0.0],
                                     params={"m": 1.0, "l": 0.5, "b": 0.1, "g": 9.81})

or from a scenario (``pendulum_rhs.toml``, ``pendulum_class.toml`` beside this file).
"""

import math

import numpy as np


def pendulum_rhs(t, x, u, p, dx):
    """In place (the fast form): writes ``dx = [q', q'']``."""
    m, l, b, g = p[0], p[1], p[2], p[3]
    dx[0] = x[1]
    dx[1] = (u - b * x[1] - m * g * l * math.sin(x[0])) / (m * l * l)


def pendulum_rhs_returning(t, x, u, p):
    """Returning (SciPy's convention): ``[q', q'']``."""
    m, l, b, g = p[0], p[1], p[2], p[3]
    return np.array([x[1], (u - b * x[1] - m * g * l * math.sin(x[0])) / (m * l * l)])


def advance_rk4(x, u, p, length, max_step):
    """The state after ``length`` [s] with ``u`` held: classical RK4, steps <= ``max_step``.

    The simulator below and the FMUs (pendulum_fmu3.py, pendulum_fmu2.py) step with it.
    """
    n = max(1, math.ceil(length / max_step - 1e-9))
    h = length / n
    x = np.array(x, dtype=float)
    for _ in range(n):
        k1 = pendulum_rhs_returning(0.0, x, u, p)
        k2 = pendulum_rhs_returning(0.0, x + 0.5 * h * k1, u, p)
        k3 = pendulum_rhs_returning(0.0, x + 0.5 * h * k2, u, p)
        k4 = pendulum_rhs_returning(0.0, x + h * k3, u, p)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class PendulumSimulator:
    """The same pendulum as a simulator object that advances itself.

    rfpt calls ``reset(x0, p)`` at the start of a run and ``advance(t, length, u)`` once per
    control period, with the torque ``u`` held; ``acceleration()`` is optional.
    """

    def __init__(self, max_step=2.5e-4):
        self.max_step = max_step
        self.x = np.zeros(2)
        self.p = np.array([1.0, 0.5, 0.1, 9.81])
        self.u = 0.0

    def reset(self, x0, p):
        self.x = np.array(x0, dtype=float)
        self.p = np.array(p, dtype=float)
        self.u = 0.0

    def advance(self, t, length, u):
        self.u = u
        self.x = advance_rk4(self.x, u, self.p, length, self.max_step)
        return self.x

    def acceleration(self):
        return float(pendulum_rhs_returning(0.0, self.x, self.u, self.p)[1])


def pendulum_inverse(ddq, dq, q, p):
    """The approximate inverse model Psi~ of the pendulum, ``inverse(ddq_def, dq, q, p) -> u``:
    the torque [N m] that the model says gives the acceleration ``ddq`` [rad/s^2].

    ``p = [m, l, b, g]`` as for the plant; the scenario ``pendulum_model.toml`` gives it
    deliberately wrong values (RFPT adapts for the difference).
    """
    m, l, b, g = p[0], p[1], p[2], p[3]
    return m * l * l * ddq + b * dq + m * g * l * math.sin(q)
