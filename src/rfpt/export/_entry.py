"""Golden vectors of the C entry points beyond ``rfpt_step``: ``rfpt_step_timed``,
``rfpt_applied`` and ``rfpt_start_from``, recorded from the Python per-step controller.

``record_entry_points`` runs a scenario's plant in a closed loop driven, cycle by cycle, by
``rfpt.Controller`` (the API a real loop calls) and writes down every call it makes, in
two segments, each starting from ``rfpt_init``:

1. **plain steps** (``rfpt_step``) every ``dt``;
2. **timed steps** (``rfpt_step_timed``) at jittered instants ``t_k = k dt + eps_k`` (the
   scenario's ``[timing]`` jitter, a seeded generator) with the measured spacing
   ``t_k - t_(k-1)``, and missed cycles (no sample: the next spacing is about ``2 dt``).

In both, the actuator saturates (the scenario's ``[actuator]`` limits) and every call is
followed by ``rfpt_applied`` with the clipped input; another controller (a PID) takes over
mid-motion (``PIDConfig(dt=dt)``, its defaults) and RFPT comes back with the PID's output of
that instant, the eq. 32a velocity estimate and no acceleration (NaN: the model's acceleration
for the PID's output): through ``rfpt_start_from`` in the plain segment, through
``rfpt_start_from_prev`` (also given the PID's previous output) in the timed one.  The
recorded calls alone, replayed on a fresh ``rfpt.Controller`` (``replay_calls``),
reproduce every output bit for bit; this is checked before anything is returned.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import ConfigError, integer
from ..blocks import backward_velocity, backward_velocity_unequal
from ..controllers import Controller, CTCConfig, PIDConfig, RFPTConfig
from ..plants import rk4_step
from ..sim import measure, nominal, saturate
from ..sim._loop import applied_command
from ._golden import (
    CALL_COLUMNS,
    CALL_START_FROM,
    CALL_START_FROM_PREV,
    CALL_STEP,
    CALL_TIMED,
    GoldenVectors,
    pwm_of,
    require_replay,
)
from ._header import DriveSettings, packed_parameters

HANDOVER = 0.4
"""Fraction of a segment's cycles after which the PID takes over."""
RESTART = 0.5
"""Fraction of a segment's cycles at which RFPT comes back (``rfpt_start_from``)."""
MISSED = (0.25, 0.75)
"""Fractions of the timed segment's cycles that are missed (no sample, no call)."""


@dataclass(frozen=True)
class EntrySchedule:
    """Where the calls of ``record_entry_points`` change, in cycles of one segment.

    Attributes
    ----------
    cycles : int
        Cycles per segment (control instants, missed ones included).
    handover : int
        First cycle driven by the PID (RFPT not called).
    restart : int
        Cycle of ``rfpt_start_from`` (RFPT steps again from the next one).
    missed : tuple of int
        Cycles of the timed segment without a sample.
    """

    cycles: int
    handover: int
    restart: int
    missed: tuple[int, ...]

    @classmethod
    def for_cycles(cls, cycles: int) -> EntrySchedule:
        """The default schedule (``HANDOVER``, ``RESTART``, ``MISSED``)."""
        integer("cycles", cycles, ge=40)
        return cls(cycles, int(HANDOVER * cycles), int(RESTART * cycles),
                   tuple(int(f * cycles) for f in MISSED))


def _jitter(timing: Any, rng: np.random.Generator, n: int) -> np.ndarray:
    """Offsets ``eps_k`` [s] of the sample instants from the timer's ticks (the scenario's
    ``timing.jitter`` distribution and ``timing.jitter_scale``; none: zeros).  The instants
    are ``k dt + eps_k`` (``jitter_model = "timer"``; a free-running model is not modelled
    here: the vectors only need unequal spacings)."""
    kind = getattr(timing, "jitter", "none")
    scale = float(getattr(timing, "jitter_scale", 0.0))
    if kind == "uniform":
        return rng.uniform(-scale, scale, n)
    if kind == "normal":
        return rng.normal(0.0, scale, n)
    return np.zeros(n)


def entry_config(scenario: Any) -> RFPTConfig | CTCConfig:
    """The controller config the entry-point vectors of a scenario run (its own, with
    ``anti_windup = true`` for RFPT); one-line errors for what they cannot be recorded for."""
    return _check(scenario)


def _check(scenario: Any) -> RFPTConfig | CTCConfig:
    cfg = scenario.controller
    if not isinstance(cfg, RFPTConfig | CTCConfig):
        raise ConfigError("controller.kind", "an RFPT or CTC controller for entry-point vectors",
                          type(cfg).__name__)
    if cfg.derivatives != "backward_difference":
        raise ConfigError("controller.derivatives", "'backward_difference' for entry-point "
                          "vectors (the spacing is what rfpt_step_timed is given)",
                          cfg.derivatives)
    if not isinstance(getattr(cfg, "model", None), str):
        raise ConfigError("controller.model", "a built-in model for entry-point vectors",
                          getattr(cfg.model, "name", cfg.model))
    if getattr(scenario.plant, "impl", None) is not None:
        raise ConfigError("plant.kind", "a built-in plant for entry-point vectors",
                          scenario.plant.name)
    if isinstance(cfg, RFPTConfig) and not cfg.anti_windup:
        # rfpt_applied acts only with anti_windup = true (Python and C): the vectors always
        # exercise it (the exported header is this config's: entry_config)
        cfg = dataclasses.replace(cfg, anti_windup=True)
    return cfg


def _segment(scenario: Any, cfg: Any, sched: EntrySchedule, timed: bool,
             rng_noise: np.random.Generator, eps: np.ndarray) -> list[tuple]:
    """One segment's rows: (inputs(6), u, ddq_def, fault, calls(6))."""
    plant = scenario.plant
    x = np.array(plant.x0, dtype=float)
    traj = scenario.trajectory.pack()
    sensor = scenario.sensor.pack()
    act = scenario.actuator.pack()
    dt = float(cfg.dt)
    n_sub = int(scenario.substeps)
    ctrl = Controller(cfg)
    pid: Controller | None = None
    u_pid_prev = math.nan
    missed = set(sched.missed) if timed else set()
    t_of = (lambda k: k * dt + float(eps[k])) if timed else (lambda k: k * dt)
    samples: list[tuple[float, float]] = []  # (t, y) of every sample taken
    rows: list[tuple] = []
    t_prev_call: float | None = None
    k = 0
    while k < sched.cycles:
        t = t_of(k)
        if k in missed:  # no sample at this instant: the input stays held
            k += 1
            continue
        y = measure(sensor, x[0], rng_noise.standard_normal())
        samples.append((t, y))
        qn, dqn, ddqn = nominal(traj, t)
        rfpt_drives = k < sched.handover or k >= sched.restart
        call, spacing, u_now, u_prev = CALL_STEP, math.nan, math.nan, math.nan
        dq_in, ddq_in = 0.0, 0.0
        if k < sched.handover or k > sched.restart:
            if timed:
                call = CALL_TIMED
                spacing = dt if t_prev_call is None else t - t_prev_call
                u = ctrl.step(y, qn, dqn, ddqn, dq=0.0, ddq=0.0, spacing=spacing)
            else:
                u = ctrl.step(y, qn, dqn, ddqn, dq=0.0, ddq=0.0)
        else:
            if pid is None:
                pid = Controller(PIDConfig(dt=dt))
            u_pid = pid.step(y, qn, dqn, ddqn)
            if k == sched.restart:  # RFPT takes over again from the PID's output
                (t0, q0), (t1, q1), (t2, q2) = samples[-1], samples[-2], samples[-3]
                # eq. 32a on the last three samples; the acceleration left to the model (a
                # NaN ddq: eq. 32b on noisy samples would start RFPT off its fixed point)
                dq_in = (backward_velocity_unequal(q0, q1, q2, t0 - t1, t1 - t2) if timed
                         else backward_velocity(q0, q1, q2, dt))
                ddq_in = math.nan
                u_now = u_pid
                if timed:  # also given the PID's previous output (rfpt_start_from_prev)
                    call, u_prev = CALL_START_FROM_PREV, u_pid_prev
                    u = ctrl.start_from(u_pid, y, dq_in, qn, dqn, ddqn, u_prev=u_prev)
                else:
                    call = CALL_START_FROM
                    u = ctrl.start_from(u_pid, y, dq_in, qn, dqn, ddqn)
            else:
                u = u_pid
            u_pid_prev = u_pid
        # what the plant receives (the limits; a PWM drive's duty, eq. 34) and what the
        # actuator reads back in the controller's units (the simulator's rules)
        u_plant = saturate(act, u)
        u_back = applied_command(act, u, False, 0.0)
        if rfpt_drives:
            fault = ctrl.fault.code if ctrl.fault is not None else 0
            ddq_def = ctrl.diagnostics["ddq_def"]
            ctrl.applied(u_back)  # read back from the drive
            rows.append(((y, dq_in, ddq_in, qn, dqn, ddqn), u, ddq_def, fault,
                         (call, spacing, u_now, u_back, 1.0 if not rows else 0.0, u_prev)))
            t_prev_call = t
        # hold the input until the next sample taken
        k_next = k + 1
        while k_next in missed:
            k_next += 1
        t_next = t_of(k_next) if k_next < sched.cycles else t + dt
        h = (t_next - t) / n_sub
        for j in range(n_sub):
            rk4_step(plant.kind, plant.params, x, u_plant, t + j * h, h)
        k = k_next
    return rows


def record_entry_points(scenario: Any, *, name: str | None = None,
                        drive: DriveSettings | None = None,
                        cycles: int | None = None) -> GoldenVectors:
    """Golden vectors that exercise ``rfpt_step``, ``rfpt_step_timed``, ``rfpt_applied``,
    ``rfpt_start_from`` and ``rfpt_start_from_prev`` (module docstring) on a scenario's plant
    and controller.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        A built-in plant and an RFPT/CTC controller with ``backward_difference``
        derivatives; its ``[actuator]`` limits saturate the input, its ``[timing]`` jitter
        spaces the timed segment's samples, its seed seeds noise and jitter.  An RFPT
        controller runs with ``anti_windup = true`` (``rfpt_applied`` acts only then; the
        header of the vectors is this config's, ``entry_config``).
    name : str, optional
        Name of the vectors (default: the scenario's).
    drive : DriveSettings, optional
        PWM drive of eq. 34 (``pwm`` column).
    cycles : int, optional
        Cycles per segment (default: the scenario's duration / dt).

    Raises
    ------
    ValueError
        A controller, model or plant the vectors cannot be recorded for (names the field).
    GoldenReplayError
        If the recorded calls, replayed on a fresh controller, do not give the outputs.
    """
    cfg = _check(scenario)
    n = int(round(scenario.duration / cfg.dt)) if cycles is None else cycles
    sched = EntrySchedule.for_cycles(n)
    ss = np.random.SeedSequence(int(scenario.seed))
    s_plain, s_timed, s_jitter = (np.random.default_rng(s) for s in ss.spawn(3))
    eps = _jitter(scenario.timing, s_jitter, sched.cycles + 1)
    rows = _segment(scenario, cfg, sched, False, s_plain, eps)
    rows += _segment(scenario, cfg, sched, True, s_timed, eps)
    inputs = np.array([r[0] for r in rows], dtype=float)
    u = np.array([r[1] for r in rows], dtype=float)
    calls = np.array([r[4] for r in rows], dtype=float)
    g = GoldenVectors(name=name or scenario.name, params=packed_parameters(cfg), inputs=inputs,
                      u=u, ddq_def=np.array([r[2] for r in rows], dtype=float),
                      fault=np.array([r[3] for r in rows], dtype=np.int32), drive=drive,
                      pwm=pwm_of(u, drive), dt=float(cfg.dt),
                      meta={"scenario": scenario.name, "schedule": dataclasses.asdict(sched)},
                      calls=calls)
    require_replay(replay_calls(cfg, g), u, "row")
    return g


def replay_calls(config: RFPTConfig | CTCConfig, g: GoldenVectors) -> np.ndarray:
    """The outputs a fresh ``rfpt.Controller`` gives for the calls of ``g``, row by row
    (a new controller where ``init`` is set); what the C replays are compared against."""
    if g.calls is None or g.calls.shape != (g.n, len(CALL_COLUMNS)):
        raise ValueError(f"g.calls: an array of shape ({g.n}, {len(CALL_COLUMNS)}), got "
                         f"{None if g.calls is None else g.calls.shape}")
    ctrl = Controller(config)
    out = np.empty(g.n)
    for k in range(g.n):
        q, dq, ddq, qn, dqn, ddqn = g.inputs[k]
        call, spacing, u_now, u_applied, init, u_prev = g.calls[k]
        if init:
            ctrl = Controller(config)
        if call == CALL_TIMED:
            out[k] = ctrl.step(q, qn, dqn, ddqn, dq=dq, ddq=ddq, spacing=spacing)
        elif call in (CALL_START_FROM, CALL_START_FROM_PREV):
            out[k] = ctrl.start_from(u_now, q, dq, qn, dqn, ddqn,
                                     ddq=None if math.isnan(ddq) else ddq,
                                     u_prev=u_prev if call == CALL_START_FROM_PREV else None)
        else:
            out[k] = ctrl.step(q, qn, dqn, ddqn, dq=dq, ddq=ddq)
        if not math.isnan(u_applied):
            ctrl.applied(u_applied)
    return out
