"""Golden vectors: every controller input and output of one Python run, cycle by cycle.

The Python controller is the reference.  A run of ``rfpt.simulate`` logs, each control
cycle, exactly what the controller received (sampled position, the true velocity and
acceleration that a ``derivatives = "measured"`` controller reads, the nominal trajectory
sample) and what it returned; ``record_golden`` takes these columns and checks that the
per-step ``rfpt.Controller`` replays them bit for bit before anything is written.

Comparison metric (docs/firmware.md): the error of cycle ``k`` is taken relative to the
output's full scale, ``|u_C[k] - u_Py[k]| / U``: the PWM range ``pwm_max`` for a PWM output
(eq. 34), else the largest ``|u_Py|`` of the run.  The output crosses zero, where an element-wise
relative error means nothing, and an actuator resolves a fraction of its full scale, not of the
present value.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _validate as check
from .._output import atomic_path, write_bytes
from ..controllers import Controller
from ..plants import pwm_signed
from ._header import DriveSettings, packed_parameters

INPUT_COLUMNS = ("q_measured", "dq", "ddq", "q_nominal", "dq_nominal", "ddq_nominal")
"""Per-cycle controller inputs, in the order of ``rfpt_step``'s arguments after the state."""

CALL_COLUMNS = ("call", "spacing", "u_now", "u_applied", "init", "u_prev")
"""Per-cycle call of an entry-point vector (``GoldenVectors.calls``): which C entry point
the cycle makes (``CALL_*``), the measured spacing ``dt_k`` [s] of ``rfpt_step_timed``, the
other controller's output ``u_now`` of ``rfpt_start_from``, the input the actuator applied
(``rfpt_applied`` after the call; NaN: no call), 1 where ``rfpt_init`` precedes the call (a
new controller instance), and the other controller's previous output ``u_prev`` of
``rfpt_start_from_prev``."""

CALL_STEP = 0
"""``rfpt_step`` (Python ``Controller.step``)."""
CALL_TIMED = 1
"""``rfpt_step_timed`` with the cycle's spacing (``Controller.step(..., spacing=dt_k)``)."""
CALL_START_FROM = 2
"""``rfpt_start_from`` (``Controller.start_from``): ``dq``, ``ddq`` of the row are the velocity
and acceleration estimates it is given; its output is ``u_now``."""
CALL_START_FROM_PREV = 3
"""``rfpt_start_from_prev`` (``Controller.start_from(..., u_prev=)``): ``rfpt_start_from``
also given the other controller's previous output ``u_prev``."""
CALL_NAMES = {CALL_STEP: "rfpt_step", CALL_TIMED: "rfpt_step_timed",
              CALL_START_FROM: "rfpt_start_from", CALL_START_FROM_PREV: "rfpt_start_from_prev"}
"""``CALL_*`` code -> the C function the cycle calls (as the target's line names it)."""

TOLERANCE_DOUBLE = 1.0e-9
"""Largest relative error of the ``double`` build (the same IEEE operations: rounding only)."""

TOLERANCE_FLOAT = 1.0e-2
"""Largest relative error of the ``float`` build over a 20 s replay: float rounding inside
eq. 32b (``1/dt^2``), which the open-loop replay lets the deformation (eq. 15) accumulate
(docs/firmware.md)."""

PWM_TOLERANCE_FLOAT = 3
"""Largest PWM difference [counts] of the ``float`` build: ``|dQ| <= TOLERANCE_FLOAT * 255``
(2.55 counts) moves ``floor(|Q|)`` by at most 3 (the double build must be exact)."""

BIN_MAGIC = 0x52465054  # "RFPT"
BIN_VERSION = 2
BIN_COLUMNS = 9  # INPUT_COLUMNS, u, pwm, fault
BIN_VERSION_CALLS = 3  # vectors with a call per cycle
BIN_COLUMNS_CALLS = BIN_COLUMNS + len(CALL_COLUMNS)  # ..., then CALL_COLUMNS (15)
BIN_HEADER = 16  # float64 words


@dataclass(frozen=True)
class GoldenVectors:
    """Inputs and outputs of one Python controller run.

    Attributes
    ----------
    name : str
        Name of the run (the scenario's).
    params : ndarray
        Packed controller parameters the run used.
    inputs : ndarray, shape (n, 6)
        Per-cycle inputs, columns ``INPUT_COLUMNS``.
    u : ndarray, shape (n,)
        Controller output of each cycle.
    ddq_def : ndarray, shape (n,)
        Deformed acceleration of each cycle (eq. 15).
    fault : ndarray of int, shape (n,)
        Fault code of each cycle.
    drive : DriveSettings or None
        PWM drive of eq. 34; ``pwm`` is the signed duty of ``u`` under it.
    pwm : ndarray of int, shape (n,)
        Signed PWM duty (zeros without a drive).
    dt : float
        Control period [s].
    meta : dict
        Provenance of the run.
    calls : ndarray, shape (n, 6), or None
        Entry-point vectors: the call of each cycle, columns ``CALL_COLUMNS``; ``None``:
        every cycle is a plain ``rfpt_step`` from one fresh state.
    """

    name: str
    params: np.ndarray
    inputs: np.ndarray
    u: np.ndarray
    ddq_def: np.ndarray
    fault: np.ndarray
    drive: DriveSettings | None
    pwm: np.ndarray
    dt: float
    meta: dict = field(default_factory=dict)
    calls: np.ndarray | None = None

    @property
    def full_scale(self) -> float:
        """Full scale of the output: ``pwm_max`` with a drive, else the largest ``|u|``."""
        if self.drive is not None:
            return float(self.drive.pwm_max)
        finite = np.isfinite(self.u)
        scale = float(np.max(np.abs(self.u[finite]))) if np.any(finite) else 1.0
        return scale if scale > 0 else 1.0

    @property
    def n(self) -> int:
        """Number of cycles."""
        return int(self.u.shape[0])

    def head(self, n: int) -> GoldenVectors:
        """The first ``n`` cycles (the controller has state: a prefix, never a decimation)."""
        check.integer("n", n, ge=1)
        return GoldenVectors(self.name, self.params, self.inputs[:n], self.u[:n],
                             self.ddq_def[:n], self.fault[:n], self.drive, self.pwm[:n],
                             self.dt, dict(self.meta),
                             None if self.calls is None else self.calls[:n])


def record_golden(config, result, *, name: str = "run",
                  drive: DriveSettings | None = None) -> GoldenVectors:
    """Golden vectors of a ``SimulationResult`` produced with ``config``.

    Raises
    ------
    GoldenReplayError
        If the per-step ``Controller`` does not replay the logged outputs exactly.
    """
    if int(getattr(result, "log_every", 1) or 1) != 1:
        raise ValueError("golden vectors need every cycle: simulate with log_every=1")
    rows = np.isfinite(np.asarray(result.t, dtype=float))  # a stopped run leaves NaN rows
    inputs = np.column_stack([getattr(result, c)[rows] for c in INPUT_COLUMNS]).astype(float)
    u = np.array(result.u_command[rows], dtype=float)
    ctrl = Controller(config)
    replay = np.array([ctrl.step(r[0], r[3], r[4], r[5], dq=r[1], ddq=r[2]) for r in inputs])
    require_replay(replay, u, "cycle")
    return GoldenVectors(name=name, params=packed_parameters(config), inputs=inputs, u=u,
                         ddq_def=np.array(result.ddq_def[rows], dtype=float),
                         fault=np.array(result.fault[rows], dtype=np.int32), drive=drive,
                         pwm=pwm_of(u, drive), dt=float(config.dt),
                         meta=dict(getattr(result, "meta", {})))


REPLAY_REQUIREMENT = ("a run that the per-step controller replays bit for bit from the rows "
                      "alone (the replay's output != the logged one at the first cycle that "
                      "differs; a cycle the C step does not make from them: saturation fed "
                      "back with anti_windup, jittered timing, an update mid-run)")
"""What ``--golden`` needs of a scenario's run (``GoldenReplayError``)."""


class GoldenReplayError(check.ConfigError, RuntimeError):
    """The golden vectors' own check failed: the per-step controller (the reference of the C
    replay) does not reproduce the run's outputs from its rows.  A one-line ``ConfigError``
    on ``--golden`` naming the first row that differs (exit 2 from the CLI); also a
    ``RuntimeError``, what this check raised before."""

    def __init__(self, what: str, row: int, got: float, want: float) -> None:
        super().__init__("--golden", REPLAY_REQUIREMENT,
                         f"{what} {row}: {float(got)!r} != {float(want)!r}")
        self.row = row


def require_replay(replay: np.ndarray, u: np.ndarray, what: str) -> None:
    """Raise ``GoldenReplayError`` (``"<what> k: replay != u"``, ``what`` a short name of the
    row: ``cycle``) at the first row where a replay differs from the recorded outputs (bit for
    bit; NaN equals NaN)."""
    same = (replay == u) | (np.isnan(replay) & np.isnan(u))
    if not np.all(same):
        k = int(np.flatnonzero(~same)[0])
        raise GoldenReplayError(what, k, replay[k], u[k])


def pwm_of(u: np.ndarray, drive: DriveSettings | None) -> np.ndarray:
    """The signed PWM duties of eq. 34 for the outputs ``u`` (int32; zeros without a drive)."""
    if drive is None:
        return np.zeros(u.shape[0], dtype=np.int32)
    return np.array([pwm_signed(x, float(drive.pwm_max), float(drive.polarity)) for x in u]
                    ).astype(np.int32)


def relative_errors(expected: np.ndarray, actual: np.ndarray,
                    full_scale: float | None = None) -> np.ndarray:
    """Per-cycle error relative to the full scale (module docstring); inf where one is NaN.

    ``|actual - expected| / full_scale``; ``full_scale`` defaults to the largest finite
    ``|expected|`` (pass ``GoldenVectors.full_scale``).
    """
    expected = np.asarray(expected, dtype=float)
    actual = np.asarray(actual, dtype=float)
    if expected.shape != actual.shape:
        raise ValueError(f"expected and actual must have the same shape, got {expected.shape} "
                         f"and {actual.shape}")
    finite = np.isfinite(expected)
    if full_scale is None:
        scale = np.max(np.abs(expected[finite])) if np.any(finite) else 1.0
    else:
        scale = check.number("full_scale", full_scale, gt=0.0)
    if scale == 0.0:
        scale = 1.0
    with np.errstate(invalid="ignore"):
        err = np.abs(actual - expected) / scale
    both_equal = actual == expected  # equal infinities
    err = np.where(both_equal, 0.0, err)
    return np.where(np.isnan(err), np.inf, err)


def save_golden(g: GoldenVectors, folder: str | Path, *, tolerance_double: float =
                TOLERANCE_DOUBLE, tolerance_float: float = TOLERANCE_FLOAT) -> dict[str, Path]:
    """Write ``golden.npz`` (all columns) and ``vectors.bin`` (for the emulated target).

    ``vectors.bin`` is little-endian float64: a header of ``BIN_HEADER`` words (magic, version,
    cycles, columns, has_drive, pwm_max, polarity, tolerance_double, tolerance_float, PWM
    tolerance of the float build, ``GoldenVectors.full_scale``, then zeros), then one row
    per cycle: ``INPUT_COLUMNS``, ``u``, ``pwm``, ``fault`` (the double build must reproduce
    the fault code of every cycle).  Version ``BIN_VERSION`` has these 9 columns; entry-point
    vectors (``g.calls`` set) are version ``BIN_VERSION_CALLS`` with ``CALL_COLUMNS`` after
    them (15 columns).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    npz = folder / "golden.npz"
    extra = {} if g.calls is None else {"calls": g.calls}
    with atomic_path(npz) as tmp:
        np.savez_compressed(tmp, name=g.name, params=g.params, inputs=g.inputs, u=g.u,
                            ddq_def=g.ddq_def, fault=g.fault, pwm=g.pwm, dt=g.dt,
                            pwm_max=g.drive.pwm_max if g.drive else 0,
                            polarity=g.drive.polarity if g.drive else 0, **extra)
    full_scale = g.full_scale
    version, columns = ((BIN_VERSION, BIN_COLUMNS) if g.calls is None else
                        (BIN_VERSION_CALLS, BIN_COLUMNS_CALLS))
    header = [float(BIN_MAGIC), float(version), float(g.n), float(columns),
              1.0 if g.drive else 0.0, float(g.drive.pwm_max) if g.drive else 0.0,
              float(g.drive.polarity) if g.drive else 0.0, tolerance_double, tolerance_float,
              float(PWM_TOLERANCE_FLOAT), full_scale]
    header += [0.0] * (BIN_HEADER - len(header))
    cols = [g.inputs, g.u, g.pwm.astype(float), g.fault.astype(float)]
    if g.calls is not None:
        cols.append(np.asarray(g.calls, dtype=float))
    rows = np.column_stack(cols).astype("<f8")
    binf = write_bytes(folder / "vectors.bin",
                       struct.pack(f"<{BIN_HEADER}d", *header) + rows.tobytes())
    return {"npz": npz, "bin": binf}


def load_golden(path: str | Path) -> GoldenVectors:
    """Read a ``golden.npz`` written by ``save_golden`` (with or without calls)."""
    with np.load(Path(path)) as z:
        pwm_max = int(z["pwm_max"])
        drive = DriveSettings(pwm_max, int(z["polarity"])) if pwm_max else None
        calls = z["calls"] if "calls" in z.files else None
        return GoldenVectors(name=str(z["name"]), params=z["params"], inputs=z["inputs"],
                             u=z["u"], ddq_def=z["ddq_def"], fault=z["fault"], drive=drive,
                             pwm=z["pwm"], dt=float(z["dt"]), calls=calls)
