"""Byte links between the host and a target: QEMU's UART on a loopback TCP socket, or a real
serial port (pyserial)."""

from __future__ import annotations

import select
import socket
import subprocess
import time
from pathlib import Path

from ._build import need_tool

QEMU = "qemu-system-arm"
QEMU_MACHINE = "mps2-an500"
CONNECT_TIMEOUT_S = 20.0
"""How long QEMU may take to start and connect its UART to the host [s]."""


class Transport:
    """A byte link: ``send`` all bytes, ``recv`` what arrives within a timeout."""

    name = "link"

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def recv(self, timeout: float) -> bytes:
        """Bytes received within ``timeout`` seconds (``b""``: none)."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class QemuTarget(Transport):
    """QEMU ``mps2-an500`` running ``elf``, its UART0 connected to a TCP socket that this host
    listens on at 127.0.0.1 (an ephemeral port; nothing else is opened)."""

    name = "qemu"

    def __init__(self, elf: str | Path, qemu: str = QEMU) -> None:
        exe = need_tool(qemu, "qemu-system-arm")
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.bind(("127.0.0.1", 0))
        self._srv.listen(1)
        port = self._srv.getsockname()[1]
        self.command = [exe, "-M", QEMU_MACHINE, "-nographic", "-monitor", "none",
                        "-serial", f"tcp:127.0.0.1:{port},nodelay=on",
                        "-semihosting-config", "enable=on,target=native",
                        "-kernel", str(elf)]
        self.proc = subprocess.Popen(self.command, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self._sock: socket.socket | None = None
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        try:
            while self._sock is None:
                if self.proc.poll() is not None:
                    out = self.proc.stdout.read().decode(errors="replace").strip()
                    raise RuntimeError(f"QEMU exited with status {self.proc.returncode} before "
                                       f"connecting its UART: {out.splitlines()[:1]}")
                if time.monotonic() > deadline:
                    raise TimeoutError(f"QEMU did not connect its UART within "
                                       f"{CONNECT_TIMEOUT_S:g} s")
                r, _, _ = select.select([self._srv], [], [], 0.1)
                if r:
                    self._sock, _ = self._srv.accept()
        except BaseException:
            self.close()
            raise
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock.setblocking(False)

    def send(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            _, w, _ = select.select([], [self._sock], [], 1.0)
            if w:
                n = self._sock.send(view)
                view = view[n:]
            elif self.proc.poll() is not None:
                raise ConnectionError("QEMU has exited")

    def recv(self, timeout: float) -> bytes:
        r, _, _ = select.select([self._sock], [], [], max(timeout, 0.0))
        if not r:
            return b""
        try:
            data = self._sock.recv(65536)
        except BlockingIOError:
            return b""
        if not data:  # the peer closed: QEMU has gone; behave like a silent target
            time.sleep(max(timeout, 0.0))
        return data

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        self._srv.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


class SerialPort(Transport):
    """A serial port through pyserial (a real board, or one end of a pseudo-terminal pair)."""

    name = "serial"

    def __init__(self, port: str, baud: int) -> None:
        from .._validate import integer

        integer("hil.baud", baud, ge=1)
        try:
            import serial
        except ImportError as exc:  # pragma: no cover - pyserial is in the hil extra
            raise FileNotFoundError("pyserial is not installed (pip install rfpt[hil])") \
                from exc
        try:
            self._port = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=2.0)
        except (serial.SerialException, OSError) as exc:
            reason = str(exc).split(":")[0] if str(exc) else type(exc).__name__
            raise ValueError(f"hil.port: cannot open {port!r} ({reason})") from None
        self._port.reset_input_buffer()

    def send(self, data: bytes) -> None:
        self._port.write(data)
        self._port.flush()

    def recv(self, timeout: float) -> bytes:
        try:
            fd = self._port.fileno()
        except (AttributeError, OSError, NotImplementedError):  # pragma: no cover - not POSIX
            fd = None
        if fd is not None:  # wait with select: no port reconfiguration per call
            r, _, _ = select.select([fd], [], [], max(timeout, 0.0))
            if not r:
                return b""
            return self._port.read(max(self._port.in_waiting, 1))
        self._port.timeout = max(timeout, 0.0)
        first = self._port.read(1)
        if not first:
            return b""
        self._port.timeout = 0
        return first + self._port.read(self._port.in_waiting or 0)

    def close(self) -> None:
        self._port.close()
