"""Logs in: every reader on files written by the field's own libraries, the mapping and its
errors, `rfpt log inspect`, the timing fit, and `rfpt replay` of a PIL lockstep log
reproducing the target's commands bit for bit."""

from __future__ import annotations

import importlib.util
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from _logfiles import write_mcap, write_rosbag1, write_rosbag2, write_ulog
from rfpt.cli import main
from rfpt.logs import LogError, LogMapping, fit_timing, read_log, select
from rfpt.sim import Timing

NAMES = ["shoulder", "elbow"]


@pytest.fixture(scope="module")
def motion():
    rng = np.random.default_rng(3)
    t = 1.7e9 + np.arange(200) * 1e-3
    pos = np.cumsum(rng.standard_normal((200, 2)) * 1e-3, axis=0)
    return t, pos, 7.0 * pos + rng.standard_normal((200, 2))


@pytest.mark.parametrize("kind", ["rosbag2-sqlite3", "rosbag2-mcap", "rosbag1", "mcap"])
def test_joint_state_logs_read_back_bit_for_bit(kind, motion, tmp_path):
    t, pos, eff = motion
    path = {"rosbag2-sqlite3": lambda: write_rosbag2(tmp_path / "bag", t, NAMES, pos, eff),
            "rosbag2-mcap": lambda: write_rosbag2(tmp_path / "bag", t, NAMES, pos, eff,
                                                  storage="mcap"),
            "rosbag1": lambda: write_rosbag1(tmp_path / "run.bag", t, NAMES, pos, eff),
            "mcap": lambda: write_mcap(tmp_path / "run.mcap", t, NAMES, pos, eff)}[kind]()
    log = read_log(path)
    tp = log.topic("/joint_states")
    assert tp.labels["position"] == NAMES
    # by joint name, reversed order: the mapping picks and orders the columns
    sig = select(log, LogMapping(q="position", u="effort", topic="/joint_states",
                                 joints=("elbow", "shoulder")))
    assert sig.joints == ["elbow", "shoulder"]
    assert np.array_equal(sig.q, pos[:, ::-1]) and np.array_equal(sig.u, eff[:, ::-1])
    assert np.allclose(sig.t, t, rtol=0, atol=1e-6)  # header.stamp, not the log time
    one = select(log, LogMapping(q="/joint_states:position[elbow]"))
    assert np.array_equal(one.q[:, 0], pos[:, 1])


def test_ulog_written_per_the_specification_reads_with_pyulog(tmp_path, motion):
    _, pos, eff = motion
    t_us = 5_000_000 + np.arange(200, dtype=np.int64) * 1000
    log = read_log(write_ulog(tmp_path / "px4.ulg", t_us, {"q": pos[:, 0], "u": eff[:, 0]}))
    sig = select(log, LogMapping(q="actuator_state:q", u="actuator_state:u"))
    assert np.array_equal(sig.q[:, 0], pos[:, 0]) and np.array_equal(sig.u[:, 0], eff[:, 0])
    assert np.allclose(sig.t, t_us * 1e-6)


def test_tables_csv_npz_and_parquet(tmp_path, motion):
    t, pos, eff = motion
    df = pd.DataFrame({"time": t - t[0], "q[0]": pos[:, 0], "q[1]": pos[:, 1],
                       "tau[0]": eff[:, 0], "tau[1]": eff[:, 1]})
    df.to_csv(tmp_path / "run.csv", index=False)
    sig = select(read_log(tmp_path / "run.csv"), LogMapping(q="q", u="tau", stamps="time"))
    assert np.array_equal(sig.q, pos) and np.array_equal(sig.u, eff)  # round-trip digits
    np.savez(tmp_path / "run.npz", stamp_ms=(t - t[0]) * 1e3, q=pos, tau=eff)
    sig = select(read_log(tmp_path / "run.npz"),
                 LogMapping(q="q", u="tau", stamps="stamp_ms", time_unit="ms"))
    assert np.array_equal(sig.q, pos) and np.allclose(sig.t, t - t[0])
    df.to_csv(tmp_path / "run.parquet")  # not Parquet: a clear one-line error either way
    if importlib.util.find_spec("pyarrow") is None:
        with pytest.raises(LogError, match="Parquet needs pyarrow"):
            read_log(tmp_path / "run.parquet")
    else:
        with pytest.raises(LogError, match="cannot read"):
            read_log(tmp_path / "run.parquet")


def test_any_numeric_message_field_by_path(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    v3s, hdr, tm, v3 = (ts.types[k] for k in (
        "geometry_msgs/msg/Vector3Stamped", "std_msgs/msg/Header",
        "builtin_interfaces/msg/Time", "geometry_msgs/msg/Vector3"))
    with Writer(tmp_path / "vec", version=9) as w:
        c = w.add_connection("/force", v3s.__msgtype__, typestore=ts)
        for k in range(20):
            msg = v3s(header=hdr(stamp=tm(sec=10, nanosec=k * 1_000_000), frame_id="f"),
                      vector=v3(x=float(k), y=2.0 * k, z=-1.0))
            w.write(c, 10_000_000_000 + k * 1_000_000, ts.serialize_cdr(msg, v3s.__msgtype__))
    sig = select(read_log(tmp_path / "vec"), LogMapping(q="/force:vector.y",
                                                        u="/force:vector.x"))
    assert np.array_equal(sig.q[:, 0], 2.0 * np.arange(20))
    assert np.allclose(sig.t, 10.0 + np.arange(20) * 1e-3)


def test_inspect_lists_topics_fields_rates_span_and_gaps(tmp_path, motion, capsys):
    t, pos, eff = motion
    keep = np.r_[0:100, 110:200]  # a 10-sample gap
    write_rosbag2(tmp_path / "bag", t[keep], NAMES, pos[keep], eff[keep])
    assert main(["log", "inspect", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "/joint_states [sensor_msgs/msg/JointState]: 190 messages, 1000" in out
    assert "1 gap(s)" in out and "longest 0.011 s" in out
    assert "position[2] (shoulder, elbow)" in out and "header.stamp" in out


def _csv(folder, t, q, u, name="run.csv"):
    pd.DataFrame({"t": t, "q": q, "u": u}).to_csv(folder / name, index=False)
    return str(folder / name)


def _command(command, path, out, *mapping):
    if command == "replay":
        return ["replay", str(path), "--scenario", "vdp_double_compartment", "--out", str(out),
                *mapping]
    return ["identify", str(path), "--model", "affine", "--out", str(out), *mapping]


def _tree(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def earlier_result(tmp_path_factory):
    """An earlier rfpt result (written as every command writes one) that a failing command
    must leave as it was."""
    from rfpt._output import output_folder

    out = tmp_path_factory.mktemp("earlier") / "out"
    with output_folder(out, command="rfpt replay") as folder:
        (folder / "report.md").write_text("an earlier result\n")
    return out


@pytest.mark.parametrize("command", ["replay", "identify"])
def test_bad_input_one_line_exit_2_nothing_written(command, tmp_path, capsys, motion,
                                                   earlier_result):
    def one_line(argv):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and err.startswith("rfpt: error: "), err
        return err

    t = np.arange(100) * 1e-3
    path = _csv(tmp_path, t, np.sin(t), np.cos(t))
    new = tmp_path / "out"
    old = shutil.copytree(earlier_result, tmp_path / "earlier")
    before = _tree(old)
    for out in (new, old):  # a new folder stays absent, an earlier result as it was
        # a missing field: the line lists every topic's fields
        err = one_line(_command(command, path, out, "--q", "position", "--u", "u"))
        assert "log.q: field 'position' is not in topic (table)" in err
        assert err.endswith("available: (table): t, q, u")
        # a missing topic, in a bag: the line lists the bag's topics and their fields
        bag = tmp_path / "bag"
        if not bag.exists():
            write_rosbag2(bag, motion[0][:20], NAMES, motion[1][:20], motion[2][:20])
        err = one_line(_command(command, bag, out, "--q", "/js:position",
                                "--u", "/joint_states:effort"))
        assert "log.q: topic '/js' is not in the log; available: /joint_states: " in err
        assert "header.stamp" in err and "position[2]" in err and "effort[2]" in err
        err = one_line(_command(command, bag, out, "--q", "/joint_states:position",
                                "--u", "/joint_states:torque"))
        assert "log.u: field 'torque' is not in topic /joint_states" in err
        # stamps that do not increase strictly: the first offending row
        t2 = t.copy()
        t2[40] = t2[38]
        bad = _csv(tmp_path, t2, np.sin(t), np.cos(t), "unordered.csv")
        err = one_line(_command(command, bad, out, "--q", "q", "--u", "u"))
        assert "log.stamps: must increase strictly; 1 of 99" in err and "row 40" in err
    assert not new.exists()
    assert _tree(old) == before


def test_nan_rows_are_dropped_and_counted(tmp_path):
    t = np.arange(400) * 1e-3
    q = 0.1 * np.sin(5 * t)
    q[[50, 51, 300]] = np.nan
    path = _csv(tmp_path, t, q, np.zeros_like(t))
    out = tmp_path / "out"
    assert main(["replay", path, "--scenario", "vdp_double_compartment", "--out", str(out),
                 "--q", "q", "--u", "u"]) == 0
    s = json.loads((out / "replay.json").read_text())
    assert s["dropped_nan_rows"] == 3 and s["cycles"] == 397 and s["rows"] == 400
    assert "NaN rows dropped: 3" in (out / "report.md").read_text()
    assert sorted(p.name for p in out.iterdir()) == [".rfpt-output", "replay.json",
                                                     "replay.nc", "replay.png", "report.md"]


@pytest.mark.parametrize("timing", [
    Timing(jitter="uniform", jitter_scale=5e-5, jitter_model="timer", miss_probability=0.01),
    Timing(jitter="normal", jitter_scale=3e-5, jitter_model="free_running")])
def test_timing_fit_recovers_the_model(timing):
    rng = np.random.default_rng(7)
    dt, n = 1e-3, 40000
    if timing.jitter_model == "timer":
        eps = rng.uniform(-1, 1, n) * timing.jitter_scale
        t = np.arange(n) * dt + eps
        keep = rng.uniform(size=n) >= timing.miss_probability
        keep[0] = True
        t = t[keep]
    else:
        t = np.cumsum(dt + rng.standard_normal(n) * timing.jitter_scale)
    fit = fit_timing(t)
    assert fit.timing.jitter == timing.jitter
    assert fit.timing.jitter_model == timing.jitter_model
    assert fit.timing.jitter_scale == pytest.approx(timing.jitter_scale, rel=0.03)
    assert fit.timing.miss_probability == pytest.approx(timing.miss_probability, abs=2e-3)
    assert fit.dt == pytest.approx(dt, rel=1e-6 if timing.jitter_model == "timer" else 5e-4)


@pytest.mark.skipif(shutil.which("qemu-system-arm") is None
                    or shutil.which("arm-none-eabi-gcc") is None,
                    reason="needs qemu-system-arm and arm-none-eabi-gcc (.ci/run installs them)")
def test_replay_of_a_pil_lockstep_log_is_bit_for_bit(tmp_path, capsys):
    pil = tmp_path / "pil"
    assert main(["pil", "motor_double_compartment", "--cycles", "1500", "--out",
                 str(pil)]) == 0
    log = pil / "motor_double_compartment.csv"
    for extra in ([], ["--reference", "q_nominal", "--reference-velocity", "dq_nominal",
                       "--reference-acceleration", "ddq_nominal"]):
        out = tmp_path / f"replay{len(extra)}"
        assert main(["replay", str(log), "--scenario", "motor_double_compartment", "--out",
                     str(out), "--q", "q_measured", "--u", "u_command", *extra]) == 0
        s = json.loads((out / "replay.json").read_text())
        assert s["commands"]["bit_equal"] is True, s["commands"]
        assert s["cycles"] == 1500 and s["reference"] == ("log" if extra else "scenario")
        import xarray as xr

        with xr.open_dataset(out / "replay.nc") as ds:
            assert np.array_equal(ds.u_replay.values, ds.u_logged.values)
            assert np.isfinite(ds.ddq_def.values[10:]).all()
    assert "bit-equal True" in capsys.readouterr().out
