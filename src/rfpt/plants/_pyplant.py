"""The plant hook of the closed loop for plants that run in Python.

A Python right-hand side (:class:`rfpt.plants._user.PythonRhs`) or a self-advancing plant
(:class:`rfpt.plants._user.StepperPlant`: an FMU, a simulator object) is called from the
compiled loop in numba object mode; the controller step and everything else stay compiled.
:func:`activate` names the plant of the run about to start (one run at a time per process:
such runs are not run in the parallel batch kernel).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, objmode

_ACTIVE: list[Any] = [None]


def activate(impl: Any) -> None:
    """Make ``impl`` the plant the object-mode hook calls."""
    _ACTIVE[0] = impl


def _derivative(t: float, x: np.ndarray, u: float, p: np.ndarray, dx: np.ndarray) -> None:
    _ACTIVE[0].derivative(t, x, u, p, dx)


def _advance(x: np.ndarray, u: float, t: float, h: float, n_steps: int, p: np.ndarray,
             work: np.ndarray) -> None:
    _ACTIVE[0].advance(x, u, t, h, n_steps, p, work)


@njit(cache=True, error_model="numpy")
def plant_derivative(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, u: float, t: float,
                     dx: np.ndarray) -> None:
    """Derivative of the active Python plant into ``dx`` (object mode)."""
    with objmode():
        _derivative(t, x, u, plant_p, dx)


@njit(cache=True, error_model="numpy")
def plant_advance(plant_kind: int, plant_p: np.ndarray, x: np.ndarray, u: float, t: float,
                  h: float, n_steps: int, work: np.ndarray) -> None:
    """Advance the active Python plant over ``n_steps * h`` [s] with ``u`` held (object
    mode)."""
    with objmode():
        _advance(x, u, t, h, n_steps, plant_p, work)
