"""``rfpt tune`` processes: workers end with their parent, trials a killed process left
RUNNING are failed and not counted, two processes starting together on a fresh SQLite study
both succeed with their own sampler seed streams (rfpt.tune._study)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import optuna
import tomli_w

from rfpt.cli import main
from rfpt.experiments._scenario import SCENARIO_DIR
from rfpt.tune._study import (
    OWNER_ATTR,
    claim_streams,
    fail_dead_trials,
    n_trials_in,
    process_identity,
    stream_seed,
)

SRC = Path(__file__).resolve().parents[1] / "src"


def _scenario(folder: Path, duration: float = 0.2) -> Path:
    doc = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text())
    doc["duration"] = duration
    path = folder / "s.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def _tune(scenario: Path, out: Path, *argv: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.Popen([sys.executable, "-m", "rfpt.cli", "tune", str(scenario), "--out",
                             str(out), "--quiet", *argv], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended


def _running_owners(db: Path) -> set[int]:
    """Process ids that own a RUNNING trial of the study database ``db`` (read-only)."""
    if not db.exists():
        return set()
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as con:
            rows = con.execute(
                "select a.value_json from trial_user_attributes a join trials t on "
                "a.trial_id = t.trial_id where a.key = ? and t.state = 'RUNNING'",
                (OWNER_ATTR,)).fetchall()
    except sqlite3.Error:
        return set()
    return {int(json.loads(v).rsplit(":", 2)[1]) for (v,) in rows}


def _dead_identity() -> str:
    pid = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                         capture_output=True, text=True, check=True).stdout.strip()
    return process_identity(os.getpid()).rsplit(":", 2)[0] + f":{pid}:1"


def test_trials_of_a_dead_process_are_failed_and_only_finished_ones_count(tmp_path):
    study = optuna.create_study(storage=f"sqlite:///{tmp_path / 'db.sqlite'}",
                                study_name="s")
    done = study.ask()
    study.tell(done, 1.0)
    orphan, mine, unknown = study.ask(), study.ask(), study.ask()
    orphan.set_user_attr(OWNER_ATTR, _dead_identity())
    mine.set_user_attr(OWNER_ATTR, process_identity())
    assert n_trials_in(study) == 1  # running trials do not count
    assert fail_dead_trials(study) == 1
    states = {t.number: t.state.name for t in study.get_trials()}
    assert states == {0: "COMPLETE", 1: "FAIL", 2: "RUNNING", 3: "RUNNING"}
    assert study.get_trials()[1].user_attrs["failed_because"].startswith("its process ended")
    assert n_trials_in(study) == 2
    del unknown
    # sampler seed streams: claimed in turn, each its own seed
    assert [claim_streams(study, 2), claim_streams(study, 1)] == [0, 2]
    assert len({stream_seed(0, k) for k in range(50)}) == 50
    assert stream_seed(0, 1) == stream_seed(0, 1) != stream_seed(1, 1)


def test_sigkill_of_tune_with_two_workers_leaves_no_process(tmp_path, capsys):
    scenario, out = _scenario(tmp_path), tmp_path / "out"
    proc = _tune(scenario, out, "--trials", "400", "--workers", "2")
    deadline = time.monotonic() + 180
    workers: list[int] = []
    while time.monotonic() < deadline and proc.poll() is None:
        kids = _children(proc.pid)
        workers = [k for k in kids
                   if b"spawn_main" in Path(f"/proc/{k}/cmdline").read_bytes()]
        if workers and _running_owners(out / "study.db") >= {proc.pid, *workers}:
            break  # both processes are running trials
        time.sleep(0.1)
    assert workers and proc.poll() is None, proc.communicate()
    everyone = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    t0 = time.monotonic()
    while any(_alive(p) for p in everyone) and time.monotonic() - t0 < 5.0:
        time.sleep(0.05)
    assert not [p for p in everyone if _alive(p)], "processes left after 5 s"
    # opened again: the trials the killed processes left running are failed, not counted
    assert main(["tune", str(scenario), "--out", str(out), "--trials", "0", "--quiet"]) == 0
    trials = optuna.load_study(study_name="vdp_double_compartment_noisy",
                               storage=f"sqlite:///{out / 'study.db'}").get_trials()
    assert not [t for t in trials if t.state.name == "RUNNING"]
    assert any(t.state.name == "FAIL" for t in trials)
    doc = json.loads((out / "result" / "tune.json").read_text())
    assert doc["n_trials"] == len(trials) and doc["n_failed"] >= 1
    assert "marked failed" in capsys.readouterr().out


def test_two_first_tunes_together_on_a_fresh_study_both_succeed_without_repeats(tmp_path):
    scenario, out = _scenario(tmp_path), tmp_path / "out"
    procs = [_tune(scenario, out, "--trials", "5", "--seed", "0") for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    trials = optuna.load_study(study_name="vdp_double_compartment_noisy",
                               storage=f"sqlite:///{out / 'study.db'}").get_trials()
    assert len(trials) == 10 and all(t.state.name == "COMPLETE" for t in trials)
    assert len({tuple(sorted(t.params.items())) for t in trials}) == 10  # no repeats
    assert sum(bool(t.user_attrs.get("start")) for t in trials) == 1  # enqueued once
    owners = {t.user_attrs[OWNER_ATTR] for t in trials}
    assert len(owners) == 2  # both processes ran trials
    doc = json.loads((out / "result" / "tune.json").read_text())
    assert doc["n_trials"] >= 5
