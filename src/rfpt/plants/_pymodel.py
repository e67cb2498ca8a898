"""Approximate models that run in Python, called from the compiled controller cycle.

A model numba cannot compile (a ``rfpt.Model`` of a Python function, or a robot model
object with ``inverse_dynamics(q, dq, ddq)`` such as Pinocchio's) is registered here under an
integer key, which the controller's packed parameters carry (``model_ref``); the compiled cycle
calls ``python_model_call`` with that key, which runs the model in numba object mode.  The
entry lives as long as its owner (the controller or the run that registered it), so several
controllers with Python models can step in one process at once.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, objmode

from .._pointers import array_address, array_at

Adapter = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]
"""``f(p, ddq, dq, q, u)``: writes the model's inputs for the accelerations ``ddq`` into
``u``."""

_REGISTRY: dict[int, Adapter] = {}
_KEYS = itertools.count(1)


_KEY_OF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def register(adapter: Adapter, owner: object | None = None) -> int:
    """Register a model adapter; returns its key (dropped when ``owner`` is collected)."""
    key = next(_KEYS)
    _REGISTRY[key] = adapter
    if owner is not None:
        weakref.finalize(owner, _REGISTRY.pop, key, None)
    return key


def key_of(model: Any) -> int:
    """The registry key of a Python model object (registered at its first use; one key per
    object for as long as it lives)."""
    key = _KEY_OF.get(model)
    if key is None:
        key = register(adapter_of(model), model)
        _KEY_OF[model] = key
    return key


def adapter_of(model: Any) -> Adapter:
    """The registry adapter of a model: a ``rfpt.Model`` of a Python function, or an
    object with ``inverse_dynamics(q, dq, ddq) -> tau``."""
    impl = getattr(model, "impl", None)
    if impl is not None:
        return impl.vector_call
    inverse = model.inverse_dynamics

    def call(p: np.ndarray, ddq: np.ndarray, dq: np.ndarray, q: np.ndarray,
             u: np.ndarray) -> None:
        u[:] = np.asarray(inverse(q, dq, ddq), dtype=float)

    return call


def _call(key: int, p: int, n_p: int, ddq: int, dq: int, q: int, u: int, n: int) -> None:
    adapter = _REGISTRY.get(key)
    out = array_at(u, n)
    if adapter is None:
        out[:] = np.nan  # an unknown key (a state from another process): no model, no output
        return
    adapter(array_at(p, n_p), array_at(ddq, n).copy(), array_at(dq, n).copy(),
            array_at(q, n).copy(), out)


@njit(cache=True, error_model="numpy")
def python_model_call(key: int, p: np.ndarray, ddq: np.ndarray, dq: np.ndarray,
                      q: np.ndarray, u: np.ndarray) -> None:
    """``u = Psi~(ddq, dq, q)`` of the Python model registered under ``key`` (object mode;
    the arrays by address, ``rfpt._pointers``)."""
    ap, addq, adq, aq, au = array_address(p), array_address(ddq), array_address(dq), \
        array_address(q), array_address(u)
    n_p, n = p.shape[0], u.shape[0]
    with objmode():
        _call(key, ap, n_p, addq, adq, aq, au, n)
