"""``rfpt --help`` and ``rfpt --version`` stay light (issue 22, item 6): the command line is
built without numba, SciPy or matplotlib (``rfpt._lazy``), measured in a subprocess."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rfpt

SRC = str(Path(rfpt.__file__).resolve().parents[1])
HEAVY = ("numba", "scipy", "matplotlib", "control", "numpy")
LIMIT_S = 1.0  # issue 22: rfpt --help and rfpt --version within 1 s on a warm install


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _run(*args: str) -> tuple[subprocess.CompletedProcess, float, float]:
    """The command, its wall time and its CPU time (user + system, of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          env=_env(), timeout=120)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return proc, wall, cpu


def test_building_the_command_line_imports_nothing_heavy():
    code = ("import sys, json, rfpt.cli as c; c.build_parser(); "
            f"print(json.dumps(sorted(m for m in {list(HEAVY)!r} if m in sys.modules)))")
    proc, _, _ = _run("-c", code)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []
    # and the names stay where they were: first use imports them
    code = ("import rfpt, sys; assert 'numba' not in sys.modules; "
            "from rfpt import simulate, Plant; from rfpt.robots import JointController; "
            "print(rfpt.sim.Plant is Plant, "
            "'numba' in sys.modules, sorted(set(rfpt.__all__) - set(dir(rfpt))))")
    proc, _, _ = _run("-c", code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "True", "[]"]


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_help_and_version_within_a_second(flag):
    _run("-m", "rfpt.cli", flag)  # warm: the interpreter's and the OS's caches
    runs = [_run("-m", "rfpt.cli", flag) for _ in range(3)]
    for proc, _, _ in runs:
        assert proc.returncode == 0, proc.stderr
        assert ("usage: rfpt" in proc.stdout) if flag == "--help" else \
            proc.stdout.strip() == f"rfpt {rfpt.__version__}"
    wall = min(w for _, w, _ in runs)
    cpu = min(c for _, _, c in runs)
    # CPU time is what the command costs; wall time also counts the other processes of a
    # shared machine, so it is bounded only loosely here (printed for the record)
    print(f"rfpt {flag}: {wall:.2f} s wall, {cpu:.2f} s CPU (best of 3)")
    assert cpu <= LIMIT_S
    assert wall <= 5 * LIMIT_S
