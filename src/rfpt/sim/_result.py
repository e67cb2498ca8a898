"""Result of one closed-loop run: time series, metrics, faults; to xarray/pandas, plots."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers import DIAGNOSTIC_NAMES, FAULT_NONE, FAULT_REASONS
from ._loop import (
    JOINT_LOG_SIZE,
    LOG_COLUMNS,
    M_DIVERGED,
    M_INPUT_TOTAL_VARIATION,
    M_MAX_ERROR,
    M_SS_MAX_ERROR,
    M_STEPS,
    M_SUM_SQ_ERROR,
    M_SUM_SQ_INPUT,
    N_JOINT_METRICS,
    N_METRICS,
)

COLUMNS = LOG_COLUMNS + DIAGNOSTIC_NAMES
_COLUMN_INDEX = {name: i for i, name in enumerate(COLUMNS)}
"""Each column's index in a one-axis row (``t`` first, at 0)."""

COLUMN_DOCS = {
    "t": "control instant [s]",
    "q": "true plant position at the instant",
    "dq": "true plant velocity",
    "ddq": "true plant acceleration just before the instant (answering the previous input)",
    "q_measured": "sampled (noisy, quantized) position the controller received",
    "q_nominal": "nominal position",
    "dq_nominal": "nominal velocity",
    "ddq_nominal": "nominal acceleration",
    "u_command": "controller output",
    "u_applied": "input the plant received (after saturation)",
    "q_used": "position the error rule used (filtered where the variant filters it)",
    "dq_raw": "velocity estimate before filtering (eq. 32a)",
    "dq_used": "velocity the error rule used",
    "ddq_raw": "acceleration estimate before filtering (eq. 32b)",
    "ddq_real_used": "realized acceleration the deformation used",
    "ddq_des": "desired acceleration (eq. 14)",
    "ddq_def": "deformed acceleration (eq. 15)",
    "ddq_def_used": "previous deformed acceleration as the deformation used it",
    "fault": "fault code of the cycle (0: healthy)",
}


@dataclass(frozen=True)
class Metrics:
    """Tracking metrics of a run, with ``e = q_N - q`` on the true position
    (docs/conventions.md §3.7).

    Attributes
    ----------
    max_error : float
        ``max |e|`` over the whole run.
    steady_state_max_error : float
        ``max |e|`` over the last half of the run.
    rms_error : float
        Root mean square of ``e`` over the whole run.
    control_effort : float
        Root mean square of the applied input.
    control_total_variation : float
        ``sum |u_k - u_{k-1}|`` of the applied input.
    diverged : bool
        A non-finite state, or an error larger than the run's error bound; the run stopped
        there and the error metrics are ``inf``.
    """

    max_error: float
    steady_state_max_error: float
    rms_error: float
    control_effort: float
    control_total_variation: float
    diverged: bool

    def to_dict(self) -> dict[str, Any]:
        return {k: (bool(v) if isinstance(v, bool | np.bool_) else float(v))
                for k, v in self.__dict__.items()}


def metrics_from_array(m: np.ndarray) -> Metrics:
    """``Metrics`` from the loop's on-the-fly metrics array (layout ``M_*``)."""
    steps = max(float(m[M_STEPS]), 1.0)
    diverged = bool(m[M_DIVERGED] != 0.0)
    return Metrics(
        max_error=float(m[M_MAX_ERROR]) if not diverged else float("inf"),
        steady_state_max_error=float(m[M_SS_MAX_ERROR]) if not diverged else float("inf"),
        rms_error=float(np.sqrt(m[M_SUM_SQ_ERROR] / steps)) if not diverged else float("inf"),
        control_effort=float(np.sqrt(m[M_SUM_SQ_INPUT] / steps)),
        control_total_variation=float(m[M_INPUT_TOTAL_VARIATION]),
        diverged=diverged,
    )


@dataclass(frozen=True)
class FaultEvent:
    """A cycle in which the controller raised a fault."""

    t: float
    step: int
    code: int
    reason: str


def joint_metrics_array(m: np.ndarray, j: int) -> np.ndarray:
    """The metrics array of joint ``j`` alone: its five accumulators in the first five
    entries, the run's counters after them (``metrics_from_array`` reads it)."""
    out = np.array(m[:N_METRICS], dtype=float)
    o = N_METRICS + j * N_JOINT_METRICS
    out[:N_JOINT_METRICS] = m[o:o + N_JOINT_METRICS]
    return out


@dataclass
class SimulationResult:
    """Time series of one run (one row per control cycle) and what produced it, for one axis
    or ``n`` joints.

    Columns (see ``COLUMN_DOCS``) are attributes: ``result.q``, ``result.ddq_def``, ...; one
    axis: arrays of shape ``(N,)``; ``n`` joints: ``(N, n)`` (``t`` is always ``(N,)``).
    """

    data: np.ndarray
    metrics_array: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        """Joints of the run (1: one axis)."""
        return int((self.data.shape[1] - 1) // JOINT_LOG_SIZE) if self.data.ndim == 2 else 1

    def column(self, name: str, joint: int | None = None) -> np.ndarray:
        """Column ``name`` of every joint ``(N, n)``, or of one ``joint`` ``(N,)``."""
        if name not in COLUMNS:
            raise KeyError(f"unknown column {name!r}; columns: {', '.join(COLUMNS)}")
        i = COLUMNS.index(name)
        if i == 0:
            return self.data[:, 0]
        cols = [i + j * JOINT_LOG_SIZE for j in range(self.n_joints)]
        return self.data[:, cols[joint]] if joint is not None else self.data[:, cols]

    def __getattr__(self, name: str) -> np.ndarray:
        i = _COLUMN_INDEX.get(name)
        if i is None:
            raise AttributeError(name)
        if self.n_joints == 1 or i == 0:
            return self.data[:, i]
        return self.column(name)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e = q_N - q`` on the true position."""
        return self.q_nominal - self.q

    def metrics(self, joint: int | None = None) -> Metrics:
        """Tracking metrics, accumulated over every cycle (steady state: last half); with ``n``
        joints the worst joint's (each metric its own worst), or one ``joint``'s."""
        if joint is None:
            return metrics_from_array(self.metrics_array)
        return metrics_from_array(joint_metrics_array(self.metrics_array, joint))

    def joint_metrics(self) -> list[Metrics]:
        """Every joint's ``Metrics``."""
        return [self.metrics(j) for j in range(self.n_joints)]

    @property
    def max_error(self) -> np.ndarray:
        """``max |q_N - q|`` over the run, per joint [rad or m] (finite up to a divergence)."""
        return self._per_joint(0)

    @property
    def steady_state_max_error(self) -> np.ndarray:
        """``max |q_N - q|`` over the run's second half, per joint."""
        return self._per_joint(1)

    def _per_joint(self, i: int) -> np.ndarray:
        n = self.n_joints
        m = self.metrics_array
        if m.shape[0] < N_METRICS + n * N_JOINT_METRICS:  # a one-axis array of the old width
            return np.array([m[i]])
        return np.array([m[N_METRICS + j * N_JOINT_METRICS + i] for j in range(n)])

    @property
    def diverged(self) -> bool:
        """The run stopped early (an error beyond the bound, or a non-finite state)."""
        return bool(self.metrics_array[M_DIVERGED] != 0.0)

    @property
    def seconds(self) -> float:
        """Wall-clock time of the loop [s] (NaN when not measured)."""
        return float(self.meta.get("seconds", np.nan))

    @property
    def tau(self) -> np.ndarray:
        """The applied inputs (torques of a robot) ``(N, n)`` (one axis ``(N,)``)."""
        return self.u_applied

    @property
    def faults(self) -> list[FaultEvent]:
        """Every cycle in which the controller flagged a fault, in order."""
        raw = self.fault
        if raw.ndim == 2:  # n joints: the cycle's code (a joint's own substitution, else 0)
            raw = np.where(np.isfinite(raw), raw, 0.0).max(axis=1) * np.where(
                np.isfinite(raw[:, 0]), 1.0, np.nan)
        ran = np.isfinite(raw)  # rows after a diverged run stopped stay NaN
        codes = np.where(ran, raw, FAULT_NONE).astype(int)
        idx = np.flatnonzero(codes != FAULT_NONE)
        return [FaultEvent(float(self.t[i]), int(i), int(codes[i]),
                           FAULT_REASONS.get(int(codes[i]), "unknown")) for i in idx]

    def to_pandas(self):
        """The time series as a ``pandas.DataFrame`` indexed by ``t`` (``n`` joints: columns
        ``q[0]``, ``q[1]``, ...)."""
        import pandas as pd

        if self.n_joints == 1:
            return pd.DataFrame(self.data, columns=list(COLUMNS)).set_index("t")
        names = ["t"] + [f"{c}[{j}]" for j in range(self.n_joints) for c in COLUMNS[1:]]
        return pd.DataFrame(self.data, columns=names).set_index("t")

    def to_xarray(self):
        """The time series as an ``xarray.Dataset`` along ``t`` (and ``joint`` for ``n``
        joints), metadata in the attributes."""
        import xarray as xr

        t = self.t
        if self.n_joints == 1:
            data_vars = {c: ("t", self.data[:, i], {"description": COLUMN_DOCS.get(c, c)})
                         for i, c in enumerate(COLUMNS) if c != "t"}
            coords = {"t": ("t", t, {"units": "s"})}
        else:
            data_vars = {c: (("t", "joint"), self.column(c),
                             {"description": COLUMN_DOCS.get(c, c)})
                         for c in COLUMNS if c != "t"}
            coords = {"t": ("t", t, {"units": "s"}), "joint": np.arange(self.n_joints)}
        ds = xr.Dataset(data_vars, coords=coords)
        for k, v in self.meta.items():
            ds.attrs[k] = v if isinstance(v, str | int | float) else repr(v)
        return ds

    def save(self, path) -> None:
        """Write the time series to ``.csv`` or ``.nc`` (NetCDF), by the file's ending, in one
        step (a temporary file renamed over ``path``: never a truncated file)."""
        from .._output import atomic_path

        if not str(path).endswith((".nc", ".csv")):
            raise ValueError(f"output format: use a .csv or .nc file name, got {str(path)!r}")
        with atomic_path(path) as tmp:
            if str(path).endswith(".nc"):
                self._write_netcdf(tmp)
            else:
                self.to_pandas().to_csv(tmp)

    def _write_netcdf(self, path) -> None:
        """The file ``to_xarray().to_netcdf(path)`` writes (NETCDF4: the same dimensions,
        variables, values, ``_FillValue`` NaN on the floats, attributes, in the same order),
        written by netCDF4 directly: ``rfpt run`` need not import xarray and pandas (1-2 s;
        tests/test_run_speed.py compares the two files)."""
        import netCDF4

        n = self.n_joints
        dims = ("t",) if n == 1 else ("t", "joint")
        with netCDF4.Dataset(path, "w", format="NETCDF4") as ds:
            ds.createDimension("t", self.data.shape[0])
            if n > 1:
                ds.createDimension("joint", n)
            for i, c in enumerate(COLUMNS):
                if c == "t":
                    continue
                values = self.data[:, i] if n == 1 else self.column(c)
                var = ds.createVariable(c, "f8", dims, fill_value=np.nan)
                var.setncattr("description", COLUMN_DOCS.get(c, c))
                var[:] = values
            var = ds.createVariable("t", "f8", ("t",), fill_value=np.nan)
            var.setncattr("units", "s")
            var[:] = self.t
            if n > 1:
                ds.createVariable("joint", "i8", ("joint",))[:] = np.arange(n)
            for k, v in self.meta.items():
                ds.setncattr(k, v if isinstance(v, str | int | float) else repr(v))

    def plot(self, axes=None, title: str | None = None):
        """Overview figure: positions, velocities, accelerations, input, error."""
        from ..io.plots import plot_run

        return plot_run(self, axes=axes, title=title)
