"""Every file a command writes stays under ``--out``, appears only complete, and an earlier
result survives a failing or killed run (rfpt._output); bad paths and values are one line.

The SIGKILL tests fork the commands from one warm process (tests/kill_server.py) and kill them
at seeded random instants: 20 kills each of ``rfpt run``, ``rfpt reproduce motor`` and
``rfpt tune``.
"""

from __future__ import annotations

import json
import math
import os
import random
import re
import shutil
import socket
import sqlite3
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
import tomli_w

from rfpt import _output
from rfpt.cli import main
from rfpt.experiments._scenario import SCENARIO_DIR

HERE = Path(__file__).parent
KILLS = 20


def _doc(base: str = "vdp_double_compartment", **fields) -> dict:
    """A shipped scenario document with dotted fields replaced (short by default)."""
    doc = tomllib.loads((SCENARIO_DIR / f"{base}.toml").read_text())
    fields.setdefault("duration", 0.2)
    for path, value in fields.items():
        node = doc
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return doc


def _write(folder: Path, doc: dict, file: str = "s.toml") -> Path:
    path = folder / file
    path.write_text(tomli_w.dumps(doc))
    return path


def _tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (hidden ones too) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: ") and "\n" not in err, err
    return err.removeprefix("rfpt: error: ")


# --- names, failures, bad paths ---------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../escaped", "/abs/path", "a/b", ".hidden", "", "x y"])
def test_a_name_that_is_not_a_file_name_is_refused_and_nothing_is_written(tmp_path, capsys,
                                                                         name):
    work = tmp_path / "deep" / "er"
    work.mkdir(parents=True)
    scenario = _write(work, _doc(name=name))
    before = _tree(tmp_path)
    for argv in (["run", str(scenario)], ["tune", str(scenario), "--trials", "1"]):
        assert main([*argv, "--out", str(work / "out")]) == 2
        assert _one_line(capsys).startswith("name: must be a plain file name")
    robot = _write(work, {"kind": "robot", "name": name, "duration": 0.1}, "robot.toml")
    before[str(robot.relative_to(tmp_path))] = robot.read_bytes()
    assert main(["run", str(robot), "--out", str(work / "out")]) == 2
    assert _one_line(capsys).startswith("name: must be a plain file name")  # one reader
    assert _tree(tmp_path) == before  # nothing written anywhere, inside --out or out of it
    assert not Path("/abs/path").exists()
    with pytest.raises(ValueError, match="must be a plain file name"):
        _output.inside(tmp_path, "../x.png")


def test_a_failing_run_leaves_the_earlier_result_byte_identical(tmp_path, capsys,
                                                                monkeypatch):
    out = tmp_path / "out"
    good, other = _write(tmp_path, _doc()), _write(tmp_path, _doc(seed=7), "other.toml")
    bad = _write(tmp_path, _doc(**{"trajectory.omega": 1e308}), "bad.toml")
    assert main(["run", str(good), "--out", str(out)]) == 0
    earlier = _tree(out)
    assert set(earlier) == {".rfpt-output", "metrics.json", "vdp_double_compartment.nc",
                            "vdp_double_compartment.png"}
    siblings = sorted(os.listdir(tmp_path))
    # a bad value found by validation (it used to end in the plot, after writing)
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert _one_line(capsys).startswith("trajectory.omega: must be a value that keeps the "
                                        "nominal acceleration finite")
    assert _tree(out) == earlier
    # a failure while the new files are written: the half-written folder is discarded
    from rfpt import _output  # rfpt run imports its writers from here when it runs

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_output, "save_figure", disk_full)
    with pytest.raises(OSError, match="No space left"):
        main(["run", str(other), "--out", str(out)])
    assert _tree(out) == earlier
    assert sorted(os.listdir(tmp_path)) == siblings  # no temporary folder left behind


def test_a_user_rhs_that_raises_mid_run_is_one_line_with_its_name_time_and_state(tmp_path,
                                                                                 capsys):
    (tmp_path / "bad_plant.py").write_text(
        "import math\n"
        "def wobbly(t, x, u, p, dx):\n"
        "    if t > 0.05:\n"
        "        raise ZeroDivisionError('the model broke')\n"
        "    dx[0] = x[1]\n"
        "    dx[1] = (u - 0.1 * x[1] - 4.905 * math.sin(x[0])) / 0.25\n")
    doc = _doc("vdp_double_compartment", duration=0.1)
    doc["plant"] = {"kind": "python", "function": "bad_plant.py:wobbly", "compiled": False,
                    "x0": [0.0, 0.0]}
    doc["controller"]["model"] = {"kind": "affine", "a_m": 0.2, "b_m": 0.0}
    doc["controller"].pop("guards")
    assert main(["run", str(_write(tmp_path, doc)), "--out", str(tmp_path / "out")]) == 2
    msg = _one_line(capsys)
    m = re.fullmatch(r"plant\.function: wobbly raised ZeroDivisionError: the model broke, at "
                     r"t = (\S+) s, x = \[\s*(\S+),\s*(\S+)\]", msg)
    assert m, msg
    assert 0.05 < float(m[1]) <= 0.051  # the first RK4 stage past 0.05 s
    assert all(math.isfinite(float(v)) for v in m.groups()[1:])  # the state of that stage
    assert not (tmp_path / "out").exists()


@pytest.fixture
def fresh(tmp_path):
    """A folder with a valid short scenario; asserts afterwards that nothing else appeared."""
    scenario = _write(tmp_path, _doc())
    before = set(os.listdir(tmp_path))
    yield tmp_path, scenario
    assert set(os.listdir(tmp_path)) - before <= {"file", "foreign"}


def test_out_that_is_a_file_or_unwritable_or_foreign_is_one_line(fresh, capsys, monkeypatch):
    tmp_path, scenario = fresh
    (tmp_path / "file").write_text("mine")
    assert main(["run", str(scenario), "--out", str(tmp_path / "file")]) == 2
    assert _one_line(capsys) == (f"--out must be a folder, got {str(tmp_path / 'file')!r} (an "
                                 "existing file)")
    assert main(["run", str(scenario), "--out", str(tmp_path / "file" / "sub")]) == 2
    assert _one_line(capsys).startswith("--out must be a folder path")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("keep me")
    assert main(["run", str(scenario), "--out", str(tmp_path / "foreign")]) == 2
    assert "'notes.txt', which rfpt did not write" in _one_line(capsys)
    assert (tmp_path / "foreign" / "notes.txt").read_text() == "keep me"
    assert (tmp_path / "file").read_text() == "mine"
    assert main(["run", str(scenario), "--out", "/proc/rfpt-no-such/out"]) == 2
    assert _one_line(capsys).startswith("--out must be")
    monkeypatch.chdir(tmp_path / "foreign")  # the folder you stand in is never swapped away
    for out in (".", ".."):
        assert main(["run", str(scenario), "--out", out]) == 2
        assert _one_line(capsys).startswith("--out must be a folder that does not hold the "
                                            "current folder")


@pytest.mark.parametrize("fields, start", [
    ({"duration": 1e9}, "duration: must be small enough for memory (the time series of its "
                        "1000000000000 cycles would need 138 TiB"),
    ({"sensor.noise_sigma": 1e308}, "sensor.noise_sigma: must be at most 1.12e+300"),
    ({"trajectory.omega": 1e308}, "trajectory.omega: must be a value that keeps"),
    ({"trajectory.amplitude": 1e308}, "trajectory.amplitude: must be a value that keeps"),
])
def test_values_that_cannot_run_are_refused_before_anything_is_created(fresh, capsys, fields,
                                                                       start):
    tmp_path, _ = fresh
    scenario = _write(tmp_path, _doc(**fields), "s.toml")
    t0 = time.perf_counter()
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 2
    assert _one_line(capsys).startswith(start)
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "out").exists()


def test_scenario_that_is_a_folder_or_nested_too_deep_is_one_line(fresh, capsys):
    tmp_path, _ = fresh
    assert main(["run", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert _one_line(capsys) == f"scenario: must be a TOML file, not a folder, got " \
                                f"{str(tmp_path)!r}"
    deep = tmp_path / "s.toml"  # the fixture's name: checked to be the only new files
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", str(deep), "--out", str(tmp_path / "out")]) == 2
    assert "not valid TOML: nested too deeply" in _one_line(capsys)
    deep.write_text("x = " + "[" * 100 + "]" * 100 + "\n")
    assert main(["sweep", str(deep), "--out", str(tmp_path / "out")]) == 2
    assert "nested too deeply (at most 64 levels" in _one_line(capsys)


def test_an_unreachable_scheduler_fails_fast_before_anything_is_written(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(tomli_w.dumps({"name": "small", "base": "vdp_double_compartment_noisy",
                                    "fixed": {"duration": 0.05},
                                    "axes": {"controller.tau": [1e-3, 2e-3]}}))
    t0 = time.perf_counter()
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--scheduler",
                 f"tcp://127.0.0.1:{port}"]) == 2
    assert _one_line(capsys).startswith("--scheduler must be the address of a Dask scheduler")
    assert time.perf_counter() - t0 < 10.0
    assert not (tmp_path / "out").exists()


def test_a_killed_commands_temporary_folder_is_removed_by_the_next_one(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / f".out.rfpt-{dead}-abcd"
    (stale / "half").mkdir(parents=True)
    mine = tmp_path / f".out.rfpt-{os.getpid()}-live"  # a running command's: kept
    mine.mkdir()
    with _output.output_folder(tmp_path / "out") as folder:
        _output.write_text(folder / "a.txt", "a")
    assert not stale.exists() and mine.exists()
    assert _tree(tmp_path / "out") == {".rfpt-output": b"rfpt\n", "a.txt": b"a"}


def test_atomic_files_follow_the_umask_and_vanish_on_failure(tmp_path):
    path = _output.write_json(tmp_path / "x.json", {"a": 1})
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_output._umask())
    with pytest.raises(RuntimeError), _output.atomic_path(tmp_path / "y.png") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError
    assert sorted(os.listdir(tmp_path)) == ["x.json"]


# --- SIGKILL at random instants ------------------------------------------------------------
class KillServer:
    def __init__(self) -> None:
        env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
        self.proc = subprocess.Popen([sys.executable, str(HERE / "kill_server.py")],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env)
        assert json.loads(self.proc.stdout.readline()) == {"ready": True}

    def ask(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def server():
    s = KillServer()
    yield s
    s.close()


PNG_END = b"IEND\xaeB`\x82"


def _complete(files: dict[str, bytes]) -> bool:
    """Every file whole: JSON and TOML parse, PNG ends with its IEND chunk, NetCDF opens."""
    for name, data in files.items():
        if name.endswith(".json"):
            json.loads(data)
        elif name.endswith(".toml"):
            tomllib.loads(data.decode())
        elif name.endswith(".png"):
            assert data.endswith(PNG_END), name
        elif name.endswith(".nc"):
            assert data.startswith(b"\x89HDF") and len(data) > 1000, name
        elif name.endswith(".md"):
            assert data.endswith(b"\n"), name
    return True


def _is_new(before: dict[str, bytes], after: dict[str, bytes], expected: set[str],
            changing: set[str]) -> None:
    """``after`` is a complete new result: the expected files, each whole, and none of the
    ``changing`` ones left from ``before`` (no mixed result)."""
    assert set(after) == expected, sorted(after)
    assert _complete(after)
    for name in changing:
        assert after[name] != before.get(name), name


class Lane:
    """One output folder the kills run against (two lanes run at once, one per core)."""

    def __init__(self, out: Path, argv: list[str], snapshot=None) -> None:
        self.out, self.argv = out, argv
        self.result = snapshot or out
        self.earlier: Path | None = None

    def keep_earlier(self) -> None:
        """Restore this result before every kill (a completed run replaced it)."""
        self.earlier = self.out.with_name(self.out.name + "-earlier")
        shutil.copytree(self.out, self.earlier)

    def reset(self) -> None:
        if self.earlier is not None and _tree(self.out) != _tree(self.earlier):
            shutil.rmtree(self.out)
            shutil.copytree(self.earlier, self.out)


def _kill_many(server, lanes: list[Lane], expected: set[str], changing: set[str], seed: int,
               span: float, after_each=None, final: bool = False) -> dict:
    """SIGKILL the lanes' commands (at once, each in its own folder) at ``KILLS`` seeded random
    instants within ``span`` (about a full run's time: shortened to a run's measured time
    whenever one ends before its kill); after each, a lane's result is the one before (byte for
    byte) or a complete new one (``_is_new``).  Then, if no run completed (or ``final``), one
    run to its end, checked the same way."""
    rng = random.Random(seed)
    stats = {"killed": 0, "finished": 0, "replaced": 0}
    for _ in range(KILLS // len(lanes)):
        for lane in lanes:
            lane.reset()
        before = [_tree(lane.result) for lane in lanes]
        got = server.ask(batch=[{"argv": lane.argv, "kill_after": rng.uniform(0.0, span)}
                                for lane in lanes])
        for lane, b, g in zip(lanes, before, got, strict=True):
            stats["killed" if g["killed"] else "finished"] += 1
            if not g["killed"]:  # a run's own time, two at once: the span from now on
                span = min(span, 1.1 * g["seconds"])
            after = _tree(lane.result)
            if after != b:
                stats["replaced"] += 1
                _is_new(b, after, expected, changing)
            res = lane.result
            leftovers = [n for n in os.listdir(res.parent) if n.startswith(f".{res.name}.")]
            assert len(leftovers) <= 1, leftovers  # the killed one's, removed by the next run
            if after_each is not None:
                after_each(lane)
    if not stats["replaced"] or final:  # a new result is checked at least once
        for lane in lanes:
            lane.reset()
        before = [_tree(lane.result) for lane in lanes]
        assert all(r["rc"] == 0 for r in server.ask(
            batch=[{"argv": lane.argv, "kill_after": None} for lane in lanes]))
        for lane, b in zip(lanes, before, strict=True):
            _is_new(b, _tree(lane.result), expected, changing)
    return stats


def test_sigkill_of_rfpt_run_never_leaves_a_truncated_or_mixed_result(server, tmp_path):
    earlier = _write(tmp_path, _doc(seed=1, **{"sensor.noise_sigma": 1e-4}), "a.toml")
    new = _write(tmp_path, _doc(seed=2, **{"sensor.noise_sigma": 1e-4}), "b.toml")
    lanes = [Lane(tmp_path / f"out{i}", ["run", str(new), "--out", str(tmp_path / f"out{i}")])
             for i in range(2)]
    for _ in range(2):  # the second warm run's time (code loaded), doubled: two run at once
        warm = server.ask(warm=["run", str(earlier), "--out", str(lanes[0].out)])
        assert warm["rc"] == 0
    span = 2.0 * warm["seconds"]
    shutil.copytree(lanes[0].out, lanes[1].out)
    for lane in lanes:
        lane.keep_earlier()
    names = set(_tree(lanes[0].out))
    stats = _kill_many(server, lanes, names, names - {".rfpt-output"}, seed=1, span=span)
    assert stats["killed"] >= KILLS // 2, stats


def test_sigkill_of_rfpt_reproduce_never_leaves_a_truncated_or_mixed_result(server,
                                                                            tmp_path):
    def argv(i: int, duration: str) -> list[str]:
        return ["reproduce", "arm", "--out", str(tmp_path / f"out{i}"), "--seeds", "1",
                "--duration", duration]

    lanes = [Lane(tmp_path / f"out{i}", argv(i, "0.12")) for i in range(2)]
    for _ in range(2):  # the second warm run's time (code loaded), doubled: two run at once
        warm = server.ask(warm=argv(0, "0.1"))
        assert warm["rc"] == 0
    span = 2.0 * warm["seconds"]
    shutil.copytree(lanes[0].out, lanes[1].out)
    for lane in lanes:
        lane.keep_earlier()
    names = set(_tree(lanes[0].out))
    assert names == {".rfpt-output", "metrics.json", "report.md", "tracking.png",
                     "torques.png", "deformation.png", "rho.png"}
    stats = _kill_many(server, lanes, names, names - {".rfpt-output"}, seed=2, span=span)
    assert stats["killed"] >= KILLS // 2, stats


def test_sigkill_of_rfpt_tune_never_leaves_a_truncated_or_mixed_result(server, tmp_path):
    scenario = _write(tmp_path, _doc("vdp_double_compartment_noisy", duration=0.2))

    def argv(i: int, trials: str) -> list[str]:
        return ["tune", str(scenario), "--out", str(tmp_path / f"out{i}"), "--trials", trials,
                "--quiet"]

    lanes = [Lane(tmp_path / f"out{i}", argv(i, "2"), tmp_path / f"out{i}" / "result")
             for i in range(2)]
    warm = server.ask(warm=argv(0, "4"))  # 4 trials: every figure is there from the start
    assert warm["rc"] == 0
    span = 2.0 * warm["seconds"] / 2.0  # the runs killed add 2 trials, not 4
    shutil.copytree(lanes[0].out, lanes[1].out)
    names = set(_tree(lanes[0].result))
    assert names == {".rfpt-output", "tune.json", "history.png", "pareto_front.png",
                     "importances.png", "vdp_double_compartment_noisy_tuned.toml"}

    def whole_database(lane: Lane) -> None:
        with sqlite3.connect(lane.out / "study.db") as db:
            assert db.execute("pragma integrity_check").fetchone()[0] == "ok"

    stats = _kill_many(server, lanes, names, {"tune.json", "history.png"}, seed=3, span=span,
                       after_each=whole_database, final=True)
    assert stats["killed"] >= KILLS // 2, stats
    # the last (complete) run failed the trials the kills left running; only finished
    # trials count
    for lane in lanes:
        with sqlite3.connect(lane.out / "study.db") as db:
            states = dict(db.execute("select state, count(*) from trials group by state"))
        assert "RUNNING" not in states, states
        doc = json.loads((lane.result / "tune.json").read_text())
        assert doc["n_trials"] == sum(states.values()) >= 6
        assert doc["n_failed"] == states.get("FAIL", 0)
