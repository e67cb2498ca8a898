"""The host's end of the rfpt_link protocol (docs/protocol.md): ``HostLink`` over a
``Transport`` (hello, one exchange per cycle, late and duplicate answers, counters), the
host-side fault injection on the frames sent (``LinkFaults``) and the link's counters
(``LinkStats``).  The loop that uses it is ``rfpt.pil.run_loop``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as v
from . import _protocol as proto
from ._transport import Transport

ACTION_OK, ACTION_CORRUPT, ACTION_DROP, ACTION_DUPLICATE, ACTION_LATE = range(5)
ACTION_NAMES = ("ok", "corrupt", "drop", "duplicate", "late")

LOCKSTEP_TIMEOUT_S = 2.0
"""Lockstep: how long the host waits for one answer before it counts the cycle as lost [s]."""
SILENT_AFTER_S = 5.0
"""A target that sends nothing for this long is silent: the host stops the plant [s]."""
HELLO_TIMEOUT_S = 10.0
"""How long the host waits for the target's INFO at the start [s]."""


class LinkError(ValueError):
    """The target refused the run's frames (joint count, dt, configuration): a one-line
    message."""


class TargetSilent(RuntimeError):
    """The target sent nothing within the silence timeout."""


@dataclass(frozen=True)
class LinkFaults:
    """Host-side fault injection on the frames the host sends, one action per cycle.

    Attributes
    ----------
    corrupt, drop, duplicate, late : float
        Probability per cycle that the frame has one bit flipped (the CRC must reject it),
        is never sent, is sent twice, or is sent only after its answer's deadline.
    seed : int
        Seed of the schedule (NumPy ``default_rng``).
    """

    corrupt: float = 0.0
    drop: float = 0.0
    duplicate: float = 0.0
    late: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("corrupt", "drop", "duplicate", "late"):
            v.number(f"link_faults.{name}", getattr(self, name), ge=0.0, le=1.0)
        v.integer("link_faults.seed", self.seed, ge=0)
        total = self.corrupt + self.drop + self.duplicate + self.late
        if total > 1.0:
            raise v.ConfigError("link_faults", "probabilities summing to <= 1", total)

    def schedule(self, n: int) -> np.ndarray:
        """The action of each of ``n`` cycles (``ACTION_*``); cycle 0 is always sent intact."""
        rng = np.random.default_rng(self.seed)
        u = rng.random(n)
        edges = np.cumsum([self.corrupt, self.drop, self.duplicate, self.late])
        actions = np.searchsorted(edges, u, side="right") + 1
        actions[u >= edges[-1]] = ACTION_OK
        actions[0] = ACTION_OK
        return actions.astype(np.int64)

    def corrupt_frame(self, frame: bytes, rng: np.random.Generator) -> bytes:
        """``frame`` with one bit flipped in one byte before the delimiter, never producing a
        zero byte (so that the target sees exactly one bad frame)."""
        b = bytearray(frame)
        while True:
            i = int(rng.integers(0, len(b) - 1))
            flipped = b[i] ^ (1 << int(rng.integers(0, 8)))
            if flipped != 0:
                b[i] = flipped
                return bytes(b)


@dataclass
class LinkStats:
    """Counters of one run (what ``pil.json`` reports)."""

    frames_sent: int = 0
    frames_lost: int = 0
    """Cycles whose command never arrived in time (lost, rejected or late): the plant kept
    the previous input."""
    crc_errors: int = 0
    injected: dict[str, int] = field(default_factory=lambda: {a: 0 for a in ACTION_NAMES[1:]})
    target_rejected: int = 0
    """Frames the target reported rejecting (its CRC counter)."""
    host_rejected: int = 0
    """Frames from the target that failed COBS/CRC on the host."""
    stale_replies: int = 0
    """Answers that arrived after their cycle's deadline (discarded)."""
    duplicate_replies: int = 0
    """Second answers to one cycle (the target answers a duplicate frame again, flagged)."""
    gap_replies: int = 0
    """Answers flagged by the target: lost frames before them were bridged with NaN."""
    timeouts: int = 0
    deadline_misses: int = 0
    host_overruns: int = 0
    busy_skips: int = 0
    late_applied: int = 0
    """Real time: late answers applied when they arrived (a command is never thrown away
    while it is the newest one)."""
    """Real time: cycles not sent because the previous frame was still unanswered (a target
    slower than dt); the target bridges them like lost frames."""
    """Real time: cycles the host started more than a period late (its schedule re-anchored)."""


class HostLink:
    """The protocol over a ``Transport``: hello, one exchange per cycle, counters."""

    def __init__(self, transport: Transport, silent_after: float = SILENT_AFTER_S) -> None:
        self.transport = transport
        self.reader = proto.FrameReader()
        self.silent_after = float(silent_after)
        self.stats = LinkStats()
        self._last_rx = time.monotonic()
        self._answered = True  # nothing sent since the last frame received
        self._target_crc = 0
        self._queue: list[tuple[proto.Reply | proto.Info | proto.Error, float]] = []
        self._sent_at: dict[int, float] = {}
        self._late: list[tuple[proto.Reply, float]] = []
        self._arrived = 0.0
        self.rtt_s: list[float] = []
        """Round-trip time of every cycle answered, in time or late [s] (send to arrival)."""

    def _pump(self, timeout: float) -> None:
        data = self.transport.recv(timeout)
        now = time.monotonic()
        if data:
            for payload in self.reader.feed(data):
                self._last_rx = now
                self._answered = True
                try:
                    msg = proto.decode(payload)
                except proto.VersionMismatch:
                    raise
                except proto.ProtocolError:
                    self.stats.host_rejected += 1
                    continue
                self._queue.append((msg, now))
        self.stats.host_rejected = max(self.stats.host_rejected, self.reader.bad)
        if now - self._last_rx > self.silent_after:
            raise TargetSilent(f"the target sent nothing for {self.silent_after:g} s")

    def _note(self, msg, at: float) -> None:
        if isinstance(msg, proto.Reply | proto.Error):
            self._target_crc = msg.crc_errors
        if isinstance(msg, proto.Reply):
            sent = self._sent_at.pop(msg.seq, None)
            if sent is not None:
                self.rtt_s.append(at - sent)

    def hello(self, timeout: float = HELLO_TIMEOUT_S, reset: bool = True) -> proto.Info:
        """Ask the target who it is (and with ``reset``, start its controllers afresh)."""
        deadline = time.monotonic() + timeout
        self._last_rx = time.monotonic()
        payload = proto.reset(0) if reset else proto.hello(0)
        self.transport.send(b"\x00" + proto.frame(payload))  # a leading delimiter resyncs
        next_try = time.monotonic() + 1.0
        while True:
            while self._queue:
                msg, _ = self._queue.pop(0)
                if isinstance(msg, proto.Info):
                    self._target_crc = 0
                    return msg
                if isinstance(msg, proto.Error) and msg.code == proto.ERR_VERSION:
                    raise proto.VersionMismatch(msg.target_version)
            now = time.monotonic()
            if now > deadline:
                raise TargetSilent(f"the target did not answer HELLO within {timeout:g} s")
            if now > next_try:  # a board that was still booting: ask again
                self.transport.send(b"\x00" + proto.frame(payload))
                next_try = now + 1.0
            self._last_rx = now
            self._pump(min(0.1, deadline - now))

    def exchange(self, cycle: proto.Cycle, action: int, deadline_s: float | None,
                 rng: np.random.Generator, faults: LinkFaults,
                 timeout: float = LOCKSTEP_TIMEOUT_S) -> tuple[proto.Reply | None, float]:
        """Send one cycle (with the injected ``action``) and wait for its answer until
        ``deadline_s`` (``time.monotonic``; ``None``: ``timeout`` seconds after sending);
        returns ``(reply or None, arrival time)``."""
        wire = proto.frame(cycle.encode())
        if self._answered:  # the silence clock starts at the first send after a frame came
            self._last_rx = time.monotonic()
            self._answered = False
        if action != ACTION_OK:
            self.stats.injected[ACTION_NAMES[action]] += 1
        if action == ACTION_CORRUPT:
            self.transport.send(faults.corrupt_frame(wire, rng))
        elif action == ACTION_DUPLICATE:
            self.transport.send(wire + wire)
        elif action in (ACTION_OK,):
            self.transport.send(wire)
        if action != ACTION_DROP and action != ACTION_LATE:
            self.stats.frames_sent += 1 + (action == ACTION_DUPLICATE)
            self._sent_at[cycle.seq] = time.monotonic()
        if deadline_s is None:
            deadline_s = time.monotonic() + timeout
        reply = self._wait(cycle.seq, deadline_s)
        arrived = self._arrived if reply is not None else time.monotonic()
        if action == ACTION_LATE:  # its deadline has passed: now it goes out
            self.transport.send(wire)
            self.stats.frames_sent += 1
            self._sent_at[cycle.seq] = time.monotonic()
        if reply is None:
            self.stats.frames_lost += 1
        return reply, arrived

    def _wait(self, seq: int, deadline_s: float) -> proto.Reply | None:
        while True:
            while self._queue:
                msg, at = self._queue.pop(0)
                self._note(msg, at)
                if isinstance(msg, proto.Reply):
                    if msg.seq == seq:
                        if msg.flags & proto.FLAG_GAP:
                            self.stats.gap_replies += 1
                        self._arrived = at
                        return msg
                    if msg.flags & proto.FLAG_DUPLICATE:
                        self.stats.duplicate_replies += 1
                    else:
                        self.stats.stale_replies += 1
                        self._late.append((msg, at))
                elif isinstance(msg, proto.Error):
                    if msg.code == proto.ERR_VERSION:
                        raise proto.VersionMismatch(msg.target_version)
                    if msg.code == proto.ERR_CRC:
                        return None  # our frame was rejected: this cycle is lost
                    if msg.code == proto.ERR_STALE:
                        continue
                    if msg.seq == seq:
                        raise LinkError(f"the target refused cycle {seq}: {msg.reason}")
            remaining = deadline_s - time.monotonic()
            if remaining <= 0:
                self.stats.timeouts += 1
                return None
            self._pump(min(remaining, 0.05))

    def take_late(self) -> list[tuple[proto.Reply, float]]:
        """The answers that arrived after their deadline since the last call, with their
        arrival times."""
        late, self._late = self._late, []
        return late

    def busy(self, max_age: float) -> bool:
        """Whether a frame sent less than ``max_age`` seconds ago is still unanswered (older
        ones are presumed lost and forgotten)."""
        now = time.monotonic()
        for seq in [q for q, t in self._sent_at.items() if now - t > max_age]:
            del self._sent_at[seq]
        return bool(self._sent_at)

    def skip(self, deadline_s: float) -> None:
        """Real time: send nothing this cycle (the target is still busy), but read what
        arrives until ``deadline_s``."""
        self.stats.busy_skips += 1
        self.stats.frames_lost += 1
        while True:
            while self._queue:
                msg, at = self._queue.pop(0)
                self._note(msg, at)
                if isinstance(msg, proto.Reply):
                    self.stats.stale_replies += 1
                    self._late.append((msg, at))
            remaining = deadline_s - time.monotonic()
            if remaining <= 0:
                return
            self._pump(min(remaining, 0.05))

    def drain(self, seconds: float = 0.05) -> None:
        """Read what is still in flight (late answers, counters) for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                self._pump(max(end - time.monotonic(), 0.0))
            except TargetSilent:
                break
            while self._queue:
                msg, at = self._queue.pop(0)
                self._note(msg, at)
                if isinstance(msg, proto.Reply):
                    if msg.flags & proto.FLAG_DUPLICATE:
                        self.stats.duplicate_replies += 1
                    else:
                        self.stats.stale_replies += 1

    def finish(self) -> LinkStats:
        """Final counters: CRC errors seen on both ends."""
        s = self.stats
        s.target_rejected = self._target_crc
        s.host_rejected = max(s.host_rejected, self.reader.bad)
        s.crc_errors = s.target_rejected + s.host_rejected
        return s
