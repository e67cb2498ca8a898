"""Host build of the firmware controller, loaded through :mod:`ctypes` (replay and benchmark).

The C library (``firmware/src/rfpt.c``) is compiled with the system ``gcc`` together with the
host harness ``firmware/host/replay.c`` and one generated ``rfpt_config.h``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from .. import _validate as check
from ..controllers._common import DIAGNOSTIC_NAMES
from ._header import FIRMWARE_PARAMS, DriveSettings

Precision = Literal["double", "float"]

HOST_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
               "-ffp-contract=off", "-fPIC", "-shared")
"""Compiler flags of the host build; ``-ffp-contract=off``: no fused multiply-add, as numba."""


def firmware_dir() -> Path:
    """The ``firmware/`` folder of the source tree (``RFPT_FIRMWARE_DIR`` overrides it)."""
    env = os.environ.get("RFPT_FIRMWARE_DIR")
    d = Path(env) if env else Path(__file__).resolve().parents[3] / "firmware"
    if not (d / "src" / "rfpt.c").is_file():
        raise FileNotFoundError(f"firmware sources not found in {d} (set RFPT_FIRMWARE_DIR to "
                                f"the repository's firmware/ folder)")
    return d


def _check_precision(precision: str) -> None:
    check.choice("precision", precision, ("double", "float"))


def build_host_library(header: str | Path, precision: Precision, build_dir: str | Path, *,
                       compiler: str = "gcc", extra_flags: tuple[str, ...] = (),
                       extra_sources: tuple[str | Path, ...] = ()) -> Path:
    """Compile the controller with the configuration header ``header`` into a shared library.

    Parameters
    ----------
    header : str or Path
        A generated ``rfpt_config.h`` (any file name; it is copied as ``rfpt_config.h``).
    precision : {"double", "float"}
        ``RFPT_REAL``; ``"float"`` defines ``RFPT_USE_FLOAT``.
    build_dir : str or Path
        Where the library goes; its name carries a hash of sources, header and flags, so that a
        rebuilt library never collides with one already loaded in this process.
    extra_sources : tuple of paths
        Further C files of the firmware project, e.g. the user's ``rfpt_user_model``
        implementation; headers beside ``header`` (``rfpt_user_model.h``) are on the include
        path.
    """
    _check_precision(precision)
    if shutil.which(compiler) is None:
        raise FileNotFoundError(f"C compiler {compiler!r} not found")
    fw = firmware_dir()
    header = Path(header)
    sources = [fw / "src" / "rfpt.c", fw / "host" / "replay.c", *map(Path, extra_sources)]
    flags = list(HOST_CFLAGS) + (["-DRFPT_USE_FLOAT"] if precision == "float" else []) + \
        list(extra_flags)
    h = hashlib.sha256()
    beside = sorted(header.parent.glob("*.h"))  # e.g. rfpt_user_model.h
    for f in [*sources, fw / "include" / "rfpt.h", fw / "target" / "golden_row.h", header,
              *beside]:
        h.update(f.read_bytes())
    h.update(" ".join(flags).encode())
    key = h.hexdigest()[:16]
    out_dir = Path(build_dir) / f"host-{precision}-{key}"
    lib = out_dir / "librfpt_host.so"
    if lib.is_file():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(header, out_dir / "rfpt_config.h")
    tmp = out_dir / f".librfpt_host.{os.getpid()}.so"
    cmd = [compiler, *flags, f"-I{fw / 'include'}", f"-I{out_dir}", f"-I{header.parent}",
           *map(str, sources),
           "-o", str(tmp), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"host build failed ({' '.join(cmd)}):\n{proc.stderr}")
    os.replace(tmp, lib)
    return lib


@dataclass(frozen=True)
class ReplayOutput:
    """What the C controller produced for each replayed cycle."""

    u: np.ndarray
    """Control output (force, or the command of eq. 33)."""
    diagnostics: np.ndarray
    """Internal signals of each cycle, shape (n, 8): ``DIAGNOSTIC_NAMES`` without the fault."""
    fault: np.ndarray
    """Fault code of the cycle (0: healthy)."""
    pwm: np.ndarray
    """Signed PWM duty of eq. 34 computed from ``u``."""

    def __getattr__(self, name: str) -> np.ndarray:
        if name in DIAGNOSTIC_NAMES[:8]:
            return self.diagnostics[:, DIAGNOSTIC_NAMES.index(name)]
        raise AttributeError(name)


_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int32)


class HostController:
    """A compiled host build of the firmware controller (one configuration, one precision)."""

    def __init__(self, library: str | Path) -> None:
        self.path = Path(library)
        lib = ctypes.CDLL(str(self.path))
        lib.rfpt_host_real_size.restype = ctypes.c_int
        lib.rfpt_host_n_packed.restype = ctypes.c_int
        lib.rfpt_host_params.argtypes = [_D]
        lib.rfpt_host_params.restype = None
        lib.rfpt_host_replay.argtypes = [_D, _D, ctypes.c_long, ctypes.c_int32, ctypes.c_int32,
                                         _D, _D, _I, _I]
        lib.rfpt_host_replay.restype = None
        lib.rfpt_host_gains.argtypes = [ctypes.c_double, ctypes.c_int, _D]
        lib.rfpt_host_gains.restype = ctypes.c_int
        lib.rfpt_host_compartment.argtypes = [ctypes.c_double, ctypes.c_double, _D]
        lib.rfpt_host_compartment.restype = ctypes.c_int
        lib.rfpt_host_time.argtypes = [_D, ctypes.c_long, ctypes.c_int, ctypes.c_void_p]
        lib.rfpt_host_time.restype = ctypes.c_double
        lib.rfpt_host_state_size.restype = ctypes.c_int
        lib.rfpt_host_state_init.argtypes = [ctypes.c_void_p]
        lib.rfpt_host_state_init.restype = ctypes.c_int
        lib.rfpt_host_check.restype = ctypes.c_int
        lib.rfpt_host_step.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 6
        lib.rfpt_host_step.restype = ctypes.c_double
        lib.rfpt_host_applied.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.rfpt_host_applied.restype = None
        lib.rfpt_host_start_from.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 7
        lib.rfpt_host_start_from.restype = ctypes.c_int
        lib.rfpt_host_start_from_prev.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 8
        lib.rfpt_host_start_from_prev.restype = ctypes.c_int
        lib.rfpt_host_set_params_packed.argtypes = [ctypes.c_void_p, _D]
        lib.rfpt_host_set_params_packed.restype = ctypes.c_int
        lib.rfpt_host_step_timed.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 7
        lib.rfpt_host_step_timed.restype = ctypes.c_double
        lib.rfpt_host_pwm.argtypes = [ctypes.c_double, ctypes.c_int32, ctypes.c_int32]
        lib.rfpt_host_pwm.restype = ctypes.c_int32
        self._lib = lib
        self.precision: Precision = "double" if lib.rfpt_host_real_size() == 8 else "float"
        if lib.rfpt_host_n_packed() != FIRMWARE_PARAMS:
            raise RuntimeError(f"header declares {lib.rfpt_host_n_packed()} packed parameters, "
                               f"Python has {FIRMWARE_PARAMS}")

    def params(self) -> np.ndarray:
        """The compiled parameters, in the packed order of ``pack_rfpt``."""
        out = np.zeros(FIRMWARE_PARAMS)
        self._lib.rfpt_host_params(out.ctypes.data_as(_D))
        return out

    def replay(self, inputs: np.ndarray, drive: DriveSettings | None = None,
               calls: np.ndarray | None = None) -> ReplayOutput:
        """Run the controller from a fresh state over ``inputs`` (n x 6, see ``INPUT_COLUMNS``).

        ``calls`` (n x 6, ``CALL_COLUMNS``; :attr:`GoldenVectors.calls`) names the entry points
        of each cycle (``rfpt_step``, ``rfpt_step_timed``, ``rfpt_start_from``,
        ``rfpt_start_from_prev``, then ``rfpt_applied``, a new instance where ``init`` is
        set), made by the same C code as on the emulated target
        (``firmware/target/golden_row.h``); ``None``: ``rfpt_step`` every cycle.
        """
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 6:
            raise ValueError(f"inputs must have shape (n, 6), got {x.shape}")
        n = x.shape[0]
        c = None
        if calls is not None:
            c = np.ascontiguousarray(calls, dtype=np.float64)
            if c.shape != (n, 6):
                raise ValueError(f"calls must have shape ({n}, 6), got {c.shape}")
        drive = drive or DriveSettings()
        u = np.empty(n)
        diag = np.empty((n, 8))
        fault = np.empty(n, dtype=np.int32)
        pwm = np.empty(n, dtype=np.int32)
        c_ptr = None if c is None else c.ctypes.data_as(_D)
        self._lib.rfpt_host_replay(x.ctypes.data_as(_D), c_ptr, n, drive.pwm_max, drive.polarity,
                                   u.ctypes.data_as(_D), diag.ctypes.data_as(_D),
                                   fault.ctypes.data_as(_I), pwm.ctypes.data_as(_I))
        return ReplayOutput(u, diag, fault, pwm)

    def new_state(self) -> ctypes.Array:
        """A fresh, caller-owned ``rfpt_state_t`` for :meth:`step`."""
        buf = (ctypes.c_uint8 * self._lib.rfpt_host_state_size())()
        rc = self._lib.rfpt_host_state_init(buf)
        if rc != 0:
            raise RuntimeError(f"rfpt_init rejected the compiled parameters (status {rc})")
        return buf

    def check(self) -> int:
        """``rfpt_params_check`` of the compiled parameters (0: ``RFPT_OK``)."""
        return int(self._lib.rfpt_host_check())

    def step(self, state: ctypes.Array, q: float, q_nominal: float, dq_nominal: float,
             ddq_nominal: float, dq: float = 0.0, ddq: float = 0.0) -> float:
        """One cycle of the C controller (``rfpt_step``) on a state from :meth:`new_state`."""
        return float(self._lib.rfpt_host_step(state, q, dq, ddq, q_nominal, dq_nominal,
                                              ddq_nominal))

    def applied(self, state: ctypes.Array, u_applied: float) -> None:
        """``rfpt_applied``: tell the C controller the input its actuator applied."""
        self._lib.rfpt_host_applied(state, float(u_applied))

    def start_from(self, state: ctypes.Array, u_now: float, q: float, dq: float, ddq: float,
                   q_nominal: float, dq_nominal: float = 0.0, ddq_nominal: float = 0.0,
                   u_prev: float | None = None) -> float:
        """``rfpt_start_from`` (bumpless start; with the other controller's previous output
        ``u_prev``: ``rfpt_start_from_prev``); returns ``u_now``, the output of this instant.

        Raises
        ------
        ValueError
            The status is not ``RFPT_OK`` (a non-finite argument, an unarmed state).
        """
        if u_prev is None:
            rc = self._lib.rfpt_host_start_from(state, float(u_now), float(q), float(dq),
                                                float(ddq), float(q_nominal), float(dq_nominal),
                                                float(ddq_nominal))
        else:
            rc = self._lib.rfpt_host_start_from_prev(state, float(u_now), float(u_prev),
                                                     float(q), float(dq), float(ddq),
                                                     float(q_nominal), float(dq_nominal),
                                                     float(ddq_nominal))
        if rc != 0:
            raise ValueError(f"rfpt_start_from: status {rc}")
        return float(u_now)

    def set_params(self, state: ctypes.Array, packed: np.ndarray) -> int:
        """``rfpt_set_params`` onto a block built from a packed parameter array (the firmware
        part of ``pack_rfpt``); returns the status (0: ``RFPT_OK``)."""
        x = np.ascontiguousarray(np.asarray(packed, dtype=np.float64)[:FIRMWARE_PARAMS])
        return int(self._lib.rfpt_host_set_params_packed(state, x.ctypes.data_as(_D)))

    def step_timed(self, state: ctypes.Array, dt_k: float, q: float, q_nominal: float,
                   dq_nominal: float, ddq_nominal: float, dq: float = 0.0,
                   ddq: float = 0.0) -> float:
        """``rfpt_step_timed``: one cycle with the measured spacing ``dt_k`` of this sample."""
        return float(self._lib.rfpt_host_step_timed(state, dt_k, q, dq, ddq, q_nominal,
                                                    dq_nominal, ddq_nominal))

    def pwm_signed(self, q_cmd: float, pwm_max: int, polarity: int) -> int:
        """``rfpt_pwm_signed`` of the C library (eq. 34)."""
        return int(self._lib.rfpt_host_pwm(float(q_cmd), int(pwm_max), int(polarity)))

    def prescription_gains(self, lambda_: float, order: int) -> np.ndarray:
        """``rfpt_prescription_gains`` of the C library (eq. 7): the ``order`` gains."""
        out = np.zeros(8)
        if self._lib.rfpt_host_gains(float(lambda_), int(order), out.ctypes.data_as(_D)) != 0:
            raise ValueError(f"lambda_ must be > 0 with finite gains and order in range, got "
                             f"lambda_={lambda_!r}, order={order!r}")
        return out[:int(order)]

    def compartment_coefficients(self, tau: float, dt: float) -> np.ndarray:
        """``rfpt_compartment_coefficients`` of the C library, in the packed order."""
        out = np.zeros(6)
        if self._lib.rfpt_host_compartment(float(tau), float(dt), out.ctypes.data_as(_D)) != 0:
            raise ValueError(f"tau and dt must be > 0, got tau={tau!r}, dt={dt!r}")
        return out

    def best_replay_ns(self, inputs: np.ndarray, repeats: int = 5) -> float:
        """Best wall time [ns] of one replay of ``inputs`` (the C loop alone, clock_gettime)."""
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        work = np.empty(x.size, dtype=np.float64)  # large enough for either precision
        return float(self._lib.rfpt_host_time(x.ctypes.data_as(_D), x.shape[0], int(repeats),
                                              work.ctypes.data))
