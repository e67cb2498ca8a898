"""A user's function as rfpt handles it, for plants (``rfpt.plants._user``) and models
(``rfpt.plants._model``) alike: the Python function behind a jitted one, how many positional
arguments it takes, a fingerprint of what its compiled copy depends on, and pickling by
reference to its module (a worker process imports the same function)."""

from __future__ import annotations

import hashlib
import inspect
from typing import Any

from .._validate import ConfigError

__all__ = ["function_fingerprint", "positional_arity", "python_function", "reduce_around"]


def python_function(func: Any) -> Any:
    """The plain Python function behind ``func`` (a numba dispatcher's ``py_func``)."""
    return getattr(func, "py_func", func)


def positional_arity(func: Any, path: str, what: str) -> int:
    """How many positional arguments a user's function (``python_function``) takes.

    Raises
    ------
    ConfigError
        Naming ``path``: not callable (``what`` it must be), or no inspectable signature.
    """
    f = python_function(func)
    if not callable(f):
        raise ConfigError(path, what, func)
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        raise ConfigError(path, "a function with an inspectable signature", func) from None
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
               for p in sig.parameters.values())


def function_fingerprint(func: Any) -> str:
    """A hash of what a compiled copy of ``func`` depends on: its name, its code and the
    source file it lives in (so an edit of the user's module makes a new copy)."""
    f = python_function(func)
    h = hashlib.sha1()
    h.update(f"{getattr(f, '__module__', '')}:{getattr(f, '__qualname__', '')}".encode())
    code = getattr(f, "__code__", None)
    if code is not None:
        h.update(code.co_code)
        h.update(repr(code.co_consts).encode())
        h.update(repr(code.co_names).encode())
    try:
        src = inspect.getsourcefile(f)
        if src:
            with open(src, "rb") as fh:
                h.update(fh.read())
    except (OSError, TypeError):
        pass
    return h.hexdigest()[:16]


def _rebuild_function(module: str, qualname: str, file: str | None) -> Any:
    """Find a user function again in another process: by module name, else by file."""
    import importlib
    import importlib.util
    import sys

    mod = sys.modules.get(module)
    if mod is None:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            if not file:
                raise
            spec = importlib.util.spec_from_file_location(module, file)
            if spec is None or spec.loader is None:
                raise
            mod = importlib.util.module_from_spec(spec)
            sys.modules[module] = mod
            spec.loader.exec_module(mod)
    obj: Any = mod
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _rebuild_around(cls: type, module: str, qualname: str, file: str | None,
                    args: tuple[Any, ...]) -> Any:
    return cls(_rebuild_function(module, qualname, file), *args)


def reduce_around(obj: Any, func: Any, args: tuple[Any, ...]) -> tuple[Any, tuple[Any, ...]]:
    """``__reduce__`` of ``obj = type(obj)(func, *args)`` around a user's function: by
    reference to the function's module (by name, else by file), so that a worker process
    finds the same function; by value for one of ``__main__``, a closure or a lambda."""
    module = getattr(func, "__module__", None)
    qualname = getattr(func, "__qualname__", "")
    if module and module != "__main__" and "<locals>" not in qualname \
            and "<lambda>" not in qualname:
        try:
            file = inspect.getsourcefile(func)
        except TypeError:
            file = None
        return (_rebuild_around, (type(obj), module, qualname, file, args))
    return (type(obj), (func, *args))
