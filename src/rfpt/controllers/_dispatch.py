"""Compiled dispatch over controller kinds: one entry point for the loop and the per-step API.

Every controller takes vectors of ``n`` joints (``n = 1``: one axis) and writes its outputs
into ``u``.  RFPT (and CTC, which is RFPT with the deformation off) is one controller for any
``n``; the one-axis baselines (PID, ADRC, SMC) run joint by joint, each joint with its own
parameter and state block; Slotine-Li is the adaptive baseline for n joints.  Every state
holds one diagnostics block per joint (``N_DIAG`` entries, joint ``j``'s at
``diagnostics_offset``).

RFPT's cycle is inlined into the loop; the baselines' cycles and RFPT's model accelerations
without a closed form (a user's or a Python model, the closed-form arm) reach it through one
first-class function argument (``CONTROLLER_FUNCTION``, ``controller_function``: cached
cfuncs), so that a loop compiles only the code its run uses (docs/benchmarks.md, "Cold
compile").
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types

from ..plants._model import MODEL_FUNCTION
from . import _adrc, _pid, _smc
from ._adrc import adrc_step
from ._common import D_FAULT, FAULT_NONE, N_DIAG, OP_CYCLE
from ._models import other_model_accelerations
from ._pid import pid_step
from ._rfpt import rfpt_applied, rfpt_step
from ._rfpt_config import G_FAULT, SJ_SIZE
from ._rfpt_layout import MODEL_ARM2, MODEL_PYTHON, MODEL_USER, P_MODEL_KIND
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


CONTROLLER_FUNCTION = types.int64(types.int64, *(types.float64[::1],) * 9,
                                   types.FunctionType(MODEL_FUNCTION))
"""The controller argument of the loop and the per-step API (first-class function type of
numba): ``(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn) -> int``.  With
``op = OP_CYCLE`` a baseline's cycle (the one-axis baselines joint by joint, Slotine-Li):
outputs into ``u``, returns the fault code.  With ``op = OP_MODEL_ACCELERATIONS`` RFPT's
model's accelerations where they have no closed form in the cycle
(``rfpt.controllers._models.model_accelerations``): returns 1 when found.  RFPT's own cycle
is inlined into the loop (speed); what only some runs need is compiled in the processes that
run it, once, not into every loop (docs/benchmarks.md, "Test suite time")."""


@njit(cache=True, error_model="numpy", inline="always")
def _first_fault(fault: int, sj: np.ndarray) -> int:
    """The first joint fault of a cycle: ``fault`` unless it is none, else joint's own."""
    return int(sj[D_FAULT]) if fault == FAULT_NONE else fault


@njit(cache=True, error_model="numpy", inline="always")
def _pid_joint(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """PID on one joint (``_joint_by_joint``'s step; PID takes no model)."""
    return pid_step(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom)


@njit(cache=True, error_model="numpy", inline="always")
def _adrc_joint(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """ADRC on one joint (``_joint_by_joint``'s step; ADRC takes no model)."""
    return adrc_step(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom)


@njit(cache=True, error_model="numpy", inline="always")
def _joint_by_joint(step, n_params, n_state, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u,  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
                    model_fn):
    """A one-axis baseline's ``step`` on every joint, each with its own ``n_params``
    parameter and ``n_state`` state block (one axis: the blocks themselves, no views);
    returns the first joint fault."""
    if q.shape[0] == 1:
        u[0] = step(p, s, q[0], dq[0], ddq[0], q_nom[0], dq_nom[0], ddq_nom[0], model_fn)
        return int(s[D_FAULT])
    fault = FAULT_NONE
    for j in range(q.shape[0]):
        pj = p[j * n_params:(j + 1) * n_params]
        sj = s[j * n_state:(j + 1) * n_state]
        u[j] = step(pj, sj, q[j], dq[j], ddq[j], q_nom[j], dq_nom[j], ddq_nom[j], model_fn)
        fault = _first_fault(fault, sj)
    return fault


def _pid_cycle(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """PID on every joint."""
    return _joint_by_joint(_pid_joint, _pid.N_PARAMS, _pid.N_STATE, p, s, q, dq, ddq, q_nom,
                           dq_nom, ddq_nom, u, model_fn)


def _adrc_cycle(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """ADRC on every joint."""
    return _joint_by_joint(_adrc_joint, _adrc.N_PARAMS, _adrc.N_STATE, p, s, q, dq, ddq, q_nom,
                           dq_nom, ddq_nom, u, model_fn)


def _smc_cycle(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """Sliding-mode control on every joint (its model through ``model_fn``)."""
    return _joint_by_joint(smc_step, _smc.N_PARAMS, _smc.N_STATE, p, s, q, dq, ddq, q_nom,
                           dq_nom, ddq_nom, u, model_fn)


def _slotine_li_cycle(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """Slotine-Li (positions only)."""
    return slotine_li_step(p, s, q, q_nom, dq_nom, ddq_nom, u)


def _rfpt_model_accelerations(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """RFPT's model accelerations solved numerically or the arm's (``q``: the result's
    vector, its length the joints)."""
    return 1 if other_model_accelerations(p, s, q.shape[0], model_fn) else 0


def _no_controller(op, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    """RFPT with a model the cycle handles itself: never called (NaN outputs, no result)."""
    for j in range(u.shape[0]):
        u[j] = np.nan
    return 0


_CYCLES = {CONTROLLER_PID: _pid_cycle, CONTROLLER_ADRC: _adrc_cycle,
           CONTROLLER_SMC: _smc_cycle, CONTROLLER_SLOTINE_LI: _slotine_li_cycle}
_RFPT_NUMERICAL = -1
"""``_compiled``'s key of RFPT's model accelerations."""


@functools.cache
def _compiled(which: int) -> Any:
    """The cached first-class function (``CONTROLLER_FUNCTION``) ``which`` names: a
    baseline's kind, ``_RFPT_NUMERICAL``, or RFPT's placeholder (``CONTROLLER_RFPT``)."""
    from numba import cfunc

    py = (_CYCLES.get(which) or
          (_rfpt_model_accelerations if which == _RFPT_NUMERICAL else _no_controller))
    return cfunc(CONTROLLER_FUNCTION, cache=True, error_model="numpy")(py)


def controller_function(kind: int, params: np.ndarray) -> Any:
    """The controller argument (``CONTROLLER_FUNCTION``) of a controller of ``kind`` with the
    packed ``params`` (one run's, or the rows of a batch: its runs share the model's kind):
    the baseline's cycle, RFPT's model accelerations for a model without a closed form in the
    cycle (a user's or a Python model, the closed-form arm), or a placeholder."""
    if kind != CONTROLLER_RFPT:
        return _compiled(int(kind))
    p = np.asarray(params)
    row = p.reshape(-1, p.shape[-1])[0] if p.size else p
    if p.size and int(row[P_MODEL_KIND]) in (MODEL_USER, MODEL_PYTHON, MODEL_ARM2):
        return _compiled(_RFPT_NUMERICAL)
    return _compiled(CONTROLLER_RFPT)


@njit(cache=True, error_model="numpy", inline="always")  # performance: inlined into the loop
def controller_step(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray, dq: np.ndarray,
                    ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray,
                    ddq_nom: np.ndarray, u: np.ndarray, model_fn, controller_fn) -> int:
    """One control cycle of the controller of kind ``kind``: outputs into ``u``, returns the
    cycle's fault code.  ``dq``, ``ddq``: measured derivatives (read by controllers that take
    them); ``model_fn``: a user's compiled model (``rfpt.plants._model.MODEL_FUNCTION``);
    ``controller_fn``: ``controller_function(kind, p)`` (RFPT's cycle is inlined here, the
    baselines' behind it)."""
    if kind == CONTROLLER_RFPT:
        return rfpt_step(p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn)
    return controller_fn(OP_CYCLE, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn)


CONTROLLER_STEP = types.int64(types.int64, *(types.float64[::1],) * 9,
                              types.FunctionType(MODEL_FUNCTION),
                              types.FunctionType(CONTROLLER_FUNCTION))
"""``controller_step`` as a first-class function (``controller_step_function``):
``(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn, controller_fn) -> fault``."""


def _controller_step_cfunc(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn,  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
                           controller_fn):
    """``controller_step`` compiled by itself (``controller_step_function``)."""
    return controller_step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn,
                           controller_fn)


@functools.cache
def controller_step_function() -> Any:
    """``controller_step`` compiled once by itself, a cached cfunc (``CONTROLLER_STEP``): the
    per-step API (``rfpt.controllers._api_step``) and the MuJoCo batch's cycle
    (``rfpt.sim._mujoco_cycles``) call it through its address, so that neither compiles the
    controller's cycle into its own code again (the one loop inlines ``controller_step``
    instead, for speed; docs/benchmarks.md, "Test suite time").  Without numba's reference
    counting, as the loop (``_nrt=False``: it allocates nothing)."""
    from numba import cfunc

    return cfunc(CONTROLLER_STEP, cache=True, error_model="numpy", _nrt=False)(
        _controller_step_cfunc)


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
                       model_fn, controller_fn) -> None:
    """Tell the controller of kind ``kind`` the inputs its actuators applied after the latest
    cycle (RFPT's saturation-aware deformation, ``rfpt_applied``; the baselines clip their
    own output and ignore it)."""
    if kind == CONTROLLER_RFPT:
        rfpt_applied(p, s, u_applied, model_fn, controller_fn)
