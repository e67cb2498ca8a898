"""The per-joint model error of a robot controller's model, estimated from a recorded run
(docs/robots.md §5, "The model error from a recorded run"; what ``rfpt setup --log`` and
``--probe`` feed the setup rule).

**What is estimated.**  The setup rule's linearized joint loop (``rfpt.calibrate``, the
noise-propagation equation) has the plant need ``1 + delta`` times the model's inertia torque
and ``1 + gamma`` times its bias torque on each joint: the torque ``tau = H~(q) x + n~(q, q')``
the controller computes from the deformed acceleration ``x`` (eq. 15) then drives the joint as

    (1 + delta_j) (H~(q) q'')_j + (1 + gamma_j) n~_j(q, q') + friction_j = tau_j

so that ``q''_j = J x_j - gamma_j / (1 + delta_j) (H~^-1 n~)_j``, ``J = 1 / (1 + delta_j)``
(the loop's response to the deformed acceleration: per joint, the ``J = H^-1 H~`` of
docs/robots.md §2).
Per joint, ``delta_j`` (the effective inertia scale ``1 + delta_j`` of the plant against the
model) and ``gamma_j`` (the bias scale: gravity, Coriolis and centrifugal terms, the model's
damping) are found by least squares on the recorded applied torque, with the joint's viscous
friction ``F_v q'_j``, Coulomb friction ``F_c tanh(q'_j / w_c)`` and an offset as nuisance
columns (dropped, Coulomb first, where the log does not excite them, e.g. a joint that never
reverses):

    tau_j = (1 + delta_j) (H~(q) q'')_j + (1 + gamma_j) n~_j(q, q') + F_v q'_j
            + F_c tanh(q'_j / w_c) + o_j

The columns are the controller's model (``inverse_dynamics``) along the *measured* motion:
the positions on a uniform grid, through the state filter, velocities and accelerations its
central differences; then the main zero-phase filter on every column and on the torque alike,
decimated (``rfpt.identify._signals``: the treatment of ``rfpt identify``).  At the default
cutoff of 5 Hz the sensor noise's second difference is negligible in the regressors (a white
position noise sigma leaves ``sigma sqrt(2 (2 pi)^4 f_c^5 / 5 fs)`` of acceleration, 4e-3
rad/s^2 at sigma = 1e-4 rad, 1 kHz), so the regressors carry no noise to bias the scales.

**Its uncertainty.**  The range the rule takes per joint is the estimate plus and minus the
largest of ``SE_FACTOR`` standard errors (the decimated rows counted as independent, as in ``rfpt
identify``) and ``RANGE_FLOOR`` (a constant scale is a linearization: the plant's and the
model's mass matrices differ by configuration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..logs._log import LogError
from ..logs._mapping import Signals
from ._lsq import LinearFit, RankDeficient, linear_fit
from ._robot import COULOMB_SPEED, DEFAULT_CUTOFF_ROBOT
from ._signals import filtered_signals

DEFAULT_CUTOFF = DEFAULT_CUTOFF_ROBOT
"""Cutoff of the main zero-phase filter [Hz]: the robot default of ``rfpt identify``.  The
Coulomb column's smoothing speed ``w_c`` is ``rfpt identify``'s robots' too
(``COULOMB_SPEED``)."""
SE_FACTOR = 3.0
"""The range's half-width is at least this many standard errors."""
RANGE_FLOOR = 0.05
"""Smallest half-width of the range (5 % of the model's torque): the allowance for a constant
scale standing for one that varies with the configuration."""
MIN_SECONDS = 2.0
"""Shortest log the estimate takes [s] (after the filters' start-up)."""
MIN_EXCITATION = 1e-3
"""A joint's inertia torque (the model's, along the filtered motion) must have an RMS above this
share of its filtered torque's."""
COLUMNS = ("inertia", "bias", "viscous", "coulomb", "offset")
"""The regressor's columns per joint (module docstring); the first two are the scales."""


@dataclass
class ModelErrorEstimate:
    """Per joint: the plant's torque against the model's (module docstring).

    Attributes
    ----------
    inertia_scale, bias_scale : list of float
        ``1 + delta_j`` and ``1 + gamma_j``: the plant's inertia and bias torque per unit of
        the model's.
    inertia_se, bias_se : list of float
        Their standard errors.
    delta_range, gamma_range : list of [float, float]
        The range the setup rule takes for ``delta_j`` and ``gamma_j``.
    residual_share : list of float
        The fit's residual RMS over the standard deviation of the filtered torque, per joint.
    joints : list of str
        The log's joint names.
    seconds, rows, cutoff : float, int, float
        The log's span [s], the decimated rows fitted, the filter's cutoff [Hz].
    dropped_columns : list of list of str
        The nuisance columns the log did not excite, per joint.
    source : str
        Where the log came from.
    """

    inertia_scale: list[float]
    inertia_se: list[float]
    bias_scale: list[float]
    bias_se: list[float]
    delta_range: list[list[float]]
    gamma_range: list[list[float]]
    residual_share: list[float]
    joints: list[str]
    seconds: float
    rows: int
    cutoff: float
    dropped_columns: list[list[str]] = field(default_factory=list)
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dict(self.__dict__)


def _half_width(se: float) -> float:
    return max(SE_FACTOR * se, RANGE_FLOOR)


def _joint_fit(cols: dict[str, np.ndarray], y: np.ndarray, j: int, name: str
               ) -> tuple[LinearFit, list[str]]:
    """The least-squares fit of one joint, the nuisance columns the rows do not excite left
    out (Coulomb first, then viscous friction, then the offset)."""
    names = list(COLUMNS)
    dropped: list[str] = []
    while True:
        y_mat = np.column_stack([cols[c] for c in names])
        try:
            return linear_fit(y_mat, y, names, f"joint {j} ({name})'s"), dropped
        except RankDeficient as exc:
            for c in ("coulomb", "viscous", "offset"):
                if c in names:
                    names.remove(c)
                    dropped.append(c)
                    break
            else:
                raise LogError(f"log.q[{name}]: the log does not excite joint {j}'s inertia "
                               f"and bias torque apart (record a motion of every joint); "
                               f"{exc}") from None


def estimate_model_error(signals: Signals, model: Any, dt: float, *,
                         cutoff: float = DEFAULT_CUTOFF, source: str = ""
                         ) -> ModelErrorEstimate:
    """The per-joint model error of ``model`` (a robot model of ``model.n_joints`` joints:
    ``inverse_dynamics(q, dq, ddq)``) from a recorded run ``signals`` (measured positions
    ``q`` and the applied torque ``u``) at the control period ``dt`` [s] (module docstring).

    Raises
    ------
    rfpt.logs.LogError
        One line naming the field: no torque mapped (``log.u``), a joint count other than the
        model's (``log.q``), rows with a NaN (``log``: the estimate differentiates the
        positions, a gap would be a jump), a log too short for the filter, a non-finite
        value, a joint whose inertia and bias torque the log does not excite.
    """
    n = int(model.n_joints)
    if signals.u is None:
        raise LogError("log.u: missing: the model error needs the applied torque (map it "
                       "with --u FIELD)")
    if signals.n_joints != n:
        raise LogError(f"log.q: must have one column per joint of the model ({n}), got "
                       f"{signals.n_joints} ({', '.join(signals.joints)})")
    if signals.dropped:
        raise LogError(f"log: {signals.dropped} of {signals.rows} rows hold a NaN in q or u "
                       "(the model error differentiates the positions: record a log without "
                       "gaps)")
    for role, a in (("q", signals.q), ("u", signals.u)):
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            r, c = (int(v) for v in bad[0])
            raise LogError(f"log.{role}[{signals.joints[c]}]: must be finite, got "
                           f"{a[r, c]!r} at row {r}")
    span = float(signals.t[-1] - signals.t[0]) if signals.t.size else 0.0
    f = filtered_signals(signals.t, signals.q, signals.u, dt, cutoff)
    usable = (f.keep[-1] - f.keep[0]) * dt if f.keep.size else 0.0
    if usable < MIN_SECONDS:
        raise LogError(f"log: {span:.4g} s is too short to estimate the model error (at least "
                       f"{MIN_SECONDS:g} s beyond the {cutoff:g} Hz filter's start-up of "
                       f"{(f.keep[0] if f.keep.size else 0) * dt:.3g} s at each end)")
    grid = f.q.shape[0]
    inertia = np.empty((grid, n))
    bias = np.empty((grid, n))
    zero = np.zeros(n)
    for i in range(grid):
        bias[i] = model.inverse_dynamics(f.q[i], f.dq[i], zero)
        inertia[i] = np.asarray(model.inverse_dynamics(f.q[i], f.dq[i], f.ddq[i])) - bias[i]
    ci, cb, v = f.main(inertia), f.main(bias), f.main(f.dq)
    tau = f.command()
    rows = ci.shape[0]
    out: dict[str, list] = {k: [] for k in ("si", "sei", "sb", "seb", "res", "drop")}
    for j in range(n):
        name = signals.joints[j]
        cols = {"inertia": ci[:, j], "bias": cb[:, j], "viscous": v[:, j],
                "coulomb": np.tanh(v[:, j] / COULOMB_SPEED), "offset": np.ones(rows)}
        excitation = float(np.sqrt(np.mean(ci[:, j] ** 2)))
        tau_rms = float(np.sqrt(np.mean(tau[:, j] ** 2)))
        if not excitation > MIN_EXCITATION * tau_rms:
            raise LogError(f"log.q[{name}]: the log does not excite joint {j}'s inertia torque "
                           f"(its RMS {excitation:.3g} N m, the torque's {tau_rms:.3g} N m): "
                           "record a motion of every joint")
        fit, dropped = _joint_fit(cols, tau[:, j], j, name)
        out["si"].append(float(fit.theta[0]))
        out["sei"].append(float(fit.se[0]))
        out["sb"].append(float(fit.theta[1]))
        out["seb"].append(float(fit.se[1]))
        out["res"].append(float(fit.residual_rms / max(float(np.std(tau[:, j])), 1e-300)))
        out["drop"].append(dropped)
    d_range = [[si - 1.0 - _half_width(se), si - 1.0 + _half_width(se)]
               for si, se in zip(out["si"], out["sei"], strict=True)]
    g_range = [[sb - 1.0 - _half_width(se), sb - 1.0 + _half_width(se)]
               for sb, se in zip(out["sb"], out["seb"], strict=True)]
    return ModelErrorEstimate(
        inertia_scale=out["si"], inertia_se=out["sei"], bias_scale=out["sb"],
        bias_se=out["seb"],
        delta_range=d_range, gamma_range=g_range, residual_share=out["res"],
        joints=list(signals.joints), seconds=span, rows=rows, cutoff=float(cutoff),
        dropped_columns=out["drop"], source=source)


__all__ = ["COLUMNS", "DEFAULT_CUTOFF", "MIN_EXCITATION", "MIN_SECONDS", "ModelErrorEstimate",
           "RANGE_FLOOR", "SE_FACTOR", "estimate_model_error"]
