"""Linear ADRC: an extended state observer plus a PD law, bandwidth-parameterized (a baseline).

The plant is seen as ``q'' = f + b0 u`` with ``b0`` the approximate input gain (``1 / m~`` for
the van der Pol model) and ``f`` the "total disturbance" (everything else, model error
included), estimated as a third state (Gao, "Scaling and bandwidth-parameterization based
controller tuning", ACC 2003; Han, IEEE TIE 56(3), 2009).

Extended state observer, discretized exactly for the control period ``h`` (zero-order hold on
``u``) in the "current" form of Herbst ("A simulative study on active disturbance rejection
control (ADRC) as a control tool for practitioners", Electronics 2(3), 2013, §3), state
``z = [z1 ~ q, z2 ~ q', z3 ~ f]``::

    z_pred = A z_{k-1} + B u_{k-1},  A = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]],
                                     B = b0 [h^2/2, h, 0]
    z_k    = z_pred + L (y_k - z_pred[0])
    L      = [1 - beta^3, 3/(2h) (1 - beta)^2 (1 + beta), (1 - beta)^3 / h^2],
    beta   = exp(-omega_o h)

which puts all three observer poles at ``z = beta`` (continuous: a triple pole at
``-omega_o``).  Control law (PD on the estimates with the nominal trajectory fed forward; the
closed loop ``(s + omega_c)^2``)::

    a_k = q_N'' + omega_c^2 (q_N - z1) + 2 omega_c (q_N' - z2)
    u_k = min(max((a_k - z3) / b0, u_min), u_max)

The observer is driven by the limited output (what the actuator applies when its limits are
the controller's).  At the first sample ``z = [y_0, 0, 0]``, ``u_{-1} = 0``.  A non-finite
measurement holds the last output, runs the observer's prediction only (no correction) and
flags ``FAULT_MEASUREMENT_LOST``.

Diagnostics: ``q_used`` = ``z1``, ``dq_used`` = ``z2``, ``ddq_des`` = ``a_k``, ``ddq_def`` =
``a_k - z3`` (the acceleration asked of ``b0 u``); the disturbance estimate ``z3`` is
``state[S_Z + 2]``; the other entries are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validate import ConfigError, number
from ._common import (
    D_FAULT,
    FAULT_MEASUREMENT_LOST,
    N_DIAG,
    baseline_diagnostics,
    check_output_limits,
)

# --- parameter layout ------------------------------------------------------------------------
P_B0, P_KP, P_KD, P_DT, P_UMIN, P_UMAX = range(6)
P_L = 6  # 3 observer gains
N_PARAMS = P_L + 3

# --- state layout (after the diagnostics block) ----------------------------------------------
S_STARTED = N_DIAG
S_Z = S_STARTED + 1  # 3 entries: z1, z2, z3
S_U_LAST = S_Z + 3
N_STATE = S_U_LAST + 1


def observer_gains(omega_o: float, dt: float) -> np.ndarray:
    """Gains ``L`` of the discrete current-form ESO with a triple pole at ``exp(-omega_o dt)``.

    Herbst 2013, §3 (the module docstring).
    """
    beta = math.exp(-omega_o * dt)
    return np.array([1.0 - beta**3,
                     1.5 / dt * (1.0 - beta) ** 2 * (1.0 + beta),
                     (1.0 - beta) ** 3 / dt**2])


@dataclass(frozen=True)
class ADRCConfig:
    """Parameters of the linear ADRC baseline (SI).

    Defaults: ``b0 = 1 / m~`` of the approximate van der Pol model (Table 1), controller
    bandwidth ``omega_c = 16`` 1/s (the paper's Lambda) and ``omega_o = 5 omega_c`` (a common
    rule, Gao 2003: observer 3-10 times faster).

    Attributes
    ----------
    b0 : float
        Approximate input gain [acceleration per unit input], nonzero.
    omega_c : float
        Controller bandwidth [rad/s]: ``k_p = omega_c^2``, ``k_d = 2 omega_c``.
    omega_o : float
        Observer bandwidth [rad/s].
    dt : float
        Control period [s].
    u_min, u_max : float
        Output limits (may be infinite).
    """

    b0: float = 1.0
    omega_c: float = 16.0
    omega_o: float = 80.0
    dt: float = 1.0e-3
    u_min: float = -math.inf
    u_max: float = math.inf

    def __post_init__(self) -> None:
        check_output_limits(self.u_min, self.u_max)
        if number("b0", self.b0) == 0.0:
            raise ConfigError("b0", "nonzero", self.b0)
        for name in ("omega_c", "omega_o", "dt"):
            number(name, getattr(self, name), gt=0.0)

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step function reads."""
        p = np.zeros(N_PARAMS)
        p[P_B0] = self.b0
        p[P_KP] = self.omega_c**2
        p[P_KD] = 2.0 * self.omega_c
        p[P_DT] = self.dt
        p[P_UMIN], p[P_UMAX] = self.u_min, self.u_max
        p[P_L:P_L + 3] = observer_gains(self.omega_o, self.dt)
        return p


@njit(cache=True, error_model="numpy")
def _predict(p: np.ndarray, z: np.ndarray, u_prev: float) -> None:
    """``z <- A z + B u_prev`` (the ESO's model: a double integrator plus a constant f)."""
    h = p[P_DT]
    b0 = p[P_B0]
    z[0] += h * z[1] + 0.5 * h * h * (z[2] + b0 * u_prev)
    z[1] += h * (z[2] + b0 * u_prev)


@njit(cache=True, error_model="numpy")
def adrc_step(p: np.ndarray, s: np.ndarray, q_meas: float, dq_meas: float, ddq_meas: float,
              q_nom: float, dq_nom: float, ddq_nom: float) -> float:
    """One ADRC cycle (module docstring); returns the limited output, updates ``s`` in place.

    ``dq_meas`` and ``ddq_meas`` are not used: the observer estimates the velocity.
    """
    z = s[S_Z:S_Z + 3]
    if not math.isfinite(q_meas):
        if s[S_STARTED] != 0.0:
            _predict(p, z, s[S_U_LAST])
        s[D_FAULT] = FAULT_MEASUREMENT_LOST
        return s[S_U_LAST]
    if s[S_STARTED] == 0.0:
        z[0] = q_meas
        z[1] = 0.0
        z[2] = 0.0
        s[S_U_LAST] = 0.0
        s[S_STARTED] = 1.0
    _predict(p, z, s[S_U_LAST])
    innovation = q_meas - z[0]
    for i in range(3):
        z[i] += p[P_L + i] * innovation
    a = ddq_nom + p[P_KP] * (q_nom - z[0]) + p[P_KD] * (dq_nom - z[1])
    u = min(max((a - z[2]) / p[P_B0], p[P_UMIN]), p[P_UMAX])
    s[S_U_LAST] = u
    baseline_diagnostics(s, z[0], np.nan, z[1], a, a - z[2])
    return u
