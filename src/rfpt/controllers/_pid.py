"""PID on the measured position, with a filtered derivative and anti-windup (a baseline).

The law (Åström & Hägglund, *Advanced PID Control*, ISA 2006, §3.3-3.5; Åström & Murray,
*Feedback Systems*, 2nd ed. 2021, §11.3-11.5), with ``e_k = q_N(t_k) - y_k`` on the sampled
position ``y_k``, control period ``h``::

    P_k = K_p e_k
    I_k = I_{k-1} + K_i h e_k                               rectangle rule, newest sample in
    D_k = T_f / (T_f + h) D_{k-1} + K_d / (T_f + h) (x_k - x_{k-1})
    v_k = P_k + I_k + D_k,      u_k = min(max(v_k, u_min), u_max)

``D`` is ``K_d s / (1 + T_f s)`` discretized by backward differences; ``x = e`` (derivative
on the error, the default for tracking: it sees ``dq_N``) or ``x = -y`` (on the measurement,
no derivative kick on reference steps).  ``T_f = 0`` is the unfiltered difference quotient.
At the first sample ``x_{k-1} = x_k`` (no kick).

Anti-windup, applied after the output is formed:

- ``"back_calculation"``: ``I_k += (h / T_t) (u_k - v_k)`` (Åström & Hägglund §3.5), tracking
  time ``T_t`` (default ``sqrt(T_i T_d)`` with ``T_i = K_p/K_i``, ``T_d = K_d/K_p``, or ``T_i``
  when there is no derivative);
- ``"clamping"`` (conditional integration): the step's integration ``K_i h e_k`` is undone when
  the output saturates and ``e_k`` would drive it further into saturation;
- ``"none"``.

A non-finite measurement holds the last output, flags ``FAULT_MEASUREMENT_LOST`` and restarts
the derivative from a quiet past at the next finite sample (the integral is kept).

Diagnostics: ``q_used`` = ``y_k``, ``dq_used`` = the filtered derivative of ``x`` (``de/dt``
or ``-dy/dt``); the acceleration entries do not apply and are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from .._validate import choice, number
from ..blocks import integrate_error
from ._common import (
    D_FAULT,
    FAULT_MEASUREMENT_LOST,
    N_DIAG,
    baseline_diagnostics,
    check_output_limits,
)

ANTI_WINDUP = {"none": 0, "back_calculation": 1, "clamping": 2}
DERIVATIVE_ON = {"error": 0, "measurement": 1}

# --- parameter layout ------------------------------------------------------------------------
P_KP, P_KI, P_KD, P_TF, P_DT, P_UMIN, P_UMAX, P_AW, P_TT, P_DON = range(10)
N_PARAMS = 10

# --- state layout (after the diagnostics block) ----------------------------------------------
S_STARTED = N_DIAG
S_INTEGRAL = S_STARTED + 1  # int e dt (the I-term is K_i times it)
S_D = S_INTEGRAL + 1  # D-term
S_X_PREV = S_D + 1  # x_{k-1}
S_U_LAST = S_X_PREV + 1
N_STATE = S_U_LAST + 1


@dataclass(frozen=True)
class PIDConfig:
    """Parameters of the PID baseline (SI; gains in output units per position unit).

    The default gains place the closed-loop poles at a triple ``-Lambda`` (``Lambda = 16``
    1/s, the paper's) on the approximate van der Pol model linearized at ``q = 0``
    (``m~ q'' + (b2~ - b1~ a~^2) q' + k~ q = Q``, Table 1):
    ``K_p = 3 Lambda^2 m~ - k~``, ``K_i = Lambda^3 m~``, ``K_d = 3 Lambda m~ - (b2~ - b1~ a~^2)``
    (``pole_placement``).

    Attributes
    ----------
    k_p, k_i, k_d : float
        Proportional [u/m], integral [u/(m s)] and derivative [u s/m] gains, >= 0.
    dt : float
        Control period [s].
    derivative_filter_tau : float
        ``T_f`` [s] of the derivative's first-order filter; 0: unfiltered.
    u_min, u_max : float
        Output limits (may be infinite); the anti-windup acts on them.
    anti_windup : {"back_calculation", "clamping", "none"}
        See the module docstring.
    tracking_time : float or None
        ``T_t`` [s] of back-calculation; ``None``: ``sqrt(T_i T_d)`` (``T_i`` without D).
    derivative_on : {"error", "measurement"}
        What the derivative acts on.
    """

    k_p: float = 668.0
    k_i: float = 4096.0
    k_d: float = 47.0
    dt: float = 1.0e-3
    derivative_filter_tau: float = 0.0
    u_min: float = -math.inf
    u_max: float = math.inf
    anti_windup: Literal["back_calculation", "clamping", "none"] = "back_calculation"
    tracking_time: float | None = None
    derivative_on: Literal["error", "measurement"] = "error"

    def __post_init__(self) -> None:
        for name in ("k_p", "k_i", "k_d", "derivative_filter_tau"):
            number(name, getattr(self, name), ge=0.0)
        number("dt", self.dt, gt=0.0)
        check_output_limits(self.u_min, self.u_max)
        choice("anti_windup", self.anti_windup, ANTI_WINDUP)
        choice("derivative_on", self.derivative_on, DERIVATIVE_ON)
        if self.tracking_time is not None:
            number("tracking_time", self.tracking_time, gt=0.0)

    @classmethod
    def pole_placement(cls, lambda_: float, mass: float, damping: float, stiffness: float,
                       **kwargs: object) -> PIDConfig:
        """Gains that put the closed loop of ``mass q'' + damping q' + stiffness q = u`` at a
        triple pole ``-lambda_``: ``mass s^3 + (damping + K_d) s^2 + (stiffness + K_p) s + K_i
        = mass (s + lambda_)^3`` (gains clipped at 0); ``kwargs`` go to the config."""
        number("lambda_", lambda_, gt=0.0)
        number("mass", mass, gt=0.0)
        k_p = max(3.0 * lambda_**2 * mass - stiffness, 0.0)
        k_d = max(3.0 * lambda_ * mass - damping, 0.0)
        return cls(k_p=k_p, k_i=lambda_**3 * mass, k_d=k_d, **kwargs)  # type: ignore[arg-type]

    def effective_tracking_time(self) -> float:
        """``T_t`` of back-calculation [s] (inf when there is no integral action)."""
        if self.tracking_time is not None:
            return float(self.tracking_time)
        if self.k_i == 0.0 or self.k_p == 0.0:
            return math.inf
        t_i = self.k_p / self.k_i
        return math.sqrt(t_i * self.k_d / self.k_p) if self.k_d > 0 else t_i

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step function reads."""
        p = np.zeros(N_PARAMS)
        p[P_KP], p[P_KI], p[P_KD] = self.k_p, self.k_i, self.k_d
        p[P_TF], p[P_DT] = self.derivative_filter_tau, self.dt
        p[P_UMIN], p[P_UMAX] = self.u_min, self.u_max
        p[P_AW] = ANTI_WINDUP[self.anti_windup]
        p[P_TT] = self.effective_tracking_time()
        p[P_DON] = DERIVATIVE_ON[self.derivative_on]
        return p


@njit(cache=True, error_model="numpy")
def pid_step(p: np.ndarray, s: np.ndarray, q_meas: float, dq_meas: float, ddq_meas: float,
             q_nom: float, dq_nom: float, ddq_nom: float) -> float:
    """One PID cycle (module docstring); returns the limited output, updates ``s`` in place.

    ``dq_meas``, ``ddq_meas``, ``dq_nom`` and ``ddq_nom`` are not used (the derivative is
    formed from the sampled positions); they keep the common controller signature.
    """
    if not math.isfinite(q_meas):
        s[S_STARTED] = 0.0
        s[D_FAULT] = FAULT_MEASUREMENT_LOST
        return s[S_U_LAST]
    h = p[P_DT]
    e = q_nom - q_meas
    x = e if p[P_DON] == 0.0 else -q_meas
    if s[S_STARTED] == 0.0:
        s[S_X_PREV] = x  # quiet past: no derivative kick at the first sample
        s[S_D] = 0.0
        s[S_STARTED] = 1.0
    t_f = p[P_TF]
    s[S_D] = (t_f * s[S_D] + p[P_KD] * (x - s[S_X_PREV])) / (t_f + h)
    s[S_X_PREV] = x
    integral = s[S_INTEGRAL:S_INTEGRAL + 1]
    integrate_error(integral, e, h, 1)
    k_i = p[P_KI]
    v = p[P_KP] * e + k_i * integral[0] + s[S_D]
    u = min(max(v, p[P_UMIN]), p[P_UMAX])
    aw = int(p[P_AW])
    if k_i > 0.0 and u != v:
        if aw == 1:
            integral[0] += h / p[P_TT] * (u - v) / k_i
        elif aw == 2 and e * (v - u) > 0.0:
            integral[0] -= e * h
    s[S_U_LAST] = u
    baseline_diagnostics(s, q_meas, np.nan, s[S_D] / p[P_KD] if p[P_KD] > 0.0 else np.nan,
                         np.nan, np.nan)
    return u
