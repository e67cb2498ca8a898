"""A van der Pol plant (eq. 31) as an FMI 3 co-simulation FMU, built with pythonfmu3 in the tests.

It integrates exactly as rfpt's own loop does (``rfpt.plants.rk4_steps``): ``substeps`` classical
Runge-Kutta steps of ``step_size / substeps`` per communication step with the input held, in
the same order of floating-point operations, written in plain Python so that the plant FMU does
not reuse rfpt's integrator.  Outputs: position ``q`` [m], velocity ``dq`` [m/s] and the
acceleration ``ddq`` [m/s^2] at the current state under the input held over the step that led
there (what rfpt's loop hands a ``derivatives = "measured"`` controller).
"""

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32


def van_der_pol_acceleration(k, a, b1, b2, m, q, dq, force):
    """Acceleration [m/s^2] of eq. 31 under ``force`` [N] (rfpt.plants._vdp's arithmetic)."""
    return (-k * q + b1 * (a * a - q * q) * dq - b2 * dq + force) / m


class VdpPlant(Fmi3Slave):
    """Van der Pol oscillator, RK4 with the input held (docs/conventions.md §3.1 at rest)."""

    author = "rfpt tests"
    description = "van der Pol plant of eq. 31, RK4 sub-steps with the input held"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.k = 150.0
        self.a = 1.2
        self.b1 = 1.5
        self.b2 = 2.5
        self.m = 1.5
        self.q0 = 0.0
        self.dq0 = 0.0
        self.substeps = 4
        self.force = 0.0
        self.q = 0.0
        self.dq = 0.0
        self.ddq = 0.0
        self._started = False
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        for name in ("k", "a", "b1", "b2", "m", "q0", "dq0"):
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.fixed))
        self.register_variable(Int32("substeps", causality=Fmi3Causality.parameter,
                                     variability=Fmi3Variability.fixed))
        self.register_variable(Float64("force", causality=Fmi3Causality.input))
        for name in ("q", "dq", "ddq"):
            self.register_variable(Float64(name, causality=Fmi3Causality.output))

    def exit_initialization_mode(self):
        self.q = self.q0
        self.dq = self.dq0
        self.ddq = self._rhs(self.q, self.dq)
        self._started = True

    def _rhs(self, q, dq):
        return van_der_pol_acceleration(self.k, self.a, self.b1, self.b2, self.m, q, dq,
                                        self.force)

    def do_step(self, current_time, step_size):
        h = step_size / self.substeps
        hh = 0.5 * h
        a0 = self.q
        a1 = self.dq
        for _ in range(self.substeps):
            k10, k11 = a1, self._rhs(a0, a1)
            k20, k21 = a1 + hh * k11, self._rhs(a0 + hh * k10, a1 + hh * k11)
            k30, k31 = a1 + hh * k21, self._rhs(a0 + hh * k20, a1 + hh * k21)
            k40, k41 = a1 + h * k31, self._rhs(a0 + h * k30, a1 + h * k31)
            a0 = a0 + h / 6.0 * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
            a1 = a1 + h / 6.0 * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
        self.q = a0
        self.dq = a1
        self.ddq = self._rhs(a0, a1)
        return True
