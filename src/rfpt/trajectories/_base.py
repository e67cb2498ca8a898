"""The trajectory objects: the common interface, the closed-form kinds, the piecewise
polynomial every other compiled kind becomes, and the Python callable."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._layout import Layout
from .._validate import ConfigError, FieldError, finite_array, integer, number
from ._packed import (
    COSINE,
    KIND_COSINE,
    KIND_SINE,
    KIND_SMOOTH_SINE,
    SINE,
    pack_blocks,
    pack_ppoly,
    pack_python,
    reference_sample,
)

Samples3 = tuple[np.ndarray, np.ndarray, np.ndarray]


def per_joint(path: str, value: Any, n: int | None, **bounds: Any) -> np.ndarray:
    """A number for every joint (broadcast) or a list of ``n`` numbers; ``n=None``: any
    length >= 1.  Bounds as ``rfpt._validate.number``."""
    if isinstance(value, list | tuple | np.ndarray):
        values = list(value)
        if not values or (n is not None and len(values) != n):
            what = f"{n} numbers (one per joint)" if n is not None else "a non-empty list"
            raise ConfigError(path, f"a number or {what}", value)
        return np.array([number(f"{path}[{j}]", v, **bounds) for j, v in enumerate(values)])
    v = number(path, value, **bounds)
    return np.full(1 if n is None else n, v)


def point_rows(path: str, value: Any, *, min_rows: int = 1, n_cols: int | None = None,
               what: str = "points") -> np.ndarray:
    """A list of points, one list of ``n_cols`` numbers (one per joint) each, as an array
    ``(rows, n_cols)``; plain numbers are points of one joint.  The first bad entry is named
    ``path[i][j]``."""
    rows = value.tolist() if isinstance(value, np.ndarray) else value
    if not isinstance(rows, list | tuple) or len(rows) < min_rows:
        raise ConfigError(path, f"a list of at least {min_rows} {what} (each a list of numbers, "
                          "one per joint)", value)
    first = rows[0]
    n = len(first) if isinstance(first, list | tuple) else 1
    if n_cols is not None and n != n_cols:
        raise ConfigError(f"{path}[0]", f"{n_cols} numbers (one per joint)", first)
    out = np.empty((len(rows), n))
    for i, row in enumerate(rows):
        if isinstance(row, list | tuple) != isinstance(first, list | tuple) or (
                isinstance(row, list | tuple) and (len(row) != n or n == 0)):
            raise ConfigError(f"{path}[{i}]", f"a list of {n} numbers (one per joint, as "
                              f"{path}[0])" if n else "a non-empty list of numbers", row)
        if isinstance(row, list | tuple):
            out[i] = [number(f"{path}[{i}][{j}]", v) for j, v in enumerate(row)]
        else:
            out[i, 0] = number(f"{path}[{i}]", row)
    return out


def increasing_times(path: str, value: Any, n: int, *,
                     first: float | None = 0.0) -> np.ndarray:
    """``n`` strictly increasing finite times [s], the first >= ``first`` (None: any)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ConfigError(path, f"a list of {n} times [s] (one per point)", value)
    out = np.empty(n)
    for i, v in enumerate(value):
        out[i] = number(f"{path}[{i}]", v, ge=first, unit="s") if i == 0 else number(
            f"{path}[{i}]", v, gt=float(out[i - 1]), unit="s")
    return out


def joint_count(path: str, *values: Any) -> int:
    """The joint count implied by the lists among ``values`` (1 if all are numbers)."""
    lengths = {len(v) for v in values if isinstance(v, list | tuple | np.ndarray)}
    if len(lengths) > 1:
        raise ConfigError(path, "lists of one length (one entry per joint)",
                          sorted(lengths))
    return lengths.pop() if lengths else 1


def joint_blocks(layout: Layout, **columns: np.ndarray) -> np.ndarray:
    """One row per joint, each ``layout``'s fields filled from ``columns`` (one value per
    joint each)."""
    n = len(next(iter(columns.values())))
    blocks = np.full((n, layout.size), np.nan)
    for name, values in columns.items():
        blocks[:, layout.offset(name) - layout.start] = values
    if np.isnan(blocks).any():
        raise ValueError(f"joint block {layout.fields}: not every field given")
    return blocks


class Reference:
    """A reference trajectory for ``n_joints`` joints: positions, velocities and accelerations
    as functions of time (SI: rad or m, s).

    Every kind has ``n_joints``, ``duration`` (``inf`` for the periodic kinds), ``pack()``
    (the flat array the compiled loop evaluates with ``reference_at``) and ``sample(t)``;
    ``rfpt.trajectories.check_limits(reference, ...)`` checks one against joint limits.
    """

    kind: str = ""
    n_joints: int = 0
    duration: float = math.inf

    def pack(self) -> np.ndarray:
        """The packed array for the compiled loop (docs/trajectories.md, "Packed layout")."""
        return self._packed.copy()

    def sample(self, t: Any) -> Samples3:
        """``(q, dq, ddq)`` at times ``t`` [s], each of shape ``(len(t), n_joints)`` (the
        compiled evaluator's values)."""
        tt = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
        out = np.empty((3, tt.size, self.n_joints))
        reference_sample(self._packed, tt, out[0], out[1], out[2])
        return out[0], out[1], out[2]


class Sine(Reference):
    """``q = offset + A sin(omega t + phase)`` per joint; with ``smooth=True`` (kind
    ``smooth_sine``) times a quintic ramp from 0 to 1 over ``ramp_time`` [s] with zero slope
    and curvature at both ends (paper §2.2).  Each parameter is a number (every joint) or one
    per joint; one joint gives ``rfpt.Trajectory``'s values bit for bit."""

    def __init__(self, amplitude: Any = 1.5, omega: Any = 10.0, phase: Any = 0.0,
                 offset: Any = 0.0, *, smooth: bool = False, ramp_time: Any = 1.0,
                 field: str = "trajectory") -> None:
        n = joint_count(field, amplitude, omega, phase, offset, ramp_time)
        self.kind = "smooth_sine" if smooth else "sine"
        self.n_joints = n
        cols = [per_joint(f"{field}.{name}", v, n, **b) for name, v, b in (
            ("amplitude", amplitude, {}), ("omega", omega, {}), ("phase", phase, {}),
            ("offset", offset, {}), ("ramp_time", ramp_time, {"gt": 0.0, "unit": "s"}))]
        self.amplitude, self.omega, self.phase, self.offset, self.ramp_time = cols
        self._packed = pack_blocks(KIND_SMOOTH_SINE if smooth else KIND_SINE, joint_blocks(
            SINE, amplitude=self.amplitude, omega=self.omega, phase=self.phase,
            offset=self.offset, ramp_time=self.ramp_time))


class Cosine(Reference):
    """``q = offset + A (1 - cos 2 pi f t)`` per joint (the robot benchmark's, docs/robots.md
    §3): starts from rest.  ``amplitude`` [rad] per joint, ``frequency`` [Hz] (one or per
    joint), ``offset`` [rad] (zeros by default); the values of ``rfpt.robots.CosineTrajectory``
    bit for bit."""

    kind = "cosine"

    def __init__(self, amplitude: Any, frequency: Any = 1.0, offset: Any = None, *,
                 field: str = "trajectory") -> None:
        n = joint_count(field, amplitude, frequency, *(() if offset is None else (offset,)))
        self.n_joints = n
        self.amplitude = per_joint(f"{field}.amplitude", amplitude, n)
        self.frequency = per_joint(f"{field}.frequency", frequency, n, gt=0.0, unit="Hz")
        self.offset = np.zeros(n) if offset is None else per_joint(f"{field}.offset", offset, n)
        omega = np.array([2.0 * math.pi * f for f in self.frequency])
        self._packed = pack_blocks(KIND_COSINE, joint_blocks(
            COSINE, amplitude=self.amplitude, omega=omega, offset=self.offset))


def _derivative_coefficients(c: np.ndarray, order: int) -> np.ndarray:
    """Coefficients (highest power first, axis 0) of the ``order``-th derivative."""
    k = c.shape[0]
    if order >= k:
        return np.zeros((1,) + c.shape[1:])
    powers = np.arange(k - 1, order - 1, -1, dtype=float)
    factor = np.ones_like(powers)
    for r in range(order):
        factor *= powers - r
    return c[:k - order] * factor.reshape((-1,) + (1,) * (c.ndim - 1))


class PiecewisePolynomial(Reference):
    """A piecewise polynomial reference: ``breakpoints`` ``x`` (m + 1, strictly increasing)
    and ``coefficients`` ``c`` (k, m, n_joints), joint ``j`` on ``[x[i], x[i+1])`` being
    ``sum_r c[r, i, j] (t - x[i])^(k - 1 - r)`` (scipy's ``PPoly`` convention).

    Before ``x[0]`` the reference holds the first position at rest, from ``x[m]`` on the last
    position at rest (``duration = x[m]``).  The ``waypoints``, ``path``, ``spline`` and
    ``samples`` kinds are piecewise polynomials; ``continuity`` says how smooth one is.
    """

    kind = "ppoly"

    def __init__(self, breakpoints: Any, coefficients: Any, *,
                 field: str = "trajectory") -> None:
        x = finite_array(f"{field}.breakpoints", breakpoints, ndim=1)
        c = finite_array(f"{field}.coefficients", coefficients)
        if c.ndim == 2:
            c = c[:, :, None]
        if x.size < 2 or not np.all(np.diff(x) > 0.0):
            bad = int(np.argmax(np.diff(x) <= 0.0)) + 1 if x.size >= 2 else 0
            raise FieldError(f"{field}.breakpoints[{bad}]", "strictly increasing (at least 2 "
                             "breakpoints)", float(x[bad]) if x.size else list(x))
        if c.ndim != 3 or c.shape[0] < 1 or c.shape[1] != x.size - 1 or c.shape[2] < 1:
            raise FieldError(f"{field}.coefficients", f"an array of shape (order, {x.size - 1}, "
                             "n_joints)", f"shape {c.shape}")
        self.breakpoints = x
        self.coefficients = c
        self.n_joints = integer(f"{field}.n_joints", c.shape[2], ge=1)
        self.duration = float(x[-1])
        self._packed = pack_ppoly(x, c)

    @property
    def order(self) -> int:
        """Number of coefficients per piece (degree + 1)."""
        return self.coefficients.shape[0]

    def to_scipy(self) -> Any:
        """The same piecewise polynomial as a ``scipy.interpolate.PPoly`` (no hold beyond the
        ends: scipy extrapolates)."""
        from scipy.interpolate import PPoly

        return PPoly(self.coefficients, self.breakpoints)

    def jumps(self, derivative: int) -> np.ndarray:
        """Per joint, the largest jump of the ``derivative``-th derivative (0, 1, 2) at the
        interior breakpoints (0 for a single piece)."""
        c = _derivative_coefficients(self.coefficients, derivative)
        if c.shape[1] < 2:
            return np.zeros(self.n_joints)
        h = np.diff(self.breakpoints)[:-1]
        left = np.zeros(c.shape[1:])[:-1]
        for r in range(c.shape[0]):
            left = left * h[:, None] + c[r, :-1]
        right = c[-1, 1:]
        return np.max(np.abs(right - left), axis=0)

    @property
    def continuity(self) -> int:
        """The highest ``d`` in -1..2 such that position and its derivatives up to ``d`` are
        continuous at every interior breakpoint (to 1e-9 of each derivative's range; -1: the
        position jumps); the held ends are not counted (``ends_at_rest`` is)."""
        d = -1
        for order in range(3):
            c = _derivative_coefficients(self.coefficients, order)
            scale = max(float(np.max(np.abs(c[-1]))), 1e-300)
            if np.any(self.jumps(order) > 1e-9 * max(scale, 1.0)):
                break
            d = order
        return d

    @property
    def ends_at_rest(self) -> bool:
        """Whether velocity and acceleration are 0 (to 1e-9) at both ends, so holding the end
        positions adds no jump."""
        ends = []
        for order in (1, 2):
            c = _derivative_coefficients(self.coefficients, order)
            h = self.breakpoints[-1] - self.breakpoints[-2]
            last = np.zeros(self.n_joints)
            for r in range(c.shape[0]):
                last = last * h + c[r, -1]
            ends += [c[-1, 0], last]
        return bool(all(np.all(np.abs(e) <= 1e-9) for e in ends))


class PythonReference(Reference):
    """A Python callable ``function(t) -> (q, dq, ddq)`` (each of ``n_joints`` numbers, or
    numbers for one joint): not compiled, the loop calls it in Python.

    ``n_joints`` defaults to the length of ``function(0.0)[0]``; ``duration`` [s] defaults to
    ``inf``; ``vectorized=True``: ``function`` takes the whole time array at once and returns
    arrays of shape ``(len(t), n_joints)``.
    """

    kind = "python"

    def __init__(self, function: Callable[[Any], Any], n_joints: int | None = None,
                 duration: float = math.inf, *, vectorized: bool = False,
                 field: str = "trajectory") -> None:
        if not callable(function):
            raise ConfigError(f"{field}.function", "a callable t -> (q, dq, ddq)", function)
        self.function = function
        self.vectorized = bool(vectorized)
        self.duration = number(f"{field}.duration", duration, gt=0.0, finite=False, unit="s")
        self._field = field
        first = self._call(np.zeros(1) if self.vectorized else 0.0, None)
        n = first[0].shape[-1]
        self.n_joints = n if n_joints is None else integer(f"{field}.n_joints", n_joints, ge=1)
        if n != self.n_joints:
            raise ConfigError(f"{field}.function", f"a callable returning {self.n_joints} "
                              f"positions (n_joints), not {n}", function)
        self._packed = pack_python(self.n_joints)

    def _call(self, t: Any, n: int | None) -> Samples3:
        try:
            out = self.function(t)
        except Exception as exc:  # noqa: BLE001 -- the user's function: one line naming it
            raise ConfigError(f"{self._field}.function", "a callable t -> (q, dq, ddq) that "
                              f"runs (it raised {type(exc).__name__}: {exc})",
                              getattr(self.function, "__name__", self.function)) from None
        try:
            q, dq, ddq = (np.asarray(a, dtype=float) for a in out)
        except (TypeError, ValueError):
            raise ConfigError(f"{self._field}.function", "a callable returning (q, dq, ddq)",
                              out) from None
        q, dq, ddq = (np.atleast_1d(a) for a in (q, dq, ddq))
        if not q.shape == dq.shape == ddq.shape or (n is not None and q.shape[-1] != n):
            raise ConfigError(f"{self._field}.function", "a callable returning q, dq, ddq of "
                              "one shape (n_joints numbers each)",
                              [a.shape for a in (q, dq, ddq)])
        return q, dq, ddq

    def __call__(self, t: float) -> Samples3:
        """``(q, dq, ddq)`` at one time ``t`` [s], arrays of ``n_joints``."""
        return self._call(float(t), self.n_joints)

    def sample(self, t: Any) -> Samples3:
        """``(q, dq, ddq)`` at times ``t`` [s], each of shape ``(len(t), n_joints)``."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if self.vectorized:
            q, dq, ddq = self._call(tt, self.n_joints)
            return tuple(a.reshape(tt.size, self.n_joints) for a in (q, dq, ddq))
        out = np.empty((3, tt.size, self.n_joints))
        for i, ti in enumerate(tt):
            out[:, i] = self._call(float(ti), self.n_joints)
        return out[0], out[1], out[2]


def stack_joint_ppolys(pieces: Sequence[Any], field: str) -> tuple[np.ndarray, np.ndarray]:
    """One ``(breakpoints, coefficients)`` from one scipy ``PPoly`` per joint with the same
    breakpoints (zero-width pieces, as at a B-spline's repeated end knots, dropped)."""
    x = np.asarray(pieces[0].x, dtype=float)
    keep = np.diff(x) > 0.0
    cs = []
    for j, pp in enumerate(pieces):
        if pp.x.shape != x.shape or not np.array_equal(pp.x, x):
            raise ConfigError(f"{field}", "one piecewise polynomial per joint on the same "
                              "breakpoints", f"joint {j} differs")
        cs.append(np.asarray(pp.c, dtype=float)[:, keep])
    xb = np.concatenate([x[:-1][keep], x[-1:]])
    return xb, np.stack(cs, axis=2)
