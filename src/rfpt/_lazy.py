"""Lazy package namespaces: a package's public names are imported when first used.

``import rfpt`` and the ``rfpt`` command line must not pay for numba, SciPy and matplotlib
before anything runs (``rfpt --help`` and ``rfpt --version`` within 1 s on a warm install,
``tests/test_cli_speed.py``).  A package whose ``__init__`` re-exports names writes its
imports as usual, but under ``if TYPE_CHECKING:`` (so linters, type checkers and the API
reference see them), and ends with

    __getattr__, __dir__ = attach(__name__, __file__)

``attach`` reads those imports from the ``__init__`` source once (the one list of the
package's names) and imports a name's module on its first access (PEP 562); the object is
then kept in the package, so later accesses cost nothing.
"""

from __future__ import annotations

import ast
import importlib
import sys
from collections.abc import Callable
from typing import Any


def _exports(file: str) -> dict[str, tuple[str, str | None]]:
    """``name -> (module, attribute)`` of the imports under ``if TYPE_CHECKING:`` in
    ``file`` (``attribute`` None: ``from . import module``)."""
    with open(file, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), file)
    out: dict[str, tuple[str, str | None]] = {}
    for node in tree.body:
        if not (isinstance(node, ast.If) and isinstance(node.test, ast.Name)
                and node.test.id == "TYPE_CHECKING"):
            continue
        for imp in node.body:
            if not isinstance(imp, ast.ImportFrom):
                continue
            base = "." * imp.level + (imp.module or "")
            for alias in imp.names:
                name = alias.asname or alias.name
                if imp.module is None:  # from . import sub
                    out[name] = (base + alias.name, None)
                else:
                    out[name] = (base, alias.name)
    return out


def attach(package: str, file: str) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` of the package ``package`` whose ``__init__`` is ``file``.

    Raises
    ------
    AttributeError
        From ``__getattr__``, for a name the package does not export.
    """
    exports = _exports(file)

    def __getattr__(name: str) -> Any:
        try:
            module, attribute = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        mod = importlib.import_module(module, package)
        obj = mod if attribute is None else getattr(mod, attribute)
        setattr(sys.modules[package], name, obj)
        return obj

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
