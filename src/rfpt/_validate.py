"""One place for input validation: every config, scenario and sweep reader calls these.

Each check returns the validated value or raises :class:`ConfigError`, a ``ValueError`` whose
one-line message names the dotted field path and the offending value (the CLI turns it into
``rfpt: error: ...`` and exit code 2).  Limits come from the constants of the code that imposes
them (``MAX_ORDER``, ``MAX_DELAY_SAMPLES``, ...), never from literals restated here.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

__all__ = ["ConfigError", "boolean", "choice", "finite_array", "integer", "number", "sign"]


class ConfigError(ValueError):
    """A bad input value: ``path`` is the dotted field (``controller.tau``), ``value`` the
    value given; ``str(err)`` is the one-line message."""

    def __init__(self, path: str, requirement: str, value: Any) -> None:
        self.path = path
        self.value = value
        self.requirement = requirement
        super().__init__(f"{path} must be {requirement}, got {_show(value)}")


def _show(value: Any) -> str:
    text = repr(value)
    text = text.replace("\n", "\\n")
    return text if len(text) <= 80 else text[:77] + "..."


def _is_real(value: Any) -> bool:
    return (not isinstance(value, bool | np.bool_)) and isinstance(
        value, int | float | np.integer | np.floating)


def number(path: str, value: Any, *, gt: float | None = None, ge: float | None = None,
           lt: float | None = None, le: float | None = None, finite: bool = True) -> float:
    """A real number (not a bool), finite unless ``finite=False``, within the given bounds."""
    bounds = [f"{op} {b:g}" for op, b in ((">", gt), (">=", ge), ("<", lt), ("<=", le))
              if b is not None]
    requirement = ("a finite number" if finite else "a number") + (
        " " + " and ".join(bounds) if bounds else "")
    if not _is_real(value):
        raise ConfigError(path, requirement, value)
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise ConfigError(path, requirement, value)
    if (gt is not None and not v > gt) or (ge is not None and not v >= ge) \
            or (lt is not None and not v < lt) or (le is not None and not v <= le):
        raise ConfigError(path, requirement, value)
    return v


def integer(path: str, value: Any, *, ge: int | None = None, le: int | None = None) -> int:
    """A whole number (an ``int``, not a bool or a float), within ``[ge, le]``."""
    if ge is not None and le is not None:
        requirement = f"an integer in {ge}..{le}"
    elif ge is not None:
        requirement = f"an integer >= {ge}"
    elif le is not None:
        requirement = f"an integer <= {le}"
    else:
        requirement = "an integer"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ConfigError(path, requirement, value)
    v = int(value)
    if (ge is not None and v < ge) or (le is not None and v > le):
        raise ConfigError(path, requirement, value)
    return v


def choice(path: str, value: Any, options: Collection[Any]) -> Any:
    """One of ``options`` (listed sorted in the message)."""
    try:
        ok = value in options
    except TypeError:  # unhashable value against a set/dict
        ok = False
    if not ok:
        shown = ", ".join(repr(o) for o in sorted(options, key=str))
        raise ConfigError(path, f"one of {shown}", value)
    return value


def boolean(path: str, value: Any) -> bool:
    """``True`` or ``False`` (not 0/1)."""
    if not isinstance(value, bool | np.bool_):
        raise ConfigError(path, "true or false", value)
    return bool(value)


def sign(path: str, value: Any) -> float:
    """+1 or -1, returned as a float."""
    if not _is_real(value) or float(value) not in (-1.0, 1.0):
        raise ConfigError(path, "-1 or +1", value)
    return float(value)


def finite_array(path: str, value: Any, *, shape: tuple[int, ...] | None = None,
                 ndim: int | None = None) -> np.ndarray:
    """A float array of finite numbers, of the given ``shape`` (or number of dimensions)."""
    what = "an array of finite numbers" + (f" of shape {shape}" if shape is not None else "") \
        + (f" with {ndim} dimension(s)" if ndim is not None and shape is None else "")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, what, value) from None
    if (shape is not None and arr.shape != shape) or (ndim is not None and arr.ndim != ndim) \
            or not np.all(np.isfinite(arr)):
        raise ConfigError(path, what, value)
    return arr
