"""Processor in the loop for robot scenarios (docs/pil.md §6): the one controller of
firmware/src/rfpt.c on two joints (the closed-form arm model) on QEMU's Cortex-M7, the arm on
the host, one frame for both joints a cycle over the real TCP serial link -- the one PIL
session of one-axis scenarios (rfpt.pil.run_loop), compared with the one loop
(rfpt.simulate)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rfpt import Controller
from rfpt.cli import main as cli_main
from rfpt.experiments import SCENARIO_DIR, load_scenario
from rfpt.pil import HostPlant, LinkFaults, ParamUpdate, QemuTarget, run_on, run_pil

HAVE_QEMU = shutil.which("arm-none-eabi-gcc") is not None and \
    shutil.which("qemu-system-arm") is not None
NEEDS_QEMU = pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm "
                                                      "absent")
CYCLES = 400


def _noisy_arm(folder: Path) -> Path:
    """arm2_benchmark with seeded sensor noise and a 16-bit encoder (the sampling path)."""
    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    text = text.replace('name = "arm2_benchmark"', 'name = "arm2_noisy"')
    text = text.replace("noise_sigma = 0.0 ", "noise_sigma = 2.0e-4\ncounts_per_revolution = "
                        "65536 ")
    path = folder / "arm2_noisy.toml"
    path.write_text(text)
    assert "noise_sigma = 2.0e-4" in text and "counts_per_revolution = 65536" in text
    return path


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    """One `rfpt pil` of the noisy arm: its folder (with the build) and pil.json."""
    folder = tmp_path_factory.mktemp("pil_arm")
    scenario = _noisy_arm(folder)
    out = folder / "out"
    assert cli_main(["pil", str(scenario), "--out", str(out), "--cycles", str(CYCLES)]) == 0
    return scenario, out, json.loads((out / "pil.json").read_text())


@NEEDS_QEMU
def test_robot_pil_lockstep_is_the_one_loop_bit_for_bit(clean_run):
    """The target's commands and the host's samples equal rfpt.simulate's in double, every
    joint and cycle (the host draws the loop's noise: one per joint and cycle)."""
    _, out, s = clean_run
    assert s["mode"] == "pil-lockstep" and s["n_joints"] == 2
    assert s["target"]["n_joints"] == 2 and s["target"]["precision"] == "double"
    assert s["cycles"] == CYCLES and s["frames_sent"] == CYCLES
    assert s["frames_lost"] == 0 and s["crc_errors"] == 0 and not s["stopped"]
    assert s["max_abs_deviation_vs_simulation"] == 0.0
    assert s["commands_bit_equal"] is True
    assert s["max_abs_command_deviation_vs_reference"] == 0.0
    assert s["metrics"] == s["reference_metrics"] and s["metrics"]["max_error"] > 0.0
    assert s["rtt_us_median"] > 0 and s["target_cycle_us_median"] > 0
    with open(out / "arm2_noisy.csv") as f:
        header = f.readline().strip().split(",")
    series = np.genfromtxt(out / "arm2_noisy.csv", delimiter=",", skip_header=1)
    assert series.shape == (CYCLES, len(header))
    u = series[:, [header.index("u_applied[0]"), header.index("u_applied[1]")]]
    assert np.abs(u).max() > 1.0  # torques [N m] were applied to both joints
    y = series[:, header.index("q_measured[1]")]
    q = series[:, header.index("q[1]")]
    assert 0.0 < np.abs(y - q).max() < 1e-2  # the sensor's noise and counts were sampled
    assert (out / "metrics.json").is_file() and (out / "arm2_noisy.png").is_file()
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        ["arm2_noisy.csv", "arm2_noisy.png", "build", "metrics.json", "pil.json", "target"])


def _replay_with_lost_frames(scenario, cycles: int, lost: set[int]) -> tuple:
    """The Python closed loop (rfpt.Controller on the host's plant) with the link's loss
    semantics: a lost cycle holds the torques; the next frame's cycle first runs the
    controller on a NaN sample with the previous frame's nominal values (docs/protocol.md
    §3), its output unused."""
    ctrl = Controller(scenario.controller)
    dt = scenario.controller.dt
    plant = HostPlant(scenario, cycles)
    tau = np.zeros(2)
    qs, taus, last = [], [], 0
    nan = np.full(2, np.nan)
    for k in range(cycles):
        t = k * dt
        y, q, _, _ = plant.sample(k, t)
        qn, dqn, ddqn = plant.nominal(t)
        qs.append(q.copy())
        if k not in lost:
            if k - last > 1:  # frames last+1 .. k-1 were lost: one NaN cycle each
                for _ in range(k - last - 1):
                    ctrl.step(nan, *plant.nominal(last * dt))
            tau = np.asarray(ctrl.step(y, qn, dqn, ddqn), dtype=float)
            last = k
        taus.append(tau.copy())
        plant.u_applied = plant.actuate(tau)
        plant.period(t)
    return np.array(qs), np.array(taus)


@NEEDS_QEMU
def test_robot_pil_survives_corrupted_frames_as_the_link_semantics_say(clean_run):
    """2 % corrupted frames: the target rejects each (CRC) and bridges the lost sample with
    NaN for both joints, the host holds the torques; the run equals, bit for bit, the Python
    loop replaying those semantics (a NaN controller cycle per lost frame)."""
    from rfpt.pil._session import ACTION_CORRUPT

    scenario_path, out, _ = clean_run
    elf = next((out / "build").glob("pil-double-*/pil.elf"))
    scenario = load_scenario(scenario_path)
    faults = LinkFaults(corrupt=0.02, seed=3)
    with QemuTarget(elf) as target:
        # each rejected frame waits out the timeout: 0.5 s, 7x the largest round trip
        # measured here on a loaded machine (67 ms), instead of the default 2 s
        run = run_on(target, scenario, mode="pil-lockstep", cycles=CYCLES, faults=faults,
                     precision="double", timeout=0.5)
    s = run.summary()
    n_bad = s["injected"]["corrupt"]
    assert n_bad > 3 and not s["stopped"] and s["cycles"] == CYCLES
    assert s["crc_errors"] == s["target_rejected"] == s["frames_lost"] == n_bad
    assert s["gap_replies"] == n_bad
    assert s["commands_bit_equal"] is False  # the lost cycles changed the run
    lost = {int(k) for k in np.flatnonzero(faults.schedule(CYCLES) == ACTION_CORRUPT)}
    assert len(lost) == n_bad
    q, tau = _replay_with_lost_frames(scenario, CYCLES, lost)
    assert np.array_equal(run.result.q, q) and np.array_equal(run.result.u_command, tau)


@NEEDS_QEMU
def test_robot_pil_parameter_update_is_the_python_update(clean_run):
    """`--set lambda=12@200` on two joints: the host packs the changed gains of both joints
    into cycle 200's frame, the target applies them; the run equals, bit for bit, the Python
    loop whose Controller.update runs at that cycle, and the plain one loop before it."""
    scenario_path, out, _ = clean_run
    elf = next((out / "build").glob("pil-double-*/pil.elf"))
    scenario = load_scenario(scenario_path)
    with QemuTarget(elf) as target:
        run = run_on(target, scenario, mode="pil-lockstep", cycles=CYCLES,
                     updates=[ParamUpdate("lambda", 12.0, 200)])
    s = run.summary()
    (rec,) = s["parameter_updates"]
    assert rec["accepted"] is True and rec["applied_at"] == 200 and len(rec["packed"]) > 2
    assert s["frames_lost"] == 0 and s["cycles"] == CYCLES
    assert s["commands_bit_equal"] is True and s["max_abs_deviation_vs_simulation"] == 0.0
    u, u0 = run.result.u_command, run.reference.u_command  # reference: without the update
    assert np.array_equal(u[:200], u0[:200]) and not np.array_equal(u[200], u0[200])


@NEEDS_QEMU
def test_robot_pil_float_build_tracks_like_the_double_controller(clean_run, tmp_path):
    """The float build of the n-joint controller (single precision on the Cortex-M7) against
    the one loop in double: tracking errors within 5 % per joint (docs/robots.md's
    closed-loop float criterion), the state within 1e-3 rad."""
    scenario_path, _, _ = clean_run
    run = run_pil(load_scenario(scenario_path), tmp_path / "float", cycles=CYCLES,
                  precision="float")
    s = json.loads((tmp_path / "float" / "pil.json").read_text())
    assert s["target"]["precision"] == "float" and s["frames_lost"] == 0
    assert 0 < s["max_abs_deviation_vs_simulation"] < 1e-3
    got, ref = run.result.joint_metrics(), run.reference.joint_metrics()
    assert len(got) == len(ref) == 2
    for g, r in zip(got, ref, strict=True):
        for key in ("max_error", "steady_state_max_error"):
            assert abs(getattr(g, key) - getattr(r, key)) <= 0.05 * getattr(r, key), key


@NEEDS_QEMU
def test_robot_pil_with_a_mujoco_plant_on_the_host(clean_run, tmp_path):
    """The arm simulated by MuJoCo on the host (the closed-form model on the target, the same
    image): the run is the one loop with that plant (rfpt.simulate) bit for bit."""
    pytest.importorskip("mujoco")
    scenario_path, out, _ = clean_run
    text = scenario_path.read_text()
    text = text[:text.index("[plant]")] + ('[plant]\nkind = "mujoco"\npath = "arm2.xml"\n'
                                           'integrator = "RK4"\n\n') \
        + text[text.index("[controller]"):]
    path = tmp_path / "arm2_mujoco_plant.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    assert scenario.n_joints == 2
    elf = next((out / "build").glob("pil-double-*/pil.elf"))  # the same controller
    with QemuTarget(elf) as target:
        run = run_on(target, scenario, mode="pil-lockstep", cycles=300)
    s = run.summary()
    assert s["frames_lost"] == 0 and s["cycles"] == 300
    assert s["max_abs_deviation_vs_simulation"] == 0.0 and s["commands_bit_equal"] is True


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_robot_hil_over_a_pseudo_terminal_equals_the_one_loop(tmp_path):
    """`rfpt hil ROBOT.toml`: the same host side on a serial port, here a pseudo-terminal with
    the host-compiled target (the one controller on two joints) on the other end."""
    import os

    from rfpt.export import export_scenario
    from rfpt.pil import DeviceSimulator, build_host_link

    path = _noisy_arm(tmp_path)
    header = export_scenario(load_scenario(path), tmp_path / "hdr")["header"]
    lib = build_host_link(header, "double", tmp_path / "build")
    master, slave = os.openpty()
    try:
        with DeviceSimulator(lib, master, n_joints=2) as dev:
            out = tmp_path / "out"
            assert cli_main(["hil", str(path), "--port", os.ttyname(slave), "--baud",
                             "921600", "--out", str(out), "--cycles", "1000"]) == 0
            assert dev.counters()["frames"] == 1000
            # real time: the one session's clocked loop with n joints (inputs applied on
            # arrival); how well 1 ms holds depends on the machine's load
            rt = tmp_path / "rt"
            assert cli_main(["hil", str(path), "--port", os.ttyname(slave), "--baud",
                             "921600", "--out", str(rt), "--cycles", "300",
                             "--realtime"]) in (0, 1)
    finally:
        os.close(master)
        os.close(slave)
    s = json.loads((out / "pil.json").read_text())
    assert s["mode"] == "hil-lockstep" and s["n_joints"] == 2 and s["frames_lost"] == 0
    assert s["max_abs_deviation_vs_simulation"] == 0.0 and s["commands_bit_equal"] is True
    r = json.loads((rt / "pil.json").read_text())
    assert r["mode"] == "hil-realtime" and r["n_joints"] == 2
    assert r["cycles"] == 300 or "diverged" in r["stopped"]
    assert r["frames_lost"] == r["deadline_misses"] + r["busy_skips"]
    assert "max_error" in r["offline"]["metrics"]


def test_robot_pil_refuses_a_urdf_joint_the_c_rnea_lacks_in_one_line(tmp_path, capsys):
    """A URDF robot's model goes to the target as its rigid-body table
    (tests/test_pil_urdf_robot.py); one with a joint the C RNEA does not compute is refused
    before anything is built."""
    pytest.importorskip("pinocchio")
    from _ur5 import UR5, write_ur5_scenario

    bad = tmp_path / "ur5_planar.urdf"
    bad.write_text(UR5.read_text().replace('<joint name="elbow_joint" type="revolute">',
                                           '<joint name="elbow_joint" type="planar">'))
    out = tmp_path / "o"
    assert cli_main(["pil", str(write_ur5_scenario(tmp_path, model_urdf=bad)), "--out",
                     str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: controller.model.urdf must be a robot of revolute")
    assert "'elbow_joint' is 'planar'" in err
    assert len(err.splitlines()) == 1 and not out.exists()


def test_robot_pil_refuses_a_baseline_controller_in_one_line(tmp_path, capsys):
    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    head, rest = text.split("[controller]\n")
    pid = tmp_path / "pid.toml"  # PID by pole placement on the model's inertia, per joint
    pid.write_text(head + '[controller]\nkind = "pid"\nlambda = 16.0\ndt = 0.001\n\n'
                   + rest[rest.index("[controller.model]"):])
    out = tmp_path / "o"
    assert cli_main(["pil", str(pid), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: controller.kind") and len(err.splitlines()) == 1
    assert not out.exists()
