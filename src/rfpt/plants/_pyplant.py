"""Plants that run in Python, called from the compiled closed loop.

A Python right-hand side (``rfpt.plants._user.PythonRhs``) or a self-advancing plant
(``rfpt.plants._user.StepperPlant``: an FMU, a MuJoCo model, a simulator object) is
registered here under an integer key that the loop receives with the plant; the loop calls
``python_plant_derivative`` and ``python_plant_advance`` with it, which run the plant in
numba object mode, while the controller step and everything else stay compiled.  A plant with
state of its own (a stepper) runs one run at a time: such runs are not run in the parallel
batch kernel.
"""

from __future__ import annotations

import itertools
import weakref
from typing import Any

import numpy as np
from numba import njit, objmode

from .._pointers import MAX_VIEWS, array_address, array_at

_REGISTRY: dict[int, Any] = {}
_KEYS = itertools.count(1)
_KEY_OF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def key_of(impl: Any) -> int:
    """The registry key of a Python plant implementation (registered at its first use)."""
    key = _KEY_OF.get(impl)
    if key is None:
        key = next(_KEYS)
        _REGISTRY[key] = impl
        weakref.finalize(impl, _REGISTRY.pop, key, None)
        _KEY_OF[impl] = key
    return key


def _input(u: np.ndarray) -> Any:
    """A one-axis plant's input is a number; an n-joint plant's, the vector."""
    return float(u[0]) if u.shape[0] == 1 else u.copy()


def _derivative(key: int, t: float, x: int, nx: int, u: int, nu: int, p: int, np_: int,
                dx: int) -> None:
    _REGISTRY[key].derivative(t, array_at(x, nx), _input(array_at(u, nu)), array_at(p, np_),
                              array_at(dx, nx))


_WORK: dict[tuple[int, int], np.ndarray] = {}
"""The ``(5, nx)`` work views handed out before, by (address, length) (``array_at``'s memo,
reshaped once)."""


def _work(work: int, nx: int) -> np.ndarray:
    key = (work, nx)
    view = _WORK.get(key)
    if view is None:
        if len(_WORK) >= MAX_VIEWS:
            _WORK.clear()
        view = _WORK[key] = array_at(work, 5 * nx).reshape(5, nx)
    return view


def _advance(key: int, x: int, nx: int, u: int, nu: int, t: float, h: float, n_steps: int,
             p: int, np_: int, work: int) -> None:
    _REGISTRY[key].advance(array_at(x, nx), _input(array_at(u, nu)), t, h, n_steps,
                           array_at(p, np_), _work(work, nx))


def _advance_derivative(key: int, x: int, nx: int, u: int, nu: int, t: float, h: float,
                        n_steps: int, p: int, np_: int, work: int, t_next: float,
                        dx: int) -> None:
    _advance(key, x, nx, u, nu, t, h, n_steps, p, np_, work)
    _derivative(key, t_next, x, nx, u, nu, p, np_, dx)


@njit(cache=True, error_model="numpy")
def python_plant_derivative(key: int, plant_p: np.ndarray, x: np.ndarray, u: np.ndarray,
                            t: float, dx: np.ndarray) -> None:
    """Derivative of the Python plant registered under ``key`` into ``dx`` (object mode; the
    arrays by address, ``rfpt._pointers``)."""
    ax, au, ap, adx = array_address(x), array_address(u), array_address(plant_p), \
        array_address(dx)
    nx, nu, npp = x.shape[0], u.shape[0], plant_p.shape[0]
    with objmode():
        _derivative(key, t, ax, nx, au, nu, ap, npp, adx)


@njit(cache=True, error_model="numpy")
def python_plant_advance(key: int, plant_p: np.ndarray, x: np.ndarray, u: np.ndarray,
                         t: float, h: float, n_steps: int, work: np.ndarray) -> None:
    """Advance the Python plant registered under ``key`` over ``n_steps * h`` [s] with ``u``
    held (object mode; the arrays by address)."""
    ax, au, ap, aw = array_address(x), array_address(u), array_address(plant_p), \
        array_address(work)
    nx, nu, npp = x.shape[0], u.shape[0], plant_p.shape[0]
    with objmode():
        _advance(key, ax, nx, au, nu, t, h, n_steps, ap, npp, aw)


@njit(cache=True, error_model="numpy")
def python_plant_advance_derivative(key: int, plant_p: np.ndarray, x: np.ndarray,
                                    u: np.ndarray, t: float, h: float, n_steps: int,
                                    work: np.ndarray, t_next: float, dx: np.ndarray) -> None:
    """``python_plant_advance`` then ``python_plant_derivative`` at ``t_next`` (the end of the
    period, ``u`` still held) in one object-mode call: the loop's cycle needs both when it
    logs or measures the acceleration, and each entry into object mode costs microseconds."""
    ax, au, ap, aw, adx = array_address(x), array_address(u), array_address(plant_p), \
        array_address(work), array_address(dx)
    nx, nu, npp = x.shape[0], u.shape[0], plant_p.shape[0]
    with objmode():
        _advance_derivative(key, ax, nx, au, nu, t, h, n_steps, ap, npp, aw, t_next, adx)
