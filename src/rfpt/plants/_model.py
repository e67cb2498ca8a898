"""User approximate models: ``rfpt.Model.from_function(inverse, params=..., name=...)``.

The approximate inverse model Psi~ (eq. 2a/3b) is the user's function: the control input that,
by the model, realizes the acceleration ``ddq_def`` at velocity ``dq`` and position ``q``;
``p`` is the model's parameter array.  One axis: ``inverse(ddq_def, dq, q, p) -> u`` on
numbers; ``n`` joints: ``inverse(ddq_def, dq, q, p) -> u`` on vectors of ``n`` (returning a
vector) or ``inverse(ddq_def, dq, q, p, u)`` writing ``u`` (vectors in, vectors out).

When numba compiles the function, the controller calls it through one first-class function
argument of the compiled cycle (``MODEL_FUNCTION``): a small wrapper compiled per process
around the user's function, while the controller and the loop stay one compiled, disk-cached
code for every model (docs/architecture.md, "User functions").  Otherwise the compiled cycle
calls it in Python (numba object mode, ``rfpt.plants._pymodel``).  Its parameters follow the
joint blocks of the controller's packed parameters.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, types

from .._validate import ConfigError
from ._crba import forward_dynamics_into
from ._rnea import rnea_into
from ._user import check_params, compile_notice, numba_reason, warn_python_fallback
from ._user_function import function_fingerprint, positional_arity, python_function, reduce_around

MODEL_FUNCTION = types.void(types.float64[::1], types.float64[::1], types.float64[::1],
                            types.float64[::1], types.float64[::1], types.float64[::1],
                            types.int64)
"""Signature of a compiled model as the controller cycle calls it (first-class function type
of numba): ``(p, ddq, dq, q, u, work, forward)``, ``u`` written with the inputs for the
accelerations ``ddq``; ``work``: the controller's scratch for the model.  A model with
closed-form forward dynamics (a rigid-body table, ``table_model_function``) is also called
with ``forward = 1``: then the second argument holds the inputs and the accelerations they
give are written into the fifth; a user's model is only called with ``forward = 0`` (its
inverse is solved numerically, ``rfpt.controllers._models``)."""

MAX_USER_MODEL_PARAMS = 4096
"""Most parameters of a user's model (they follow the joint blocks of the packed
controller parameters)."""

FORM_SCALAR = "scalar"
"""One axis: ``inverse(ddq, dq, q, p) -> u`` on numbers."""
FORM_RETURNING = "returning"
"""``n`` joints: ``inverse(ddq, dq, q, p) -> u`` on vectors."""
FORM_IN_PLACE = "in_place"
"""``n`` joints: ``inverse(ddq, dq, q, p, u)`` writing ``u``."""


def inverse_form(func: Any, n_joints: int, path: str = "model.function") -> str:
    """The form of a user's inverse, told apart by its arity and the joint count."""
    what = "a function inverse(ddq_def, dq, q, p) -> u"
    arity = positional_arity(func, path, what)
    if arity == 4:
        return FORM_SCALAR if n_joints == 1 else FORM_RETURNING
    if arity == 5 and n_joints > 1:
        return FORM_IN_PLACE
    want = "4 arguments" if n_joints == 1 else "4 or 5 arguments"
    raise ConfigError(path, f"{what} ({want}; {getattr(python_function(func), '__name__', func)}"
                      f" takes {arity})", func)


def check_inverse_signature(func: Any, path: str = "model.function") -> None:
    """``func`` must be a function of four positional arguments ``(ddq_def, dq, q, p)``."""
    inverse_form(func, 1, path)


def _call_python(f: Any, form: str, ddq: np.ndarray, dq: np.ndarray, q: np.ndarray,
                 p: np.ndarray, u: np.ndarray) -> None:
    if form == FORM_SCALAR:
        u[0] = float(f(float(ddq[0]), float(dq[0]), float(q[0]), p))
    elif form == FORM_IN_PLACE:
        f(ddq, dq, q, p, u)
    else:
        u[:] = np.asarray(f(ddq, dq, q, p), dtype=float)


def check_inverse_output(func: Any, params: np.ndarray, path: str = "model.function",
                         n_joints: int = 1) -> None:
    """Call the inverse once at zero accelerations, velocities and positions: it must give
    ``n_joints`` finite numbers (Python)."""
    f = python_function(func)
    form = inverse_form(f, n_joints, path)
    name = getattr(f, "__name__", f)
    z = np.zeros(n_joints)
    u = np.full(n_joints, np.nan)
    try:
        if form == FORM_SCALAR:
            out = f(0.0, 0.0, 0.0, params.copy())
            if isinstance(out, bool) or not isinstance(out, int | float | np.integer
                                                       | np.floating):
                raise ConfigError(path, "a function returning one number u; it returned "
                                  f"{type(out).__name__}", name)
            u[0] = float(out)
        elif form == FORM_IN_PLACE:
            f(z.copy(), z.copy(), z.copy(), params.copy(), u)
        else:
            got = np.asarray(f(z.copy(), z.copy(), z.copy(), params.copy()), dtype=float)
            if got.shape != (n_joints,):
                raise ConfigError(path, f"a function returning {n_joints} inputs (one per "
                                  f"joint); it returned shape {got.shape}", name)
            u[:] = got
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 -- the user's function: reported in one line
        text = str(exc).strip().splitlines()
        raise ConfigError(path, f"callable at zero (raised {type(exc).__name__}: "
                          f"{text[0] if text else ''})", name) from None
    if not np.all(np.isfinite(u)):
        what = "a finite u" if n_joints == 1 else f"{n_joints} finite inputs"
        raise ConfigError(path, f"a function returning {what}; it returned "
                          f"{u.tolist() if n_joints > 1 else u[0]!r}", name)


_COMPILES: dict[tuple[str, str], bool] = {}


def numba_compiles_inverse(func: Any, params: np.ndarray, n_joints: int = 1) -> bool:
    """Whether numba compiles the inverse in its form (tried once per function and process)."""
    from numba.core.errors import NumbaError

    f = python_function(func)
    form = inverse_form(f, n_joints)
    key = (function_fingerprint(f), form)
    if key not in _COMPILES:
        compile_notice(getattr(f, "__qualname__", None) or getattr(f, "__name__", "model"))
        try:
            fj = njit(error_model="numpy")(f)
            z = np.zeros(n_joints)
            p = np.ascontiguousarray(params, dtype=float)
            if form == FORM_SCALAR:
                out = fj(0.0, 0.0, 0.0, p)
                ok = isinstance(out, float | int | np.floating | np.integer)
            elif form == FORM_IN_PLACE:
                fj(z, z.copy(), z.copy(), p, np.zeros(n_joints))
                ok = True
            else:
                out = fj(z, z.copy(), z.copy(), p)
                ok = np.asarray(out).shape == (n_joints,)
            _COMPILES[key] = bool(ok)
            _REASONS[key] = "" if ok else "it returns the wrong type or shape when compiled"
        except (NumbaError, TypeError, ValueError, NotImplementedError) as exc:
            _COMPILES[key] = False
            _REASONS[key] = numba_reason(exc)
    return _COMPILES[key]


_REASONS: dict[tuple[str, str], str] = {}
"""Why numba does not compile an inverse (``numba_compiles_inverse``'s key)."""


@functools.cache
def _wrapper(func: Any, form: str) -> Any:
    """The first-class function (``MODEL_FUNCTION``) around a compiled user inverse: made once
    per function and process (about 0.2 s), not cached on disk."""
    from numba import cfunc

    user = njit(error_model="numpy", inline="always")(func)
    if form == FORM_SCALAR:
        def model(p, ddq, dq, q, u, work, forward):  # pragma: no cover -- compiled
            u[0] = user(ddq[0], dq[0], q[0], p)
    elif form == FORM_IN_PLACE:
        def model(p, ddq, dq, q, u, work, forward):  # pragma: no cover -- compiled
            user(ddq, dq, q, p, u)
    else:
        def model(p, ddq, dq, q, u, work, forward):  # pragma: no cover -- compiled
            out = user(ddq, dq, q, p)
            for j in range(u.shape[0]):
                u[j] = out[j]
    return cfunc(MODEL_FUNCTION, error_model="numpy")(model)


@functools.cache
def no_model() -> Any:
    """The model argument of a cycle whose model is not a user's compiled one (never
    called; writes NaN)."""
    from numba import cfunc

    def model(p, ddq, dq, q, u, work, forward):  # pragma: no cover -- compiled
        for j in range(u.shape[0]):
            u[j] = np.nan
    return cfunc(MODEL_FUNCTION, cache=True, error_model="numpy")(model)


def _table_model(p, a, dq, q, b, work, forward):  # type: ignore[no-untyped-def]  # pragma: no cover
    if forward:
        forward_dynamics_into(p, q, dq, a, b, work)  # b = the accelerations under inputs a
    else:
        rnea_into(p, q, dq, a, b, work)  # b = the inputs for the accelerations a


def is_table_model(model: object) -> bool:
    """A rigid-body table model (``RigidBodyTable`` or ``RigidBodyModel``): ``MODEL_TABLE``,
    compiled RNEA in the cycle."""
    from ..plants._rigid_body_model import RigidBodyModel
    from ..plants._rigid_body_table import RigidBodyTable

    return isinstance(model, RigidBodyTable | RigidBodyModel)


@functools.cache
def table_model_function() -> Any:
    """The model argument of a cycle whose model is a rigid-body table: its compiled RNEA
    (``forward = 0``) and forward dynamics (CRBA and Cholesky, ``forward = 1``) on the table
    packed in the controller's parameters, compiled once and cached on disk.  Through this
    argument, not linked into the loop, the table's code is compiled in the processes that
    use a table model only (docs/benchmarks.md, "Cold compile")."""
    from numba import cfunc

    return cfunc(MODEL_FUNCTION, cache=True, error_model="numpy", _nrt=False)(_table_model)


class _Inverse:
    """The user's inverse; pickles by reference to its module (like the user plants)."""

    def __init__(self, func: Any, n_params: int, form: str = FORM_SCALAR) -> None:
        self.func = python_function(func)
        self.n_params = int(n_params)
        self.form = form

    def __reduce__(self) -> Any:
        return reduce_around(self, self.func, (self.n_params, self.form))

    def __call__(self, ddq: float, dq: float, q: float, p: np.ndarray) -> float:
        return float(self.func(ddq, dq, q, p))

    def vector_call(self, p: np.ndarray, ddq: np.ndarray, dq: np.ndarray, q: np.ndarray,
                    u: np.ndarray) -> None:
        """The model in the controller's convention ``(p, ddq, dq, q, u)`` (Python)."""
        _call_python(self.func, self.form, ddq, dq, q, p, u)


class CompiledInverse(_Inverse):
    """An inverse numba compiles: the controller calls it through ``function``."""

    def key(self) -> str:
        """Identifies the function (same function, same parameter count: same model)."""
        return f"model-{self.n_params}-{self.form}-{function_fingerprint(self.func)}"

    def function(self) -> Any:
        """The first-class function the compiled cycle calls (``MODEL_FUNCTION``)."""
        return _wrapper(self.func, self.form)


class PythonInverse(_Inverse):
    """An inverse called in Python from the compiled cycle (numba object mode)."""

    def key(self) -> str:
        """Identifies the function (runs of the same function share a batch)."""
        return f"pymodel-{self.n_params}-{self.form}-{function_fingerprint(self.func)}"


@dataclass(frozen=True, eq=False)
class Model:
    """An approximate inverse model Psi~ (eq. 2a/3b) written by the user.

    Use as ``RFPTConfig(model=Model.from_function(...))`` (also ``CTCConfig``,
    ``SMCConfig`` for one axis); the config's ``model_params`` are then not used.

    Attributes
    ----------
    name : str
    compiled : bool
        Whether numba compiles the function (else the cycle calls it in Python).
    params : numpy.ndarray
        The parameter array ``p`` handed to the function.
    impl : CompiledInverse or PythonInverse
    param_names : tuple of str
        Names of the entries of ``params`` (empty for a plain list).
    n_joints : int
        Joints the model maps (1: numbers in and out).
    """

    name: str
    compiled: bool
    params: np.ndarray
    impl: Any
    param_names: tuple[str, ...] = field(default=())
    n_joints: int = 1

    @classmethod
    def from_function(cls, inverse: Any, params: Any = None, name: str | None = None,
                      compiled: bool | None = None, path: str = "model",
                      n_joints: int = 1) -> Model:
        """A model from the user's inverse (module docstring).

        Parameters
        ----------
        inverse : callable
            The control input that realizes acceleration ``ddq_def`` at ``(dq, q)`` by the
            model; ``p`` the parameter array.  One axis: numbers; ``n_joints > 1``: vectors,
            returning ``u`` or writing it into a fifth argument.
        params : sequence of float or dict, optional
            The parameters (a table keeps its order).
        name : str, optional
            Defaults to the function's name.
        compiled : bool, optional
            ``None``: compiled when numba compiles the function, Python otherwise; ``False``:
            always Python; ``True``: compiled, a ``ValueError`` if numba cannot.
        path : str
            Dotted name of the field in error messages.
        n_joints : int
            Joints of the model (1..64).

        Raises
        ------
        ValueError
            A one-line error naming ``path``: wrong signature, too many parameters, a call
            that raises or returns a wrong shape or a non-finite value.
        """
        from .._validate import integer

        n = integer(f"{path}.n_joints", n_joints, ge=1, le=64)
        form = inverse_form(inverse, n, f"{path}.function")
        p, names = check_params(params, f"{path}.params")
        if p.shape[0] > MAX_USER_MODEL_PARAMS:
            raise ConfigError(f"{path}.params", f"at most {MAX_USER_MODEL_PARAMS} parameters",
                              p.shape[0])
        check_inverse_output(inverse, p, f"{path}.function", n)
        f = python_function(inverse)
        if compiled is None:
            compiled = numba_compiles_inverse(f, p, n)
            if not compiled:
                warn_python_fallback(f"{path}.function", getattr(f, "__name__", "model"),
                                     _REASONS.get((function_fingerprint(f),
                                                   inverse_form(f, n)), ""))
        elif compiled and not numba_compiles_inverse(f, p, n):
            raise ConfigError(f"{path}.function", "a function numba compiles (compiled=True)",
                              getattr(f, "__name__", f))
        impl = (CompiledInverse if compiled else PythonInverse)(f, p.shape[0], form)
        return cls(name or getattr(f, "__name__", "model"), bool(compiled), p, impl, names, n)

    def with_params(self, params: Any) -> Model:
        """The same function with other parameters (same count)."""
        p, names = check_params(params, "model.params")
        if p.shape[0] != self.params.shape[0]:
            raise ConfigError("model.params", f"{self.params.shape[0]} parameters", p.tolist())
        return Model(self.name, self.compiled, p, self.impl, names or self.param_names,
                     self.n_joints)

    def identity(self) -> str:
        """What makes two models the same function (their code and form)."""
        return self.impl.key()

    def __repr__(self) -> str:
        return f"Model({self.name!r}, params={self.params.tolist()})"


def is_user_model(model: object) -> bool:
    """True for a ``Model`` (not one of the built-in model names)."""
    return isinstance(model, Model)


def model_function(model: object) -> Any:
    """The first-class model argument of the compiled cycle for a configured model."""

    if isinstance(model, Model) and model.compiled:
        return model.impl.function()
    if is_table_model(model):
        return table_model_function()
    return no_model()


__all__ = ["MODEL_FUNCTION", "Model", "is_user_model", "model_function", "no_model",
           "table_model_function"]
