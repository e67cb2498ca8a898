"""The PIL/HIL session: one loop for one axis and for robots (a plant of ``n`` joints, one
frame for all joints a cycle) over a ``HostLink``.

The host simulates the plant (``HostPlant``), sends each cycle's sample
and nominal values to the target and applies the command it answers.  Lockstep: the host waits
for each answer (wall time does not matter), so the run is deterministic and, in the double
build, equal to ``rfpt.simulate``'s closed loop.  Real time: cycles start at ``k dt`` on
the wall clock; an answer that misses its deadline (the next tick) is not applied, and the
measured round-trip times and start jitter are recorded and fed back into the simulator's
timing model (``rfpt.sim.Timing``) for an offline comparison.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as v
from ..controllers._common import D_FAULT
from ..sim import N_METRICS, SimulationResult, Timing, simulate
from ..sim._loop import (
    JOINT_LOG_SIZE,
    L_DDQ,
    L_DDQN,
    L_DQ,
    L_DQN,
    L_Q,
    L_QN,
    L_T,
    L_U,
    L_UA,
    L_Y,
    M_DIVERGED,
    M_DIVERGED_AT,
    M_FIRST_FAULT_AT,
    M_FIRST_FAULT_CODE,
    M_INPUT_TOTAL_VARIATION,
    M_MAX_ERROR,
    M_N_FAULTS,
    M_SS_MAX_ERROR,
    M_STEPS,
    M_SUM_SQ_ERROR,
    M_SUM_SQ_INPUT,
    N_JOINT_METRICS,
    N_LOG_BASE,
    init_metrics,
    n_log,
    n_metrics,
)
from . import _protocol as proto
from ._plant import HostPlant
from ._session import (
    LOCKSTEP_TIMEOUT_S,
    HostLink,
    LinkError,
    LinkFaults,
    LinkStats,
    TargetSilent,
)


@dataclass
class PilRun:
    """Result of one PIL/HIL run."""

    mode: str
    result: SimulationResult
    stats: LinkStats
    info: proto.Info
    rtt_us: np.ndarray
    """Round-trip time of each answered cycle [us] (send to arrival; late answers too)."""
    start_jitter_us: np.ndarray
    """Real time: lateness of each cycle's start against its tick [us]."""
    target_cycles: np.ndarray
    """Target clock ticks of each answered cycle (its own cycle time)."""
    stopped: str = ""
    reference: SimulationResult | None = None
    offline: dict[str, Any] | None = None
    updates: list[dict[str, Any]] = field(default_factory=list)
    """``--set``: each parameter update and what became of it."""
    loop_seconds: float = 0.0
    """Wall time of the cycles (the loop alone: no build, boot or reference run) [s]."""
    reference_updated: tuple[np.ndarray, np.ndarray] | None = None
    """With updates the target applied: ``(q, u)`` of the Python closed loop whose
    ``rfpt.Controller.update`` runs at the same cycles (the reference then)."""

    @property
    def cycles(self) -> int:
        return int(self.result.metrics_array[M_STEPS])

    def deviation(self) -> tuple[float, float]:
        """``(max |q_PIL - q_sim|, that / max |q_sim|)`` against the Python closed loop."""
        if self.reference is None:
            return math.nan, math.nan
        n = self.cycles
        q = self.result.q[:n]
        q_ref = self.reference.q[:n] if self.reference_updated is None else \
            self.reference_updated[0][:n]
        dev = float(np.max(np.abs(q - q_ref))) if n else 0.0
        scale = float(np.max(np.abs(q_ref))) if n else 0.0
        return dev, dev / scale if scale > 0 else dev

    def command_comparison(self) -> dict[str, Any]:
        """The commands against the reference's (the updated Python loop's with updates,
        else ``rfpt.simulate``'s): the largest deviation, each joint's, and whether every one
        is bit-equal (every joint, every cycle)."""
        if self.reference is None and self.reference_updated is None:
            return {}
        n = self.cycles
        u = np.asarray(self.result.u_command[:n], dtype=float)
        u_ref = np.asarray(self.reference_updated[1] if self.reference_updated is not None
                           else self.reference.u_command, dtype=float)[:n]
        if u.shape != u_ref.shape:
            return {"max_abs_command_deviation_vs_reference": math.nan,
                    "commands_bit_equal": False}
        per_joint = np.max(np.abs(u - u_ref).reshape(n, -1), axis=0) if n else \
            np.zeros(1)
        return {"max_abs_command_deviation_vs_reference":
                float(np.max(np.abs(u - u_ref))) if n else 0.0,
                "max_abs_command_deviation_per_joint": [float(x) for x in per_joint],
                "commands_bit_equal": bool(np.array_equal(u.view(np.int64),
                                                          u_ref.view(np.int64)))}

    def summary(self) -> dict[str, Any]:
        """The content of ``pil.json``."""
        dev, rel = self.deviation()
        out: dict[str, Any] = {
            "mode": self.mode,
            "cycles": self.cycles,
            "n_joints": self.result.n_joints,
            **link_fields(self.stats, self.info, self.rtt_us, self.target_cycles, dev, rel),
            "loop_seconds": self.loop_seconds,
            "cycles_per_second": self.cycles / self.loop_seconds if self.loop_seconds > 0
            else math.nan,
            "stopped": self.stopped,
            "metrics": self.result.metrics().to_dict(),
            "reference": "rfpt.simulate: the scenario's ideal fixed-cycle closed loop, same "
                         "seed (timing effects and faults off)",
        }
        if self.reference is not None:
            out["reference_metrics"] = self.reference.metrics().to_dict()
        if self.updates:
            out["parameter_updates"] = self.updates
        if self.reference_updated is not None:
            out["reference"] = ("the Python closed loop (rfpt.Controller, rfpt.pil.HostPlant) "
                                "with Controller.update at the cycles the target applied the "
                                "updates; reference_metrics: rfpt.simulate without them")
        out.update(self.command_comparison())
        if self.start_jitter_us.size:
            j = self.start_jitter_us
            out["start_jitter_us_median"] = float(np.median(j))
            out["start_jitter_us_p99"] = float(np.percentile(j, 99))
        if self.offline is not None:
            out["offline"] = self.offline
        return out


def link_fields(s: LinkStats, info: proto.Info, rtt: np.ndarray, target_cycles: np.ndarray,
                dev: float, rel: float) -> dict[str, Any]:
    """The link's part of ``pil.json``: frames, losses, CRC errors, the deviation from the
    reference run, round-trip times [us], the target and its own cycle time [us], injected
    faults and the counters of ``LinkStats``."""
    us_per_tick = 1e6 / info.clock_hz if info.clock_hz else math.nan
    return {
        "frames_sent": s.frames_sent,
        "frames_lost": s.frames_lost,
        "crc_errors": s.crc_errors,
        "max_abs_deviation_vs_simulation": dev,
        "max_rel_deviation_vs_simulation": rel,
        "rtt_us_median": float(np.median(rtt)) if rtt.size else math.nan,
        "rtt_us_p99": float(np.percentile(rtt, 99)) if rtt.size else math.nan,
        "rtt_us_max": float(np.max(rtt)) if rtt.size else math.nan,
        "target": {"precision": info.precision, "n_joints": info.n_joints,
                   "clock_hz": info.clock_hz, "dt": info.dt, "fingerprint": info.fingerprint,
                   "protocol_version": proto.VERSION},
        "target_cycle_us_median": float(np.median(target_cycles) * us_per_tick)
        if target_cycles.size else math.nan,
        "target_cycle_us_max": float(np.max(target_cycles) * us_per_tick)
        if target_cycles.size else math.nan,
        "injected": dict(s.injected),
        "target_rejected": s.target_rejected,
        "host_rejected": s.host_rejected,
        "stale_replies": s.stale_replies,
        "duplicate_replies": s.duplicate_replies,
        "gap_replies": s.gap_replies,
        "timeouts": s.timeouts,
        "deadline_misses": s.deadline_misses,
        "host_overruns": s.host_overruns,
        "busy_skips": s.busy_skips,
        "late_applied": s.late_applied,
    }


def _running_sum(x: np.ndarray) -> float:
    """The sum of ``x`` in order, one term after the other (as the compiled loop accumulates:
    the same bits; ``np.sum`` adds pairwise)."""
    return float(np.cumsum(x)[-1]) if x.size else 0.0


def _metrics(log: np.ndarray, n: int, n_joints: int, diverged_at: float, n_faults: int,
             first_fault: tuple[float, int]) -> np.ndarray:
    """The loop's metrics array (layout ``M_*`` of the compiled loop, then each joint's five
    accumulators; the first five entries the worst joint's) of ``n`` logged cycles."""
    m = np.zeros(n_metrics(n_joints))
    init_metrics(m)
    m[M_STEPS] = n
    if n:
        for j in range(n_joints):
            o = j * JOINT_LOG_SIZE
            e = np.abs(log[:n, o + L_QN] - log[:n, o + L_Q])
            ua = log[:n, o + L_UA]
            ss = e[n // 2:] if diverged_at < 0 else e[log.shape[0] // 2:n]
            acc = (float(np.max(e)), float(np.max(ss)) if ss.size else 0.0,
                   _running_sum(e * e), _running_sum(ua * ua),
                   _running_sum(np.abs(np.diff(ua))))
            m[N_METRICS + j * N_JOINT_METRICS:N_METRICS + (j + 1) * N_JOINT_METRICS] = acc
        for i, at in enumerate((M_MAX_ERROR, M_SS_MAX_ERROR, M_SUM_SQ_ERROR, M_SUM_SQ_INPUT,
                                M_INPUT_TOTAL_VARIATION)):
            m[at] = max(m[N_METRICS + j * N_JOINT_METRICS + i] for j in range(n_joints))
    if diverged_at >= 0:
        m[M_DIVERGED] = 1.0
        m[M_DIVERGED_AT] = diverged_at
    m[M_N_FAULTS] = n_faults
    if n_faults:
        m[M_FIRST_FAULT_AT], m[M_FIRST_FAULT_CODE] = first_fault
    return m


def run_cycles(info: proto.Info, dt: float, n_joints: int, duration: float,
               cycles: int | None, timeout: float, what: str) -> int:
    """The number of cycles of a run (``cycles``, default ``round(duration / dt)``), after
    checking ``timeout`` and that the target runs this ``dt`` [s] (a float target's rounded dt
    within 1e-6) and ``n_joints`` joints (the scenario's ``what``); one-line errors."""
    n = int(round(duration / dt)) if cycles is None else v.integer("pil.cycles", cycles, ge=1)
    v.number("pil.timeout", timeout, gt=0.0)
    if abs(info.dt - dt) > (1e-6 if info.real_size == 4 else 1e-9) * dt:  # float: rounded dt
        raise LinkError(f"the target runs dt = {info.dt:g} s, the scenario dt = {dt:g} s")
    if info.n_joints != n_joints:
        raise LinkError(f"the target controls {info.n_joints} joints, the scenario's {what} "
                        f"{n_joints}")
    return n


class _Clock:
    """Real time: the cycles' ticks on the wall clock (the plant advanced to each), and the
    commands applied from their arrival on."""

    def __init__(self, dt: float, plant: HostPlant, link: HostLink) -> None:
        self.dt, self.plant, self.link = dt, plant, link
        self.start = time.monotonic() + 0.02
        self.t_plant = 0.0
        self.last_applied = -1
        self.jitter: list[float] = []
        """Lateness of each cycle's start against its tick [us]."""

    def wait(self, k: int) -> tuple[float, float, float]:
        """Sleep until cycle ``k``'s tick: ``(t, wake, deadline)``, the plant's instant of the
        sample [s], the wall-clock wake-up and the cycle's deadline."""
        dt = self.dt
        tick = self.start + k * dt
        _sleep_until(tick)
        wake = time.monotonic()
        if wake - tick > dt:  # the host overran a whole period: re-anchor its clock
            self.link.stats.host_overruns += 1
            self.start = wake - k * dt
            tick = wake
        eps = min(max(wake - tick, 0.0), 0.45 * dt)
        self.jitter.append((wake - tick) * 1e6)
        t = k * dt + eps
        self.plant.advance(self.t_plant, t)
        self.t_plant = t
        return t, wake, self.start + (k + 1) * dt

    def apply(self, reply, arrived: float, t: float, wake: float, n_joints: int):
        """Apply, in sequence order, the late answers and this cycle's ``reply`` (arrived at
        ``arrived``) newer than the last applied, each from its arrival on; returns the last
        command applied (``None``: none)."""
        events = [(r.seq, at, r) for r, at in self.link.take_late()]
        if reply is not None:
            events.append((reply.seq, arrived, reply))
        u_cmd = None
        for seq_r, at, r in sorted(events, key=lambda e: e[0]):
            if seq_r <= self.last_applied:
                continue
            t_apply = max(t + min(max(at - wake, 0.0), 0.999 * self.dt), self.t_plant)
            self.plant.advance(self.t_plant, t_apply)
            self.t_plant = t_apply
            u_cmd = np.array(r.u[:n_joints], dtype=float)
            self.plant.u_applied = self.plant.actuate(u_cmd)
            self.last_applied = seq_r
            if r is not reply:
                self.link.stats.late_applied += 1
        return u_cmd


def _cycle_frame(k: int, dt: float, y: np.ndarray, nominal: tuple, dq: np.ndarray,
                 ddq: np.ndarray, entries: tuple, measured: bool) -> proto.Cycle:
    """Cycle ``k``'s ``CYCLE`` frame: every joint's sample and nominal values at ``k dt``."""
    qn, dqn, ddqn = nominal
    joints = tuple(proto.JointSample(float(y[j]), float(qn[j]), float(dqn[j]), float(ddqn[j]),
                                     float(dq[j]), float(ddq[j])) for j in range(y.shape[0]))
    return proto.Cycle(k, k * dt, dt, joints, entries, derivatives=measured)


def _diverged(e: np.ndarray, dq: np.ndarray, u: np.ndarray, error_bound: float) -> bool:
    """Whether a cycle ends the run: a tracking error ``e`` beyond ``error_bound`` on any
    joint, or a non-finite error, velocity or input."""
    e = np.abs(e)
    return not (np.all(np.isfinite(e)) and np.all(np.isfinite(dq))
                and np.all(np.isfinite(u))) or bool(np.any(e > error_bound))


def _log_row(row: np.ndarray, t: float, sample: tuple, nominal: tuple, u_cmd: np.ndarray,
             u_new: np.ndarray, joint_faults: tuple) -> None:
    """One log row (the compiled loop's layout, ``rfpt.sim._loop``): ``t``, then each
    joint's sample ``(y, q, dq, ddq)``, nominal values, command, applied input and fault."""
    y, q, dq, ddq = sample
    qn, dqn, ddqn = nominal
    row[L_T] = t
    for j in range(q.shape[0]):
        o = j * JOINT_LOG_SIZE
        row[o + L_Q], row[o + L_DQ], row[o + L_DDQ], row[o + L_Y] = q[j], dq[j], ddq[j], y[j]
        row[o + L_QN], row[o + L_DQN], row[o + L_DDQN] = qn[j], dqn[j], ddqn[j]
        row[o + L_U], row[o + L_UA] = u_cmd[j], u_new[j]
        row[o + N_LOG_BASE + D_FAULT] = joint_faults[j]


def run_loop(scenario, link: HostLink, info: proto.Info, *, cycles: int | None = None,
             realtime: bool = False, timeout: float = LOCKSTEP_TIMEOUT_S,
             faults: LinkFaults | None = None, mode: str | None = None,
             error_bound: float | None = None, reference: bool = True,
             updates: list | None = None) -> PilRun:
    """Close the loop over ``link`` for ``cycles`` control cycles: one loop for one axis and
    for robots (a plant of ``n`` joints, one frame for all joints a cycle).

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        The plant side (and the controller the target was built from).
    link : HostLink
        A link whose ``HostLink.hello`` has returned ``info``.
    cycles : int, optional
        Default: the scenario's ``round(duration / dt)``.
    realtime : bool
        Pace the cycles at ``dt`` on the wall clock (else lockstep).
    timeout : float
        Lockstep: how long to wait for an answer [s] (real time: the next tick).
    faults : LinkFaults, optional
        Host-side injection on the frames sent.
    error_bound : float, optional
        A tracking error beyond it (on any joint) stops the run as diverged (default the
        scenario's ``simulation.error_bound``).
    updates : list of rfpt.pil._updates.ParamUpdate, optional
        Parameter updates sent with the frames of their cycles (``--set``).
    """
    from ._updates import UpdateSchedule

    dt = float(scenario.controller.dt)
    nj = int(getattr(scenario, "n_joints", 1))
    if error_bound is None:
        error_bound = float(getattr(scenario, "error_bound", 1.0e6))
    n = run_cycles(info, dt, nj, scenario.duration, cycles, timeout, "plant")
    faults = faults or LinkFaults()
    actions = faults.schedule(n)
    rng = np.random.default_rng(faults.seed + 1)
    measured = getattr(scenario.controller, "derivatives", "") == "measured"
    plant = HostPlant(scenario, n)
    schedule = UpdateSchedule(scenario.controller, updates)
    log = np.full((n, n_log(nj)), np.nan)
    ticks: list[int] = []
    u_cmd = np.zeros(nj)
    diverged_at = -1.0
    n_faults, first_fault = 0, (-1.0, 0)
    stopped = ""
    done = 0
    clock = _Clock(dt, plant, link) if realtime else None
    loop_start = time.perf_counter()
    for k in range(n):
        if clock is not None:
            t, wake, deadline = clock.wait(k)
        else:
            t, wake, deadline = k * dt, time.monotonic(), None
        y, q, dq, ddq = plant.sample(k, t)
        qn, dqn, ddqn = plant.nominal(t)
        nominal = (qn, dqn, ddqn) if t == k * dt else plant.nominal(k * dt)
        cycle = _cycle_frame(k, dt, y, nominal, dq, ddq, schedule.entries(k), measured)
        try:
            skipped = realtime and link.busy(timeout)
            if skipped:
                link.skip(deadline)
                reply, arrived = None, time.monotonic()
            else:
                reply, arrived = link.exchange(cycle, int(actions[k]), deadline, rng, faults,
                                               timeout)
        except TargetSilent as exc:
            stopped = f"cycle {k}: {exc}; the plant was stopped (input 0)"
            plant.u_applied = np.zeros(nj)
            break
        fault = 0
        joint_faults = (0,) * nj
        schedule.answer(k, reply)
        if reply is not None:
            ticks.append(reply.cycles)
            joint_faults = tuple(reply.fault[:nj])
            fault = next((int(f) for f in joint_faults if f), 0)  # the first joint's with one
        elif realtime and not skipped:
            link.stats.deadline_misses += 1
        if clock is not None:  # each command acts from its arrival on, late ones too
            newest = clock.apply(reply, arrived, t, wake, nj)
            u_cmd = u_cmd if newest is None else newest
            u_new = plant.u_applied
        elif reply is not None:
            u_cmd = np.array(reply.u[:nj], dtype=float)
            u_new = plant.actuate(u_cmd)
        else:
            u_new = plant.u_applied
        _log_row(log[k], t, (y, q, dq, ddq), (qn, dqn, ddqn), u_cmd, u_new, joint_faults)
        if fault:
            if n_faults == 0:
                first_fault = (t, fault)
            n_faults += 1
        done = k + 1
        if _diverged(qn - q, dq, u_new, error_bound):
            diverged_at = t
            stopped = (f"cycle {k}: diverged (|e| = {float(np.max(np.abs(qn - q))):g}); the "
                       f"plant was stopped (input 0)")
            plant.u_applied = np.zeros(nj)
            break
        if not realtime:
            plant.u_applied = u_new
            plant.period(t)
    loop_seconds = time.perf_counter() - loop_start
    link.drain(0.05)
    stats = link.finish()
    metrics = _metrics(log, done, nj, diverged_at, n_faults, first_fault)
    meta = {"scenario": scenario.name, "mode": mode or ("realtime" if realtime else "lockstep"),
            "dt": dt, "seed": int(scenario.seed), "n_joints": nj}
    result = SimulationResult(log[:done] if done < n else log, metrics, meta)
    run = PilRun(meta["mode"], result, stats, info, np.asarray(link.rtt_s, dtype=float) * 1e6,
                 np.asarray(clock.jitter if clock else [], dtype=float),
                 np.asarray(ticks, dtype=float), stopped, loop_seconds=loop_seconds)
    run.updates = schedule.records()
    if reference and done:
        _add_references(run, scenario, done, schedule.applied(), realtime, error_bound)
    return run


def _add_references(run: PilRun, scenario, n: int, applied: list, realtime: bool,
                    error_bound: float) -> None:
    """The runs a PIL run is compared with: ``rfpt.simulate`` of its ``n`` cycles, the Python
    loop with the updates the target applied (if any), and in real time the simulator with
    the measured timing."""
    from ._updates import python_reference

    if applied:
        run.reference_updated = python_reference(scenario, n, applied, error_bound)
    run.reference = simulate(scenario.plant, scenario.controller, scenario.trajectory,
                             n * float(scenario.controller.dt), sensor=scenario.sensor,
                             actuator=scenario.actuator, seed=scenario.seed,
                             substeps=scenario.substeps, error_bound=error_bound)
    if realtime and run.rtt_us.size:
        run.offline = offline_comparison(scenario, run, n, error_bound)


def measured_timing(run: PilRun, dt: float) -> Timing:
    """The simulator's timing model fitted to a real-time run: release jitter (normal, timer
    model) of the measured start lateness, output latency = the median round-trip time, and
    missed cycles at the rate of cycles whose sample never reached the controller (busy
    skips); late answers are applied late in PIL, which the timing model cannot express
    (its latencies stay below dt)."""
    j = run.start_jitter_us * 1e-6
    scale = float(np.std(np.minimum(j, 0.45 * dt))) if j.size else 0.0
    latency = min(float(np.median(run.rtt_us)) * 1e-6, 0.999 * dt)
    miss = min(run.stats.busy_skips / max(run.cycles, 1), 0.99)
    return Timing(jitter="normal" if scale > 0 else "none", jitter_scale=scale,
                  jitter_model="timer", output_latency=latency, miss_probability=miss)


def offline_comparison(scenario, run: PilRun, n: int, error_bound: float) -> dict[str, Any]:
    """Run the simulator with the timing measured in real time (``measured_timing``):
    like for like with the real-time PIL run."""
    dt = float(scenario.controller.dt)
    timing = measured_timing(run, dt)
    sim = simulate(scenario.plant, scenario.controller, scenario.trajectory, n * dt,
                   sensor=scenario.sensor, actuator=scenario.actuator, seed=scenario.seed,
                   substeps=scenario.substeps, timing=timing, error_bound=error_bound)
    return {"timing": timing.effects(), "metrics": sim.metrics().to_dict()}


def _sleep_until(t: float) -> None:
    """Sleep until ``time.monotonic() >= t`` (the last 0.5 ms spinning)."""
    while True:
        left = t - time.monotonic()
        if left <= 0:
            return
        if left > 6e-4:
            time.sleep(left - 5e-4)
