"""User approximate models: ``rfpt.Model.from_function(inverse, params=..., name=...)``.

The approximate inverse model Psi~ (eq. 2a/3b) is the user's function
``inverse(ddq_def, dq, q, p) -> u``: the control input that, by the model, realizes the
acceleration ``ddq_def`` at velocity ``dq`` and position ``q``; ``p`` is the model's parameter
array.  The function is compiled with numba into its own copy of the controller step (the
model hook of :mod:`rfpt.controllers._rfpt`, see :mod:`rfpt.sim._specialize`) when numba
compiles it, else it is called in Python (numba object mode) from the compiled step.  Its
parameters live in the controller's packed parameter block (``MAX_MODEL_PARAMS`` entries).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import ConfigError
from ._user import _rebuild_function, check_params, function_fingerprint, python_function

MODEL_USER_COMPILED = 10
"""Approximate model kind: the user's inverse compiled into a specialized controller step."""
MODEL_USER_PYTHON = 11
"""Approximate model kind: the user's inverse called in Python (numba object mode)."""

MAX_USER_MODEL_PARAMS = 5
"""Entries of the packed parameter block a model's parameters occupy (``MAX_MODEL_PARAMS``
of :mod:`rfpt.controllers._rfpt`)."""


def check_inverse_signature(func: Any, path: str = "model.function") -> None:
    """``func`` must be a function of four positional arguments ``(ddq_def, dq, q, p)``."""
    f = python_function(func)
    if not callable(f):
        raise ConfigError(path, "a function inverse(ddq_def, dq, q, p) -> u", func)
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        raise ConfigError(path, "a function with an inspectable signature", func) from None
    params = [p for p in sig.parameters.values()
              if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(params) != 4:
        raise ConfigError(path, "a function inverse(ddq_def, dq, q, p) -> u (4 arguments; "
                          f"{getattr(f, '__name__', f)} takes {len(params)})", func)


def check_inverse_output(func: Any, params: np.ndarray, path: str = "model.function") -> None:
    """Call ``inverse(0, 0, 0, p)`` once: it must return one finite number (Python)."""
    f = python_function(func)
    name = getattr(f, "__name__", f)
    try:
        out = f(0.0, 0.0, 0.0, params.copy())
    except Exception as exc:  # noqa: BLE001 -- the user's function: reported in one line
        text = str(exc).strip().splitlines()
        raise ConfigError(path, f"callable at (0, 0, 0, p) (raised {type(exc).__name__}: "
                          f"{text[0] if text else ''})", name) from None
    if isinstance(out, bool) or not isinstance(out, int | float | np.integer | np.floating):
        raise ConfigError(path, "a function returning one number u; it returned "
                          f"{type(out).__name__}", name)
    if not math.isfinite(float(out)):
        raise ConfigError(path, f"a function returning a finite u; it returned {out!r}", name)


_COMPILES: dict[str, bool] = {}


def numba_compiles_inverse(func: Any, params: np.ndarray) -> bool:
    """Whether numba compiles ``inverse(float, float, float, array) -> float`` (tried once per
    function and process)."""
    from numba import njit
    from numba.core.errors import NumbaError

    f = python_function(func)
    key = function_fingerprint(f)
    if key not in _COMPILES:
        try:
            out = njit(error_model="numpy")(f)(0.0, 0.0, 0.0, np.ascontiguousarray(params))
            _COMPILES[key] = isinstance(out, float | int | np.floating | np.integer)
        except (NumbaError, TypeError, ValueError, NotImplementedError):
            _COMPILES[key] = False
    return _COMPILES[key]


def _rebuild_inverse(cls: type, module: str, qualname: str, file: str | None,
                     n_params: int) -> Any:
    return cls(_rebuild_function(module, qualname, file), n_params)


class _Inverse:
    """The user's inverse; pickles by reference to its module (like the user plants)."""

    def __init__(self, func: Any, n_params: int) -> None:
        self.func = python_function(func)
        self.n_params = int(n_params)

    def __reduce__(self) -> Any:
        f = self.func
        module = getattr(f, "__module__", None)
        qualname = getattr(f, "__qualname__", "")
        if module and module != "__main__" and "<locals>" not in qualname \
                and "<lambda>" not in qualname:
            try:
                file = inspect.getsourcefile(f)
            except TypeError:
                file = None
            return (_rebuild_inverse, (type(self), module, qualname, file, self.n_params))
        return (type(self), (f, self.n_params))

    def __call__(self, ddq: float, dq: float, q: float, p: np.ndarray) -> float:
        return float(self.func(ddq, dq, q, p))


class CompiledInverse(_Inverse):
    """An inverse compiled with numba into a specialized copy of the controller step."""

    def key(self) -> str:
        """Identifies the compiled copy (same function, same parameter count: same copy)."""
        return f"model-{self.n_params}-{function_fingerprint(self.func)}"


class PythonInverse(_Inverse):
    """An inverse called in Python from the compiled step (numba object mode)."""

    def key(self) -> str:
        """Identifies the function (runs of the same function share a batch)."""
        return f"pymodel-{self.n_params}-{function_fingerprint(self.func)}"


@dataclass(frozen=True, eq=False)
class Model:
    """An approximate inverse model Psi~ (eq. 2a/3b) written by the user.

    Use as ``RFPTConfig(model=Model.from_function(...))`` (also :class:`CTCConfig`,
    :class:`SMCConfig`); the config's ``model_params`` are then not used.

    Attributes
    ----------
    name : str
    kind : int
        ``MODEL_USER_COMPILED`` or ``MODEL_USER_PYTHON``.
    params : numpy.ndarray
        The parameter array ``p`` handed to the function (at most ``MAX_USER_MODEL_PARAMS``).
    param_names : tuple of str
        Names of the entries of ``params`` (empty for a plain list).
    impl : CompiledInverse or PythonInverse
    """

    name: str
    kind: int
    params: np.ndarray
    impl: Any
    param_names: tuple[str, ...] = field(default=())

    @classmethod
    def from_function(cls, inverse: Any, params: Any = None, name: str | None = None,
                      compiled: bool | None = None, path: str = "model") -> Model:
        """A model from ``inverse(ddq_def, dq, q, p) -> u``.

        Parameters
        ----------
        inverse : callable
            The control input that realizes acceleration ``ddq_def`` at ``(dq, q)`` by the
            model; ``p`` the parameter array.
        params : sequence of float or dict, optional
            The parameters (a table keeps its order); at most ``MAX_USER_MODEL_PARAMS``.
        name : str, optional
            Defaults to the function's name.
        compiled : bool, optional
            ``None``: compiled when numba compiles the function, Python otherwise; ``False``:
            always Python; ``True``: compiled, a :class:`ValueError` if numba cannot.
        path : str
            Dotted name of the field in error messages.

        Raises
        ------
        ValueError
            A one-line error naming ``path``: wrong signature, too many parameters, a call
            that raises or returns a non-number or a non-finite value.
        """
        check_inverse_signature(inverse, f"{path}.function")
        p, names = check_params(params, f"{path}.params")
        if p.shape[0] > MAX_USER_MODEL_PARAMS:
            raise ConfigError(f"{path}.params", f"at most {MAX_USER_MODEL_PARAMS} parameters "
                              "(the model block of the packed controller parameters; "
                              f"MAX_MODEL_PARAMS), got {p.shape[0]}", p.tolist())
        check_inverse_output(inverse, p, f"{path}.function")
        f = python_function(inverse)
        if compiled is None:
            compiled = numba_compiles_inverse(f, p)
        elif compiled and not numba_compiles_inverse(f, p):
            raise ConfigError(f"{path}.function", "a function numba compiles (compiled=True)",
                              getattr(f, "__name__", f))
        impl = CompiledInverse(f, p.shape[0]) if compiled else PythonInverse(f, p.shape[0])
        kind = MODEL_USER_COMPILED if compiled else MODEL_USER_PYTHON
        return cls(name or getattr(f, "__name__", "model"), kind, p, impl, names)

    def with_params(self, params: Any) -> Model:
        """The same function with other parameters (same count)."""
        p, names = check_params(params, "model.params")
        if p.shape[0] != self.params.shape[0]:
            raise ConfigError("model.params", f"{self.params.shape[0]} parameters", p.tolist())
        return Model(self.name, self.kind, p, self.impl, names or self.param_names)

    def identity(self) -> str:
        """What makes two models share one compiled step (their function)."""
        return self.impl.key()

    def __repr__(self) -> str:
        return f"Model({self.name!r}, params={self.params.tolist()})"


def is_user_model(model: object) -> bool:
    """True for a :class:`Model` (not one of the built-in model names)."""
    return isinstance(model, Model)


def pack_model(p: np.ndarray, kind_at: int, params_at: int, model: Any, model_params: dict,
               builtin_kinds: dict, builtin_names: dict) -> None:
    """Write a model's kind to ``p[kind_at]`` and its parameters from ``p[params_at]``."""
    if isinstance(model, Model):
        p[kind_at] = model.kind
        p[params_at:params_at + model.params.shape[0]] = model.params
        return
    p[kind_at] = builtin_kinds[model]
    for i, name in enumerate(builtin_names[model]):
        p[params_at + i] = model_params[name]
