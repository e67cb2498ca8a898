"""Host build of the firmware controller, loaded through ctypes (replay, per-step use,
benchmark).

The C library (``firmware/src/rfpt.c``) is compiled with the system ``gcc`` together with the
host harness ``firmware/host/replay.c`` and one generated ``rfpt_config.h`` (with the
compile-time limits it names: ``RFPT_CONFIG_CFLAGS``).  One build serves its compiled block and
any packed block within its limits (``HostController.block``).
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
from ._header import DriveSettings, header_flags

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
        A generated ``rfpt_config.h`` (any file name; it is copied as ``rfpt_config.h``); the
        build takes the limits it names (``RFPT_CONFIG_CFLAGS``).
    precision : {"double", "float"}
        ``RFPT_REAL``; ``"float"`` defines ``RFPT_USE_FLOAT``.
    build_dir : str or Path
        Where the library goes; its name carries a hash of sources, header and flags, so that a
        rebuilt library never collides with one already loaded in this process.
    extra_flags : tuple of str
        Further compiler flags (e.g. ``-DRFPT_MAX_JOINTS=8`` for blocks beyond the header's).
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
        header_flags(header) + list(extra_flags)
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
_V = ctypes.c_void_p


def _real(precision: str) -> type:
    return ctypes.c_double if precision == "double" else ctypes.c_float


class HostBlock:
    """A parameter block (``rfpt_params_t``) of a host build, from packed parameters
    (``HostController.block``); keeps its memory (and a model hook) alive."""

    def __init__(self, host: HostController, packed: np.ndarray) -> None:
        self.host = host
        self.packed = np.ascontiguousarray(packed, dtype=np.float64)
        self.buf = (ctypes.c_uint8 * host._lib.rfpt_host_block_size())()
        self.status = int(host._lib.rfpt_host_unpack(self.buf, self.packed.ctypes.data_as(_D),
                                                     self.packed.size))
        self._hook = None

    @property
    def _as_parameter_(self) -> ctypes.Array:
        return self.buf

    def check(self) -> tuple[int, int]:
        """``rfpt_params_check_joint``: the status (0: ``RFPT_OK``) and the joint that failed
        (-1: a global field)."""
        joint = ctypes.c_int(-1)
        rc = self.host._lib.rfpt_host_check(self.buf, ctypes.byref(joint))
        return int(rc), int(joint.value)

    def set_model(self, fn) -> None:
        """The vector model hook (a ``HostController.MODEL_FN`` callback; ``RFPT_MODEL_USER``):
        ``fn(p, n, ddq, dq, q, u, ctx)``, kept alive with the block."""
        hook = self.host.model_fn_type(fn)
        self._hook = hook
        self.host._lib.rfpt_host_set_model(self.buf, ctypes.cast(hook, _V), None)


    def set_model_pointer(self, fn: ctypes.c_void_p, ctx: ctypes.c_void_p | None = None) -> None:
        """The vector model hook as a C function pointer (e.g. ``rfpt_rnea_model`` of the
        library) and its context (kept alive by the caller)."""
        self._hook = (fn, ctx)
        self.host._lib.rfpt_host_set_model(self.buf, fn, ctx)


class HostState:
    """A caller-owned ``rfpt_state_t`` of a host build (and the block it is armed with)."""

    def __init__(self, host: HostController, block: HostBlock | None = None) -> None:
        self.host = host
        self.block = block
        self.buf = (ctypes.c_uint8 * host._lib.rfpt_host_state_size())()
        self.status = int(host._lib.rfpt_host_state_init(self.buf, block))
        self.n = int(host._lib.rfpt_host_state_joints(self.buf))

    @property
    def _as_parameter_(self) -> ctypes.Array:
        return self.buf


class HostController:
    """A compiled host build of the firmware controller (one configuration header, one
    precision); its per-step calls take numbers for one joint and vectors for ``n``."""

    def __init__(self, library: str | Path) -> None:
        self.path = Path(library)
        lib = ctypes.CDLL(str(self.path))
        sig = {
            "rfpt_host_real_size": ([], ctypes.c_int),
            "rfpt_host_limits": ([ctypes.POINTER(ctypes.c_int)], None),
            "rfpt_host_n_packed": ([], ctypes.c_int),
            "rfpt_host_compiled": ([], _V),
            "rfpt_host_pack": ([_V, _D, ctypes.c_long], ctypes.c_long),
            "rfpt_host_check": ([_V, ctypes.POINTER(ctypes.c_int)], ctypes.c_int),
            "rfpt_host_block_size": ([], ctypes.c_int),
            "rfpt_host_unpack": ([_V, _D, ctypes.c_long], ctypes.c_int),
            "rfpt_host_set_model": ([_V, _V, _V], None),
            "rfpt_host_replay": ([_D, _D, ctypes.c_long, ctypes.c_int32, ctypes.c_int32, _D,
                                  _D, _I, _I], None),
            "rfpt_host_gains": ([ctypes.c_double, ctypes.c_int, _D], ctypes.c_int),
            "rfpt_host_compartment": ([ctypes.c_double, ctypes.c_double, _D], ctypes.c_int),
            "rfpt_host_time": ([_D, ctypes.c_long, ctypes.c_int, _V], ctypes.c_double),
            "rfpt_host_pwm": ([ctypes.c_double, ctypes.c_int32, ctypes.c_int32],
                              ctypes.c_int32),
            "rfpt_host_state_size": ([], ctypes.c_int),
            "rfpt_host_state_init": ([_V, _V], ctypes.c_int),
            "rfpt_host_state_joints": ([_V], ctypes.c_int),
            "rfpt_host_step": ([_V, ctypes.c_double, _D, _D, _D], ctypes.c_int),
            "rfpt_host_step1": ([_V] + [ctypes.c_double] * 7, ctypes.c_double),
            "rfpt_host_applied": ([_V, _D], None),
            "rfpt_host_start_from": ([_V, _D], ctypes.c_int),
            "rfpt_host_set_params": ([_V, _V], ctypes.c_int),
        }
        for name, (args, res) in sig.items():
            f = getattr(lib, name)
            f.argtypes = args
            f.restype = res
        self._lib = lib
        self.precision: Precision = "double" if lib.rfpt_host_real_size() == 8 else "float"
        limits = (ctypes.c_int * 3)()
        lib.rfpt_host_limits(limits)
        self.max_joints, self.max_model_size, self.max_delay = (int(x) for x in limits)
        real = ctypes.POINTER(_real(self.precision))
        self.model_fn_type = ctypes.CFUNCTYPE(None, real, ctypes.c_int, real, real, real, real,
                                              _V)
        """ctypes type of a vector model hook ``fn(p, n, ddq, dq, q, u, ctx)``
        (``rfpt_model_fn``)."""
        self.n_packed = int(lib.rfpt_host_n_packed())
        self.n_joints = int(self.params()[0])

    def params(self) -> np.ndarray:
        """The compiled parameters, in the packed order of ``pack_rfpt``."""
        out = np.zeros(self.n_packed)
        n = self._lib.rfpt_host_pack(self._lib.rfpt_host_compiled(), out.ctypes.data_as(_D),
                                     out.size)
        if n != out.size:
            raise RuntimeError(f"header declares {out.size} packed parameters, the compiled "
                               f"block packs to {n}")
        return out

    def block(self, packed: np.ndarray) -> HostBlock:
        """A parameter block from packed parameters (``rfpt_params_unpack``; its ``status``
        is 0 when the array has the layout, then ``check()`` says whether it is valid)."""
        return HostBlock(self, np.asarray(packed, dtype=float))

    def pack(self, block: HostBlock) -> np.ndarray:
        """``rfpt_params_pack`` of a block (as the build's precision holds it)."""
        out = np.zeros(block.packed.size)
        n = self._lib.rfpt_host_pack(block, out.ctypes.data_as(_D), out.size)
        return out[:n]

    def replay(self, inputs: np.ndarray, drive: DriveSettings | None = None,
               calls: np.ndarray | None = None) -> ReplayOutput:
        """Run the compiled one-axis controller from a fresh state over ``inputs`` (n x 6, see
        ``INPUT_COLUMNS``).

        ``calls`` (n x 6, ``CALL_COLUMNS``; ``GoldenVectors.calls``) names the entry points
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

    def new_state(self, block: HostBlock | None = None) -> HostState:
        """A fresh, caller-owned state armed with ``block`` (default: the compiled one).

        Raises
        ------
        RuntimeError
            ``rfpt_init`` refused the block (the status says why).
        """
        state = HostState(self, block)
        if state.status != 0:
            raise RuntimeError(f"rfpt_init rejected the parameters (status {state.status})")
        return state

    def check(self) -> int:
        """``rfpt_params_check`` of the compiled parameters (0: ``RFPT_OK``)."""
        return int(self._lib.rfpt_host_check(self._lib.rfpt_host_compiled(), None))

    def _vectors(self, state: HostState, *values) -> np.ndarray:
        n = state.n
        return np.concatenate([np.broadcast_to(np.asarray(v, dtype=float), (n,))
                               for v in values])

    def step(self, state: HostState, q, q_nominal, dq_nominal, ddq_nominal, dq=0.0, ddq=0.0,
             spacing: float | None = None):
        """One cycle of the C controller on a state from ``new_state``: ``rfpt_step``
        (``spacing``: ``rfpt_step_timed``) for one joint, returning a number;
        ``rfpt_step_n`` (``rfpt_step_timed_n``) for ``n``, returning the vector."""
        s = 0.0 if spacing is None else float(spacing)
        if state.n == 1 and np.ndim(q) == 0:
            return float(self._lib.rfpt_host_step1(state, s, q, dq, ddq, q_nominal, dq_nominal,
                                                   ddq_nominal))
        u, _, _ = self.step_n(state, q, q_nominal, dq_nominal, ddq_nominal, dq, ddq, spacing)
        return u

    def step_n(self, state: HostState, q, q_nominal, dq_nominal, ddq_nominal, dq=0.0, ddq=0.0,
               spacing: float | None = None) -> tuple[np.ndarray, int, np.ndarray]:
        """``rfpt_step_n``: ``(u, fault, diagnostics)``, the diagnostics per joint in the
        order of ``rfpt_diag_t`` (fault last), shape (n, 9)."""
        x = self._vectors(state, q, dq, ddq, q_nominal, dq_nominal, ddq_nominal)
        u = np.zeros(state.n)
        diag = np.zeros((state.n, 9))
        fault = self._lib.rfpt_host_step(state, 0.0 if spacing is None else float(spacing),
                                         x.ctypes.data_as(_D), u.ctypes.data_as(_D),
                                         diag.ctypes.data_as(_D))
        return u, int(fault), diag

    def applied(self, state: HostState, u_applied) -> None:
        """``rfpt_applied``: tell the C controller the input(s) its actuators applied."""
        x = self._vectors(state, u_applied)
        self._lib.rfpt_host_applied(state, x.ctypes.data_as(_D))

    def start_from(self, state: HostState, u_now, q, dq, ddq, q_nominal, dq_nominal=0.0,
                   ddq_nominal=0.0, u_prev=None):
        """``rfpt_start_from`` (bumpless start; with the other controller's previous outputs
        ``u_prev``: ``rfpt_start_from_prev``); returns ``u_now``, the output of this instant.

        Raises
        ------
        ValueError
            The status is not ``RFPT_OK`` (a non-finite argument, an unarmed state).
        """
        prev = np.nan if u_prev is None else u_prev
        x = self._vectors(state, u_now, q, dq, ddq, q_nominal, dq_nominal, ddq_nominal, prev)
        rc = self._lib.rfpt_host_start_from(state, x.ctypes.data_as(_D))
        if rc != 0:
            raise ValueError(f"rfpt_start_from: status {rc}")
        return float(u_now) if state.n == 1 and np.ndim(u_now) == 0 else \
            np.broadcast_to(np.asarray(u_now, dtype=float), (state.n,)).copy()

    def set_params(self, state: HostState, packed: np.ndarray) -> int:
        """``rfpt_set_params`` onto a block built from packed parameters (kept with the
        state); returns the status (0: ``RFPT_OK``)."""
        block = self.block(packed)
        if block.status != 0:
            return block.status
        rc = int(self._lib.rfpt_host_set_params(state, block))
        if rc == 0:
            state.block = block
        return rc

    def step_timed(self, state: HostState, dt_k: float, q, q_nominal, dq_nominal, ddq_nominal,
                   dq=0.0, ddq=0.0):
        """``rfpt_step_timed``: one cycle with the measured spacing ``dt_k`` of this sample."""
        return self.step(state, q, q_nominal, dq_nominal, ddq_nominal, dq, ddq, spacing=dt_k)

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
