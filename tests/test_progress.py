"""Progress bars: drawn on a terminal, silent on a pipe and with ``--quiet``."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

from rfpt._progress import progress, start_bar, track


def _drain(fd: int, sink: list[bytes]) -> threading.Thread:
    def run() -> None:
        while True:
            try:
                data = os.read(fd, 4096)
            except OSError:  # EIO: the terminal's other side closed
                return
            if not data:
                return
            sink.append(data)
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_bar_on_a_pseudo_terminal_nothing_on_a_pipe_or_when_quiet():
    master, slave = os.openpty()
    got: list[bytes] = []
    reader = _drain(master, got)
    with os.fdopen(slave, "w") as tty:
        with progress(3, "work", file=tty, unit="run") as bar:
            for _ in range(3):
                bar.update(1)
        assert list(track(range(4), "quiet", file=tty, quiet=True)) == [0, 1, 2, 3]
    reader.join(5)
    os.close(master)
    text = b"".join(got).decode(errors="replace")
    assert "work" in text and "3/3" in text and "run" in text
    assert "quiet" not in text

    r, w = os.pipe()
    with os.fdopen(w, "w") as pipe:
        bar = start_bar(5, "piped", file=pipe)
        bar.update(5)
        bar.close()
        assert list(track([1, 2], "piped", file=pipe)) == [1, 2]
    with os.fdopen(r) as f:
        assert f.read() == ""


def _tune_cmd(tmp, name, *extra):
    return [sys.executable, "-m", "rfpt.cli", "tune", "vdp_double_compartment_noisy", "--out",
            str(tmp / name), "--trials", "3", "--storage", "memory", *extra]


def test_rfpt_tune_shows_a_bar_on_a_terminal_and_nothing_with_quiet_or_a_pipe(tmp_path):
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    ttys = {}
    procs = {}
    for name, extra in (("tty", ()), ("quiet", ("--quiet",))):
        master, slave = os.openpty()
        procs[name] = subprocess.Popen(_tune_cmd(tmp_path, name, *extra), stderr=slave,
                                       stdout=subprocess.PIPE, env=env)
        os.close(slave)
        sink: list[bytes] = []
        ttys[name] = (master, sink, _drain(master, sink))
    procs["pipe"] = subprocess.Popen(_tune_cmd(tmp_path, "pipe"), stderr=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env)
    outs = {name: p.communicate(timeout=300) for name, p in procs.items()}
    assert all(p.returncode == 0 for p in procs.values()), outs
    text = {}
    for name, (master, sink, reader) in ttys.items():
        reader.join(10)
        os.close(master)
        text[name] = b"".join(sink).decode(errors="replace")
    assert "tune vdp_double_compartment_noisy" in text["tty"] and "3/3" in text["tty"]
    assert "trial" in text["tty"]
    assert text["quiet"] == ""
    assert outs["pipe"][1] == b""
    for name in procs:  # the command did its work every time
        assert (tmp_path / name / "tune.json").exists()
        assert b"3 trials; best" in outs[name][0]
