"""``spline``: a scipy spline given directly, or interpolating given points; ``samples``: a
recorded reference (time + positions, CSV or NPZ) smoothed into a spline.

``spline``
    A scipy ``PPoly`` (``CubicSpline``, ``PchipInterpolator``, ``Akima1DInterpolator`` are
    ones) or ``BSpline``: its coefficients are packed as they are (a ``BSpline`` through
    ``PPoly.from_spline``), one joint per column of ``y``.  Continuity is the spline's own: a
    degree-k B-spline with simple knots is C^(k-1) (``continuity`` reports it, capped at 2).
    ``Spline.from_points``: the interpolating B-spline of degree 1, 3 or 5 (``scipy.interpolate
    .make_interp_spline``) with ``boundary = "rest"`` (velocity, and for degree 5 acceleration,
    0 at both ends; the default) or ``"not-a-knot"``; at least ``degree + 1`` points.
``samples``
    A cubic smoothing spline per joint (``scipy.interpolate.make_smoothing_spline``,
    minimizing ``sum (q_i - f(t_i))^2 + lam ∫ f''(t)^2 dt``), with the samples as knots:
    C2, natural ends (acceleration 0 at the first and last sample); ``dq`` and ``ddq`` are the
    spline's derivatives.  The smoothing ``lam``: given; or from a cutoff frequency ``f_c``
    [Hz] as ``lam = 1 / (h (2 pi f_c)^4)`` with ``h`` the mean sample spacing -- for uniform
    samples the spline's gain is then ``1 / (1 + (f / f_c)^4)``, 1/2 at ``f_c``; or, given
    neither, by generalized cross-validation (scipy's default; slow beyond a few thousand
    samples).  ``lam = 0`` interpolates.  Times are shifted so that the first sample is at
    t = 0.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError, choice, number, string
from ._base import PiecewisePolynomial, increasing_times, point_rows, stack_joint_ppolys

DEGREES = (1, 3, 5)
BOUNDARIES = ("rest", "not-a-knot")
MIN_SAMPLES = 5
"""scipy's smoothing spline needs at least 5 samples."""


def _pieces_of(spline: Any, field: str) -> tuple[np.ndarray, np.ndarray]:
    from scipy.interpolate import BSpline, PPoly

    if isinstance(spline, BSpline):
        c = np.asarray(spline.c)
        cols = c.reshape(c.shape[0], -1)
        per = [PPoly.from_spline(BSpline(spline.t, cols[:, j], spline.k))
               for j in range(cols.shape[1])]
        return stack_joint_ppolys(per, f"{field}.spline")
    if isinstance(spline, PPoly):
        x = np.asarray(spline.x, dtype=float)
        c = np.asarray(spline.c, dtype=float)
        if x.size >= 2 and x[-1] < x[0]:
            raise ConfigError(f"{field}.spline", "a spline on increasing breakpoints",
                              f"decreasing x from {x[0]:g} to {x[-1]:g}")
        if c.ndim > 3:
            raise ConfigError(f"{field}.spline", "a spline of one or n joints (y of shape (m,) "
                              "or (m, n))", f"coefficients of shape {c.shape}")
        keep = np.diff(x) > 0.0
        return np.append(x[:-1][keep], x[-1]), c[:, keep]
    raise ConfigError(f"{field}.spline", "a scipy.interpolate PPoly (CubicSpline, ...) or "
                      "BSpline", type(spline).__name__)


class Spline(PiecewisePolynomial):
    """A scipy spline as a reference: ``PPoly`` (``CubicSpline`` ...) or ``BSpline`` of one
    joint (``y`` of shape ``(m,)``) or ``n`` joints (``(m, n)``), coefficients packed as they
    are; ``continuity`` is the spline's own (module docstring of ``rfpt.trajectories._splines``).
    """

    kind = "spline"

    def __init__(self, spline: Any, *, field: str = "trajectory") -> None:
        x, c = _pieces_of(spline, field)
        super().__init__(x, c, field=field)

    @classmethod
    def from_points(cls, times: Any, positions: Any, *, degree: int = 3,
                    boundary: str = "rest", field: str = "trajectory") -> Spline:
        """The interpolating spline of ``degree`` (1, 3, 5) through ``positions`` (one list of
        n numbers per time) at ``times`` [s]; ``boundary``: ``"rest"`` (zero velocity, and for
        degree 5 acceleration, at both ends) or ``"not-a-knot"``."""
        from scipy.interpolate import make_interp_spline

        choice(f"{field}.degree", degree, DEGREES)
        choice(f"{field}.boundary", boundary, BOUNDARIES)
        q = point_rows(f"{field}.positions", positions, min_rows=1)
        order = int(degree) + 1
        if len(q) < order:
            raise ConfigError(f"{field}.positions", f"at least {order} points (the order of a "
                              f"degree-{degree} spline)", len(q))
        t = increasing_times(f"{field}.times", times, len(q))
        bc = None
        if boundary == "rest" and degree > 1:
            ends = [(d, np.zeros(q.shape[1])) for d in range(1, (degree + 1) // 2)]
            bc = (ends, ends)
        return cls(make_interp_spline(t, q, k=int(degree), bc_type=bc, axis=0), field=field)


def _smoothing_lam(t: np.ndarray, lam: Any, cutoff: Any, field: str) -> float | None:
    if lam is not None and cutoff is not None:
        raise ConfigError(f"{field}.cutoff", "left out when lam is given (one smoothing rule)",
                          cutoff)
    if lam is not None:
        return number(f"{field}.lam", lam, ge=0.0)
    if cutoff is not None:
        fc = number(f"{field}.cutoff", cutoff, gt=0.0, unit="Hz")
        h = (t[-1] - t[0]) / (t.size - 1)
        return 1.0 / (h * (2.0 * math.pi * fc) ** 4)
    return None


class Samples(PiecewisePolynomial):
    """A recorded reference: positions sampled at ``times``, smoothed per joint into a cubic
    smoothing spline whose derivatives are ``dq``, ``ddq`` (the rule: module docstring of
    ``rfpt.trajectories._splines``; docs/trajectories.md).

    Parameters
    ----------
    times : (N,) array_like
        Strictly increasing sample times [s], N >= 5; shifted to start at 0.
    positions : (N, n_joints) or (N,) array_like
        Positions [rad or m].
    lam : float, optional
        Smoothing parameter (>= 0; 0 interpolates).
    cutoff : float, optional
        Cutoff frequency [Hz] setting ``lam`` (gain 1/2 there); neither: GCV.
    field : str
        Dotted name of this trajectory in error messages.

    Attributes
    ----------
    lam : ndarray (n_joints,)
        The smoothing parameter given or set from ``cutoff`` (NaN where cross-validation
        chose it: scipy does not report it).
    """

    kind = "samples"

    def __init__(self, times: Any, positions: Any, *, lam: Any = None, cutoff: Any = None,
                 field: str = "trajectory") -> None:
        from scipy.interpolate import PPoly, make_smoothing_spline

        q = point_rows(f"{field}.positions", positions, min_rows=MIN_SAMPLES, what="samples")
        t = increasing_times(f"{field}.times", times, len(q), first=None)
        t = t - t[0]
        rule = _smoothing_lam(t, lam, cutoff, field)
        per, lams = [], []
        for j in range(q.shape[1]):
            spl = make_smoothing_spline(t, q[:, j], lam=rule)
            per.append(PPoly.from_spline(spl))
            lams.append(np.nan if rule is None else rule)
        self.lam = np.array(lams)
        x, c = stack_joint_ppolys(per, f"{field}.positions")
        super().__init__(x, c, field=field)

    @classmethod
    def from_file(cls, file: str | Path, *, time_column: str | None = None,
                  columns: Any = None, lam: Any = None, cutoff: Any = None,
                  field: str = "trajectory") -> Samples:
        """Samples from a CSV file (a header row of column names, then one row per sample;
        time column: ``time_column`` or the first, positions: ``columns`` or all others) or an
        NPZ file (arrays named ``time_column`` (default ``"t"``) and ``columns`` (default
        ``["q"]``), each of N rows)."""
        t, q = read_samples(file, time_column=time_column, columns=columns, field=field)
        return cls(t, q, lam=lam, cutoff=cutoff, field=field)


def _names(path: str, value: Any) -> list[str] | None:
    if value is None:
        return None
    if not isinstance(value, list | tuple) or not value:
        raise ConfigError(path, "a non-empty list of column names", value)
    return [string(f"{path}[{i}]", v, nonempty=True) for i, v in enumerate(value)]


def _pick(path: str, name: str, available: list[str], file: Path) -> int:
    if name not in available:
        raise ConfigError(path, f"a column of {file.name} ({', '.join(available)})", name)
    return available.index(name)


def read_samples(file: str | Path, *, time_column: str | None = None, columns: Any = None,
                 field: str = "trajectory") -> tuple[np.ndarray, np.ndarray]:
    """``(t, q)`` from a CSV or NPZ file (``Samples.from_file``)."""
    path = Path(string(f"{field}.file", str(file) if isinstance(file, Path) else file,
                       nonempty=True))
    if path.suffix.lower() not in (".csv", ".npz"):
        raise ConfigError(f"{field}.file", "a .csv or .npz file", str(path))
    if not path.is_file():
        raise ConfigError(f"{field}.file", "an existing file", str(path))
    if time_column is not None:
        string(f"{field}.time_column", time_column, nonempty=True)
    names = _names(f"{field}.columns", columns)
    if path.suffix.lower() == ".npz":
        t, q = _read_npz(path, time_column or "t", names or ["q"], field)
        row, first = "row", 0
    else:
        t, q = _read_csv(path, time_column, names, field)
        row, first = "line", 2
    bad = np.flatnonzero(~np.isfinite(t[1:]) | ~(np.diff(t) > 0.0)) + 1
    if not np.isfinite(t[0]) or bad.size:
        i = 0 if not np.isfinite(t[0]) else int(bad[0])
        raise ConfigError(f"{field}.file", "a file of finite, strictly increasing times "
                          f"({row} {i + first}: {float(t[i])!r}"
                          + (f" after {float(t[i - 1])!r})" if i else ")"),
                          str(path))
    if not np.all(np.isfinite(q)):
        i, j = (int(v[0]) for v in np.nonzero(~np.isfinite(q)))
        raise ConfigError(f"{field}.file", f"a file of finite positions ({row} {i + first}, "
                          f"position column {j}: {float(q[i, j])!r})", str(path))
    return t, q


def _read_npz(path: Path, time_name: str, names: list[str],
              field: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: np.asarray(npz[k]) for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{field}.file", f"a readable NPZ file ({exc})", str(path)) from None
    avail = sorted(arrays)
    t = arrays[avail[_pick(f"{field}.time_column", time_name, avail, path)]]
    cols = []
    for i, name in enumerate(names):
        a = arrays[avail[_pick(f"{field}.columns[{i}]", name, avail, path)]]
        if a.ndim not in (1, 2) or a.shape[0] != t.shape[0]:
            raise ConfigError(f"{field}.columns[{i}]", f"an array of {t.shape[0]} rows (as "
                              f"{time_name!r})", f"{name!r} of shape {a.shape}")
        cols.append(a.reshape(a.shape[0], -1))
    if t.ndim != 1:
        raise ConfigError(f"{field}.time_column", "a 1-D array of times", f"shape {t.shape}")
    return t.astype(float), np.concatenate(cols, axis=1).astype(float)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_csv(path: Path, time_column: str | None, names: list[str] | None,
              field: str) -> tuple[np.ndarray, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows:
        raise ConfigError(f"{field}.file", "a CSV file with a header row and samples",
                          str(path))
    header = [h.strip() for h in rows[0]]
    if all(_is_float(h) for h in header):
        raise ConfigError(f"{field}.file", "a CSV file whose first row names the columns "
                          "(t, q1, ...)", str(path))
    if len(header) < 2 and names is None:
        raise ConfigError(f"{field}.file", "a CSV file with a time column and at least one "
                          f"position column ({len(header)} column: {', '.join(header)})",
                          str(path))
    ti = 0 if time_column is None else _pick(f"{field}.time_column", time_column, header, path)
    qi = ([i for i in range(len(header)) if i != ti] if names is None else
          [_pick(f"{field}.columns[{i}]", nm, header, path) for i, nm in enumerate(names)])
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ConfigError(f"{field}.file", f"rows of {len(header)} values (line {r} has "
                              f"{len(row)})", str(path))
        for c, cell in enumerate(row):
            try:
                data[r - 2, c] = float(cell)
            except ValueError:
                raise ConfigError(f"{field}.file", f"numbers below the header (line {r}, column "
                                  f"{header[c]!r})", cell) from None
    return data[:, ti], data[:, qi]

