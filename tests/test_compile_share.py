"""The suite's xdist workers compile a function once between them (tests/_compile_share.py):
two processes that start the same compile at the same moment, with one empty cache, compile
it once; the other loads it.  Without the lock both would compile (numba looks into its
cache only before it starts)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent

CHILD = """
import json, os, sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
import _compile_share
_compile_share.install()
from rfpt.plants._drive import pwm_signed
barrier = Path({barrier!r})
(barrier / str(os.getpid())).touch()
while len(list(barrier.iterdir())) < 2:  # both started: the compiles overlap
    time.sleep(0.01)
pwm_signed(0.5, 255.0, 1.0)
print(json.dumps([sum(pwm_signed._cache_misses.values()), sum(pwm_signed._cache_hits.values())]))
"""


def test_two_processes_compile_a_function_once(tmp_path):
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",
                                                            "RFPT_NUMBA_CACHE_DIR")}
    env["RFPT_CACHE_DIR"] = str(cache)
    code = CHILD.format(tests=str(HERE), barrier=str(barrier))
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              text=True) for _ in range(2)]
    counts = [json.loads(p.communicate(timeout=600)[0]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    # [misses, hits] of each: one compiled, the other loaded what it saved
    assert sorted(counts) == [[0, 1], [1, 0]]
