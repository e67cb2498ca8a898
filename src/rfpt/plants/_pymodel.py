"""The model hook of the controller step for an approximate model that runs in Python.

A :class:`rfpt.plants._model.PythonInverse` is called from the compiled controller step in
numba object mode; the built-in models keep their compiled code.  :func:`activate` names the
model of the run (or the per-step controller) about to step: one at a time per process.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, objmode

from ._dispatch import inverse_model_at as _builtin_inverse_model_at
from ._model import MODEL_USER_PYTHON

_ACTIVE: list[Any] = [None]


def activate(impl: Any) -> None:
    """Make ``impl`` the model the object-mode hook calls."""
    _ACTIVE[0] = impl


def _call(p: np.ndarray, ddq: float, dq: float, q: float) -> float:
    impl = _ACTIVE[0]
    return float(impl.func(ddq, dq, q, p[:impl.n_params]))


@njit(cache=True, error_model="numpy")
def _python_inverse(p: np.ndarray, i0: int, ddq: float, dq: float, q: float) -> float:
    with objmode(u="float64"):
        u = _call(p[i0:], ddq, dq, q)
    return u


@njit(cache=True, error_model="numpy", inline="always")
def inverse_model_at(kind: int, p: np.ndarray, i0: int, ddq: float, dq: float,
                     q: float) -> float:
    """Control input of the approximate model (Psi~, eq. 2a/3b) for ``ddq``: the active
    Python model, else a built-in one; parameters ``p[i0:]``."""
    if kind == MODEL_USER_PYTHON:
        return _python_inverse(p, i0, ddq, dq, q)
    return _builtin_inverse_model_at(kind, p, i0, ddq, dq, q)


@njit(cache=True, error_model="numpy")
def inverse_model(kind: int, p: np.ndarray, ddq: float, dq: float, q: float) -> float:
    """Control input of the approximate model for ``ddq`` (:func:`inverse_model_at`)."""
    return inverse_model_at(kind, p, 0, ddq, dq, q)
