"""The pendulum of pendulum.py as an FMI 2 co-simulation FMU (pythonfmu; build_fmu.py).

Input ``u`` [N m]; outputs ``q`` [rad], ``dq`` [rad/s], ``ddq`` [rad/s^2]; parameters ``m``,
``l``, ``b``, ``g`` (as in pendulum.py), ``q0``, ``dq0`` (initial state) and ``max_step`` (the
FMU's own RK4 step [s]).
"""

import numpy as np
from pendulum import advance_rk4, pendulum_rhs_returning
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Pendulum(Fmi2Slave):
    author = "rfpt examples"
    description = "Damped pendulum driven by a torque"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m, self.l, self.b, self.g = 1.0, 0.5, 0.1, 9.81
        self.q0, self.dq0, self.max_step = 0.0, 0.0, 2.5e-4
        self.u, self.q, self.dq, self.ddq = 0.0, 0.0, 0.0, 0.0
        for name in ("m", "l", "b", "g", "q0", "dq0", "max_step"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        for name in ("q", "dq", "ddq"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def _p(self):
        return np.array([self.m, self.l, self.b, self.g])

    def exit_initialization_mode(self):
        self.q, self.dq = self.q0, self.dq0
        x = np.array([self.q, self.dq])
        self.ddq = float(pendulum_rhs_returning(0.0, x, self.u, self._p())[1])

    def do_step(self, current_time, step_size):
        x = advance_rk4([self.q, self.dq], self.u, self._p(), step_size, self.max_step)
        self.q, self.dq = float(x[0]), float(x[1])
        self.ddq = float(pendulum_rhs_returning(0.0, x, self.u, self._p())[1])
        return True
