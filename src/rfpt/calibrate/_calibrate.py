"""Healthy extremes of the guarded signals over many seeds, and the guard bounds they give.

The rule (``RULES``), the same for every variant, applied to that variant's own healthy
runs (the filtering of a variant changes the noise the deformation sees, so the bounds differ):

- ``max_jump = JUMP_MARGIN * max |y_k - (2 y_(k-1) - y_(k-2))| + quantum``: the largest
  distance of a healthy sample from the linear extrapolation of the last two (acceleration
  times dt^2, noise, quantization, timing jitter), with margin, plus one encoder count; when
  the timing skips cycles (``miss_probability > 0``) at least ``JUMP_MARGIN * max |dq_N| dt``
  (a skipped cycle doubles the sample spacing: the sample departs from the extrapolation by
  ``dq dt``, however rarely the calibration seeds caught one at full speed);
- ``max_deformation = DEFORMATION_MARGIN * max |q_def - q_des|``;
- ``growth_floor = GROWTH_FLOOR_FRACTION * max |q_def - q_des|`` and ``growth_cycles =
  max(2 L + 2, GROWTH_CYCLES)``, ``L`` the longest healthy run of cycles in which
  ``|q_def - q_des|`` grew while above that floor (the rule of
  ``rfpt.controllers._guards.growth_count``): sustained growth well inside the bound, which
  catches a slow drift of the iteration (a stuck actuator, a wrong ``B_c``) before it reaches
  ``max_deformation``;
- ``max_error = ERROR_MARGIN * max |e|``, ``e`` the controller's own error (``q_ref - q_used``:
  the aligned variant compares with the filtered nominal, as in the step);
- ``u_limit``: the actuator's limit when it has one (``pwm_max``, or the smaller of ``|u_min|``,
  ``u_max``), with ``max_saturated_cycles = max(2 x longest healthy saturated run,
  SATURATED_CYCLES_MIN)``; without a limit ``U_MARGIN * max |Q|`` and
  ``SATURATED_CYCLES_MIN``;
- ``rearm_cycles = ceil(REARM_TIME_CONSTANTS / (Lambda dt))``: a few time constants of the
  prescription (eq. 14) in the fallback before the adaptation re-arms.

Maxima are over every cycle of every seed (the start transient included), so a calibrated
guard never trips on the calibration runs; the margins cover seeds not seen (checked on 100
other seeds per shipped scenario by the tests).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from .._validate import integer
from ..controllers import DIAGNOSTIC_NAMES, Guards, RFPTConfig
from ..controllers._rfpt_config import (
    P_JOINTS,
    PJ_FILTER_QV,
    PJ_SIZE,
    VARIANT_DOUBLE_COMPARTMENT_ALIGNED,
    VARIANTS,
)
from ..sim import Faults
from ..sim._batch import run_spec, simulate_batch
from ..sim._loop import L_DQN, L_QN, L_T, L_U, L_Y, N_LOG_BASE, log_column

JUMP_MARGIN = 2.0
DEFORMATION_MARGIN = 2.0
GROWTH_FLOOR_FRACTION = 0.5
GROWTH_CYCLES = 3
ERROR_MARGIN = 2.0
U_MARGIN = 2.0
SATURATED_CYCLES_MIN = 10
REARM_TIME_CONSTANTS = 2.0
CALIBRATION_SEEDS_START = 1
"""Calibration runs use seeds ``1..N``; the false-alarm check uses others."""
MAX_SEEDS = 10_000
CHUNK = 10
"""Seeds per batch call (bounds the memory of the full-rate logs)."""

RULES = {
    "max_jump": f"{JUMP_MARGIN:g} x max |y_k - (2 y_(k-1) - y_(k-2))| (with skipped cycles at "
                f"least {JUMP_MARGIN:g} x max |dq_N| dt) + one encoder count",
    "max_deformation": f"{DEFORMATION_MARGIN:g} x max |q_def - q_des|",
    "growth_floor": f"{GROWTH_FLOOR_FRACTION:g} x max |q_def - q_des|",
    "growth_cycles": f"max(2 L + 2, {GROWTH_CYCLES}), L the longest healthy run of growth "
                     f"above growth_floor",
    "max_error": f"{ERROR_MARGIN:g} x max |e| (e = q_ref - q_used, the controller's error)",
    "u_limit": f"the actuator limit; without one {U_MARGIN:g} x max |Q|",
    "max_saturated_cycles": f"max(2 x longest healthy run of |Q| >= u_limit, "
                            f"{SATURATED_CYCLES_MIN})",
    "rearm_cycles": f"ceil({REARM_TIME_CONSTANTS:g} / (Lambda dt)): "
                    f"{REARM_TIME_CONSTANTS:g} time constants of eq. 14",
}
"""How each bound is derived (written into the TOML comments and calibration.json)."""

_DEF = N_LOG_BASE + DIAGNOSTIC_NAMES.index("ddq_def")
_DES = N_LOG_BASE + DIAGNOSTIC_NAMES.index("ddq_des")
_QUSED = N_LOG_BASE + DIAGNOSTIC_NAMES.index("q_used")
_FAULT = N_LOG_BASE + DIAGNOSTIC_NAMES.index("fault")


@dataclass(frozen=True)
class Calibration:
    """Healthy extremes per seed and the guards derived from them.

    Attributes
    ----------
    scenario : str
        Scenario name.
    variant : str
        RFPT variant the bounds belong to.
    seeds : list of int
        Calibration seeds.
    extremes : dict
        Per-seed maxima: ``jump``, ``deviation``, ``error``, ``u``, ``saturated_run``.
    guards : Guards
        The calibrated guards.
    """

    scenario: str
    variant: str
    seeds: list[int]
    extremes: dict[str, list[float]]
    guards: Guards
    actuator_limit: float | None = None
    quantum: float = 0.0
    notes: list[str] = field(default_factory=list)
    dt: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (calibration.json)."""
        ext = {}
        for k, v in self.extremes.items():
            a = np.array(v, dtype=float)  # (seeds,) or, n joints, (seeds, n)
            ext[k] = {"max": float(np.max(a)), "median": float(np.median(a)),
                      "per_seed": [x.tolist() if a.ndim > 1 else float(x) for x in a]}
            if a.ndim > 1:
                ext[k]["joint_max"] = a.max(axis=0).tolist()
        g = {n: _json_bound(getattr(self.guards, n)) for n in Guards.__dataclass_fields__}
        return {"scenario": self.scenario, "variant": self.variant, "seeds": self.seeds,
                "rules": RULES, "margins": {
                    "jump": JUMP_MARGIN, "deformation": DEFORMATION_MARGIN,
                    "growth_floor": GROWTH_FLOOR_FRACTION, "error": ERROR_MARGIN,
                    "u": U_MARGIN},
                "actuator_limit": self.actuator_limit, "quantum": self.quantum,
                "healthy_extremes": ext, "guards": g, "notes": list(self.notes)}


def _json_bound(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [_json_bound(x) for x in v]
    return v if math.isfinite(v) else "inf"


@njit(cache=True, error_model="numpy")
def _filtered(p: np.ndarray, off: int, u: np.ndarray) -> np.ndarray:
    """The double compartment of the step (eq. 22, 29, 30), at rest under ``u[0]``."""
    tau = 1.0 / p[off + 5]
    s1 = tau * u[0]
    s2 = tau * u[0]
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        a = p[off] * s1 + p[off + 3] * u[k]
        b = p[off + 1] * s1 + p[off + 2] * s2 + p[off + 4] * u[k]
        s1 = a
        s2 = b
        out[k] = s2 * p[off + 5]
    return out


@njit(cache=True, error_model="numpy")
def _longest_growth(deviation: np.ndarray, floor: float) -> int:
    """Longest count of ``rfpt.controllers._guards.growth_count`` over a healthy run."""
    count = 0
    longest = 0
    for k in range(1, deviation.shape[0]):
        if deviation[k] > floor and deviation[k] > deviation[k - 1]:
            count += 1
        else:
            count = 0
        longest = max(longest, count)
    return longest


def _longest_run(mask: np.ndarray) -> int:
    """Longest stretch of consecutive ``True``."""
    if not mask.any():
        return 0
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))


def actuator_limit(actuator: Any) -> float | None:
    """The actuator's output limit magnitude, or ``None`` when it has none."""
    if getattr(actuator, "pwm_max", 0) > 0:
        return float(actuator.pwm_max)
    lo, hi = float(actuator.u_min), float(actuator.u_max)
    if math.isfinite(lo) and math.isfinite(hi):
        return min(abs(lo), abs(hi))
    return None


def _joint_extremes(log: np.ndarray, j: int, p: np.ndarray, aligned: bool,
                    limit: float | None) -> dict[str, Any]:
    """Joint ``j``'s healthy extremes of one run's full-rate log (module docstring)."""
    y = log[:, log_column(L_Y, j)]
    qn = np.ascontiguousarray(log[:, log_column(L_QN, j)])
    ref = _filtered(p, P_JOINTS + j * PJ_SIZE + PJ_FILTER_QV, qn) if aligned else qn
    u = np.abs(log[:, log_column(L_U, j)])
    deviation = np.abs(log[:, log_column(_DEF, j)] - log[:, log_column(_DES, j)])
    return {"speed": float(np.max(np.abs(log[:, log_column(L_DQN, j)]))),
            "jump": float(np.max(np.abs(np.diff(y, 2)))) if y.size > 2 else 0.0,
            "deviation": float(np.max(deviation)), "deviation_series": deviation,
            "error": float(np.max(np.abs(ref - log[:, log_column(_QUSED, j)]))),
            "u": float(np.max(u)), "saturated": u >= limit if limit else None}


def calibrate(scenario: Any, seeds: int = 20, *, threads: int | None = None) -> Calibration:
    """Calibrate the guards of an RFPT scenario on ``seeds`` healthy runs (module docstring).

    A robot (``n`` joints): the per-joint bounds (``max_jump``, ``max_deformation``,
    ``max_error``, ``u_limit`` without an actuator limit) from each joint's own extremes, the
    growth floor from ``max_j |q_def_j - q_des_j|`` (the growth guard watches that maximum), a
    cycle saturated when any joint is; ``extremes`` then hold one list of ``n`` per seed.

    Parameters
    ----------
    scenario : Scenario
        An RFPT scenario; its own guards and faults are ignored (healthy, unguarded runs).
    seeds : int
        Number of seeds (``1..seeds``).
    threads : int, optional
        numba threads of the batch engine.
    """
    seeds = integer("--seeds", seeds, ge=1, le=MAX_SEEDS)
    cfg = scenario.controller
    if not isinstance(cfg, RFPTConfig):
        raise ValueError(f"controller.kind must be 'rfpt' to calibrate guards, got "
                         f"{type(cfg).__name__}")
    n = int(getattr(scenario, "n_joints", 1))
    healthy = dataclasses.replace(scenario, faults=Faults(),
                                  controller=dataclasses.replace(cfg, guards=Guards()))
    p = healthy.controller.pack()
    aligned = VARIANTS[cfg.variant] == VARIANT_DOUBLE_COMPARTMENT_ALIGNED \
        and cfg.filter_position
    limit = actuator_limit(scenario.actuator)
    quantum = float(getattr(scenario.sensor, "quantum", 0.0) or 0.0)
    seed_list = list(range(CALIBRATION_SEEDS_START, CALIBRATION_SEEDS_START + seeds))
    keys = ("jump", "deviation", "error", "u", "speed")
    per: dict[str, list[np.ndarray]] = {k: [] for k in keys}  # (n,) per seed
    saturated_run: list[float] = []
    deviations = []
    notes: list[str] = []
    for i in range(0, seeds, CHUNK):
        chunk = seed_list[i:i + CHUNK]
        res = simulate_batch([run_spec(healthy, s) for s in chunk], log_every=1,
                             threads=threads)
        for j, s in enumerate(chunk):
            log = res.log[j]
            log = log[np.isfinite(log[:, L_T])]
            faults = log[:, [log_column(_FAULT, k) for k in range(n)]]
            if np.any(faults != 0):
                raise ValueError(f"{scenario.name}: the healthy run of seed {s} raised fault "
                                 f"code {int(faults[faults != 0][0])} without guards; "
                                 f"calibrate a scenario that runs cleanly")
            joints = [_joint_extremes(log, k, p, aligned, limit) for k in range(n)]
            for k in keys:
                per[k].append(np.array([jx[k] for jx in joints]))
            deviations.append(np.max([jx["deviation_series"] for jx in joints], axis=0))
            saturated_run.append(float(_longest_run(np.any(
                [jx["saturated"] for jx in joints], axis=0))) if limit else 0.0)
    arr = {k: np.array(v) for k, v in per.items()}  # (seeds, n)
    jump = arr["jump"].max(axis=0)
    if float(getattr(scenario.timing, "miss_probability", 0.0) or 0.0) > 0.0:
        skipped = arr["speed"].max(axis=0) * float(cfg.dt)
        if np.any(skipped > jump):
            notes.append(f"timing skips cycles: max_jump from max |dq_N| dt = "
                         f"{_fmt_values(skipped)} (healthy max residual {_fmt_values(jump)})")
            jump = np.maximum(jump, skipped)
    dev = arr["deviation"].max(axis=0)
    floor = _round_up(GROWTH_FLOOR_FRACTION * float(dev.max()))
    growth_run = [float(_longest_growth(d, floor)) for d in deviations]
    growth_cycles = max(2 * int(max(growth_run)) + 2, GROWTH_CYCLES)
    err = arr["error"].max(axis=0)
    if limit is not None:
        u_limit: Any = float(limit)
        sat = max(2 * int(max(saturated_run)), SATURATED_CYCLES_MIN)
    else:
        u_limit = _joint_bound([_round_up(U_MARGIN * x) for x in arr["u"].max(axis=0)])
        sat = SATURATED_CYCLES_MIN
        notes.append("no actuator limit: u_limit from the healthy peak output")
    lam = max(np.atleast_1d(np.asarray(cfg.lambda_, dtype=float)))
    rearm = int(math.ceil(REARM_TIME_CONSTANTS / (lam * cfg.dt) - 1e-9))
    guards = Guards(max_jump=_joint_bound([_round_up(JUMP_MARGIN * x + quantum) for x in jump]),
                    max_deformation=_joint_bound([_round_up(DEFORMATION_MARGIN * x)
                                                  for x in dev]),
                    growth_floor=floor, growth_cycles=growth_cycles,
                    max_error=_joint_bound([_round_up(ERROR_MARGIN * x) for x in err]),
                    u_limit=u_limit, max_saturated_cycles=sat, rearm_cycles=max(rearm, 1))
    ext: dict[str, list[Any]] = {k: [_plain_joints(v) for v in arr[k]] for k in keys}
    ext["saturated_run"] = saturated_run
    ext["growth_run"] = growth_run
    return Calibration(scenario.name, cfg.variant, seed_list, ext, guards, limit, quantum,
                       notes, float(cfg.dt))


def _joint_bound(values: list[float]) -> float | tuple[float, ...]:
    """One joint: the number; ``n`` joints: one number per joint."""
    return float(values[0]) if len(values) == 1 else tuple(float(v) for v in values)


def _plain_joints(v: np.ndarray) -> float | list[float]:
    return float(v[0]) if v.size == 1 else [float(x) for x in v]


def _fmt_values(v: Any) -> str:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    return f"{a[0]:.4g}" if a.size == 1 else "[" + ", ".join(f"{x:.4g}" for x in a) + "]"


def _round_up(x: float) -> float:
    """``x`` rounded up to 3 significant digits (readable bounds, never below ``x``)."""
    if not (math.isfinite(x) and x > 0):
        return x if x > 0 else math.inf
    e = math.floor(math.log10(x)) - 2
    return float(f"{math.ceil(x / 10.0**e - 1e-9) * 10.0**e:.6g}")


def _fmt(x: Any) -> str:
    """A bound in TOML: a number, or a list of one per joint."""
    if isinstance(x, tuple | list):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return repr(float(f"{x:.6g}")) if math.isfinite(x) else "inf"


def _joint_max(values: list[Any]) -> Any:
    """The maximum over the seeds (per joint for lists of per-joint values)."""
    a = np.array(values, dtype=float)
    return float(a.max()) if a.ndim == 1 else a.max(axis=0)


def guards_table(cal: Calibration) -> str:
    """The ``[controller.guards]`` TOML table, each bound commented with its derivation."""
    g, e = cal.guards, {k: _joint_max(v) for k, v in cal.extremes.items()}
    n = len(cal.seeds)
    src = f"{n} healthy seeds"
    lines = [
        f"[controller.guards]              # rfpt calibrate: {src} "
        f"({cal.seeds[0]}..{cal.seeds[-1]}), variant {cal.variant} (docs/guards.md)",
        f"max_jump = {_fmt(g.max_jump)}"
        f"  # {RULES['max_jump']}: healthy max {_fmt_values(e['jump'])}, max |dq_N| dt "
        f"{_fmt_values(e['speed'] * cal.dt)}, count {cal.quantum:.4g}",
        f"max_deformation = {_fmt(g.max_deformation)}"
        f"  # {RULES['max_deformation']}: healthy max {_fmt_values(e['deviation'])}",
        f"growth_floor = {_fmt(g.growth_floor)}"
        f"  # {RULES['growth_floor']}",
        f"growth_cycles = {g.growth_cycles}"
        f"  # {RULES['growth_cycles']}: L = {int(e['growth_run'])}",
        f"max_error = {_fmt(g.max_error)}"
        f"  # {RULES['max_error']}: healthy max {_fmt_values(e['error'])}",
        f"u_limit = {_fmt(g.u_limit)}"
        f"  # {RULES['u_limit']}: healthy max |Q| {_fmt_values(e['u'])}",
        f"max_saturated_cycles = {g.max_saturated_cycles}"
        f"  # {RULES['max_saturated_cycles']}: healthy longest {int(e['saturated_run'])}",
        f"rearm_cycles = {g.rearm_cycles}  # {RULES['rearm_cycles']}",
    ]
    return "\n".join(lines) + "\n"


_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-\"' ]+?)\s*\]\]?\s*(#.*)?$")


def with_guards_table(text: str, table: str) -> str:
    """TOML ``text`` with its ``[controller.guards]`` table (if any) replaced by ``table``,
    placed after the last ``[controller...]`` table."""
    lines = text.splitlines()
    out: list[str] = []
    skipping = False
    for line in lines:
        m = _HEADER.match(line)
        if m:
            skipping = m.group(1).replace(" ", "") == "controller.guards"
        if not skipping:
            out.append(line)
    # insert before the first header after the controller tables
    insert_at, in_controller = len(out), False
    for i, line in enumerate(out):
        m = _HEADER.match(line)
        if not m:
            continue
        name = m.group(1).replace(" ", "")
        if name == "controller" or name.startswith("controller."):
            in_controller = True
        elif in_controller:
            insert_at = i
            break
    while insert_at > 0 and out[insert_at - 1].strip() == "":
        insert_at -= 1
    block = ["", *table.rstrip("\n").splitlines()]
    if insert_at == len(out):
        block.append("")
    merged = out[:insert_at] + block + [x for x in out[insert_at:]]
    return "\n".join(merged).rstrip("\n") + "\n"


def write_calibration(cal: Calibration, source_text: str, out: str | Path,
                      filename: str) -> dict[str, Path]:
    """Write ``out/filename`` (the scenario with the calibrated guards) and
    ``out/calibration.json`` (the folder replaced as a whole when both are written:
    rfpt._output)."""
    from .._output import output_folder, write_text

    out = Path(out)
    filename = Path(filename).name  # a file name only: it stays inside out
    with output_folder(out, command="rfpt calibrate") as folder:
        write_text(folder / filename, with_guards_table(source_text, guards_table(cal)))
        write_text(folder / "calibration.json", json.dumps(cal.to_dict(), indent=2) + "\n")
    return {"scenario": out / filename, "calibration": out / "calibration.json"}
