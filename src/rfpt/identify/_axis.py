"""One-axis identification: a model of ``rfpt.identify._models`` by least squares on the
filtered signals (``rfpt.identify._signals``), with the transport delay, the sensor noise
and the cycle timing of the log.

The transport delay: the filtered command is shifted by ``delta`` (interpolated) on a grid of
``DELAY_STEP`` x dt in ``[0, MAX_DELAY_PERIODS dt]`` and the fit with the smallest residual
wins (refined by a parabola through its neighbours).  The command is a zero-order hold, which
on a grid of its own samples acts half a period late, so the delay from the command to the
measured response is ``delta - dt / 2`` (at least 0).  The fit uses the first
``1 - holdout`` of the log; the rest is the held-out test (NRMSE of the predicted command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..logs._log import LogError
from ..logs._mapping import Signals
from ..logs._timing import TimingFit, fit_timing
from ._lsq import LinearFit, linear_fit, nrmse
from ._models import COULOMB_SPEED, MODEL_COLUMNS, regressor
from ._signals import Filtered, FittedRun, Noise, filtered_signals, sensor_noise

DELAY_STEP = 0.05
"""Resolution of the delay search, in periods."""
MAX_DELAY_PERIODS = 5.0
"""Longest delay searched, in periods."""
DEFAULT_CUTOFF_AXIS = 10.0
"""Default cutoff of the filter for one axis [Hz]."""


@dataclass
class AxisIdentification(FittedRun):
    """The result of ``identify_axis``.

    Attributes
    ----------
    kind : str
        The model.
    fit : LinearFit
        The linear-in-parameters coefficients with standard errors.
    physical : dict
        The model's parameters in the scenario's terms, each ``{"value", "se"}``.
    delay : float
        Transport delay from the command to the response [s].
    noise : Noise
        The sensor noise.
    timing : TimingFit
        The cycle timing.
    holdout_nrmse : float
        Of the predicted command on the held-out part.
    fit_nrmse : float
        On the part fitted.
    """

    kind: str
    fit: LinearFit
    physical: dict[str, dict[str, float]]
    delay: float
    noise: Noise
    timing: TimingFit
    holdout_nrmse: float
    fit_nrmse: float
    prior: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """For ``identification.json``."""
        return {"model": self.kind, "coefficients": self.fit.as_dict(),
                "parameters": self.physical, "condition_number": self.fit.condition,
                "rows": self.fit.rows, "residual_rms": self.fit.residual_rms,
                "transport_delay": self.delay,
                "noise": {"sigma": self.noise.sigma, "quantum": self.noise.quantum,
                          "sigma_beyond_quantization": self.noise.sigma_beyond_quantization},
                "timing": self.timing.to_dict(),
                "holdout": {"fraction": self.holdout, "nrmse": self.holdout_nrmse},
                "fit_nrmse": self.fit_nrmse,
                "filter": {"kind": "zero-phase Butterworth (sosfiltfilt)", "order": 4,
                           "cutoff_hz": self.cutoff, "on": "position and command"},
                "samples": {"rows": self.signals.rows, "dropped_nan_rows":
                            self.signals.dropped}}


def _fit_at(y_all: np.ndarray, f: Filtered, kind: str, delay: float,
            rows: slice) -> tuple[LinearFit, float]:
    u = f.command(delay)[rows, 0]
    fit = linear_fit(y_all[rows], u, MODEL_COLUMNS[kind], f"the {kind} model's")
    return fit, fit.residual_rms


def best_delay(cost, dt: float, periods: float = MAX_DELAY_PERIODS) -> float:
    """The shift [s] minimizing ``cost(shift)`` on the grid of the module docstring."""
    shifts = np.arange(0.0, periods + 1e-9, DELAY_STEP) * dt
    costs = np.array([cost(s) for s in shifts])
    i = int(np.argmin(costs))
    if 0 < i < len(shifts) - 1:
        c0, c1, c2 = costs[i - 1], costs[i], costs[i + 1]
        den = c0 - 2.0 * c1 + c2
        if den > 0:
            return float(shifts[i] + 0.5 * (c0 - c2) / den * (shifts[1] - shifts[0]))
    return float(shifts[i])


def _motor_constants(prior: dict[str, Any]) -> dict[str, float]:
    p = prior.get("motor")
    if p is None:
        raise LogError("identify --model dc_motor: needs --scenario with a dc_motor plant (the "
                       "datasheet's torque constant, back-EMF constant, resistance, supply and "
                       "PWM full scale are not identifiable from position and PWM)")
    return p


def physical_parameters(kind: str, fit: LinearFit, prior: dict[str, Any]) -> dict[str, dict]:
    """The model's parameters in the scenario's terms (module docstring of ``_models``)."""
    th = dict(zip(fit.names, fit.theta, strict=True))
    se = dict(zip(fit.names, fit.se, strict=True))
    out: dict[str, dict[str, float]] = {}

    def put(name, value, err):
        out[name] = {"value": float(value), "se": float(err)}

    if kind == "affine":
        for n in fit.names:
            put(n, th[n], se[n])
        put("w_c", COULOMB_SPEED, 0.0)
    elif kind == "van_der_pol":
        put("m", th["m"], se["m"])
        put("k", th["k"], se["k"])
        put("b1", th["b1"], se["b1"])
        c1 = th["c1"]
        if c1 >= 0 or th["b1"] <= 0:
            put("b2", c1, se["c1"])
            put("a", 0.0, 0.0)
        else:
            a = math.sqrt(-c1 / th["b1"])
            put("b2", 0.0, 0.0)
            put("a", a, 0.5 * a * math.hypot(se["c1"] / c1, se["b1"] / th["b1"]))
        put("c1", c1, se["c1"])
    else:
        m = _motor_constants(prior)
        g = m["torque_constant"] * m["supply_voltage"] / (m["pwm_max"] * m["resistance"])
        electrical = m["torque_constant"] * m["back_emf_constant"] / m["resistance"]
        put("inertia", th["a"] * g, se["a"] * g)
        put("viscous_friction", th["d"] * g - electrical, se["d"] * g)
        put("coulomb_friction", th["c"] * g, se["c"] * g)
        put("spring_stiffness", th["s"] * g, se["s"] * g)
        rest = -th["o"] / th["s"] if th["s"] != 0 else 0.0
        put("spring_rest_angle", rest, abs(se["o"] / th["s"]) if th["s"] != 0 else 0.0)
        put("torque_constant", m["torque_constant"], 0.0)
        put("back_emf_constant", m["back_emf_constant"], 0.0)
        put("resistance", m["resistance"], 0.0)
        put("pwm_gain", g, 0.0)
        for n in fit.names:
            put(f"pwm_{n}", th[n], se[n])
    return out


def identify_axis(sig: Signals, kind: str, *, cutoff: float | None = None,
                  holdout: float = 0.3, dt: float | None = None,
                  prior: dict[str, Any] | None = None) -> AxisIdentification:
    """Identify one axis (module docstring) from mapped ``rfpt.logs.Signals``.

    Raises
    ------
    rfpt.logs.LogError
        No command mapped, more than one joint, too short a log; a rank-deficient regressor
        (``RankDeficient``, naming the parameters the log does not excite).
    """
    from .._validate import number

    prior = prior or {}
    if kind not in MODEL_COLUMNS:
        raise LogError(f"identify.model: must be one of {', '.join(MODEL_COLUMNS)}, got "
                       f"{kind!r}")
    if sig.u is None:
        raise LogError("log.u: missing: identification needs the logged command (--u FIELD)")
    if sig.n_joints != 1:
        raise LogError(f"identify --model {kind}: one axis, got {sig.n_joints} joints "
                       f"({', '.join(sig.joints)}); map one with --joints or use --model robot")
    holdout = number("identify.holdout", holdout, ge=0.0, lt=0.9)
    if kind == "dc_motor":
        _motor_constants(prior)
    timing = fit_timing(sig.t, dt)
    cutoff = DEFAULT_CUTOFF_AXIS if cutoff is None else cutoff
    f = filtered_signals(sig.t, sig.q, sig.u, timing.dt, cutoff)
    split = int(round((1.0 - holdout) * f.t.size))
    if split < 3 * len(MODEL_COLUMNS[kind]):
        raise LogError(f"log: too few samples to fit ({split} after filtering and the held-out "
                       "part)")
    rows = slice(0, split)
    y_all = f.main(regressor(kind, f.q[:, 0], f.dq[:, 0], f.ddq[:, 0]))
    shift = best_delay(lambda s: _fit_at(y_all, f, kind, s, rows)[1], timing.dt)
    fit, _ = _fit_at(y_all, f, kind, shift, rows)
    u_all = f.command(shift)[:, 0]
    pred = y_all @ fit.theta
    test = slice(split, None)
    hold = float(nrmse(pred[test], u_all[test])[0]) if split < f.t.size else math.nan
    noise = sensor_noise(sig.q)[0]
    return AxisIdentification(
        kind=kind, fit=fit, physical=physical_parameters(kind, fit, prior),
        delay=max(shift - 0.5 * timing.dt, 0.0), noise=noise, timing=timing,
        holdout_nrmse=hold, fit_nrmse=float(nrmse(pred[rows], u_all[rows])[0]), cutoff=cutoff,
        holdout=holdout, filtered=f, split=split, prediction=pred, measured=u_all, signals=sig,
        prior=prior)
