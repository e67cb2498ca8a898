"""The n-joint baselines: independent-joint PID and the Slotine-Li adaptive controller.

PID: the one-axis PID step on every joint with its own gains and state (the dispatch runs
every one-axis baseline joint by joint).  Slotine-Li (docs/robots.md §3; Slotine & Li,
*Applied Nonlinear Control*, 1991, §9.2): with ``q~ = q - q_N``, ``s = dq~ + Lambda_s q~``,
``dq_r = dq_N - Lambda_s q~`` and ``ddq_r = ddq_N - Lambda_s dq~``::

    tau = Y(q, dq, dq_r, ddq_r) a^ - K_D s,       da^/dt = -Gamma Y^T s

on the benchmark arm's lumped parameters ``a^ = (a1, a2, a3, a4)``, integrated once per control
period (explicit Euler).  ``dq`` is the eq. 32a estimate on the sampled angles, as for every
other controller of the benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .._layout import Layout
from .._trig import sincos
from .._validate import ConfigError, number
from ..blocks import backward_velocity
from ..plants._arm2 import Arm2Parameters, arm2_mass_matrix
from ._common import (
    D_DDQ_DES,
    D_DQ_RAW,
    D_DQ_USED,
    D_FAULT,
    D_Q_USED,
    FAULT_NONE,
    HISTORY,
    N_DIAG,
    push_position_at,
)
from ._pid import N_STATE as N_PID_STATE
from ._pid import PIDConfig


@dataclass(frozen=True)
class JointPIDConfig:
    """Independent PID per joint (``joints``: one :class:`rfpt.controllers.PIDConfig` each)."""

    joints: tuple[PIDConfig, ...]

    def __post_init__(self) -> None:
        if not self.joints or not all(isinstance(j, PIDConfig) for j in self.joints):
            raise ConfigError("controller.joints", "a non-empty list of PIDConfig", self.joints)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @classmethod
    def pole_placement(cls, lambda_: float, inertias: np.ndarray, dt: float = 1e-3
                       ) -> JointPIDConfig:
        """Each joint's loop ``H~_jj q'' = u`` at a triple pole ``-lambda_`` (the same
        closed-loop bandwidth as the eq. 14 prescription): ``K_p = 3 Lambda^2 H~_jj``,
        ``K_i = Lambda^3 H~_jj``, ``K_d = 3 Lambda H~_jj``."""
        return cls(tuple(PIDConfig.pole_placement(lambda_, float(m), 0.0, 0.0, dt=dt)
                         for m in inertias))

    def pack(self) -> np.ndarray:
        """The joints' PID parameter arrays one after another."""
        return np.concatenate([j.pack() for j in self.joints])

    def state_size(self) -> int:
        """Length of the state array."""
        return self.n_joints * N_PID_STATE


SLP = Layout(("lambda_s", 1), ("k_d", 2), ("gamma", 4), ("dt", 1), ("a0", 4))
SL_LAMBDA, SL_KD, SL_GAMMA, SL_DT, SL_A0 = SLP.offsets(*SLP.fields)
SLS = Layout(("a_hat", 4), ("hist", 2 * HISTORY), ("started", 1), start=2 * N_DIAG)
"""Slotine-Li state after the two joints' diagnostics blocks."""
SLS_A, SLS_HIST, SLS_STARTED = SLS.offsets(*SLS.fields)


@dataclass(frozen=True)
class SlotineLiConfig:
    """Parameters of the Slotine-Li adaptive controller on the benchmark arm.

    Attributes
    ----------
    lambda_s : float
        ``Lambda_s`` [1/s] of the sliding variable.
    k_d : tuple of 2 floats
        ``K_D`` [N m s/rad], diagonal.
    gamma : tuple of 4 floats
        Adaptation gains ``Gamma`` (diagonal) for ``a1..a4``.
    dt : float
        Control period [s].
    initial : Arm2Parameters
        The model whose lumped parameters start ``a^`` (the approximate arm).
    """

    lambda_s: float = 16.0
    k_d: tuple[float, float] = (0.0, 0.0)
    gamma: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 0.5)
    dt: float = 1e-3
    initial: Arm2Parameters = field(default_factory=Arm2Parameters.approximate)

    def __post_init__(self) -> None:
        number("controller.lambda_s", self.lambda_s, gt=0.0)
        number("controller.dt", self.dt, gt=0.0)
        if len(self.k_d) != 2:
            raise ConfigError("controller.k_d", "2 numbers", self.k_d)
        for i, v in enumerate(self.k_d):
            number(f"controller.k_d[{i}]", v, ge=0.0)
        if len(self.gamma) != 4:
            raise ConfigError("controller.gamma", "4 numbers", self.gamma)
        for i, v in enumerate(self.gamma):
            number(f"controller.gamma[{i}]", v, ge=0.0)

    @classmethod
    def same_bandwidth(cls, lambda_: float, gamma: float, initial: Arm2Parameters | None = None,
                       dt: float = 1e-3) -> SlotineLiConfig:
        """Gains at the bandwidth of the eq. 14 prescription with ``Lambda``: ``Lambda_s =
        Lambda`` and ``K_D = 2 Lambda H~_jj(q = 0)`` so that, with the model right, each joint's
        error ``H~_jj (dq~' + Lambda q~)' = -K_D s`` has its poles at ``-Lambda`` (once) and
        ``-2 Lambda``; ``Gamma = gamma I``."""
        initial = initial if initial is not None else Arm2Parameters.approximate()
        p = np.concatenate([initial.lumped(), [0.0]])
        h11, _, h22 = arm2_mass_matrix(p, 0, 0.0)
        return cls(lambda_s=lambda_, k_d=(2 * lambda_ * h11, 2 * lambda_ * h22),
                   gamma=(gamma,) * 4, dt=dt, initial=initial)

    n_joints = 2

    def pack(self) -> np.ndarray:
        """Flat parameters (layout ``SLP``)."""
        p = np.zeros(SLP.size)
        p[SL_LAMBDA] = self.lambda_s
        p[SLP.slice("k_d")] = self.k_d
        p[SLP.slice("gamma")] = self.gamma
        p[SL_DT] = self.dt
        p[SLP.slice("a0")] = self.initial.lumped()
        return p

    def state_size(self) -> int:
        """Length of the state array."""
        return SLS.end


@njit(cache=True, error_model="numpy", inline="always")
def slotine_li_regressor(q2: float, dq1: float, dq2: float, dqr1: float, dqr2: float,
                         ddqr1: float, ddqr2: float) -> tuple[float, float, float, float,
                                                              float, float, float, float]:
    """``Y(q, dq, dq_r, ddq_r)`` of the benchmark arm (docs/robots.md §3), row-major 2x4:
    ``Y a = H(q) ddq_r + C(q, dq) dq_r`` with ``C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]``."""
    sn, c = sincos(q2)
    y13 = 2.0 * c * ddqr1 + c * ddqr2 - sn * dq2 * dqr1 - sn * (dq1 + dq2) * dqr2
    y14 = 2.0 * sn * ddqr1 + sn * ddqr2 + c * dq2 * dqr1 + c * (dq1 + dq2) * dqr2
    y23 = c * ddqr1 + sn * dq1 * dqr1
    y24 = sn * ddqr1 - c * dq1 * dqr1
    return ddqr1, ddqr2, y13, y14, 0.0, ddqr1 + ddqr2, y23, y24


@njit(cache=True, error_model="numpy")
def slotine_li_step(p: np.ndarray, s: np.ndarray, q: np.ndarray, q_nom: np.ndarray,
                    dq_nom: np.ndarray, ddq_nom: np.ndarray, tau: np.ndarray) -> None:
    """One Slotine-Li cycle (module docstring); torques into ``tau``."""
    dt = p[SL_DT]
    if s[SLS_STARTED] == 0.0:
        for i in range(4):
            s[SLS_A + i] = p[SL_A0 + i]
        for j in range(2):
            for i in range(HISTORY):
                s[SLS_HIST + j * HISTORY + i] = q[j]
        s[SLS_STARTED] = 1.0
    lam = p[SL_LAMBDA]
    push_position_at(s, SLS_HIST, q[0])
    push_position_at(s, SLS_HIST + HISTORY, q[1])
    o1 = SLS_HIST
    o2 = SLS_HIST + HISTORY
    dq1 = backward_velocity(s[o1], s[o1 + 1], s[o1 + 2], dt)
    dq2 = backward_velocity(s[o2], s[o2 + 1], s[o2 + 2], dt)
    e1 = q[0] - q_nom[0]
    e2 = q[1] - q_nom[1]
    de1 = dq1 - dq_nom[0]
    de2 = dq2 - dq_nom[1]
    s1 = de1 + lam * e1
    s2 = de2 + lam * e2
    dqr1 = dq_nom[0] - lam * e1
    dqr2 = dq_nom[1] - lam * e2
    ddqr1 = ddq_nom[0] - lam * de1
    ddqr2 = ddq_nom[1] - lam * de2
    y11, y12, y13, y14, y21, y22, y23, y24 = slotine_li_regressor(q[1], dq1, dq2, dqr1, dqr2,
                                                                  ddqr1, ddqr2)
    a = s[SLS_A:SLS_A + 4]
    tau[0] = y11 * a[0] + y12 * a[1] + y13 * a[2] + y14 * a[3] - p[SL_KD] * s1
    tau[1] = y21 * a[0] + y22 * a[1] + y23 * a[2] + y24 * a[3] - p[SL_KD + 1] * s2
    a[0] -= dt * p[SL_GAMMA] * (y11 * s1 + y21 * s2)
    a[1] -= dt * p[SL_GAMMA + 1] * (y12 * s1 + y22 * s2)
    a[2] -= dt * p[SL_GAMMA + 2] * (y13 * s1 + y23 * s2)
    a[3] -= dt * p[SL_GAMMA + 3] * (y14 * s1 + y24 * s2)
    _diagnostics(s, 0, q[0], dq1, ddqr1)
    _diagnostics(s, 1, q[1], dq2, ddqr2)


@njit(cache=True, error_model="numpy", inline="always")
def _diagnostics(s: np.ndarray, j: int, q: float, dq: float, ddq_r: float) -> None:
    """Joint ``j``'s diagnostics block: the sample, the eq. 32a velocity, the reference
    acceleration as the desired one (the rest NaN)."""
    d = j * N_DIAG
    for i in range(N_DIAG):
        s[d + i] = np.nan
    s[d + D_Q_USED] = q
    s[d + D_DQ_RAW] = dq
    s[d + D_DQ_USED] = dq
    s[d + D_DDQ_DES] = ddq_r
    s[d + D_FAULT] = FAULT_NONE
