"""Processor- and hardware-in-the-loop: the C controller on a target, the plant on the host,
one frame of the rfpt_link protocol per control cycle, one loop for one axis and robots
(docs/pil.md, docs/protocol.md)."""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._api import run_hil, run_on, run_pil, write_outputs
    from ._build import build_fuzzer, build_host_link, build_target
    from ._device import DeviceSimulator
    from ._loop import PilRun, run_loop
    from ._plant import HostPlant, loop_noise
    from ._protocol import (
        VERSION,
        Cycle,
        Error,
        FrameReader,
        Info,
        JointSample,
        ProtocolError,
        Reply,
        VersionMismatch,
        cobs_decode,
        cobs_encode,
        crc32,
        decode,
        frame,
        unframe,
    )
    from ._session import HostLink, LinkError, LinkFaults, LinkStats, TargetSilent
    from ._transport import QemuTarget, SerialPort, Transport
    from ._updates import ParamUpdate, parse_set

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "VERSION",
    "Cycle",
    "DeviceSimulator",
    "Error",
    "FrameReader",
    "HostLink",
    "HostPlant",
    "Info",
    "JointSample",
    "LinkError",
    "LinkFaults",
    "LinkStats",
    "ParamUpdate",
    "PilRun",
    "ProtocolError",
    "QemuTarget",
    "Reply",
    "SerialPort",
    "TargetSilent",
    "Transport",
    "VersionMismatch",
    "build_fuzzer",
    "build_host_link",
    "build_target",
    "cobs_decode",
    "cobs_encode",
    "crc32",
    "decode",
    "frame",
    "loop_noise",
    "parse_set",
    "run_hil",
    "run_loop",
    "run_on",
    "run_pil",
    "unframe",
    "write_outputs",
]
