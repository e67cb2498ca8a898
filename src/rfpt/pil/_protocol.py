"""The framed serial protocol of processor/hardware in the loop, host side (docs/protocol.md).

The C implementation is ``firmware/link/rfpt_link.c``; the tests check that the two agree
byte for byte.  Frame: ``COBS(payload || crc32_le) 0x00``, CRC-32 of IEEE 802.3 / ISO-HDLC
(``zlib.crc32``: reflected polynomial 0xEDB88320, initial and final XOR 0xFFFFFFFF; the C
table is ``crc32_c_table`` of this module); payload: ``u8 version, u8 type, u32 seq,
body``, every number little-endian, reals IEEE-754 binary64.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

VERSION = 4
"""Protocol version (``RFPT_LINK_VERSION``); 4: parameter updates name an entry of the n-joint
packed layout (``u16`` index); 3: the CRC-32 frame check (2: CRC-16)."""
MAX_JOINTS = 8
"""Joints one frame carries at most (``RFPT_LINK_MAX_JOINTS``)."""
MAX_PARAMS = 8
"""Parameter updates one ``CYCLE`` carries at most (``RFPT_LINK_MAX_PARAMS``)."""
SEQ_NONE = 0xFFFFFFFF
"""Sequence number of an ERROR answering an unreadable frame."""

CYCLE, HELLO, RESET = 0x01, 0x02, 0x03
REPLY, INFO, ERROR = 0x81, 0x82, 0x8F

FLAG_GAP = 0x01
FLAG_DUPLICATE = 0x02
FLAG_PARAM_APPLIED = 0x04
FLAG_PARAM_REJECTED = 0x08
CYCLE_PARAM = 0x01
CYCLE_DERIVATIVES = 0x02

ERR_CRC, ERR_VERSION, ERR_TYPE, ERR_LENGTH, ERR_JOINTS, ERR_DT, ERR_STALE = range(1, 8)
ERROR_NAMES = {ERR_CRC: "CRC or COBS wrong", ERR_VERSION: "protocol version",
               ERR_TYPE: "unknown frame type", ERR_LENGTH: "wrong length",
               ERR_JOINTS: "joint count", ERR_DT: "sample time differs from the compiled dt",
               ERR_STALE: "stale sequence number"}

_HEADER = struct.Struct("<BBI")
_CYCLE_FIXED = struct.Struct("<BBdd")
_JOINT_IN = struct.Struct("<4d")
_JOINT_DERIV = struct.Struct("<2d")
_PARAM = struct.Struct("<Hd")  # index into the packed layout (rfpt.h RFPT_P_*, RFPT_PJ_*)
_REPLY_FIXED = struct.Struct("<BBHI")
_JOINT_OUT = struct.Struct("<dB")
_INFO = struct.Struct("<BBBBId16s")
_ERROR = struct.Struct("<BBH")


class ProtocolError(ValueError):
    """A frame that cannot be read (the host never acts on it)."""


CRC32_POLYNOMIAL = 0xEDB88320
"""The CRC-32 polynomial (IEEE 802.3, bit-reflected), the one definition of the frame check:
``zlib.crc32`` computes it here, the table ``crc32_c_table`` writes it for the C side."""
CRC_SIZE = 4
"""Bytes of the frame check on the wire (little-endian, after the payload)."""


def crc32(data: bytes) -> int:
    """CRC-32 of ``data`` (IEEE 802.3 / ISO-HDLC: ``zlib.crc32``; ``crc32(b"123456789")`` is
    0xCBF43926, the catalogued check value)."""
    return zlib.crc32(data) & 0xFFFFFFFF


def crc32_table() -> tuple[int, ...]:
    """The 256-entry byte table of ``CRC32_POLYNOMIAL`` (Sarwate's table-driven CRC)."""
    table = []
    for byte in range(256):
        c = byte
        for _ in range(8):
            c = (c >> 1) ^ CRC32_POLYNOMIAL if c & 1 else c >> 1
        table.append(c)
    return tuple(table)


def crc32_c_table() -> str:
    """The C initializer of that table, as ``firmware/link/rfpt_link.c`` holds it (a test
    checks the file against this text)."""
    t = crc32_table()
    rows = [", ".join(f"0x{x:08X}u" for x in t[i:i + 6]) for i in range(0, 256, 6)]
    return "{\n" + ",\n".join(f"    {r}" for r in rows) + "}"


def cobs_encode(data: bytes) -> bytes:
    """Consistent overhead byte stuffing: ``data`` without any zero byte (no delimiter).

    Each zero-delimited run becomes blocks ``len+1, bytes``; a run of 254 bytes or more is cut
    into ``0xFF`` blocks of 254 bytes (which imply no zero), as ``rfpt_cobs_encode`` does.
    """
    out = bytearray()
    for run in bytes(data).split(b"\x00"):
        while len(run) >= 254:
            out.append(0xFF)
            out += run[:254]
            run = run[254:]
        out.append(len(run) + 1)
        out += run
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of ``cobs_encode``; raises ``ProtocolError`` on an invalid encoding."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        i += 1
        if code == 0 or i + code - 1 > n:
            raise ProtocolError("COBS: invalid code byte")
        block = data[i:i + code - 1]
        if 0 in block:
            raise ProtocolError("COBS: zero byte inside a frame")
        out += block
        i += code - 1
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


def frame(payload: bytes) -> bytes:
    """The wire frame of a payload: ``COBS(payload || crc32 little-endian)`` then ``0x00``."""
    return cobs_encode(payload + struct.pack("<I", crc32(payload))) + b"\x00"


def unframe(body: bytes) -> bytes:
    """The payload of a frame's bytes before its delimiter; checks COBS and the CRC."""
    raw = cobs_decode(body)
    if len(raw) < _HEADER.size + CRC_SIZE:
        raise ProtocolError(f"frame too short ({len(raw)} bytes)")
    payload, (crc,) = raw[:-CRC_SIZE], struct.unpack("<I", raw[-CRC_SIZE:])
    if crc != crc32(payload):
        raise ProtocolError("CRC mismatch")
    return payload


@dataclass(frozen=True)
class JointSample:
    """What the host sends for one joint: the measurement and the nominal trajectory."""

    q: float
    q_nominal: float
    dq_nominal: float
    ddq_nominal: float
    dq: float = 0.0
    """Measured velocity (read only with ``derivatives = "measured"``)."""
    ddq: float = 0.0
    """Measured acceleration (likewise)."""


@dataclass(frozen=True)
class Cycle:
    """Host -> target: one control cycle (type ``CYCLE``)."""

    seq: int
    t: float
    """Sampling instant [s]."""
    dt: float
    """Control period [s] (the target refuses one other than its compiled dt)."""
    joints: tuple[JointSample, ...]
    params: tuple[tuple[int, float], ...] = ()
    """Parameter updates, applied together before the cycle runs: ``(index in the packed
    parameter order, value)`` each, at most ``MAX_PARAMS``."""
    derivatives: bool = False
    """Send the measured velocity and acceleration too (a ``measured`` controller)."""

    def encode(self) -> bytes:
        n = len(self.joints)
        if not 1 <= n <= MAX_JOINTS:
            raise ValueError(f"cycle.joints: 1..{MAX_JOINTS} joints, got {n}")
        if len(self.params) > MAX_PARAMS:
            raise ValueError(f"cycle.params: at most {MAX_PARAMS} updates, got "
                             f"{len(self.params)}")
        flags = (CYCLE_PARAM if self.params else 0) | \
            (CYCLE_DERIVATIVES if self.derivatives else 0)
        out = [_HEADER.pack(VERSION, CYCLE, self.seq & 0xFFFFFFFF),
               _CYCLE_FIXED.pack(n, flags, self.t, self.dt)]
        for j in self.joints:
            out.append(_JOINT_IN.pack(j.q, j.q_nominal, j.dq_nominal, j.ddq_nominal))
            if self.derivatives:
                out.append(_JOINT_DERIV.pack(j.dq, j.ddq))
        if self.params:
            out.append(bytes([len(self.params)]))
            out += [_PARAM.pack(int(i), float(x)) for i, x in self.params]
        return b"".join(out)


@dataclass(frozen=True)
class Reply:
    """Target -> host: the commands of one cycle (type ``REPLY``)."""

    seq: int
    flags: int
    crc_errors: int
    """Frames the target rejected so far (CRC/COBS/overflow, modulo 65536)."""
    cycles: int
    """Target clock ticks spent on the cycle."""
    u: tuple[float, ...]
    fault: tuple[int, ...]


@dataclass(frozen=True)
class Info:
    """Target -> host: the answer to ``HELLO`` and ``RESET``."""

    seq: int
    n_joints: int
    real_size: int
    max_joints: int
    clock_hz: int
    dt: float
    fingerprint: str
    """Of the parameters in force: the compiled ``RFPT_CONFIG_FINGERPRINT`` until an update is
    applied, then ``rfpt.export.fingerprint`` of the updated block (``RESET`` restores the
    compiled one)."""

    @property
    def precision(self) -> str:
        return "double" if self.real_size == 8 else "float"


@dataclass(frozen=True)
class Error:
    """Target -> host: a frame the target did not act on."""

    seq: int
    code: int
    target_version: int
    crc_errors: int

    @property
    def reason(self) -> str:
        return ERROR_NAMES.get(self.code, f"error {self.code}")


def hello(seq: int = 0) -> bytes:
    """Payload of a ``HELLO``."""
    return _HEADER.pack(VERSION, HELLO, seq & 0xFFFFFFFF)


def reset(seq: int = 0) -> bytes:
    """Payload of a ``RESET`` (the compiled parameters again, fresh controller states; the
    sequence restarts)."""
    return _HEADER.pack(VERSION, RESET, seq & 0xFFFFFFFF)


def encode_reply(r: Reply) -> bytes:
    """Payload of a ``REPLY`` (the device simulator's Python side and the tests)."""
    out = [_HEADER.pack(VERSION, REPLY, r.seq & 0xFFFFFFFF),
           _REPLY_FIXED.pack(len(r.u), r.flags, r.crc_errors & 0xFFFF, r.cycles & 0xFFFFFFFF)]
    out += [_JOINT_OUT.pack(u, f) for u, f in zip(r.u, r.fault, strict=True)]
    return b"".join(out)


def decode(payload: bytes) -> Cycle | Reply | Info | Error:
    """A payload as its message; ``ProtocolError`` for a bad one.  A version other than
    ``VERSION`` raises ``VersionMismatch``."""
    if len(payload) < _HEADER.size:
        raise ProtocolError(f"payload too short ({len(payload)} bytes)")
    version, kind, seq = _HEADER.unpack_from(payload)
    body = payload[_HEADER.size:]
    if version != VERSION:
        raise VersionMismatch(version)
    if kind == REPLY:
        if len(body) < _REPLY_FIXED.size:
            raise ProtocolError("REPLY too short")
        n, flags, crc_errors, cycles = _REPLY_FIXED.unpack_from(body)
        if not 1 <= n <= MAX_JOINTS or len(body) != _REPLY_FIXED.size + n * _JOINT_OUT.size:
            raise ProtocolError("REPLY: wrong length")
        joints = [_JOINT_OUT.unpack_from(body, _REPLY_FIXED.size + i * _JOINT_OUT.size)
                  for i in range(n)]
        return Reply(seq, flags, crc_errors, cycles, tuple(j[0] for j in joints),
                     tuple(j[1] for j in joints))
    if kind == INFO:
        if len(body) != _INFO.size:
            raise ProtocolError("INFO: wrong length")
        n, rs, mj, _, hz, dt, fp = _INFO.unpack(body)
        return Info(seq, n, rs, mj, hz, dt, fp.rstrip(b"\x00").decode("ascii", "replace"))
    if kind == ERROR:
        if len(body) != _ERROR.size:
            raise ProtocolError("ERROR: wrong length")
        return Error(seq, *_ERROR.unpack(body))
    if kind == CYCLE:
        if len(body) < _CYCLE_FIXED.size:
            raise ProtocolError("CYCLE too short")
        n, flags, t, dt = _CYCLE_FIXED.unpack_from(body)
        deriv = bool(flags & CYCLE_DERIVATIVES)
        size = _JOINT_IN.size + (_JOINT_DERIV.size if deriv else 0)
        want = _CYCLE_FIXED.size + n * size
        count = 0
        if flags & CYCLE_PARAM:  # u8 count, then the updates
            count = body[want] if len(body) > want else 0
            if not 1 <= count <= MAX_PARAMS:
                raise ProtocolError("CYCLE: wrong length")
            want += 1 + count * _PARAM.size
        if not 1 <= n <= MAX_JOINTS or len(body) != want or \
                flags & ~(CYCLE_PARAM | CYCLE_DERIVATIVES):
            raise ProtocolError("CYCLE: wrong length")
        joints = []
        for i in range(n):
            at = _CYCLE_FIXED.size + i * size
            q, qn, dqn, ddqn = _JOINT_IN.unpack_from(body, at)
            dq, ddq = _JOINT_DERIV.unpack_from(body, at + _JOINT_IN.size) if deriv else (0.0, 0.0)
            joints.append(JointSample(q, qn, dqn, ddqn, dq, ddq))
        at = _CYCLE_FIXED.size + n * size + 1
        params = tuple(_PARAM.unpack_from(body, at + i * _PARAM.size) for i in range(count))
        return Cycle(seq, t, dt, tuple(joints), params, deriv)
    raise ProtocolError(f"unknown frame type 0x{kind:02x}")


class VersionMismatch(ProtocolError):
    """The other end speaks another protocol version."""

    def __init__(self, version: int) -> None:
        super().__init__(f"protocol version mismatch: the target speaks version {version}, "
                         f"this host version {VERSION}")
        self.version = version


@dataclass
class FrameReader:
    """Splits a received byte stream into payloads at the ``0x00`` delimiters.

    ``bad`` counts frames whose COBS or CRC was wrong (they are dropped, never returned).
    """

    max_frame: int = 1024
    bad: int = 0
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[bytes]:
        """The payloads completed by ``data``, in order."""
        out = []
        for chunk_end in _split_keep(data):
            part, done = chunk_end
            self._buf += part
            if not done:
                if len(self._buf) > self.max_frame:
                    self._buf.clear()
                    self.bad += 1
                continue
            body = bytes(self._buf)
            self._buf.clear()
            if not body:
                continue
            try:
                out.append(unframe(body))
            except ProtocolError:
                self.bad += 1
        return out


def _split_keep(data: bytes):
    """``(part, ends_with_delimiter)`` pieces of ``data`` split at zero bytes."""
    start = 0
    while True:
        i = data.find(b"\x00", start)
        if i < 0:
            if start < len(data):
                yield data[start:], False
            return
        yield data[start:i], True
        start = i + 1

