"""Sweep robustness: diverged and faulted runs are data, a raising run costs only itself, a
killed sweep (SIGKILL mid-run) leaves only whole chunk files and resumes to the same result."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

from rfpt.controllers import FAULT_NONFINITE_MEASUREMENT
from rfpt.sim._loop import M_RUN_ERROR
from rfpt.sweep import SweepStore, pack_chunk, run_sweep, sweep_from_dict
from rfpt.sweep._runner import execute, run_chunk, run_errors

SRC = Path(__file__).resolve().parents[1] / "src"


def doc(**over):
    d = {"name": "robust", "base": "vdp_double_compartment_noisy",
         "fixed": {"duration": 0.5,
                   "faults": {"events": [{"kind": "nonfinite", "start": 0.2,
                                          "duration": 0.003}]},
                   # unguarded: the wrong sign of b_c must diverge (the shipped guards catch it)
                   **{f"controller.guards.{g}": math.inf for g in (
                       "max_jump", "max_deformation", "growth_floor", "max_error", "u_limit")}},
         "sweep": {"chunk_size": 2, "error_bound": 10.0},
         "axes": {"controller.b_c": [-1, 1], "seed": {"range": [0, 2]}}}
    d.update(over)
    return d


def test_diverged_and_faulted_runs_are_recorded(tmp_path):
    ds = run_sweep(sweep_from_dict(doc()), tmp_path / "o", progress=False, report=False)
    healthy = ds.sel({"controller.b_c": -1})
    wrong = ds.sel({"controller.b_c": 1})
    assert np.all(healthy.diverged == 0) and np.all(wrong.diverged == 1)
    assert np.all((wrong.diverged_at > 0) & (wrong.diverged_at < 0.5))
    assert np.all(healthy.n_faults == 3)
    np.testing.assert_allclose(healthy.first_fault_at, 0.2)
    assert np.all(healthy.first_fault_code == FAULT_NONFINITE_MEASUREMENT)
    assert np.all(ds.run_error == 0)
    reasons = json.loads(ds.attrs["fault_reasons"])
    assert "non-finite measurement" in reasons[str(FAULT_NONFINITE_MEASUREMENT)]


def test_a_run_that_raises_is_recorded_and_the_others_run(tmp_path):
    sweep = sweep_from_dict(doc())
    task = pack_chunk(sweep, 0)
    idx, batch = task.groups[0]
    # the batch call raises, then each run is retried alone (and raises too)
    bad = batch.take(np.arange(len(batch)))
    # a corrupt task: numba cannot type an object array, the call raises before compiling
    # (a reshaped int array would compile a second loop for ~25 s, then fail at run time)
    bad.seeds = bad.seeds.astype(object)
    task.groups[0] = (idx, bad)
    chunk, metrics = run_chunk(task, threads=1)
    errors = run_errors(chunk)
    assert sorted(errors) == [0, 1] and all("Error" in m for m in errors.values())
    assert np.all(metrics[:, M_RUN_ERROR] == 1.0) and np.all(np.isnan(metrics[:, 0]))
    store = SweepStore(tmp_path / "o", sweep)

    def submit(todo):
        for c in todo:
            if c == 0:
                yield chunk, metrics, errors
            elif c == 1:
                yield c, None, "KilledWorker: worker lost"  # a whole chunk lost: pending
            else:
                yield (*run_chunk(pack_chunk(sweep, c)), run_errors(c))
    assert execute(sweep, store, chunks=range(sweep.n_chunks), submit=submit) == 1
    ds = store.dataset()
    assert int(ds.run_error.sum()) == 2
    assert set(json.loads(ds.attrs["run_errors"])) == {"0", "1"}
    assert json.loads(ds.attrs["failed_chunks"]) == {"1": "KilledWorker: worker lost"}
    assert store.pending_chunks() == [1]


def test_killed_sweep_resumes_without_corrupt_files(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("""
name = "killme"
base = "vdp_double_compartment_noisy"
[fixed]
duration = 20.0
[sweep]
chunk_size = 2
[axes]
seed = { range = [0, 40] }
""")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen([sys.executable, "-m", "rfpt.cli", "sweep", str(f), "--out",
                             str(out), "--threads", "1", "--no-progress", "--no-report"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    chunks = out / "chunks"
    deadline = time.time() + 120
    while time.time() < deadline:
        if chunks.exists() and len(list(chunks.glob("chunk_*.npy"))) >= 3:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    done = sorted(chunks.glob("chunk_*.npy"))
    assert 3 <= len(done) < 20
    for p in done:  # every chunk file is whole
        assert np.load(p).shape[0] == 2
    assert not (out / "sweep.nc").exists()
    from rfpt.sweep import load_sweep

    resumed = run_sweep(load_sweep(f), out, resume=True, progress=False, report=False,
                        threads=1)
    assert resumed.attrs["complete"] == 1
    full = run_sweep(load_sweep(f), tmp_path / "full", progress=False, report=False,
                     threads=1)
    xr.testing.assert_identical(resumed, full)
