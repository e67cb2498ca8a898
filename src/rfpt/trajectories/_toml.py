"""The ``[trajectory]`` table of a scenario file: one reader for every kind (keys:
docs/scenarios.md, "Trajectories for n joints")."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import FieldError, boolean, choice, integer, mapping, number, raising, string
from ._base import Cosine, PythonReference, Reference, Sine
from ._ruckig import Waypoints
from ._splines import Samples, Spline
from ._toppra import JointPath

_SINE = ("amplitude", "omega", "phase", "offset", "ramp_time")
KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "sine": (("amplitude", "omega"), _SINE),
    "smooth_sine": (("amplitude", "omega"), _SINE),
    "cosine": (("amplitude",), ("amplitude", "frequency", "offset")),
    "waypoints": (("waypoints", "max_velocity", "max_acceleration", "max_jerk"),
                  ("waypoints", "max_velocity", "max_acceleration", "max_jerk", "mode",
                   "times")),
    "path": (("waypoints", "max_velocity", "max_acceleration"),
             ("waypoints", "max_velocity", "max_acceleration", "max_torque", "gridpoints")),
    "spline": (("times", "positions"), ("times", "positions", "degree", "boundary")),
    "samples": (("file",), ("file", "time_column", "columns", "lam", "cutoff")),
    "python": (("function",), ("function", "n_joints", "duration", "vectorized")),
}
"""Per kind: (required keys, all keys besides ``kind``)."""
KINDS = tuple(KEYS)


def _degrees(path: str, value: Any) -> Any:
    """Angles [deg] (a number or a list) to radians, each entry checked."""
    if isinstance(value, list | tuple):
        return [math.radians(number(f"{path}[{i}]", a)) for i, a in enumerate(value)]
    return math.radians(number(path, value))


def _file(base_dir: Path | None, path: str, value: Any) -> Path:
    p = Path(string(path, value, nonempty=True)).expanduser()
    return p if p.is_absolute() or base_dir is None else Path(base_dir) / p


def _function(base_dir: Path | None, path: str, ref: Any) -> Callable[..., Any]:
    from ..plants._load import load_object, split_reference

    module, name = split_reference(path, ref)
    if module.endswith(".py"):
        ref = f"{_file(base_dir, path, module)}:{name}"
    return load_object(path, ref)


def _build(kind: str, tb: Mapping[str, Any], path: str, base_dir: Path | None,
           inverse_dynamics: Callable[..., Any] | None) -> Reference:
    get = tb.get
    if kind in ("sine", "smooth_sine"):
        return Sine(get("amplitude"), get("omega"), get("phase", 0.0), get("offset", 0.0),
                    smooth=kind == "smooth_sine", ramp_time=get("ramp_time", 1.0), field=path)
    if kind == "cosine":
        off = get("offset")
        return Cosine(_degrees(f"{path}.amplitude", get("amplitude")), get("frequency", 1.0),
                       None if off is None else _degrees(f"{path}.offset", off), field=path)
    if kind == "waypoints":
        return Waypoints(get("waypoints"), get("max_velocity"), get("max_acceleration"),
                         get("max_jerk"), mode=choice(f"{path}.mode", get("mode", "stop"),
                                                      ("stop", "pass")),
                         times=get("times"), field=path)
    if kind == "path":
        return JointPath(get("waypoints"), get("max_velocity"), get("max_acceleration"),
                         max_torque=get("max_torque"), inverse_dynamics=inverse_dynamics,
                         gridpoints=integer(f"{path}.gridpoints", get("gridpoints", 50), ge=2),
                         field=path)
    if kind == "spline":
        return Spline.from_points(get("times"), get("positions"),
                                  degree=integer(f"{path}.degree", get("degree", 3)),
                                  boundary=get("boundary", "rest"), field=path)
    if kind == "samples":
        return Samples.from_file(_file(base_dir, f"{path}.file", get("file")),
                                 time_column=get("time_column"), columns=get("columns"),
                                 lam=get("lam"), cutoff=get("cutoff"), field=path)
    fn = _function(base_dir, f"{path}.function", get("function"))
    n = get("n_joints")
    return PythonReference(fn, None if n is None else integer(f"{path}.n_joints", n, ge=1),
                           number(f"{path}.duration", get("duration", math.inf), gt=0.0,
                                  finite=False, unit="s"),
                           vectorized=boolean(f"{path}.vectorized", get("vectorized", False)),
                           field=path)


def trajectory_from_table(table: Any, path: str = "trajectory", base_dir: str | Path | None = None,
                          *, n_joints: int | None = None,
                          inverse_dynamics: Callable[[np.ndarray, np.ndarray, np.ndarray], Any]
                          | None = None) -> Reference:
    """The trajectory of a parsed ``[trajectory]`` table (``kind`` and that kind's keys,
    docs/scenarios.md).

    Parameters
    ----------
    table : mapping
        The table (``tomllib``'s dict).
    path : str
        Its dotted name in messages (``trajectory.waypoints[2][1]: must be ..., got ...``).
    base_dir : path, optional
        Folder that relative files (``samples`` ``file``, ``python`` ``function``) are in
        (the scenario file's); default: the working directory.
    n_joints : int, optional
        The plant's joint count: a trajectory of another count is an error naming both.
    inverse_dynamics : callable, optional
        ``inverse_dynamics(q, dq, ddq) -> tau`` of the robot, for ``path`` with
        ``max_torque``.

    Raises
    ------
    FieldError
        Any bad key or value, in one line naming the field and the value.
    """
    base = None if base_dir is None else Path(base_dir)
    with raising(FieldError):
        tb = mapping(path, table)
        if "kind" not in tb:
            raise FieldError(f"{path}.kind: missing (one of {', '.join(KINDS)})")
        kind = choice(f"{path}.kind", tb["kind"], KINDS)
        required, allowed = KEYS[kind]
        for key, value in tb.items():
            if key != "kind" and key not in allowed:
                raise FieldError(f"{path}.{key}: unknown key for kind {kind!r} "
                                 f"(value {value!r})")
        for key in required:
            if key not in tb:
                raise FieldError(f"{path}.{key}: missing (required for kind {kind!r})")
        traj = _build(kind, tb, path, base, inverse_dynamics)
    if n_joints is not None and traj.n_joints != n_joints:
        raise FieldError(f"{path}: must have {n_joints} joints (the plant's), got "
                         f"{traj.n_joints}")
    return traj
