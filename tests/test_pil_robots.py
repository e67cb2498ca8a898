"""Processor in the loop for robot scenarios (docs/pil.md §6): the one controller of
firmware/src/rfpt.c on two joints (the closed-form arm model) on QEMU's Cortex-M7, the arm on
the host, one frame for both joints a cycle over the real TCP serial link."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rfpt.robots._scenario import SCENARIO_DIR, load_robot_scenario

from rfpt.cli import main as cli_main
from rfpt.pil import LinkFaults, QemuTarget, run_robot_on

HAVE_QEMU = shutil.which("arm-none-eabi-gcc") is not None and \
    shutil.which("qemu-system-arm") is not None
NEEDS_QEMU = pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm "
                                                      "absent")
CYCLES = 400


def _noisy_arm(folder: Path) -> Path:
    """arm2_benchmark with seeded sensor noise and a 16-bit encoder (the sampling path)."""
    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    text = text.replace('name = "arm2_benchmark"', 'name = "arm2_noisy"')
    text = text.replace("noise_sigma = 0.0", "noise_sigma = 2.0e-4")
    text = text.replace("encoder_counts = 0 ", "encoder_counts = 65536 ")
    path = folder / "arm2_noisy.toml"
    path.write_text(text)
    assert "noise_sigma = 2.0e-4" in text and "encoder_counts = 65536" in text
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
def test_robot_pil_lockstep_is_the_python_robot_loop_bit_for_bit(clean_run):
    _, out, s = clean_run
    assert s["mode"] == "pil-lockstep" and s["n_joints"] == 2
    assert s["target"]["n_joints"] == 2 and s["target"]["precision"] == "double"
    assert s["cycles"] == CYCLES and s["frames_sent"] == CYCLES
    assert s["frames_lost"] == 0 and s["crc_errors"] == 0 and not s["stopped"]
    assert s["max_abs_deviation_vs_simulation"] == 0.0
    assert s["torques_bit_equal"] is True
    assert s["max_abs_torque_deviation_vs_simulation"] == 0.0
    assert s["metrics"]["max_error"] == s["reference_metrics"]["max_error"]
    assert s["rtt_us_median"] > 0 and s["target_cycle_us_median"] > 0
    series = np.loadtxt(out / "arm2_noisy.csv", delimiter=",", skiprows=1)
    assert series.shape == (CYCLES, 1 + 4 * 2)
    assert np.abs(series[:, 5:7]).max() > 1.0  # torques [N m] were applied
    assert (out / "metrics.json").is_file() and (out / "arm2_noisy.png").is_file()


def _replay_with_lost_frames(scenario, cycles: int, lost: set[int]) -> tuple:
    """The Python robot loop of the compiled arm with the link's loss semantics: a lost
    cycle holds the torques; the next frame's cycle first runs the controller on a NaN sample
    with the previous frame's nominal values (docs/protocol.md §3), its output unused."""
    from rfpt.controllers import Controller
    from rfpt.pil._plant import loop_noise
    from rfpt.plants._arm2 import arm2_rk4
    from rfpt.robots._loop import _sensor
    from rfpt.sim._loop import measure

    model = scenario.build_model()
    ctrl = Controller(scenario.build_controller(model, 2))
    dt = ctrl.config.dt
    sens = scenario.sensor
    noise = loop_noise(sens["seed"], 2 * cycles).reshape(cycles, 2)
    sensor = _sensor(sens["noise_sigma"], sens["encoder_counts"]).pack()
    qn, dqn, ddqn = scenario.trajectory.sample(np.arange(cycles) * dt)
    arm, x = scenario.build_plant().pack(), np.zeros(4)
    tau = np.zeros(2)
    qs, taus, last = [], [], 0
    nan = np.full(2, np.nan)
    for k in range(cycles):
        qs.append(x[:2].copy())
        if k not in lost:
            if k - last > 1:  # frames last+1 .. k-1 were lost: one NaN cycle each
                for _ in range(k - last - 1):
                    ctrl.step(nan, qn[last], dqn[last], ddqn[last])
            y = np.array([measure(sensor, x[j], noise[k, j]) for j in range(2)])
            tau = ctrl.step(y, qn[k], dqn[k], ddqn[k])
            last = k
        taus.append(tau.copy())
        arm2_rk4(arm, x, tau[0], tau[1], dt / 4, 4)
    return np.array(qs), np.array(taus)


@NEEDS_QEMU
def test_robot_pil_survives_corrupted_frames_as_the_link_semantics_say(clean_run):
    """2 % corrupted frames: the target rejects each (CRC) and bridges the lost sample with
    NaN for both joints, the host holds the torques; the run equals, bit for bit, the Python
    loop replaying those semantics (a NaN controller cycle per lost frame)."""
    from rfpt.pil._session import ACTION_CORRUPT

    scenario_path, out, clean = clean_run
    elf = next((out / "build").glob("pil-double-*/pil.elf"))
    scenario = load_robot_scenario(scenario_path)
    faults = LinkFaults(corrupt=0.02, seed=3)
    with QemuTarget(elf) as target:
        run = run_robot_on(target, scenario, mode="pil-lockstep", cycles=CYCLES,
                           faults=faults, precision="double")
    s = run.summary()
    n_bad = s["injected"]["corrupt"]
    assert n_bad > 3 and not s["stopped"] and s["cycles"] == CYCLES
    assert s["crc_errors"] == s["target_rejected"] == s["frames_lost"] == n_bad
    assert s["gap_replies"] == n_bad
    assert s["torques_bit_equal"] is False  # the lost cycles changed the run
    lost = {int(k) for k in np.flatnonzero(faults.schedule(CYCLES) == ACTION_CORRUPT)}
    assert len(lost) == n_bad
    q, tau = _replay_with_lost_frames(scenario, CYCLES, lost)
    assert np.array_equal(run.q, q) and np.array_equal(run.tau, tau)


@NEEDS_QEMU
def test_robot_pil_float_build_tracks_like_the_double_controller(clean_run, tmp_path):
    """The float build of the n-joint controller (single precision on the Cortex-M7) against
    the Python loop in double: tracking errors within 5 % per joint (docs/robots.md's
    closed-loop float criterion), the state within 1e-3 rad."""
    scenario_path, _, _ = clean_run
    out = tmp_path / "float"
    assert cli_main(["pil", str(scenario_path), "--out", str(out), "--cycles", str(CYCLES),
                     "--precision", "float"]) == 0
    s = json.loads((out / "pil.json").read_text())
    assert s["target"]["precision"] == "float" and s["frames_lost"] == 0
    assert 0 < s["max_abs_deviation_vs_simulation"] < 1e-3
    for key in ("max_error", "steady_state_max_error"):
        got, ref = np.array(s["metrics"][key]), np.array(s["reference_metrics"][key])
        assert np.all(np.abs(got - ref) <= 0.05 * ref), key


@NEEDS_QEMU
def test_robot_pil_with_a_mujoco_plant_on_the_host(clean_run, tmp_path):
    """The arm simulated by MuJoCo on the host (the closed-form model on the target): the run
    is the scenario's Python loop (simulate_robot) bit for bit."""
    pytest.importorskip("mujoco")
    scenario_path, out, _ = clean_run
    text = scenario_path.read_text()
    text = text[:text.index("[plant]")] + ('[plant]\nkind = "mujoco"\npath = "arm2.xml"\n'
                                           'n_sub = 4\nintegrator = "RK4"\n\n') \
        + text[text.index("[model]"):]
    path = tmp_path / "arm2_mujoco_plant.toml"
    path.write_text(text)
    scenario = load_robot_scenario(path)
    elf = next((out / "build").glob("pil-double-*/pil.elf"))  # the same controller
    with QemuTarget(elf) as target:
        run = run_robot_on(target, scenario, mode="pil-lockstep", cycles=300)
    s = run.summary()
    assert s["frames_lost"] == 0 and s["cycles"] == 300
    assert s["max_abs_deviation_vs_simulation"] == 0.0 and s["torques_bit_equal"] is True


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_robot_hil_over_a_pseudo_terminal_equals_python(tmp_path):
    """`rfpt hil ROBOT.toml`: the same host side on a serial port, here a pseudo-terminal with
    the host-compiled target (the one controller on two joints) on the other end."""
    import os

    from rfpt.export import export_scenario
    from rfpt.pil import DeviceSimulator, build_host_link

    path = _noisy_arm(tmp_path)
    header = export_scenario(load_robot_scenario(path), tmp_path / "hdr")["header"]
    lib = build_host_link(header, "double", tmp_path / "build")
    master, slave = os.openpty()
    try:
        with DeviceSimulator(lib, master, n_joints=2) as dev:
            out = tmp_path / "out"
            assert cli_main(["hil", str(path), "--port", os.ttyname(slave), "--baud",
                             "921600", "--out", str(out), "--cycles", "1000"]) == 0
            assert dev.counters()["frames"] == 1000
    finally:
        os.close(master)
        os.close(slave)
    s = json.loads((out / "pil.json").read_text())
    assert s["mode"] == "hil-lockstep" and s["n_joints"] == 2 and s["frames_lost"] == 0
    assert s["max_abs_deviation_vs_simulation"] == 0.0 and s["torques_bit_equal"] is True


def test_robot_pil_refuses_a_pinocchio_model_in_one_line(tmp_path, capsys):
    assert cli_main(["pil", "arm2_mujoco_pinocchio", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: model.kind") and "closed-form arm" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "build").exists()


def test_robot_pil_refuses_a_baseline_controller_and_real_time(tmp_path, capsys):
    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    pid = tmp_path / "pid.toml"
    pid.write_text(text.replace('kind = "rfpt"', 'kind = "pid"').split("variant")[0]
                   + "lambda = 16.0\ndt = 0.001\n" + text[text.index("[trajectory]"):])
    assert cli_main(["pil", str(pid), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().startswith("rfpt: error: controller.kind")
    assert cli_main(["pil", "arm2_benchmark", "--out", str(tmp_path / "o"), "--realtime"]) == 2
    assert capsys.readouterr().err.strip().startswith("rfpt: error: pil.realtime")
