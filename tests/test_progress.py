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


def test_rfpt_tune_shows_a_bar_on_a_terminal_and_nothing_on_a_pipe(tmp_path):
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    master, slave = os.openpty()
    tty = subprocess.Popen(_tune_cmd(tmp_path, "tty"), stderr=slave, stdout=subprocess.PIPE,
                           env=env)
    os.close(slave)
    got: list[bytes] = []
    reader = _drain(master, got)
    pipe = subprocess.Popen(_tune_cmd(tmp_path, "pipe"), stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, env=env)
    outs = {"tty": tty.communicate(timeout=300), "pipe": pipe.communicate(timeout=300)}
    assert tty.returncode == 0 and pipe.returncode == 0, outs
    reader.join(10)
    os.close(master)
    text = b"".join(got).decode(errors="replace")
    assert "tune vdp_double_compartment_noisy" in text and "3/3" in text and "trial" in text
    assert outs["pipe"][1] == b""
    for name in outs:  # the command did its work both times
        assert (tmp_path / name / "result" / "tune.json").exists()
        assert b"3 trials; best" in outs[name][0]


def test_rfpt_faults_bar_on_a_terminal_nothing_when_captured(tmp_path, monkeypatch, capsys):
    from rfpt.cli import main

    argv = ["faults", "vdp_double_compartment_noisy", "--duration", "2.5", "--start", "0.5",
            "--variants", "double_compartment"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert capsys.readouterr().err == ""  # captured: not a terminal
    master, slave = os.openpty()
    got: list[bytes] = []
    reader = _drain(master, got)
    with os.fdopen(slave, "w") as tty:
        monkeypatch.setattr(sys, "stderr", tty)
        assert main([*argv, "--out", str(tmp_path / "b")]) == 0
        assert main([*argv, "--out", str(tmp_path / "c"), "--quiet"]) == 0
        monkeypatch.undo()
    reader.join(5)
    os.close(master)
    text = b"".join(got).decode(errors="replace")
    assert text.count("faults: 100%") == 1 and "18/18" in text  # one bar: not with --quiet


def test_rfpt_sweep_bar_on_a_terminal_nothing_when_captured_quiet_or_no_progress(
        tmp_path, monkeypatch, capsys):
    import tomli_w

    from rfpt.cli import main
    from rfpt.sweep import run_sweep, sweep_from_dict

    doc = {"name": "bar", "base": "vdp_double_compartment_noisy", "fixed": {"duration": 0.05},
           "sweep": {"chunk_size": 2}, "axes": {"seed": {"range": [0, 6]}}}
    f = tmp_path / "bar.toml"
    f.write_text(tomli_w.dumps(doc))
    assert main(["sweep", str(f), "--out", str(tmp_path / "a"), "--no-report"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "bar: complete" in captured.out  # captured: not a terminal
    master, slave = os.openpty()
    got: list[bytes] = []
    reader = _drain(master, got)
    with os.fdopen(slave, "w") as tty:
        monkeypatch.setattr(sys, "stderr", tty)
        assert main(["sweep", str(f), "--out", str(tmp_path / "b"), "--no-report"]) == 0
        assert main(["sweep", str(f), "--out", str(tmp_path / "c"), "--no-report",
                     "--quiet"]) == 0
        assert main(["sweep", str(f), "--out", str(tmp_path / "d"), "--no-report",
                     "--no-progress"]) == 0
        monkeypatch.undo()
        # the Python API: a bar on the given terminal, resumed from the runs already done
        sweep = sweep_from_dict(doc)
        run_sweep(sweep, tmp_path / "e", max_chunks=1, progress=False, report=False)
        run_sweep(sweep, tmp_path / "e", resume=True, progress=tty, report=False)
    reader.join(5)
    os.close(master)
    text = b"".join(got).decode(errors="replace")
    assert text.count("sweep bar: 100%") == 2, text  # not with --quiet nor --no-progress
    assert "6/6" in text and "run" in text
    assert "2/6" in text  # the resumed run's bar starts at the chunk already stored
    assert "[####" not in text  # the sweep's own progress line is gone
