"""Reading a scenario document: ``Table`` hands out checked fields by dotted path, and
``BuildContext`` carries what the plant and controller builders need to know of the rest
of the scenario (control period, sub-steps, joint count, the reference's start)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as check


class ScenarioError(check.FieldError):
    """A scenario field is missing, unknown, of the wrong type or out of range (a
    ``ValueError``; ``.path`` is the dotted field)."""


_MISSING = object()
MAX_CYCLES = float(2**53)
"""Most control cycles a run may have: cycle numbers are float64 in the fault schedule
(``rfpt.sim._faults``), exact up to 2**53."""


class Table:
    """A TOML table being read: hands out fields by name, remembers which were read.

    Every access checks its field with ``rfpt._validate`` and names the field's dotted path
    in its error message (a ``ScenarioError``); ``done`` rejects the keys nobody asked
    for.
    """

    def __init__(self, data: Any, path: str) -> None:
        with check.raising(ScenarioError):
            self.data = check.mapping(path or "scenario", data)
        self.path = path
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        if not (isinstance(key, str) and key.replace("_", "a").isalnum() and key.isascii()):
            key = repr(key)  # a key with spaces, newlines or odd characters, quoted
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str, required: bool = True) -> Table:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise ScenarioError(f"{self._name(key)}: missing table [{self._name(key)}]")
            return Table({}, self._name(key))
        return Table(self.data[key], self._name(key))

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise ScenarioError(f"{self._name(key)}: missing (required)")
            return default
        return self.data[key]

    def _checked(self, fn: Callable[..., Any], key: str, default: Any, *args: Any,
                 **kwargs: Any) -> Any:
        """``fn(dotted path, value, ...)`` of ``rfpt._validate``, raising ScenarioError."""
        v = self.raw(key, default)
        with check.raising(ScenarioError):
            return fn(self._name(key), v, *args, **kwargs)

    def number(self, key: str, default: Any = _MISSING, *, min: float | None = None,
               max: float | None = None, min_exclusive: bool = False,
               allow_inf: bool = False) -> float:
        """A real number (finite unless ``allow_inf``) in ``[min, max]`` (``(min, max]`` with
        ``min_exclusive``)."""
        return self._checked(check.number, key, default, gt=min if min_exclusive else None,
                             ge=None if min_exclusive else min, le=max, finite=not allow_inf)

    def integer(self, key: str, default: Any = _MISSING, *, min: int | None = None,
                max: int | None = None) -> int:
        """A whole number in ``[min, max]``."""
        return self._checked(check.integer, key, default, ge=min, le=max)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        """``true`` or ``false``."""
        return self._checked(check.boolean, key, default)

    def choice(self, key: str, choices: Any, default: Any = _MISSING) -> str:
        """One of the strings ``choices``."""
        return self._checked(check.choice, key, default, choices)

    def string(self, key: str, default: Any = _MISSING) -> str:
        """A string."""
        return self._checked(check.string, key, default)

    def sign(self, key: str, default: Any = _MISSING) -> float:
        """+1 or -1."""
        return self._checked(check.sign, key, default)

    def numbers(self, key: str, n: int, default: Any = _MISSING, *, min: float | None = None,
                max: float | None = None, min_exclusive: bool = False,
                allow_inf: bool = False) -> float | tuple[float, ...]:
        """A number for every joint, or a list of ``n`` numbers (one per joint), each as
        ``number``; a list of another length is an error naming both counts."""
        v = self.raw(key, default)
        if not isinstance(v, list | tuple):
            return self.number(key, default, min=min, max=max, min_exclusive=min_exclusive,
                               allow_inf=allow_inf)
        if len(v) != n:
            raise ScenarioError(f"{self._name(key)}: must have {n} values (one per joint of "
                                f"the plant), got {len(v)} ({v!r})")
        with check.raising(ScenarioError):
            return tuple(check.number(f"{self._name(key)}[{i}]", x,
                                      gt=min if min_exclusive else None,
                                      ge=None if min_exclusive else min, le=max,
                                      finite=not allow_inf) for i, x in enumerate(v))

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            k = unknown[0]
            raise ScenarioError(f"{self._name(k)}: unknown key (value {self.data[k]!r})")


@dataclass
class BuildContext:
    """What a plant or controller builder knows of the scenario around its table.

    Attributes
    ----------
    dt : float
        The control period [s] (``controller.dt``).
    substeps : int
        RK4 sub-steps per period (``simulation.substeps``); a plant that steps itself over
        the period (MuJoCo, Pinocchio) takes it as its own sub-step count.
    base_dir : Path or None
        The scenario file's folder (relative files are looked up there first).
    n_joints : int
        The plant's joints (set once the plant is built).
    q_start : ndarray or None
        The reference's positions at ``t = 0`` (set once the trajectory is read).
    plant_dynamics : object or None
        A robot plant's rigid-body dynamics (``mass_matrix(q)``), for the convergence
        analysis and the PID pole placement.
    """

    dt: float
    substeps: int = 4
    base_dir: Path | None = None
    n_joints: int = 1
    q_start: np.ndarray | None = None
    plant_dynamics: Any = None
    extras: dict[str, Any] = field(default_factory=dict)


PlantBuilder = Callable[[Table, BuildContext], Any]
ControllerBuilder = Callable[[Table, BuildContext], Any]

