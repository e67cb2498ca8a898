"""Compiled dispatch over controller kinds: one entry point for the loop and the per-step API.

Every controller takes vectors of ``n`` joints (``n = 1``: one axis) and writes its outputs
into ``u``.  RFPT (and CTC, which is RFPT with the deformation off) is one controller for any
``n``; the one-axis baselines (PID, ADRC, SMC) run joint by joint, each joint with its own
parameter and state block; Slotine-Li is the adaptive baseline for n joints.  Every state
holds one diagnostics block per joint (``N_DIAG`` entries, joint ``j``'s at
``diagnostics_offset``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import _adrc, _pid, _smc
from ._adrc import adrc_step
from ._common import D_FAULT, FAULT_NONE, N_DIAG
from ._pid import pid_step
from ._rfpt import rfpt_applied, rfpt_step
from ._rfpt_config import G_FAULT, SJ_SIZE
from ._slotine_li_step import slotine_li_step
from ._smc import smc_step

CONTROLLER_RFPT = 0
"""RFPT (all feedback variants) and plain CTC, which is RFPT with adaptation off."""
CONTROLLER_PID = 1
"""PID with a filtered derivative and anti-windup (baseline), per joint."""
CONTROLLER_ADRC = 2
"""Linear ADRC: extended state observer plus PD (baseline), per joint."""
CONTROLLER_SMC = 3
"""Sliding-mode control, boundary layer or super-twisting (baseline), per joint."""
CONTROLLER_SLOTINE_LI = 4
"""The Slotine-Li adaptive controller (baseline): the closed-form benchmark arm or any
rigid-body table (``rfpt.controllers._slotine_li_step``)."""

JOINT_STATE_SIZE = {CONTROLLER_PID: _pid.N_STATE, CONTROLLER_ADRC: _adrc.N_STATE,
                    CONTROLLER_SMC: _smc.N_STATE}
"""State entries per joint of the one-axis baselines."""
JOINT_PARAMS_SIZE = {CONTROLLER_PID: _pid.N_PARAMS, CONTROLLER_ADRC: _adrc.N_PARAMS,
                     CONTROLLER_SMC: _smc.N_PARAMS}
"""Parameter entries per joint of the one-axis baselines."""


@njit(cache=True, error_model="numpy", inline="always")
def diagnostics_offset(kind: int, j: int) -> int:
    """Offset of joint ``j``'s diagnostics block in the state of a controller of ``kind``."""
    if kind == CONTROLLER_RFPT:
        return j * SJ_SIZE
    if kind == CONTROLLER_PID:
        return j * _pid.N_STATE
    if kind == CONTROLLER_ADRC:
        return j * _adrc.N_STATE
    if kind == CONTROLLER_SMC:
        return j * _smc.N_STATE
    return j * N_DIAG


@njit(cache=True, error_model="numpy", inline="always")
def _per_joint(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray, dq: np.ndarray,
               ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
               u: np.ndarray, model_fn) -> int:
    """A one-axis baseline on every joint; returns the first joint fault (0: none)."""
    if q.shape[0] == 1:  # one axis: the blocks themselves, no views
        if kind == CONTROLLER_PID:
            u[0] = pid_step(p, s, q[0], dq[0], ddq[0], q_nom[0], dq_nom[0], ddq_nom[0])
        elif kind == CONTROLLER_ADRC:
            u[0] = adrc_step(p, s, q[0], dq[0], ddq[0], q_nom[0], dq_nom[0], ddq_nom[0])
        else:
            u[0] = smc_step(p, s, q[0], dq[0], ddq[0], q_nom[0], dq_nom[0], ddq_nom[0],
                            model_fn)
        return int(s[D_FAULT])
    fault = FAULT_NONE
    for j in range(q.shape[0]):
        if kind == CONTROLLER_PID:
            pj = p[j * _pid.N_PARAMS:(j + 1) * _pid.N_PARAMS]
            sj = s[j * _pid.N_STATE:(j + 1) * _pid.N_STATE]
            u[j] = pid_step(pj, sj, q[j], dq[j], ddq[j], q_nom[j], dq_nom[j], ddq_nom[j])
        elif kind == CONTROLLER_ADRC:
            pj = p[j * _adrc.N_PARAMS:(j + 1) * _adrc.N_PARAMS]
            sj = s[j * _adrc.N_STATE:(j + 1) * _adrc.N_STATE]
            u[j] = adrc_step(pj, sj, q[j], dq[j], ddq[j], q_nom[j], dq_nom[j], ddq_nom[j])
        else:
            pj = p[j * _smc.N_PARAMS:(j + 1) * _smc.N_PARAMS]
            sj = s[j * _smc.N_STATE:(j + 1) * _smc.N_STATE]
            u[j] = smc_step(pj, sj, q[j], dq[j], ddq[j], q_nom[j], dq_nom[j], ddq_nom[j],
                            model_fn)
        jf = int(sj[D_FAULT])
        if fault == FAULT_NONE:
            fault = jf
    return fault


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def controller_step(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray, dq: np.ndarray,
                    ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray,
                    ddq_nom: np.ndarray, u: np.ndarray, model_fn) -> int:
    """One control cycle of the controller of kind ``kind``: outputs into ``u``, returns the
    cycle's fault code.  ``dq``, ``ddq``: measured derivatives (read by controllers that take
    them); ``model_fn``: a user's compiled model (``rfpt.plants._model.MODEL_FUNCTION``)."""
    if kind == CONTROLLER_RFPT:
        return rfpt_step(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn)
    if kind == CONTROLLER_SLOTINE_LI:
        return slotine_li_step(p, s, q, q_nom, dq_nom, ddq_nom, u)
    return _per_joint(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn)


@njit(cache=True, error_model="numpy", inline="always")
def controller_fault(kind: int, p: np.ndarray, s: np.ndarray, n: int) -> int:
    """The fault code of the controller's latest cycle."""
    if kind == CONTROLLER_RFPT:
        return int(s[n * SJ_SIZE + G_FAULT])
    for j in range(n):
        f = int(s[diagnostics_offset(kind, j) + D_FAULT])
        if f != FAULT_NONE:
            return f
    return FAULT_NONE


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def controller_applied(kind: int, p: np.ndarray, s: np.ndarray, u_applied: np.ndarray,
                       model_fn) -> None:
    """Tell the controller of kind ``kind`` the inputs its actuators applied after the latest
    cycle (RFPT's saturation-aware deformation, ``rfpt_applied``; the baselines clip their
    own output and ignore it)."""
    if kind == CONTROLLER_RFPT:
        rfpt_applied(p, s, u_applied, model_fn)
