"""Processes compiling at once share their compiles (``rfpt._jit_cache.share_compiles``: rfpt's
tuning and Dask workers, the suite's xdist workers): two processes that start the same compile
at the same moment, with one empty cache, compile it once; the other loads it.  Without the
lock both would compile (numba looks into its cache only before it starts)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, os, sys, time
from pathlib import Path
from rfpt._jit_cache import share_compiles
share_compiles()
from rfpt.plants._drive import pwm_signed
barrier = Path({barrier!r})
(barrier / str(os.getpid())).touch()
while len(list(barrier.iterdir())) < {n}:  # all started: the compiles overlap
    time.sleep(0.01)
for args in {calls}:
    pwm_signed(*args)
print(json.dumps([sum(pwm_signed._cache_misses.values()), sum(pwm_signed._cache_hits.values())]))
"""
FLOATS, INTS = (0.5, 255.0, 1.0), (1, 255.0, 1.0)
"""Two signatures of one function (a float and an int first argument)."""


def _at_once(tmp_path: Path, *calls: tuple) -> list[list[int]]:
    """``[misses, hits]`` of ``pwm_signed``'s disk cache in one process per entry of ``calls``
    (the calls it makes), all started at once on one cache folder (``tmp_path / "cache"``)."""
    barrier = tmp_path / f"barrier-{len(list(tmp_path.glob('barrier-*')))}"
    barrier.mkdir()
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",
                                                            "RFPT_NUMBA_CACHE_DIR")}
    env["RFPT_CACHE_DIR"] = str(cache)
    procs = [subprocess.Popen([sys.executable, "-c", CHILD.replace("{n}", str(len(calls)))
                               .format(barrier=str(barrier), calls=c)],
                              env=env, stdout=subprocess.PIPE, text=True) for c in calls]
    counts = [json.loads(p.communicate(timeout=600)[0]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    return counts


def test_two_processes_compile_a_function_once(tmp_path):
    counts = _at_once(tmp_path, [FLOATS], [FLOATS])
    # [misses, hits] of each: one compiled, the other loaded what it saved
    assert sorted(counts) == [[0, 1], [1, 0]]


def test_two_signatures_saved_at_once_are_both_kept(tmp_path):
    """Two processes saving two signatures of one function into its index at once: both
    entries are kept (numba's index save alone reads, extends and replaces the file), so a
    third process loads both."""
    assert sorted(_at_once(tmp_path, [FLOATS], [INTS])) == [[1, 0], [1, 0]]
    assert _at_once(tmp_path, [FLOATS, INTS]) == [[0, 2]]
