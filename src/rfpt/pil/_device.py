"""A device simulator: the target side of the link (the C ``rfpt_link`` and controller,
compiled for the host and loaded through ctypes) serving a file descriptor, e.g. the
master end of a pseudo-terminal pair.  It stands in for a board in ``rfpt hil`` tests."""

from __future__ import annotations

import ctypes
import os
import select
import threading
import time
from pathlib import Path

import numpy as np

from . import _protocol as proto

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int32)
_OUT = ctypes.c_void_p  # an output buffer (create_string_buffer)


class HostLinkLibrary:
    """The host build of ``firmware/link`` (``rfpt.pil.build_host_link``)."""

    def __init__(self, path: str | Path) -> None:
        lib = ctypes.CDLL(str(path))
        sz = ctypes.c_size_t
        lib.pil_host_crc32.argtypes = [ctypes.c_char_p, sz]
        lib.pil_host_crc32.restype = ctypes.c_uint32
        lib.pil_host_cobs_encode.argtypes = [ctypes.c_char_p, sz, _OUT]
        lib.pil_host_cobs_encode.restype = sz
        lib.pil_host_cobs_decode.argtypes = [ctypes.c_char_p, sz, _OUT, sz]
        lib.pil_host_cobs_decode.restype = ctypes.c_long
        lib.pil_host_frame.argtypes = [ctypes.c_char_p, sz, _OUT]
        lib.pil_host_frame.restype = sz
        lib.pil_host_unframe.argtypes = [ctypes.c_char_p, sz, _OUT, sz]
        lib.pil_host_unframe.restype = ctypes.c_long
        lib.pil_host_decode_cycle.argtypes = [ctypes.c_char_p, sz, _D]
        lib.pil_host_decode_cycle.restype = ctypes.c_int
        lib.pil_host_encode_cycle.argtypes = [_D, _OUT]
        lib.pil_host_encode_cycle.restype = sz
        lib.pil_host_encode_reply.argtypes = [ctypes.c_uint32, ctypes.c_int, ctypes.c_int,
                                              ctypes.c_uint, ctypes.c_uint32, _D, _I,
                                              _OUT]
        lib.pil_host_encode_reply.restype = sz
        lib.pil_host_decode_reply.argtypes = [ctypes.c_char_p, sz, _D]
        lib.pil_host_decode_reply.restype = ctypes.c_int
        lib.pil_host_device_size.restype = ctypes.c_int
        lib.pil_host_device_init.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.pil_host_device_init.restype = ctypes.c_int
        lib.pil_host_device_feed.argtypes = [ctypes.c_void_p, ctypes.c_char_p, sz, _OUT, sz]
        lib.pil_host_device_feed.restype = sz
        lib.pil_host_device_counters.argtypes = [ctypes.c_void_p, _D]
        lib.pil_host_device_counters.restype = None
        lib.pil_host_device_params.argtypes = [ctypes.c_void_p, ctypes.c_int, _OUT, _D]
        lib.pil_host_device_params.restype = None
        lib.pil_host_n_joints.restype = ctypes.c_int
        self.lib = lib
        self.n_joints = int(lib.pil_host_n_joints())
        """Joints of the compiled controller."""
        self.version = lib.pil_host_version()
        self.max_joints = lib.pil_host_max_joints()
        self.real_size = lib.pil_host_real_size()

    def crc32(self, data: bytes) -> int:
        return int(self.lib.pil_host_crc32(data, len(data)))

    def cobs_encode(self, data: bytes) -> bytes:
        out = ctypes.create_string_buffer(len(data) + len(data) // 254 + 2)
        n = self.lib.pil_host_cobs_encode(data, len(data), out)
        return out.raw[:n]

    def cobs_decode(self, data: bytes) -> bytes | None:
        out = ctypes.create_string_buffer(len(data) + 1)
        n = self.lib.pil_host_cobs_decode(data, len(data), out, len(out))
        return None if n < 0 else out.raw[:n]

    def frame(self, payload: bytes) -> bytes:
        out = ctypes.create_string_buffer(len(payload) + len(payload) // 254 + 8)
        n = self.lib.pil_host_frame(payload, len(payload), out)
        if n == 0:
            raise ValueError(f"payload too long ({len(payload)} bytes)")
        return out.raw[:n]

    def unframe(self, body: bytes) -> bytes | None:
        out = ctypes.create_string_buffer(1024)
        n = self.lib.pil_host_unframe(body, len(body), out, len(out))
        return None if n < 0 else out.raw[:n]

    def decode_cycle(self, payload: bytes) -> tuple[int, np.ndarray]:
        """``(error code, flat fields)``: seq, n, flags, t, dt, 6 per joint (q, dq, ddq, q_nom,
        dq_nom, ddq_nom), the number of parameter updates, then ``MAX_PARAMS`` pairs (index,
        value)."""
        out = np.zeros(5 + 6 * self.max_joints + 1 + 2 * proto.MAX_PARAMS)
        err = self.lib.pil_host_decode_cycle(payload, len(payload), out.ctypes.data_as(_D))
        return int(err), out

    def encode_cycle(self, flat: np.ndarray) -> bytes:
        buf = ctypes.create_string_buffer(1024)
        x = np.ascontiguousarray(flat, dtype=float)
        n = self.lib.pil_host_encode_cycle(x.ctypes.data_as(_D), buf)
        return buf.raw[:n]

    def encode_reply(self, r: proto.Reply) -> bytes:
        u = np.ascontiguousarray(r.u, dtype=float)
        f = np.ascontiguousarray(r.fault, dtype=np.int32)
        buf = ctypes.create_string_buffer(256)
        n = self.lib.pil_host_encode_reply(r.seq, len(r.u), r.flags, r.crc_errors, r.cycles,
                                           u.ctypes.data_as(_D), f.ctypes.data_as(_I), buf)
        return buf.raw[:n]

    def decode_reply(self, payload: bytes) -> tuple[int, np.ndarray]:
        out = np.zeros(5 + 2 * self.max_joints)
        err = self.lib.pil_host_decode_reply(payload, len(payload), out.ctypes.data_as(_D))
        return int(err), out


class DeviceSimulator:
    """The C target side (``rfpt_link_feed`` on memory buffers) behind a file descriptor.

    Parameters
    ----------
    library : str or Path
        A host build of ``firmware/link`` with the scenario's ``rfpt_config.h``.
    fd : int
        Read and write end, e.g. the master of ``os.openpty``.
    n_joints : int, optional
        Joints the device controls (default and the only one accepted: the compiled
        controller's).
    mute_after : int, optional
        Stop answering once this many cycles were run (a board that hangs).
    """

    def __init__(self, library: str | Path, fd: int, n_joints: int | None = None,
                 mute_after: int | None = None) -> None:
        self.mute_after = mute_after
        self.link = HostLinkLibrary(library)
        self.fd = fd
        self._mem = (ctypes.c_uint8 * self.link.lib.pil_host_device_size())()
        n = self.link.n_joints if n_joints is None else n_joints
        if self.link.lib.pil_host_device_init(self._mem, n) != 0:
            raise ValueError(f"device.n_joints must be {self.link.n_joints} (the compiled "
                             f"controller's joints), got {n!r}")
        self._out = ctypes.create_string_buffer(1 << 16)
        self.muted_at: float | None = None
        self._stop = threading.Event()
        self._mute = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="rfpt-device", daemon=True)

    def feed(self, data: bytes) -> bytes:
        """The device's answers to ``data``."""
        n = self.link.lib.pil_host_device_feed(self._mem, data, len(data), self._out,
                                               len(self._out))
        return self._out.raw[:n]

    def counters(self) -> dict[str, int]:
        """``crc_errors`` (frames rejected), ``frames`` (cycles acted on), ``bridged``."""
        out = np.zeros(3)
        self.link.lib.pil_host_device_counters(self._mem, out.ctypes.data_as(_D))
        return {"crc_errors": int(out[0]), "frames": int(out[1]), "bridged": int(out[2])}

    def parameters(self, joint: int = 0) -> tuple[str, np.ndarray]:
        """The fingerprint the C link computes for its compiled block
        (``rfpt_link_params_fingerprint``) and the gains in force of ``joint``
        (``RFPT_MAX_ORDER``)."""
        if not 0 <= joint < self.link.n_joints:
            raise ValueError(f"joint must be in 0..{self.link.n_joints - 1}, got {joint!r}")
        fp = ctypes.create_string_buffer(16)
        gains = np.zeros(5)
        self.link.lib.pil_host_device_params(self._mem, joint, fp, gains.ctypes.data_as(_D))
        return fp.raw.decode("ascii"), gains

    def mute(self) -> None:
        """Stop answering (a board that hangs): the host must notice the silence."""
        if not self._mute.is_set():
            self.muted_at = time.monotonic()
        self._mute.set()

    def _serve(self) -> None:
        while not self._stop.is_set():
            r, _, _ = select.select([self.fd], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(self.fd, 4096)
            except OSError:
                return
            if self.mute_after is not None and self.counters()["frames"] >= self.mute_after:
                self.mute()
            if not data or self._mute.is_set():
                continue
            answer = self.feed(data)
            view = memoryview(answer)
            while view:
                view = view[os.write(self.fd, view):]

    def start(self) -> DeviceSimulator:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)

    def __enter__(self) -> DeviceSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
