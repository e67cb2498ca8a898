"""The fault table: a scenario under each fault kind at a few severities, per RFPT variant.

Definitions (also in ``docs/faults.md``); ``k0`` is the fault's first cycle, ``k1`` the first
cycle after it (for the persistent ``encoder_counts`` offset, ``k1 = k0``: the offset is a step
that never ends), ``e = q_N - q`` on the true position, and the *reference* is the fault-free
run of the same scenario, variant and seed:

- **output_finite**: the controller's command and the plant's input are finite in every cycle.
- **max_abs_output**: ``max |u_applied|`` over the run (the input the plant received).
- **fault_flagged**: the controller raised a fault code (any code of ``FAULT_REASONS``) in a
  cycle ``k_f <= k < max(k_f + FLAG_WINDOW, k1)`` (``FLAG_WINDOW = 50`` cycles: within 50
  cycles of the start, or while the fault still acts) in which the reference run raised none;
  ``k_f`` is the first cycle the fault acts (for seeded spikes, the first spike) or, for
  ``overrun``, the first cycle the controller runs again (it cannot flag a cycle in which it
  does not run).  **flag_delay_cycles** counts from ``k_f``; **why_not_flagged** (rows not
  flagged) compares the fault with the guard bounds and the healthy noise.
- **recovered**: with the band ``B = BAND_FACTOR * max |e_ref|`` over ``[t(k1), T]``
  (``BAND_FACTOR = 2``; plus the offset ``|counts * quantum|`` for ``encoder_counts``, which the
  controller cannot see), ``|e|`` is within ``B`` in every cycle from some ``k_r >= k1`` to the
  end of the run, and that final stretch lasts at least ``MIN_HOLD = 1 s``.  The run must not
  have diverged.
- **recovery_time_s**: ``t(k_r) - t(k1)``, ``k_r`` the first cycle of that final stretch;
  ``None`` when not recovered.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as check
from .._progress import start_bar
from ..controllers import DIAGNOSTIC_NAMES, FAULT_REASONS, Guards
from ..sim import Actuator, Faults, InjectedFault
from ..sim._batch import BatchResult, run_spec, simulate_batch
from ..sim._faults import F_START
from ..sim._loop import L_DQN, L_Q, L_QN, L_T, L_U, L_UA, M_DIVERGED, N_LOG_BASE, log_column
from ..sim._simulate import log_bytes

VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned")
FLAG_WINDOW = 50
"""Cycles after the fault's start within which a fault code counts as flagging it."""
BAND_FACTOR = 2.0
"""Recovery band: this many times the reference run's max |e| after the fault."""
MIN_HOLD = 1.0
"""Seconds the error must stay within the band, to the end of the run, to count as recovered."""
WINDOW_CYCLES = 50
"""Length of the magnitude faults (stuck) and of the spike window [cycles]."""
SPIKES = 3
"""Seeded spikes per spike case."""
DIVERGED_ERROR_BOUND = 1.0e3
"""Error bound of the fault runs (position units): beyond it a run counts as diverged."""

_F = DIAGNOSTIC_NAMES.index("fault")


@dataclass(frozen=True)
class FaultCase:
    """A fault kind at a severity: what the severity means and the event it gives."""

    fault: str
    severity: float
    unit: str
    event: InjectedFault


SEVERITIES: dict[str, tuple[tuple[float, ...], str]] = {
    "dropout": ((5, 20, 50), "cycles without a new sample"),
    "stuck": ((0.0, 0.1, 1.0), "stuck value minus the true position at the start, in "
                               "trajectory amplitudes (50 cycles)"),
    "spike": ((0.01, 0.1, 1.0), "spike magnitude in trajectory amplitudes (3 seeded spikes in "
                                "50 cycles)"),
    "encoder_counts": ((1, 10, 100), "encoder counts lost (persistent offset)"),
    "nonfinite": ((1, 5, 20), "cycles of NaN samples"),
    "actuator_stuck": ((10, 50, 200), "cycles with the actuator stuck at 0"),
    "actuator_saturated": ((10, 50, 200), "cycles with the actuator at its upper limit"),
    "overrun": ((2, 10, 50), "consecutive missed cycles"),
}
"""Default severities of the fault table per kind, and what the number means."""


def joint_amplitude(trajectory: Any, j: int = 0, duration: float = 10.0) -> float:
    """Joint ``j``'s trajectory amplitude (a trajectory without one: half the range of its
    positions over ``duration``), 1 when that is 0."""
    amp = getattr(trajectory, "amplitude", None)
    if amp is not None:
        a = np.atleast_1d(np.asarray(amp, dtype=float))
        value = abs(float(a[j if a.size > 1 else 0]))
    else:
        q = np.asarray(trajectory.sample(np.linspace(0.0, duration, 2001))[0]).reshape(2001, -1)
        value = 0.5 * float(np.ptp(q[:, j]))
    return value or 1.0


def fault_cases(scenario: Any, start: float, reference_q: Callable[[float], float],
                kinds: Sequence[str] | None = None, joint: int = 0
                ) -> tuple[list[FaultCase], list[str]]:
    """The fault cases for ``scenario`` starting at ``start`` [s], and notes on skipped kinds.

    ``reference_q(t)`` is the true position of the fault-free run at ``t`` (for ``stuck``);
    ``joint``: the joint the faults act on (a robot; its amplitude scales the magnitudes).
    """
    dt = float(scenario.controller.dt)
    amp = joint_amplitude(scenario.trajectory, joint, float(scenario.duration))
    act = scenario.actuator
    notes = []
    cases: list[FaultCase] = []
    for kind in kinds or SEVERITIES:
        if kind not in SEVERITIES:
            raise ValueError(f"--kinds: unknown fault kind {kind!r}; known: {sorted(SEVERITIES)}")
        sev, unit = SEVERITIES[kind]
        if kind == "encoder_counts" and not scenario.sensor.quantum > 0:
            notes.append("encoder_counts: skipped, the scenario's sensor has no encoder quantum")
            continue
        if kind == "actuator_saturated" and not _limited(act):
            notes.append("actuator_saturated: skipped, the scenario's actuator has no finite "
                         "limit (give --actuator-limit)")
            continue
        for s in sev:
            if kind in ("dropout", "nonfinite", "actuator_stuck", "actuator_saturated",
                        "overrun"):
                ev = InjectedFault(kind, start, duration=s * dt,
                                   value=1.0 if kind == "actuator_saturated" else
                                   (0.0 if kind == "actuator_stuck" else math.nan),
                                   joint=joint)
            elif kind == "stuck":
                ev = InjectedFault(kind, start, duration=WINDOW_CYCLES * dt,
                                   value=reference_q(start) + s * amp, joint=joint)
            elif kind == "spike":
                ev = InjectedFault(kind, start, duration=WINDOW_CYCLES * dt, value=s * amp,
                                   count=SPIKES, joint=joint)
            else:  # encoder_counts
                ev = InjectedFault(kind, start, value=float(s), joint=joint)
            cases.append(FaultCase(kind, float(s), unit, ev))
    return cases, notes


def why_not_flagged(kind: str, severity: float, scenario: Any, ref_log: np.ndarray,
                    k_on: int, joint: int = 0) -> str:
    """Why a fault at this severity is below what the guards can tell from the healthy run's
    motion and noise (numbers from the reference run at the fault's start, on the faulted
    ``joint``)."""
    g = getattr(scenario.controller, "guards", None)
    if g is None or not g.active:
        return "the scenario carries no guards ([controller.guards]; rfpt calibrate)"
    dt = float(scenario.controller.dt)
    k = min(max(k_on, 0), ref_log.shape[0] - 1)
    v = abs(float(ref_log[k, log_column(L_DQN, joint)]))
    ddq = ref_log[:, log_column(N_LOG_BASE + DIAGNOSTIC_NAMES.index("ddq_raw"), joint)]
    ddq_noise = float(np.nanstd(np.diff(ddq[np.isfinite(ddq)]))) / math.sqrt(2.0)
    amp = joint_amplitude(scenario.trajectory, joint, float(scenario.duration))
    max_jump = g.joint_bound("max_jump", joint)
    max_def = g.joint_bound("max_deformation", joint)
    if kind in ("spike", "stuck", "encoder_counts"):
        jump = severity * (scenario.sensor.quantum if kind == "encoder_counts" else amp)
        return (f"a jump of {jump:.3g} is below max_jump = {max_jump:.3g} (the healthy "
                f"sample-to-sample change, motion and noise, with margin), and the "
                f"deformation it causes stays inside max_deformation = "
                f"{max_def:.3g} and below sustained growth")
    if kind in ("dropout", "overrun"):
        n = int(severity)
        return (f"{n} held or missed cycles at |dq_N| = {v:.3g}: a held sample departs from "
                f"the extrapolation by about {v * dt:.3g} and the sample after the gap by "
                f"about {v * n * dt:.3g}, against max_jump = {max_jump:.3g}; the frozen "
                f"estimates move q_def less than the healthy noise of the realized "
                f"acceleration (about {ddq_noise:.3g} per cycle)")
    if kind in ("actuator_stuck", "actuator_saturated"):
        u = abs(float(ref_log[k, log_column(L_U, joint)]))
        return (f"the input differs from the command by about {u:.3g} at the start, a "
                f"change of the realized acceleration below its healthy noise (about "
                f"{ddq_noise:.3g} per cycle) for {int(severity)} cycles, so the deformation "
                f"stays inside its bounds (max_deformation = {max_def:.3g}, growth "
                f"above {g.growth_floor:.3g} for {g.growth_cycles} cycles)")
    return "no guard watches this fault"


def _limited(act: Actuator) -> bool:
    return act.pwm_max > 0 or (math.isfinite(act.u_min) and math.isfinite(act.u_max))


def with_variant(scenario: Any, variant: str) -> Any:
    """The scenario with another RFPT variant."""
    return dataclasses.replace(scenario,
                               controller=dataclasses.replace(scenario.controller,
                                                              variant=variant))


def _columns(log: np.ndarray, column: int, n_joints: int) -> np.ndarray:
    """Column ``column`` of every joint, ``(N, n)`` (one axis ``(N, 1)``)."""
    return log[:, [log_column(column, j) for j in range(n_joints)]]


def _cycle_codes(log: np.ndarray, n_joints: int) -> np.ndarray:
    """The fault code of every cycle: the largest over the joints (a NaN row stays NaN)."""
    codes = _columns(log, N_LOG_BASE + _F, n_joints)
    if n_joints == 1:
        return codes[:, 0]
    return np.where(np.isfinite(codes), codes, 0.0).max(axis=1) * np.where(
        np.isfinite(codes[:, 0]), 1.0, np.nan)


def _worst_error(log: np.ndarray, n_joints: int) -> np.ndarray:
    """``max_j |q_N,j - q_j|`` of every cycle (one axis: ``|e|``)."""
    e = np.abs(_columns(log, L_QN, n_joints) - _columns(log, L_Q, n_joints))
    return e[:, 0] if n_joints == 1 else e.max(axis=1)


def evaluate(log: np.ndarray, ref_log: np.ndarray, k0: int, k1: int, dt: float,
             offset: float, diverged: bool, k_flag: int | None = None,
             n_joints: int = 1) -> dict[str, Any]:
    """The table's columns for one faulted run (``log``) against its reference run
    (``k_flag``: first cycle of the flag window, default ``k0``); ``n_joints`` joints: the
    fault code of a cycle is the largest of the joints', the error the worst joint's, the
    outputs every joint's."""
    n = int(np.count_nonzero(np.isfinite(log[:, L_T])))
    log = log[:n]
    u_cmd, u_app = _columns(log, L_U, n_joints), _columns(log, L_UA, n_joints)
    finite = bool(np.all(np.isfinite(u_cmd)) and np.all(np.isfinite(u_app)))
    codes = _cycle_codes(log, n_joints)
    ref_codes = _cycle_codes(ref_log, n_joints)
    kf = k0 if k_flag is None else int(k_flag)
    stop = min(max(kf + FLAG_WINDOW, k1), n, ref_log.shape[0])
    window = codes[kf:stop]
    # a code counts only where the fault-free run raised none (a guard that already tripped
    # there, e.g. a permanent fallback, does not flag this fault)
    hits = np.flatnonzero((window != 0) & ~(ref_codes[kf:stop] != 0))
    first_code = int(window[hits[0]]) if hits.size else 0
    e = _worst_error(log, n_joints)
    e_ref = _worst_error(ref_log, n_joints)
    band = BAND_FACTOR * float(np.max(e_ref[k1:])) + abs(offset) if k1 < e_ref.shape[0] \
        else math.nan
    recovered, t_rec = False, None
    n_total = ref_log.shape[0]
    if not diverged and n == n_total and k1 < n:
        outside = np.flatnonzero(~(e[k1:] <= band))
        k_r = k1 + (int(outside[-1]) + 1 if outside.size else 0)
        if (n - k_r) * dt >= MIN_HOLD:
            recovered, t_rec = True, (k_r - k1) * dt
    during = e[k0:max(k1, k0 + 1)]
    return {
        "output_finite": finite,
        "max_abs_output": float(np.max(np.abs(u_app))) if n else math.nan,
        "max_abs_command": float(np.max(np.abs(u_cmd))) if n else math.nan,
        "fault_flagged": bool(hits.size),
        "flag_delay_cycles": int(hits[0]) if hits.size else None,
        "flag_code": first_code,
        "flag_reason": FAULT_REASONS.get(first_code, f"fault code {first_code}")
        if first_code else None,
        "recovered": recovered,
        "recovery_time_s": t_rec,
        "band": band,
        "max_error_during": float(np.max(during)) if during.size else math.nan,
        "max_error_after": float(np.max(e[k1:])) if k1 < n else math.nan,
        "diverged": bool(diverged),
    }


def fault_table(scenario: Any, *, variants: Sequence[str] = VARIANTS, start: float = 3.0,
                duration: float | None = 6.0, kinds: Sequence[str] | None = None,
                seed: int | None = None, actuator_limit: float | None = None,
                threads: int | None = None, joints: Sequence[int] | None = None
                ) -> tuple[list[dict[str, Any]], list[str]]:
    """Run the fault table of ``scenario`` (module docstring); ``(rows, notes)``.

    A robot (``n`` joints): every fault acts on one joint (``joints``, default every joint; a
    row per joint, its ``joint`` key); the flag is any joint's fault code, the error and the
    recovery band the worst joint's.

    Parameters
    ----------
    scenario : Scenario
        An RFPT scenario (its own ``[faults]`` are replaced by each case's).
    variants : sequence of str
        RFPT variants to run.
    start : float
        Start of every fault [s].
    duration : float, optional
        Simulated time per run [s] (default 6 s; ``None``: the scenario's).
    seed : int, optional
        Noise seed (default: the scenario's).
    actuator_limit : float, optional
        Symmetric limits ``[-U, U]`` for a scenario whose actuator has none (needed by
        ``actuator_saturated``).
    joints : sequence of int, optional
        The joints the faults act on (a robot; default all).
    """
    n_joints = int(getattr(scenario, "n_joints", 1))
    if joints is None:
        joints = list(range(n_joints))
    joints = [check.integer("--joints", j, ge=0, le=n_joints - 1) for j in joints]
    if not joints:
        raise ValueError("--joints: give at least one joint")
    if duration is not None:
        duration = check.number("--duration", duration, gt=0.0, unit="s")
        cycles = int(round(duration / float(scenario.controller.dt)))
        check.fits_in_memory("--duration", duration,
                             4 * log_bytes(cycles, 1, int(getattr(scenario, "n_joints", 1))),
                             f"the time series of its runs, {cycles} cycles each")
        scenario = dataclasses.replace(scenario, duration=duration)
    dt = float(scenario.controller.dt)
    if not (isinstance(start, int | float) and 0 <= start and start + MIN_HOLD + 0.5 <
            scenario.duration):
        raise ValueError(f"--start must be in [0, duration - {MIN_HOLD + 0.5:g} s] (room to "
                         f"recover), got {start!r} with duration {scenario.duration:g} s")
    if actuator_limit is not None:
        actuator_limit = check.number("--actuator-limit", actuator_limit, gt=0.0)
        if scenario.actuator.pwm_max > 0:
            raise ValueError("--actuator-limit: the scenario has a PWM drive (limit pwm_max)")
        scenario = dataclasses.replace(scenario, actuator=dataclasses.replace(
            scenario.actuator, u_min=-float(actuator_limit), u_max=float(actuator_limit)))
    if not hasattr(scenario.controller, "variant"):
        raise ValueError(f"rfpt faults: the scenario's controller must be RFPT, got "
                         f"{type(scenario.controller).__name__}")
    for v in variants:
        if v not in VARIANTS:
            raise ValueError(f"--variants: unknown variant {v!r}; known: {list(VARIANTS)}")
    seed = int(scenario.seed if seed is None else seed)
    healthy = {v: dataclasses.replace(with_variant(scenario, v), faults=Faults())
               for v in variants}
    own = scenario.controller.variant
    pre_notes: list[str] = []
    if scenario.controller.guards.active:
        for v in variants:
            if v != own:  # guards are calibrated per variant (rfpt calibrate)
                healthy[v] = dataclasses.replace(healthy[v], controller=dataclasses.replace(
                    healthy[v].controller, guards=Guards()))
        others = [v for v in variants if v != own]
        if others:
            pre_notes.append(f"the scenario's guards are calibrated for {own}; "
                             f"{', '.join(others)} run without guards (rfpt calibrate a "
                             f"scenario of that variant)")
    refs = simulate_batch([run_spec(healthy[v], seed, DIVERGED_ERROR_BOUND) for v in variants],
                          log_every=1, threads=threads)
    ref_log = {v: refs.log[i] for i, v in enumerate(variants)}
    runs, meta = [], []
    notes: list[str] = []
    k_start = int(math.ceil(start / dt - 1e-9))
    for v in variants:
        for j in joints:
            q_start = float(ref_log[v][k_start, log_column(L_Q, j)])
            cases, notes = fault_cases(scenario, start, lambda t, q=q_start: q, kinds, j)
            for c in cases:
                sc = dataclasses.replace(healthy[v], faults=Faults((c.event,), seed=seed))
                runs.append(run_spec(sc, seed, DIVERGED_ERROR_BOUND))
                meta.append((v, c))
    bar = start_bar(len(runs), "faults", unit="run")  # in parts, for the progress bar
    step = max(16, -(-len(runs) // 20))
    parts = []
    for i in range(0, len(runs), step):
        parts.append(simulate_batch(runs[i:i + step], log_every=1, threads=threads))
        bar.update(len(parts[-1]))
    bar.close()
    res = BatchResult(np.concatenate([p.metrics_array for p in parts]),
                      np.concatenate([p.final_state for p in parts]),
                      np.concatenate([p.log for p in parts]), 1) if parts else \
        simulate_batch([], log_every=1)
    rows = []
    for i, (v, c) in enumerate(meta):
        k0, k1f = c.event.cycles(dt)
        k1 = k0 if math.isinf(k1f) else int(k1f)
        sched = Faults((c.event,), seed=seed).schedule(
            dt, int(round(scenario.duration / dt)), scenario.sensor.quantum,
            scenario.actuator.pack())
        k_on = int(np.min(sched[:, F_START])) if sched.shape[0] else k0
        k_flag = k1 if c.fault == "overrun" else k_on
        offset = c.event.value * scenario.sensor.quantum if c.fault == "encoder_counts" else 0.0
        row = {"fault": c.fault, "severity": c.severity, "variant": v}
        if n_joints > 1:
            row["joint"] = int(c.event.joint)
        row.update(evaluate(res.log[i], ref_log[v], k0, k1, dt, offset,
                            bool(res.metrics_array[i][M_DIVERGED]), k_flag, n_joints))
        if not row["fault_flagged"]:
            row["why_not_flagged"] = why_not_flagged(c.fault, c.severity, healthy[v],
                                                     ref_log[v], k_flag, int(c.event.joint))
        rows.append(row)
    return rows, pre_notes + notes
