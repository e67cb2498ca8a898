"""One place for input validation: every config, scenario and sweep reader calls these.

Each check returns the validated value or raises ``ConfigError``, a ``ValueError`` whose
one-line message names the dotted field path and the offending value (the CLI turns it into
``rfpt: error: ...`` and exit code 2).  Limits come from the constants of the code that imposes
them (``MAX_ORDER``, ``MAX_DELAY_SAMPLES``, ...), never from literals restated here.

The readers of files (scenarios, sweeps, fault tables) raise a ``FieldError``, whose
message puts a colon after the path (``controller.tau: must be ..., got ...``) and which also
carries the readers' one-line messages about several fields (``plant.function: give either
...``); ``raising`` re-raises the checks' errors as such a class.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

__all__ = ["FILE_STEM_RULE", "MAX_NESTING", "ConfigError", "FieldError", "available_memory",
           "boolean", "choice", "file_stem", "finite_array", "fits_in_memory", "integer",
           "mapping", "number", "raising", "read_toml", "sequence", "sign", "string"]


class ConfigError(ValueError):
    """A bad input value: ``path`` is the dotted field (``controller.tau``), ``value`` the
    value given; ``str(err)`` is the one-line message."""

    def __init__(self, path: str, requirement: str, value: Any) -> None:
        self.path = path
        self.value = value
        self.requirement = requirement
        super().__init__(self.render(path, requirement, value))

    @staticmethod
    def render(path: str, requirement: str, value: Any) -> str:
        """The one-line message."""
        return f"{path} must be {requirement}, got {_show(value)}"


class FieldError(ConfigError):
    """A bad field of a file being read: ``path: must be <requirement>, got <value>``.

    ``FieldError(path, requirement, value)`` is a failed check; ``FieldError(message)`` a
    reader's own one-line message, which starts with the dotted path and a colon
    (``"duration: must be at least one control period (0.001 s), got 0.0"``).
    """

    def __init__(self, path: str, requirement: str | None = None, value: Any = None) -> None:
        if requirement is not None:
            super().__init__(path, requirement, value)
            return
        message = path
        self.path = message.partition(":")[0]
        self.value = value
        self.requirement = ""
        ValueError.__init__(self, message)

    @staticmethod
    def render(path: str, requirement: str, value: Any) -> str:
        """The one-line message."""
        return f"{path}: must be {requirement}, got {_show(value)}"


@contextmanager
def raising(error: type[ConfigError], prefix: str = "") -> Iterator[None]:
    """Re-raise a ``ConfigError`` of the checks inside as ``error`` (a subclass), its
    path prefixed by ``prefix``; other exceptions pass unchanged."""
    try:
        yield
    except ConfigError as exc:
        if isinstance(exc, error) and not prefix:
            raise
        if exc.requirement:
            raise error(prefix + exc.path, exc.requirement, exc.value) from None
        raise error(prefix + str(exc)) from None


def _show(value: Any) -> str:
    text = repr(value)
    text = text.replace("\n", "\\n")
    return text if len(text) <= 80 else text[:77] + "..."


def _is_real(value: Any) -> bool:
    return (not isinstance(value, bool | np.bool_)) and isinstance(
        value, int | float | np.integer | np.floating)


def number(path: str, value: Any, *, gt: float | None = None, ge: float | None = None,
           lt: float | None = None, le: float | None = None, finite: bool = True,
           nan: bool = False, unit: str = "") -> float:
    """A real number (not a bool), finite unless ``finite=False``, within the given bounds.

    ``nan=True`` (with ``finite=False``, no bounds) also lets NaN through; ``unit`` is shown
    in the message (``"s"``: ``a finite number >= 0 [s]``).
    """
    bounds = [f"{op} {b:g}" for op, b in ((">", gt), (">=", ge), ("<", lt), ("<=", le))
              if b is not None]
    requirement = ("a finite number" if finite else "a number") + (
        " " + " and ".join(bounds) if bounds else "") + (f" [{unit}]" if unit else "")
    if not _is_real(value):
        raise ConfigError(path, requirement, value)
    v = float(value)
    if (math.isnan(v) and not nan) or (finite and math.isinf(v)):
        raise ConfigError(path, requirement, value)
    if math.isnan(v):
        return v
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


def string(path: str, value: Any, *, nonempty: bool = False) -> str:
    """A ``str`` (not empty with ``nonempty=True``)."""
    if not isinstance(value, str) or (nonempty and not value):
        raise ConfigError(path, "a non-empty string" if nonempty else "a string", value)
    return value


_FILE_STEM = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,127}")
FILE_STEM_RULE = ("a plain file name (1-128 of the characters A-Z a-z 0-9 . _ + -, starting "
                  "with a letter or digit)")
"""What a name that becomes a file name must be: a scenario's ``name`` (``NAME.nc``,
``NAME_tuned.toml``, ``NAME.fmu``), so that the file stays inside the output folder."""


def file_stem(path: str, value: Any) -> str:
    """A name usable as a file name in the output folder (``FILE_STEM_RULE``): no folder
    part, not ``..``, not absolute."""
    if not isinstance(value, str) or _FILE_STEM.fullmatch(value) is None:
        raise ConfigError(path, FILE_STEM_RULE, value)
    return value


def mapping(path: str, value: Any, *, nonempty: bool = False,
            what: str = "a table") -> Mapping[str, Any]:
    """A mapping (a TOML table; not empty with ``nonempty=True``); ``what`` names it in the
    message."""
    if not isinstance(value, Mapping) or (nonempty and not value):
        article, _, rest = what.partition(" ")
        raise ConfigError(path, f"a non-empty {rest}" if nonempty and article in ("a", "an")
                          else what, value)
    return value


def sequence(path: str, value: Any, *, length: int | None = None,
             what: str = "a list") -> list[Any] | tuple[Any, ...]:
    """A list or tuple (not a string), of ``length`` items if given; ``what`` names it in the
    message."""
    if not isinstance(value, list | tuple) or (length is not None and len(value) != length):
        raise ConfigError(path, what, value)
    return value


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


MAX_NESTING = 64
"""Deepest nesting of tables and arrays a TOML input file may have (a scenario needs 4)."""


def _depth(doc: Any) -> int:
    depth, level = 0, [doc]
    while level:
        depth += 1
        if depth > MAX_NESTING:
            return depth
        level = [v for x in level for v in (x.values() if isinstance(x, dict) else x)
                 if isinstance(v, dict | list)]
    return depth - 1


def read_toml(path: Any, what: str, error: type[ConfigError] = FieldError) -> dict[str, Any]:
    """The parsed TOML file ``path`` (a scenario, a sweep) or one line naming ``what`` (the
    argument: ``scenario``) or the file: a folder, an unreadable file, not UTF-8, not TOML,
    nested deeper than ``MAX_NESTING``.  A missing file raises ``FileNotFoundError``."""
    import tomllib
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise error(what, "a TOML file, not a folder", str(path)) from None
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise error(what, f"a readable TOML file ({exc.strerror or type(exc).__name__})",
                    str(path)) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{p}: not valid TOML: nested too deeply (at most {MAX_NESTING} levels "
                    "of tables and arrays)") from None
    if _depth(doc) > MAX_NESTING:
        raise error(f"{p}: nested too deeply (at most {MAX_NESTING} levels of tables and "
                    "arrays)")
    return doc


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``; else the
    physical memory; ``None`` when unknown)."""
    import os

    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def fits_in_memory(path: str, value: Any, n_bytes: float, what: str,
                   error: type[ConfigError] = ConfigError) -> None:
    """Refuse ``value`` of the field ``path`` when what it makes (``what``, ``n_bytes``)
    would not fit in the memory available now (``available_memory``): one line instead of
    a ``MemoryError`` after minutes, or after files were created."""
    avail = available_memory()
    if avail is not None and n_bytes > avail:
        raise error(path, f"small enough for memory ({what} would need {_size(n_bytes)}, "
                    f"{_size(avail)} available)", value)
