"""The search space of ``rfpt tune``: which controller fields are tuned, and in what ranges.

Parameters (of an RFPT scenario's ``[controller]``):

``lambda``
    ``Lambda`` [1/s] of the prescription (eq. 14), searched in log space.
``kc_ac``
    The product ``K_c A_c`` [dimensionless] of the deformation (eq. 15), searched linearly;
    ``K_c`` stays the scenario's and ``A_c = kc_ac / K_c``.  Near the fixed point
    ``G' ~ 1 + B_c K_c A_c F'`` (eq. 21), so this product, not ``A_c`` alone, sets the
    contraction.
``tau``
    Time constant [s] of the compartments on position and velocity (eq. 22), log space.
``tau_acc``
    Time constant [s] of the compartments on the acceleration pair (docs/conventions.md §3.4),
    log space; only for the variants that filter (not ``exact_delay``).

``B_c`` is not searched: its sign is fixed by the convergence analysis
(``rfpt.analysis.recommend_deformation``, ``B_c = -sign(F')``; robots: the sign of the
eigenvalues of ``H^-1 H~``, ``rfpt.tune._robots``).

Robots (``n`` joints): every parameter is one number shared by all joints (the tuned scenario
writes it as a number, which the scenario reader broadcasts to every joint); a scenario with
per-joint values starts from their geometric mean.  One shared ``Lambda`` keeps the joints at
one closed-loop bandwidth and the search space four-dimensional whatever ``n``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate

PARAMETERS = ("lambda", "kc_ac", "tau", "tau_acc")
"""Names of the tunable parameters, in search order."""


@dataclass(frozen=True)
class ParamRange:
    """One searched parameter: ``name`` (one of ``PARAMETERS``), its range and start.

    ``start`` is the scenario's own value (evaluated as the first trial of a new study).
    """

    name: str
    low: float
    high: float
    log: bool
    start: float

    def suggest(self, trial: Any) -> float:
        """The value an optuna ``trial`` proposes for this parameter."""
        return float(trial.suggest_float(self.name, self.low, self.high, log=self.log))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "low": self.low, "high": self.high, "log": self.log,
                "start": self.start}


def shared(value: Any) -> float:
    """One number for a parameter given for all joints or per joint (a robot's per-joint
    values: their geometric mean, the start of the shared value)."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    return float(v[0]) if np.all(v == v[0]) else float(np.exp(np.mean(np.log(v))))


def start_values(controller: Any) -> dict[str, float]:
    """The tunable parameters of an RFPT controller config, as the scenario sets them (a
    robot's per-joint values as one shared number: ``shared``)."""
    tau_acc = controller.tau if controller.tau_acc is None else controller.tau_acc
    return {"lambda": shared(controller.lambda_),
            "kc_ac": float(controller.k_c * controller.a_c),
            "tau": shared(controller.tau), "tau_acc": shared(tau_acc)}


def default_ranges(start: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """Default ranges around the scenario's values: ``Lambda`` within 4x, ``tau`` and
    ``tau_acc`` within 8x, ``K_c A_c`` in ``[0.05, 2.5]`` (the simple map's ``|G'| < 1``
    needs ``K_c A_c |F'| < 2``; the constraint decides per trial)."""
    return {"lambda": (start["lambda"] / 4.0, start["lambda"] * 4.0),
            "kc_ac": (0.05, 2.5),
            "tau": (start["tau"] / 8.0, start["tau"] * 8.0),
            "tau_acc": (start["tau_acc"] / 8.0, start["tau_acc"] * 8.0)}


def parse_range(text: str) -> tuple[str, float, float]:
    """``NAME=LOW:HIGH`` (the ``--range`` option) as ``(name, low, high)``."""
    name, sep, rest = str(text).partition("=")
    lo_s, sep2, hi_s = rest.partition(":")
    if not sep or not sep2:
        raise _validate.ConfigError("--range", "NAME=LOW:HIGH", text)
    name = _validate.choice("--range", name.strip(), PARAMETERS)
    try:
        low, high = float(lo_s), float(hi_s)
    except ValueError:
        raise _validate.ConfigError(f"--range {name}", "LOW:HIGH with two numbers",
                                    rest) from None
    return name, low, high


def search_space(controller: Any, overrides: Mapping[str, tuple[float, float]] | None = None,
                 names: Iterable[str] | None = None) -> list[ParamRange]:
    """The searched parameters of an RFPT ``controller`` config (module docstring).

    Parameters
    ----------
    controller : RFPTConfig
    overrides : mapping, optional
        ``name -> (low, high)`` replacing the default range.
    names : iterable of str, optional
        Which parameters (default: all that apply to the variant).

    Raises
    ------
    ValueError
        For an unknown name, a non-finite bound, ``low > high`` or a bound ``<= 0`` (a start
        outside its range is allowed: it is then not evaluated as the first trial).
    """
    if type(controller).__name__ != "RFPTConfig":
        raise _validate.ConfigError("controller.kind", "'rfpt' (rfpt tune tunes the RFPT "
                                    "controller)", type(controller).__name__)
    start = start_values(controller)
    ranges = default_ranges(start)
    for name, (low, high) in dict(overrides or {}).items():
        name = _validate.choice("--range", name, PARAMETERS)
        low = _validate.number(f"--range {name}.low", low)
        high = _validate.number(f"--range {name}.high", high)
        if low > high:
            raise _validate.ConfigError(f"--range {name}", "LOW <= HIGH",
                                        f"{low:g}:{high:g}")
        ranges[name] = (low, high)
    if names is None:
        names = [n for n in PARAMETERS
                 if not (n == "tau_acc" and controller.variant == "exact_delay")]
    out = []
    for name in names:
        name = _validate.choice("parameter", name, PARAMETERS)
        low, high = ranges[name]
        log = name != "kc_ac"
        if low <= 0:
            raise _validate.ConfigError(f"--range {name}.low", "> 0", low)
        out.append(ParamRange(name, float(low), float(high), log, start[name]))
    return out


def overrides_for(params: Mapping[str, float], k_c: float, b_c: float) -> dict[str, Any]:
    """Scenario overrides (dotted paths) that set the tuned ``params`` and ``B_c``."""
    out: dict[str, Any] = {"controller.b_c": int(b_c)}
    if "lambda" in params:
        out["controller.lambda"] = float(params["lambda"])
    if "kc_ac" in params:
        out["controller.a_c"] = float(params["kc_ac"]) / float(k_c)
    if "tau" in params:
        out["controller.tau"] = float(params["tau"])
    if "tau_acc" in params:
        out["controller.tau_acc"] = float(params["tau_acc"])
    return out


def in_range(r: ParamRange, value: float) -> bool:
    """Whether ``value`` lies in ``r`` (the start is enqueued only then)."""
    return math.isfinite(value) and r.low <= value <= r.high
