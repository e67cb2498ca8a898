"""User plants: a right-hand side the user writes (compiled or Python) and self-advancing
"stepper" plants (an FMU, a simulator object).

Three implementations, each the ``impl`` of a ``rfpt.Plant`` of its kind:

* ``CompiledRhs`` (``PLANT_COMPILED``): ``rhs(t, x, u, p) -> dx`` (returning) or
  ``rhs(t, x, u, p, dx)`` (in place), compiled with numba into two small first-class functions
  the one loop calls (``rfpt.plants._loop_plants.plant_functions``), integrated with the
  loop's classical RK4; ``u`` is a number for one joint, a vector for ``n``;
* ``PythonRhs`` (``PLANT_PYTHON``): the same two forms for a function numba cannot
  compile (or ``compiled=False``); the controller step stays compiled, the plant is called in
  Python (a C callback, ``rfpt.plants._pyplant``), with the same RK4 arithmetic;
* ``StepperPlant`` (``PLANT_STEPPER``): an object that advances itself over each control
  period with the input held (``reset``, ``advance``, optionally ``acceleration``), e.g. an FMU
  (``rfpt.plants._fmu``) or a MuJoCo model.

The state vector starts with position and velocity; any number of further entries follow.
"""

from __future__ import annotations

import math
import sys
import warnings
from typing import Any, Protocol

import numpy as np

from .._validate import ConfigError
from ._rk4 import rk4
from ._user_function import function_fingerprint, positional_arity, python_function, reduce_around

_RK4_IN_PYTHON = getattr(rk4, "py_func", rk4)
"""``rk4`` as Python (the function itself when numba is disabled)."""

PLANT_COMPILED = 10
"""Kind code of a user plant whose right-hand side runs compiled in the closed loop."""
PLANT_PYTHON = 11
"""Kind code of a user plant whose right-hand side runs in Python."""
PLANT_STEPPER = 12
"""Kind code of a plant that advances itself over each control period (FMU, simulator)."""
USER_KINDS = (PLANT_COMPILED, PLANT_PYTHON, PLANT_STEPPER)

FORM_RETURNING = "returning"
"""``rhs(t, x, u, p) -> dx`` (SciPy's convention)."""
FORM_IN_PLACE = "in_place"
"""``rhs(t, x, u, p, dx)`` writing ``dx`` (numbalsoda's, DifferentialEquations.jl's)."""


class UserCodeError(ValueError):
    """The user's code (a plant's right-hand side or stepper, a model) raised during a run:
    one line naming the field that named it, the function, the exception, the time and the
    state (``.path``, ``.function``, ``.t``, ``.x``; the exception is chained)."""

    def __init__(self, path: str, function: str, exc: BaseException | str,
                 t: float | None = None, x: Any = None, *, verb: str = "raised") -> None:
        self.path, self.function, self.t = path, function, t
        self.x = None if x is None else np.array(x, dtype=float)
        if isinstance(exc, BaseException):
            text = str(exc).strip().splitlines()
            what = f"{type(exc).__name__}" + (f": {text[0]}" if text else "")
        else:
            what = exc
        where = "" if t is None else f", at t = {t:.9g} s, x = [" + ", ".join(
            f"{v:.6g}" for v in self.x.tolist()) + "]"
        super().__init__(f"{path}: {function} {verb} {what}{where}")


def _name_of(obj: Any) -> str:
    return getattr(python_function(obj), "__qualname__", None) or type(obj).__name__


def rhs_form(func: Any, path: str = "plant.function") -> str:
    """Which of the two right-hand-side forms ``func`` has, told apart by its signature.

    Raises
    ------
    ConfigError
        If ``func`` is not callable or takes neither 4 nor 5 positional arguments.
    """
    what = "a function rhs(t, x, u, p) or rhs(t, x, u, p, dx)"
    arity = positional_arity(func, path, what)
    if arity == 4:
        return FORM_RETURNING
    if arity == 5:
        return FORM_IN_PLACE
    raise ConfigError(path, f"{what} (4 or 5 arguments; "
                      f"{getattr(python_function(func), '__name__', func)} takes {arity})", func)


def call_rhs(func: Any, form: str, t: float, x: np.ndarray, u: float, p: np.ndarray,
             dx: np.ndarray) -> None:
    """Evaluate a right-hand side of either form into ``dx`` (Python)."""
    if form == FORM_IN_PLACE:
        func(t, x, u, p, dx)
    else:
        dx[:] = func(t, x, u, p)


def check_rhs(func: Any, form: str, x0: np.ndarray, params: np.ndarray,
              path: str = "plant.function", u: Any = 0.0) -> None:
    """Call the right-hand side once at ``x0`` with ``u = 0``: it must give ``len(x0)`` finite
    derivatives.

    Raises
    ------
    ConfigError
        Naming ``path`` and what came back (wrong shape, non-finite values, an exception).
    """
    n = x0.shape[0]
    dx = np.full(n, np.nan)  # an in-place rhs that leaves entries unset shows as NaN
    f = python_function(func)
    try:
        if form == FORM_IN_PLACE:
            out = f(0.0, x0.copy(), _copy(u), params.copy(), dx)
            got = dx
        else:
            out = f(0.0, x0.copy(), _copy(u), params.copy())
            got = np.asarray(out, dtype=float)
    except Exception as exc:  # noqa: BLE001 -- the user's function: reported in one line
        text = str(exc).strip().splitlines()
        raise ConfigError(path, f"callable at x0 (raised {type(exc).__name__}: "
                          f"{text[0] if text else ''})", getattr(f, "__name__", f)) from None
    if got.shape != (n,):
        raise ConfigError(f"{path}", f"a function returning {n} derivatives (len(x0)); it "
                          f"returned shape {got.shape}", getattr(f, "__name__", f))
    if form == FORM_IN_PLACE and np.any(np.isnan(got)):
        unset = [i for i in range(n) if math.isnan(got[i])]
        raise ConfigError(f"{path}", f"a function writing all {n} derivatives (len(x0)) "
                          f"into dx; dx{unset} stayed unset or NaN", getattr(f, "__name__", f))
    if not np.all(np.isfinite(got)):
        raise ConfigError(f"{path}", "a function returning finite derivatives at x0; it "
                          f"returned {got.tolist()}", getattr(f, "__name__", f))


_COMPILES: dict[str, str] = {}
"""Per function and form: ``""`` (numba compiles it) or why numba does not."""

FIRST_USE_SECONDS = 10
"""About how long a user function's first use in a process compiles (numba: the trial
compile, then the loop's RK4 with the function inlined), measured on a 2-core AMD EPYC (say so
in ``compile_notice``)."""


class PythonFallbackWarning(UserWarning):
    """A user function numba cannot compile runs in Python (about 100x slower per step)."""


def compile_notice(what: str) -> None:
    """``rfpt: compiling a loop for `what` (first use, ~N s)`` on standard error, unless
    rfpt is quiet (the CLI's ``--quiet``, ``rfpt._progress.set_quiet``)."""
    from .. import _progress

    if not _progress.is_quiet():
        print(f"rfpt: compiling a loop for `{what}` (first use in this process, "
              f"~{FIRST_USE_SECONDS} s)", file=sys.stderr, flush=True)


def warn_python_fallback(path: str, what: str, reason: str) -> None:
    """Warn once per function (``PythonFallbackWarning``) that ``what`` runs in Python
    because numba cannot compile it, with numba's ``reason``."""
    if (path, what, reason) in _WARNED:
        return
    _WARNED.add((path, what, reason))
    warnings.warn(f"{path}: numba cannot compile `{what}` ({reason}); it runs in Python, "
                  "about 100x slower per step (compiled=False silences this)",
                  PythonFallbackWarning, stacklevel=3)


_WARNED: set[tuple[str, str, str]] = set()


def numba_reason(exc: BaseException) -> str:
    """The first informative line of a numba (or other) compile error."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    skip = ("Failed in nopython mode pipeline", "During:", "File ", "^", "<source")
    useful = [ln for ln in lines if not ln.startswith(skip)] or lines or [""]
    text = useful[0][:160]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _copy(u: Any) -> Any:
    return u.copy() if isinstance(u, np.ndarray) else u


def numba_compile_error(func: Any, form: str, x0: np.ndarray, params: np.ndarray,
                        u: Any = 0.0) -> str:
    """Why numba does not compile ``func`` for the loop's argument types (``""``: it does;
    tried once per function and process, announced by ``compile_notice``; numba's typing and
    lowering errors mean no)."""
    from numba import njit
    from numba.core.errors import NumbaError

    f = python_function(func)
    key = f"{form}-{np.ndim(u)}-{function_fingerprint(f)}"
    if key not in _COMPILES:
        compile_notice(getattr(f, "__qualname__", None) or getattr(f, "__name__", "rhs"))
        try:
            jf = njit(error_model="numpy")(f)
            x = np.ascontiguousarray(x0, dtype=float)
            p = np.ascontiguousarray(params, dtype=float)
            if form == FORM_IN_PLACE:
                jf(0.0, x.copy(), _copy(u), p, np.zeros(x.shape[0]))
            else:
                np.asarray(jf(0.0, x.copy(), _copy(u), p), dtype=float)
            _COMPILES[key] = ""
        except (NumbaError, TypeError, ValueError, NotImplementedError) as exc:
            _COMPILES[key] = numba_reason(exc)
    return _COMPILES[key]


def numba_compiles(func: Any, form: str, x0: np.ndarray, params: np.ndarray,
                   u: Any = 0.0) -> bool:
    """Whether numba compiles ``func`` for the loop's argument types
    (``numba_compile_error``)."""
    return not numba_compile_error(func, form, x0, params, u)


def plant_identity(impl: Any) -> str:
    """What makes two user plants share one compiled call (their implementation's key)."""
    key = getattr(impl, "key", None)
    return key() if callable(key) else f"{type(impl).__name__}-{id(impl)}"


class _RhsPlant:
    """Common part of the two right-hand-side plants: pickles by reference to the user's
    module (by name, else by file), so a worker process finds the same function."""

    def __init__(self, func: Any, form: str, n_state: int) -> None:
        self.func = python_function(func)
        self.form = form
        self.n_state = int(n_state)

    def __reduce__(self) -> Any:
        return reduce_around(self, self.func, (self.form, self.n_state))

    def start(self, x: np.ndarray, p: np.ndarray) -> None:
        """Nothing to prepare before a run."""

    def derivative(self, t: float, x: np.ndarray, u: float, p: np.ndarray,
                   dx: np.ndarray) -> None:
        """Write the derivative at ``(t, x, u)`` into ``dx`` (Python); an exception of the
        user's function becomes a ``UserCodeError`` naming it, ``t`` and ``x``."""
        try:
            call_rhs(self.func, self.form, t, x, u, p, dx)
        except Exception as exc:  # noqa: BLE001 -- the user's function: one line
            raise UserCodeError("plant.function", _name_of(self.func), exc, t, x) from exc

    def derivative_checked(self, t: float, x: np.ndarray, u: float, p: np.ndarray,
                           dx: np.ndarray) -> None:
        """``derivative``, and a ``UserCodeError`` (the function, ``t``, ``x``) when it
        returns a non-finite derivative at a finite state (NaN or inf from a finite state is
        the function's doing; from a state that already overflowed it is not)."""
        _RhsPlant.derivative(self, t, x, u, p, dx)
        if not np.all(np.isfinite(dx)) and np.all(np.isfinite(x)):
            raise UserCodeError("plant.function", _name_of(self.func),
                                "a non-finite derivative dx = [" + ", ".join(
                                    f"{v:.6g}" for v in np.asarray(dx, float).tolist()) + "]",
                                t, x, verb="returned")


class CompiledRhs(_RhsPlant):
    """A right-hand side compiled with numba into its own copy of the closed loop."""

    def key(self) -> str:
        """Identifies the compiled copy of the loop (same function and form: same copy)."""
        return f"{self.form}-{self.n_state}-{function_fingerprint(self.func)}"


def _python_stage(data: tuple[Any, Any, np.ndarray], x: np.ndarray, t: float,
                  dx: np.ndarray) -> None:
    """``rk4``'s derivative of a right-hand side called in Python, ``data = (rhs, u, p)``."""
    rhs, u, p = data
    rhs(t, x, u, p, dx)


def rk4_advance(rhs: Any, x: np.ndarray, u: float, t: float, h: float, n_steps: int,
                p: np.ndarray, work: np.ndarray) -> None:
    """``n_steps`` classical Runge-Kutta steps of ``h`` [s] from ``t`` with ``u`` held, in
    place: the compiled loop's RK4 (``rfpt.plants._rk4``) run in Python, on the rows of
    ``work`` (5 x len(x)).  ``rhs(t, x, u, p, dx)``."""
    _RK4_IN_PYTHON(_python_stage, (rhs, u, p), x, t, h, n_steps, work[0], work[1], work[2],
                   work[3], work[4])


class PythonRhs(_RhsPlant):
    """A right-hand side called in Python from the compiled loop (``rfpt.plants._pyplant``)."""

    def key(self) -> str:
        """Identifies the function (runs of the same function share a batch)."""
        return f"py-{self.form}-{self.n_state}-{function_fingerprint(self.func)}"

    def advance(self, x: np.ndarray, u: float, t: float, h: float, n_steps: int,
                p: np.ndarray, work: np.ndarray) -> None:
        """RK4 over ``n_steps`` steps of ``h`` [s], ``x`` in place (``rk4_advance``)."""
        rk4_advance(self.derivative, x, u, t, h, n_steps, p, work)


class CheckedRhs(PythonRhs):
    """A right-hand side called in Python that refuses a non-finite derivative at a finite
    state (``derivative_checked``): the run that locates where a loop's state turned
    non-finite (``rfpt.simulate``, the batch engine)."""

    def key(self) -> str:
        """Identifies the function (as ``PythonRhs``, checked)."""
        return "checked-" + super().key()

    def derivative(self, t: float, x: np.ndarray, u: float, p: np.ndarray,
                   dx: np.ndarray) -> None:
        """``derivative_checked``."""
        self.derivative_checked(t, x, u, p, dx)


class Stepper(Protocol):
    """What a self-advancing plant provides (an FMU, a MuJoCo model, a simulator object).

    ``reset(x0, p)`` puts it at the start of a run (initial state ``x0``, parameters ``p``;
    it may return the state it actually starts from, e.g. an FMU's outputs);
    ``advance(t, length, u)`` integrates it over ``[t, t + length]`` [s] with the input ``u``
    held and returns the new state (position, velocity, then anything).  An optional
    ``acceleration()`` returns the current acceleration; without it the loop uses the change
    of velocity over the last period divided by its length.
    """

    def reset(self, x0: np.ndarray, p: np.ndarray) -> None: ...

    def advance(self, t: float, length: float, u: float) -> Any: ...


class StepperPlant:
    """Adapts a ``Stepper`` to the loop's plant hook (called through ``rfpt.plants._pyplant``)."""

    def __init__(self, stepper: Any, n_state: int) -> None:
        for name in ("reset", "advance"):
            if not callable(getattr(stepper, name, None)):
                raise ConfigError("plant.stepper", f"an object with a {name}() method",
                                  type(stepper).__name__)
        self.stepper = stepper
        self.n_state = int(n_state)
        self._acc = 0.0

    def key(self) -> str:
        """Identifies the stepper (runs of the same stepper share a batch)."""
        key = getattr(self.stepper, "key", None)
        return key() if callable(key) else f"stepper-{id(self.stepper)}"

    def start(self, x: np.ndarray, p: np.ndarray) -> None:
        """Reset the stepper to the initial state ``x`` with parameters ``p``; a stepper
        whose ``reset`` returns a state (e.g. an FMU's outputs) overwrites ``x`` with it."""
        self._acc = 0.0
        try:
            got = self.stepper.reset(np.array(x, dtype=float), np.array(p, dtype=float))
        except Exception as exc:  # noqa: BLE001 -- the user's simulator: one line
            raise UserCodeError("plant.stepper", f"{_name_of(self.stepper)}.reset", exc,
                                0.0, x) from exc
        if got is not None:
            got = np.asarray(got, dtype=float)
            if got.shape != x.shape:
                raise ConfigError("plant.stepper.reset", f"returning {x.shape[0]} state "
                                  "entries (or None)", got.shape)
            x[:] = got

    def derivative(self, t: float, x: np.ndarray, u: float, p: np.ndarray,
                   dx: np.ndarray) -> None:
        """``dx[0] = x[1]``, ``dx[1]`` the acceleration; further entries NaN (not known)."""
        acc = getattr(self.stepper, "acceleration", None)
        a = float(acc()) if callable(acc) else math.nan
        dx[:] = np.nan
        dx[0] = x[1]
        dx[1] = a if math.isfinite(a) else self._acc

    def advance(self, x: np.ndarray, u: float, t: float, h: float, n_steps: int,
                p: np.ndarray, work: np.ndarray) -> None:
        """One call of the stepper over ``n_steps * h`` [s]; its state into ``x``."""
        length = h * n_steps
        u_in = u if isinstance(u, np.ndarray) else float(u)
        try:
            new = np.asarray(self.stepper.advance(float(t), float(length), u_in), dtype=float)
        except Exception as exc:  # noqa: BLE001 -- the user's simulator: one line
            raise UserCodeError("plant.stepper", f"{_name_of(self.stepper)}.advance", exc,
                                t, x) from exc
        if new.shape != x.shape:
            raise ConfigError("plant.stepper.advance", f"returning {x.shape[0]} state entries",
                              new.shape)
        self._acc = (new[1] - x[1]) / length if length > 0 else self._acc
        x[:] = new


def check_x0(x0: Any, path: str = "plant.x0", n: int | None = None) -> np.ndarray:
    """A plant's initial state: finite, at least position and velocity (``n`` if given)."""
    try:
        arr = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, "a list of finite numbers [q, dq, ...]", x0) from None
    if arr.ndim != 1 or arr.shape[0] < 2 or (n is not None and arr.shape[0] != n) \
            or not np.all(np.isfinite(arr)):
        need = f"{n} finite numbers" if n is not None else \
            "a list of at least 2 finite numbers [q, dq, ...]"
        raise ConfigError(path, need, x0)
    return arr


def check_params(params: Any, path: str = "plant.params") -> tuple[np.ndarray, tuple[str, ...]]:
    """A parameter array (a sequence of numbers, or a mapping name -> number, whose order
    is kept) and the parameter names (empty for a plain sequence)."""
    if params is None:
        return np.zeros(0), ()
    if isinstance(params, dict):
        names = tuple(str(k) for k in params)
        vals = []
        for k, v in params.items():
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                    or not math.isfinite(float(v)):
                raise ConfigError(f"{path}.{k}", "a finite number", v)
            vals.append(float(v))
        return np.array(vals, dtype=float), names
    try:
        arr = np.asarray(params, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, "a list of finite numbers or a table", params) from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError(path, "a list of finite numbers or a table", params)
    return arr, ()
