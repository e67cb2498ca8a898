"""Sliding-mode control with a boundary layer, optionally super-twisting (a baseline).

With ``e = q_N - q``, ``e' = q_N' - q'`` and the sliding variable ``s = e' + lambda e``
(Slotine & Li, *Applied Nonlinear Control*, Prentice Hall 1991, §7.1-7.2), the commanded
acceleration and the input through the approximate model (equivalent control)::

    a = q_N'' + lambda e' + v,        u = Psi~(a, q', q)         (Psi~: eq. 2a / 3b)

    boundary layer:  v = K sat(s / phi)                           (Slotine & Li eq. 7.26)
    super-twisting:  v = k1 |s|^(1/2) sign(s) + w,  w_k = w_{k-1} + h k2 sign(s_k)
                     (Levant, Int. J. Control 58(6), 1993; Moreno & Osorio, IEEE TAC 57(4),
                     2012)

Where the model is exact, ``s' = -v``: outside the boundary layer ``|s|`` falls at the rate
``K`` and reaches the layer after ``(|s_0| - phi) / K``; inside it decays as
``exp(-K t / phi)``, so the error dynamics are ``(d/dt + lambda)(d/dt + K/phi) e = 0``.

The velocity is eq. 32a on the sampled position (or the measured one), optionally through a
first-order low-pass (one compartment, eq. 22a with output ``S_1 / tau``) of time constant
``velocity_filter_tau``.  A non-finite measurement holds the last output, flags
``FAULT_MEASUREMENT_LOST`` and restarts from a quiet past at the next finite sample.

Diagnostics: ``q_used``, ``dq_raw``, ``dq_used`` as named, ``ddq_des`` = ``a``; the sliding
variable is ``state[S_SIGMA]``; the other entries are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numba import njit

from .._validate import choice, number
from ..blocks import compartment_chain_step, discretize_compartments
from ..plants._model import Model
from ._common import (
    D_FAULT,
    DERIVATIVE_SOURCES,
    FAULT_MEASUREMENT_LOST,
    HISTORY,
    N_DIAG,
    baseline_diagnostics,
    check_output_limits,
    estimate_derivatives,
    push_position,
)
from ._models import one_axis_input, pack_one_axis_model
from ._rfpt_config import MAX_MODEL_PARAMS, check_model

SWITCHING = {"boundary_layer": 0, "super_twisting": 1}

# --- parameter layout ------------------------------------------------------------------------
(P_LAMBDA, P_K, P_PHI, P_K1, P_K2, P_SWITCHING, P_DT, P_UMIN, P_UMAX, P_DERIVATIVES,
 P_FILTER, P_FILTER_PHI, P_FILTER_GAMMA, P_FILTER_INV_TAU, P_MODEL_KIND, P_MODEL_SIZE,
 P_MODEL_REF) = range(17)
P_MODEL = 17  # MAX_MODEL_PARAMS entries
N_PARAMS = P_MODEL + MAX_MODEL_PARAMS

# --- state layout (after the diagnostics block) ----------------------------------------------
S_STARTED = N_DIAG
S_HIST = S_STARTED + 1  # HISTORY entries, newest first
S_FILTER = S_HIST + HISTORY  # 1 entry: the velocity low-pass
S_W = S_FILTER + 1  # super-twisting integral term
S_SIGMA = S_W + 1  # latest sliding variable
S_U_LAST = S_SIGMA + 1
S_SCRATCH = S_U_LAST + 1  # 4 entries: a user model's call vectors
N_STATE = S_SCRATCH + 4


@dataclass(frozen=True)
class SMCConfig:
    """Parameters of the sliding-mode baseline (SI; defaults: the van der Pol case).

    Attributes
    ----------
    lambda_ : float
        Slope of the sliding surface [1/s] (16: the paper's Lambda).
    k : float
        Switching gain ``K`` [acceleration units], boundary-layer law.
    phi : float
        Boundary-layer half width [velocity units], > 0.
    switching : {"boundary_layer", "super_twisting"}
        The discontinuous term (module docstring).
    k1, k2 : float
        Super-twisting gains [sqrt(velocity)/s, acceleration/s].
    dt : float
        Control period [s].
    velocity_filter_tau : float
        Time constant [s] of a first-order low-pass on the velocity estimate; 0: none.
    derivatives : {"backward_difference", "measured"}
        Velocity from eq. 32a on the sampled position, or given each cycle.
    model : {"van_der_pol", "affine"} or Model
        The approximate inverse model Psi~ (eq. 31 inverted, or eq. 33), or a user's
        (``rfpt.Model.from_function``), as in ``RFPTConfig``.
    model_params : dict
        Its parameters: ``k, a, b1, b2, m`` or ``a_m, b_m`` (not used with a ``Model``,
        which carries its own).
    u_min, u_max : float
        Output limits (may be infinite).
    """

    lambda_: float = 16.0
    k: float = 80.0
    phi: float = 5.0
    switching: Literal["boundary_layer", "super_twisting"] = "boundary_layer"
    k1: float = 15.0
    k2: float = 110.0
    dt: float = 1.0e-3
    velocity_filter_tau: float = 0.0
    derivatives: Literal["backward_difference", "measured"] = "backward_difference"
    model: Literal["van_der_pol", "affine"] | Model = "van_der_pol"
    model_params: dict = field(default_factory=lambda: {"k": 100.0, "a": 1.0, "b1": 1.0,
                                                         "b2": 2.0, "m": 1.0})
    u_min: float = -math.inf
    u_max: float = math.inf

    def __post_init__(self) -> None:
        for name in ("lambda_", "k", "phi", "k1", "k2", "dt", "velocity_filter_tau"):
            positive = name in ("lambda_", "phi", "dt")
            number(name, getattr(self, name), gt=0.0 if positive else None,
                   ge=None if positive else 0.0)
        check_output_limits(self.u_min, self.u_max)
        choice("switching", self.switching, SWITCHING)
        choice("derivatives", self.derivatives, DERIVATIVE_SOURCES)
        check_model(self.model, self.model_params)

    def reaching_time(self, s0: float) -> float:
        """Time [s] the boundary-layer law takes from ``|s| = |s0|`` to the layer, exact model:
        ``max(|s0| - phi, 0) / K``."""
        return max(abs(s0) - self.phi, 0.0) / self.k if self.k > 0 else math.inf

    def pack(self) -> np.ndarray:
        """The flat parameter array the compiled step function reads."""
        p = np.zeros(N_PARAMS)
        p[P_LAMBDA], p[P_K], p[P_PHI] = self.lambda_, self.k, self.phi
        p[P_K1], p[P_K2] = self.k1, self.k2
        p[P_SWITCHING] = SWITCHING[self.switching]
        p[P_DT] = self.dt
        p[P_UMIN], p[P_UMAX] = self.u_min, self.u_max
        p[P_DERIVATIVES] = DERIVATIVE_SOURCES[self.derivatives]
        if self.velocity_filter_tau > 0:
            c = discretize_compartments(self.velocity_filter_tau, self.dt, 1)
            p[P_FILTER] = 1.0
            p[P_FILTER_PHI], p[P_FILTER_GAMMA] = c.phi[0, 0], c.gamma[0]
            p[P_FILTER_INV_TAU] = 1.0 / self.velocity_filter_tau
        pack_one_axis_model(p, P_MODEL_KIND, P_MODEL_SIZE, P_MODEL, self.model,
                            self.model_params)
        return p


@njit(cache=True, error_model="numpy")
def smc_step(p: np.ndarray, s: np.ndarray, q_meas: float, dq_meas: float, ddq_meas: float,
             q_nom: float, dq_nom: float, ddq_nom: float, model_fn) -> float:
    """One sliding-mode cycle (module docstring); returns the limited output."""
    source = int(p[P_DERIVATIVES])
    if not math.isfinite(q_meas) or (source == 1 and not math.isfinite(dq_meas)):
        s[S_STARTED] = 0.0
        s[D_FAULT] = FAULT_MEASUREMENT_LOST
        return s[S_U_LAST]
    h = p[P_DT]
    hist = s[S_HIST:S_HIST + HISTORY]
    if s[S_STARTED] == 0.0:  # quiet past: history at the first sample, filter at rest
        for i in range(HISTORY):
            hist[i] = q_meas
        s[S_FILTER] = 0.0
        s[S_STARTED] = 1.0
    push_position(hist, q_meas)
    dq_raw, _ = estimate_derivatives(hist, h, source, dq_meas, ddq_meas)
    dq = dq_raw
    if p[P_FILTER] != 0.0:
        dq = compartment_chain_step(p[P_FILTER_PHI:P_FILTER_PHI + 1].reshape((1, 1)),
                                    p[P_FILTER_GAMMA:P_FILTER_GAMMA + 1],
                                    p[P_FILTER_INV_TAU], s[S_FILTER:S_FILTER + 1], dq_raw)
    e = q_nom - q_meas
    de = dq_nom - dq
    lam = p[P_LAMBDA]
    sigma = de + lam * e
    if int(p[P_SWITCHING]) == 0:
        v = p[P_K] * min(max(sigma / p[P_PHI], -1.0), 1.0)
    else:
        sgn = 1.0 if sigma > 0.0 else (-1.0 if sigma < 0.0 else 0.0)
        s[S_W] += h * p[P_K2] * sgn
        v = p[P_K1] * math.sqrt(abs(sigma)) * sgn + s[S_W]
    a = ddq_nom + lam * de + v
    u = one_axis_input(p, P_MODEL_KIND, P_MODEL_SIZE, P_MODEL, P_MODEL_REF, a, dq, q_meas,
                       s[S_SCRATCH:S_SCRATCH + 4], model_fn)
    u = min(max(u, p[P_UMIN]), p[P_UMAX])
    s[S_SIGMA] = sigma
    s[S_U_LAST] = u
    baseline_diagnostics(s, q_meas, dq_raw, dq, a, np.nan)
    return u
