"""Finding user code named in a scenario: ``"pkg.module:name"`` or ``"file.py:name"``.

A dotted module is imported as usual (it must be on ``sys.path``); a path ending in ``.py`` is
loaded from that file (relative paths are resolved against the scenario file's folder before
validation, ``rfpt.experiments._scenario.resolve_paths``).  Every failure is one
``ConfigError`` naming the field and the value.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

from .._validate import ConfigError

_FORM = "'pkg.module:name' or 'path/file.py:name'"


def split_reference(path: str, ref: Any) -> tuple[str, str]:
    """``(module or file, attribute)`` of a reference ``"module:name"``."""
    if not isinstance(ref, str) or ":" not in ref.strip(":") or ref.count(":") < 1:
        raise ConfigError(path, f"a reference {_FORM}", ref)
    module, _, name = ref.rpartition(":")
    if not module or not name:
        raise ConfigError(path, f"a reference {_FORM}", ref)
    return module, name


def check_reference(path: str, ref: Any) -> tuple[str, str]:
    """A reference's form, and its file for ``"file.py:name"``, checked without importing
    anything (a scenario is validated before its code runs); ``(module or file, name)``."""
    module, name = split_reference(path, ref)
    if module.endswith(".py") and not Path(module).is_file():
        raise ConfigError(path, f"a reference {_FORM} to an existing file", ref)
    return module, name


def file_module_name(file: Path) -> str:
    """The module name a user file is loaded under (stable across processes)."""
    digest = hashlib.sha1(str(file.resolve()).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in file.stem)
    return f"_rfpt_user_{stem}_{digest}"


def load_module(path: str, module: str, ref: str) -> Any:
    """Import ``module`` (a dotted name or a ``.py`` file)."""
    try:
        if module.endswith(".py"):
            file = Path(module)
            if not file.is_file():
                raise ConfigError(path, f"a reference {_FORM} to an existing file", ref)
            name = file_module_name(file)
            if name in sys.modules:
                return sys.modules[name]
            spec = importlib.util.spec_from_file_location(name, file)
            if spec is None or spec.loader is None:
                raise ConfigError(path, f"a reference {_FORM} to a Python file", ref)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod
            try:
                spec.loader.exec_module(mod)
            except BaseException:
                sys.modules.pop(name, None)
                raise
            return mod
        return importlib.import_module(module)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 -- any import failure: one line naming the field
        text = str(exc).strip().splitlines()
        raise ConfigError(path, f"an importable module (import failed: {type(exc).__name__}: "
                          f"{text[0] if text else ''})", ref) from None


def load_object(path: str, ref: Any) -> Any:
    """The object a reference ``"module:name"`` names (``name`` may be dotted)."""
    module, name = split_reference(path, ref)
    obj = load_module(path, module, ref)
    for part in name.split("."):
        if not hasattr(obj, part):
            raise ConfigError(path, f"a name defined in {module!r}", ref)
        obj = getattr(obj, part)
    return obj
