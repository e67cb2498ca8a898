"""Compiled dispatch over controller kinds: one entry point for the simulation loop."""

from __future__ import annotations

import numpy as np
from numba import njit

from ._adrc import adrc_step
from ._pid import pid_step
from ._rfpt import rfpt_applied, rfpt_step  # rfpt:model-hook-rfpt
from ._smc import smc_step  # rfpt:model-hook-smc

CONTROLLER_RFPT = 0
"""RFPT (all feedback variants) and plain CTC, which is RFPT with adaptation off."""
CONTROLLER_PID = 1
"""PID with a filtered derivative and anti-windup (baseline)."""
CONTROLLER_ADRC = 2
"""Linear ADRC: extended state observer plus PD (baseline)."""
CONTROLLER_SMC = 3
"""Sliding-mode control, boundary layer or super-twisting (baseline)."""


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def controller_step(kind: int, p: np.ndarray, s: np.ndarray, q_meas: float, dq_meas: float,
                    ddq_meas: float, q_nom: float, dq_nom: float, ddq_nom: float) -> float:
    """One control cycle of the controller of kind ``kind``; returns its output."""
    if kind == CONTROLLER_RFPT:
        return rfpt_step(p, s, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom)
    if kind == CONTROLLER_PID:
        return pid_step(p, s, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom)
    if kind == CONTROLLER_ADRC:
        return adrc_step(p, s, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom)
    if kind == CONTROLLER_SMC:
        return smc_step(p, s, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom)
    return np.nan


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def controller_applied(kind: int, p: np.ndarray, s: np.ndarray, u_applied: float) -> None:
    """Tell the controller of kind ``kind`` the input its actuator applied after the latest
    cycle (RFPT's saturation-aware deformation, :func:`rfpt.controllers._rfpt.rfpt_applied`;
    the baselines clip their own output and ignore it)."""
    if kind == CONTROLLER_RFPT:
        rfpt_applied(p, s, u_applied)
