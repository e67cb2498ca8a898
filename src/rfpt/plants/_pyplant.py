"""Plants that run in Python, called from the compiled closed loop.

A Python right-hand side (``rfpt.plants._user.PythonRhs``) or a self-advancing plant
(``rfpt.plants._user.StepperPlant``: an FMU, a MuJoCo model, a simulator object) is
registered here under an integer key that the loop receives with the plant; the loop calls
``python_plant_derivative``, ``python_plant_advance`` and ``python_plant_advance_derivative``
with it, while the controller step and everything else stay compiled.  A plant with state of
its own (a stepper) runs one run at a time: such runs are not run in the parallel batch
kernel.

How the compiled loop reaches Python: through three C function pointers, ctypes callbacks
into this module's ``_derivative``, ``_advance`` and ``_advance_derivative``, made once per
process and registered with LLVM under fixed symbol names (``SYMBOLS``).  The compiled code
calls those symbols with numbers only (the arrays by address and length, ``rfpt._pointers``),
so it is compiled once and cached on disk like the rest of the loop; the linker finds the
symbols when the cached code is loaded.  (numba's ``with objmode()`` blocks, used before,
are compiled again in every process: about a second of every run of a Python-stepped plant,
docs/benchmarks.md, "Warm rfpt run".)

A C callback cannot raise into the compiled loop.  An exception of the plant is kept
(per thread) instead, the plant's state and derivative are set to NaN (the loop stops the run
as diverged at its next check), later calls of the run return at once, and the loop's Python
caller raises the exception when the loop returns (``raise_pending``; ``rfpt.sim._run``).
"""

from __future__ import annotations

import ctypes
import itertools
import threading
import weakref
from typing import Any

import numpy as np
from llvmlite import binding as ll
from llvmlite import ir
from numba import config, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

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


_PENDING = threading.local()
"""``error``: the exception a Python plant raised in this thread's running loop (None: none)."""


def raise_pending() -> None:
    """Raise (and forget) the exception a Python plant raised in the loop this thread ran
    last; nothing when there was none."""
    exc = getattr(_PENDING, "error", None)
    if exc is not None:
        _PENDING.error = None
        raise exc


def discard_pending() -> None:
    """Forget an exception left from an earlier loop of this thread (before a new run)."""
    _PENDING.error = None


def _failed(exc: BaseException, x: int, nx: int, dx: int) -> None:
    """Keep the first exception of the run; the state (and derivative) NaN: the loop stops."""
    if getattr(_PENDING, "error", None) is None:
        _PENDING.error = exc
    array_at(x, nx)[:] = np.nan
    if dx:
        array_at(dx, nx)[:] = np.nan


def _derivative(key: int, t: float, x: int, nx: int, u: int, nu: int, p: int, np_: int,
                dx: int) -> None:
    if getattr(_PENDING, "error", None) is not None:
        _failed(_PENDING.error, x, nx, dx)
        return
    try:
        _REGISTRY[key].derivative(t, array_at(x, nx), _input(array_at(u, nu)),
                                  array_at(p, np_), array_at(dx, nx))
    except BaseException as exc:  # noqa: BLE001 -- raised by the loop's caller
        _failed(exc, x, nx, dx)


def _advance(key: int, x: int, nx: int, u: int, nu: int, t: float, h: float, n_steps: int,
             p: int, np_: int, work: int) -> None:
    if getattr(_PENDING, "error", None) is not None:
        _failed(_PENDING.error, x, nx, 0)
        return
    try:
        _REGISTRY[key].advance(array_at(x, nx), _input(array_at(u, nu)), t, h, n_steps,
                               array_at(p, np_), _work(work, nx))
    except BaseException as exc:  # noqa: BLE001 -- raised by the loop's caller
        _failed(exc, x, nx, 0)


def _advance_derivative(key: int, x: int, nx: int, u: int, nu: int, t: float, h: float,
                        n_steps: int, p: int, np_: int, work: int, t_next: float,
                        dx: int) -> None:
    _advance(key, x, nx, u, nu, t, h, n_steps, p, np_, work)
    _derivative(key, t_next, x, nx, u, nu, p, np_, dx)


_ARGUMENTS = {
    "rfpt_python_plant_derivative": (_derivative, "ifiiiiiii"),
    "rfpt_python_plant_advance": (_advance, "iiiiiffiiii"),
    "rfpt_python_plant_advance_derivative": (_advance_derivative, "iiiiiffiiiifi"),
}
"""The symbol the compiled code calls -> (the Python function behind it, its arguments: ``i`` a
64-bit integer (a key, an address, a length, a step count), ``f`` a double (a time, a
step)); one definition for the callbacks and the compiled calls."""
SYMBOLS = tuple(_ARGUMENTS)
"""The symbol names."""
_C_TYPES = {"i": ctypes.c_int64, "f": ctypes.c_double}
_CALLBACKS = {name: ctypes.CFUNCTYPE(None, *(_C_TYPES[k] for k in kinds))(func)
              for name, (func, kinds) in _ARGUMENTS.items()}
"""The ctypes callbacks by symbol (kept alive here for the process)."""
for _name, _callback in _CALLBACKS.items():
    ll.add_symbol(_name, ctypes.cast(_callback, ctypes.c_void_p).value)


def _typed_call(symbol: str, args: tuple):  # type: ignore[no-untyped-def]
    """``(signature, codegen)`` of an intrinsic calling ``symbol`` with the arguments ``args``
    converted to the symbol's argument types (``_ARGUMENTS``)."""
    kinds = _ARGUMENTS[symbol][1]
    if len(args) != len(kinds):
        raise TypeError(f"{symbol} takes {len(kinds)} arguments, got {len(args)}")
    targets = [types.int64 if k == "i" else types.float64 for k in kinds]

    def codegen(context, builder, signature, llargs):  # type: ignore[no-untyped-def]
        fnty = ir.FunctionType(ir.VoidType(), [context.get_value_type(t) for t in targets])
        fn = cgutils.get_or_insert_function(builder.module, fnty, symbol)
        builder.call(fn, [context.cast(builder, v, ty, target) for v, ty, target
                          in zip(llargs, signature.args, targets, strict=True)])
        return context.get_dummy_value()

    return types.void(*args), codegen


@intrinsic
def _call_derivative(typingctx, key, t, x, nx, u, nu, p, np_, dx):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """``_derivative`` through its symbol (compiled code)."""
    return _typed_call(SYMBOLS[0], (key, t, x, nx, u, nu, p, np_, dx))


@intrinsic
def _call_advance(typingctx, key, x, nx, u, nu, t, h, n_steps, p, np_,  # type: ignore[no-untyped-def]  # noqa: ARG001
                  work):
    """``_advance`` through its symbol (compiled code)."""
    return _typed_call(SYMBOLS[1], (key, x, nx, u, nu, t, h, n_steps, p, np_,
                                                   work))


@intrinsic
def _call_advance_derivative(typingctx, key, x, nx, u, nu, t, h, n_steps,  # type: ignore[no-untyped-def]  # noqa: ARG001
                             p, np_, work, t_next, dx):
    """``_advance_derivative`` through its symbol (compiled code)."""
    return _typed_call(SYMBOLS[2], (key, x, nx, u, nu, t, h, n_steps, p,
                                                     np_, work, t_next, dx))


@njit(cache=True, error_model="numpy")
def python_plant_derivative(key: int, plant_p: np.ndarray, x: np.ndarray, u: np.ndarray,
                            t: float, dx: np.ndarray) -> None:
    """Derivative of the Python plant registered under ``key`` into ``dx`` (a call into
    Python through ``SYMBOLS``; the arrays by address)."""
    _call_derivative(key, t, array_address(x), x.shape[0], array_address(u), u.shape[0],
                     array_address(plant_p), plant_p.shape[0], array_address(dx))


@njit(cache=True, error_model="numpy")
def python_plant_advance(key: int, plant_p: np.ndarray, x: np.ndarray, u: np.ndarray,
                         t: float, h: float, n_steps: int, work: np.ndarray) -> None:
    """Advance the Python plant registered under ``key`` over ``n_steps * h`` [s] with ``u``
    held (a call into Python; the arrays by address)."""
    _call_advance(key, array_address(x), x.shape[0], array_address(u), u.shape[0], t, h,
                  n_steps, array_address(plant_p), plant_p.shape[0], array_address(work))


@njit(cache=True, error_model="numpy")
def python_plant_advance_derivative(key: int, plant_p: np.ndarray, x: np.ndarray,
                                    u: np.ndarray, t: float, h: float, n_steps: int,
                                    work: np.ndarray, t_next: float, dx: np.ndarray) -> None:
    """``python_plant_advance`` then ``python_plant_derivative`` at ``t_next`` (the end of the
    period, ``u`` still held) in one call into Python: the loop's cycle needs both when it
    logs or measures the acceleration, and each call costs microseconds."""
    _call_advance_derivative(key, array_address(x), x.shape[0], array_address(u), u.shape[0],
                             t, h, n_steps, array_address(plant_p), plant_p.shape[0],
                             array_address(work), t_next, array_address(dx))


if config.DISABLE_JIT:  # plain Python (NUMBA_DISABLE_JIT=1): the plant called directly
    def python_plant_derivative(key: int, plant_p: np.ndarray, x: np.ndarray,  # noqa: F811
                                u: np.ndarray, t: float, dx: np.ndarray) -> None:
        """Derivative of the Python plant registered under ``key`` into ``dx``."""
        _REGISTRY[key].derivative(t, x, _input(u), plant_p, dx)

    def python_plant_advance(key: int, plant_p: np.ndarray, x: np.ndarray,  # noqa: F811
                             u: np.ndarray, t: float, h: float, n_steps: int,
                             work: np.ndarray) -> None:
        """Advance the Python plant registered under ``key`` over ``n_steps * h`` [s]."""
        _REGISTRY[key].advance(x, _input(u), t, h, n_steps, plant_p, work[:5])

    def python_plant_advance_derivative(key: int, plant_p: np.ndarray,  # noqa: F811
                                        x: np.ndarray, u: np.ndarray, t: float, h: float,
                                        n_steps: int, work: np.ndarray, t_next: float,
                                        dx: np.ndarray) -> None:
        """``python_plant_advance`` then ``python_plant_derivative`` at ``t_next``."""
        python_plant_advance(key, plant_p, x, u, t, h, n_steps, work)
        python_plant_derivative(key, plant_p, x, u, t_next, dx)
