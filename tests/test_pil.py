"""Processor/hardware in the loop (docs/pil.md): the C controller on QEMU's Cortex-M7 closes the
loop with the host's plant over the UART, and the same host code drives a serial port (here a
pseudo-terminal pair with the host-compiled C target on the other end)."""

from __future__ import annotations

import json
import os
import shutil
import time

import pytest

from rfpt.cli import main as cli_main
from rfpt.experiments import load_scenario
from rfpt.export import export_scenario
from rfpt.pil import DeviceSimulator, build_host_link
from rfpt.pil import _protocol as proto

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
HAVE_QEMU = shutil.which("arm-none-eabi-gcc") is not None and \
    shutil.which("qemu-system-arm") is not None
NEEDS_QEMU = pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm "
                                                      "absent")
VDP = "vdp_double_compartment_noisy"
MOTOR = "motor_double_compartment"
PIL_KEYS = {"mode", "cycles", "frames_sent", "frames_lost", "crc_errors",
            "max_abs_deviation_vs_simulation", "rtt_us_median", "rtt_us_p99"}


def _summary(out) -> dict:
    return json.loads((out / "pil.json").read_text())


def _check_lockstep_equal(s: dict, cycles: int) -> None:
    assert PIL_KEYS <= set(s)
    assert s["cycles"] == cycles and s["frames_sent"] == cycles
    assert s["frames_lost"] == 0 and s["crc_errors"] == 0
    assert s["max_rel_deviation_vs_simulation"] <= 1e-9
    assert s["rtt_us_median"] > 0 and s["rtt_us_p99"] >= s["rtt_us_median"]
    assert s["metrics"]["max_error"] == pytest.approx(s["reference_metrics"]["max_error"],
                                                      rel=1e-9)


@NEEDS_QEMU
def test_pil_lockstep_van_der_pol_5000_cycles_equals_python(tmp_path):
    assert cli_main(["pil", VDP, "--out", str(tmp_path), "--cycles", "5000"]) == 0
    s = _summary(tmp_path)
    assert s["mode"] == "pil-lockstep" and s["target"]["precision"] == "double"
    _check_lockstep_equal(s, 5000)
    assert s["target"]["clock_hz"] == 25_000_000 and s["target_cycle_us_median"] > 0
    assert (tmp_path / "metrics.json").is_file() and (tmp_path / f"{VDP}.png").is_file()
    assert (tmp_path / f"{VDP}.csv").is_file()


@NEEDS_QEMU
def test_pil_lockstep_motor_5000_cycles_equals_python(tmp_path):
    assert cli_main(["pil", MOTOR, "--out", str(tmp_path), "--cycles", "5000"]) == 0
    _check_lockstep_equal(_summary(tmp_path), 5000)


@NEEDS_QEMU
def test_pil_float_build_within_the_firmwares_closed_loop_tolerance(tmp_path):
    """docs/firmware.md: a float build tracks like Python within a millimetre per metre of the
    trajectory (or one encoder count)."""
    assert cli_main(["pil", VDP, "--out", str(tmp_path), "--cycles", "2000", "--precision",
                     "float"]) == 0
    s = _summary(tmp_path)
    assert s["target"]["precision"] == "float" and s["frames_lost"] == 0
    sc = load_scenario(VDP)
    dev = s["max_abs_deviation_vs_simulation"]
    assert 0 < dev <= max(1e-3 * sc.trajectory.amplitude, sc.sensor.quantum)


@NEEDS_QEMU
def test_pil_one_percent_corrupted_frames(tmp_path):
    n = 2000
    assert cli_main(["pil", VDP, "--out", str(tmp_path), "--cycles", str(n), "--corrupt",
                     "0.01", "--link-seed", "5"]) == 0
    s = _summary(tmp_path)
    corrupted = s["injected"]["corrupt"]
    assert 10 <= corrupted <= 35
    assert s["cycles"] == n                       # the run completed
    assert s["target_rejected"] == corrupted      # every corrupted frame counted ...
    assert s["crc_errors"] == corrupted
    assert s["frames_lost"] == corrupted          # ... and never acted on: no command back,
    assert s["gap_replies"] == corrupted          # the next frame bridged it with NaN
    clean = s["reference_metrics"]                # = the clean PIL run (test above)
    assert s["metrics"]["max_error"] <= 2 * clean["max_error"]
    assert s["metrics"]["rms_error"] <= 2 * clean["rms_error"]


@NEEDS_QEMU
def test_pil_realtime_records_round_trips_and_fits_the_timing_model(tmp_path):
    assert cli_main(["pil", VDP, "--out", str(tmp_path), "--cycles", "400", "--realtime"]) \
        in (0, 1)
    s = _summary(tmp_path)
    # how well a 1 ms loop holds depends on the machine's load: on a busy machine most cycles
    # miss their deadline and the plant may run away (stopped, with the reason)
    assert s["mode"] == "pil-realtime"
    assert s["cycles"] == 400 or "diverged" in s["stopped"]
    assert 0 < s["rtt_us_median"] <= s["rtt_us_p99"]
    # every cycle without its command in time: answered late, or not sent (target busy)
    assert s["frames_lost"] == s["deadline_misses"] + s["busy_skips"]
    assert s["late_applied"] <= s["deadline_misses"]
    timing = s["offline"]["timing"]
    assert timing["output_latency"] == pytest.approx(min(s["rtt_us_median"] * 1e-6,
                                                         0.999e-3))
    assert "max_error" in s["offline"]["metrics"]


# --- the real-port path: a pseudo-terminal pair, the C target on the other end ---------------

@pytest.fixture()
def pty_device(tmp_path):
    made = []

    def make(scenario=VDP, extra_flags=(), mute_after=None):
        header = export_scenario(load_scenario(scenario), tmp_path / "hdr")["header"]
        lib = build_host_link(header, "double", tmp_path / "build", extra_flags=extra_flags)
        master, slave = os.openpty()
        dev = DeviceSimulator(lib, master, mute_after=mute_after).start()
        made.append((dev, master, slave))
        return dev, os.ttyname(slave)

    yield make
    for dev, master, slave in made:
        dev.stop()
        os.close(master)
        os.close(slave)


def test_hil_over_a_pseudo_terminal_equals_python(tmp_path, pty_device):
    dev, port = pty_device()
    out = tmp_path / "out"
    assert cli_main(["hil", VDP, "--port", port, "--baud", "921600", "--out", str(out),
                     "--cycles", "3000"]) == 0
    s = _summary(out)
    assert s["mode"] == "hil-lockstep"
    _check_lockstep_equal(s, 3000)
    assert dev.counters()["frames"] == 3000


def test_hil_link_faults_are_counted_and_survived(tmp_path, pty_device):
    dev, port = pty_device()
    out = tmp_path / "out"
    assert cli_main(["hil", VDP, "--port", port, "--out", str(out), "--cycles", "4000",
                     "--corrupt", "0.01", "--drop", "0.003", "--duplicate", "0.01", "--late",
                     "0.003", "--timeout", "0.25", "--link-seed", "11"]) == 0
    s = _summary(out)
    inj = s["injected"]
    assert min(inj.values()) >= 5
    assert s["cycles"] == 4000
    assert s["target_rejected"] == inj["corrupt"] == dev.counters()["crc_errors"]
    assert s["frames_lost"] == inj["corrupt"] + inj["drop"] + inj["late"]
    assert s["duplicate_replies"] == inj["duplicate"]   # answered twice, run once
    assert s["stale_replies"] == inj["late"]            # late answers discarded
    # cycles acted on by the target: every intact frame once, late ones too, duplicates once
    assert dev.counters()["frames"] == 4000 - inj["corrupt"] - inj["drop"]
    clean = s["reference_metrics"]
    assert s["metrics"]["max_error"] <= 2 * clean["max_error"]
    assert s["metrics"]["rms_error"] <= 2 * clean["rms_error"]


def test_hil_silent_target_stops_the_plant_within_the_timeout(tmp_path, pty_device, capsys):
    dev, port = pty_device(mute_after=300)  # the board hangs after 300 cycles
    out = tmp_path / "out"
    rc = cli_main(["hil", VDP, "--port", port, "--out", str(out), "--cycles", "2000",
                   "--timeout", "0.1", "--silent-after", "0.5"])
    stopped_at = time.monotonic()
    assert rc == 1
    s = _summary(out)
    assert "target sent nothing for 0.5 s" in s["stopped"] and "input 0" in s["stopped"]
    # 300 cycles answered, then the cycles whose answer timed out (input held) until the
    # silence was declared
    assert s["cycles"] - s["frames_lost"] == 300 and s["frames_lost"] >= 1
    assert stopped_at - dev.muted_at < 0.5 + 3.0  # detected within the stated timeout
    assert "stopped" in capsys.readouterr().err


# --- bad input: one line, exit 2 ------------------------------------------------------------

def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: ") and "\n" not in err and "Traceback" not in err
    return err


def test_port_that_does_not_exist(tmp_path, capsys):
    rc = cli_main(["hil", VDP, "--port", "/dev/rfpt-no-such-port", "--out", str(tmp_path)])
    assert rc == 2
    assert "hil.port: cannot open '/dev/rfpt-no-such-port'" in _one_line_error(capsys)


def test_qemu_not_installed(tmp_path, capsys, monkeypatch):
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    rc = cli_main(["pil", VDP, "--out", str(tmp_path / "out"), "--cycles", "10"])
    assert rc == 2
    assert "qemu-system-arm not found on PATH" in _one_line_error(capsys)


def test_protocol_version_mismatch(tmp_path, pty_device, capsys):
    _, port = pty_device(extra_flags=("-DRFPT_LINK_VERSION=9",))
    rc = cli_main(["hil", VDP, "--port", port, "--out", str(tmp_path / "out"), "--cycles",
                   "10"])
    assert rc == 2
    assert "protocol version mismatch: the target speaks version 9, this host version " \
        f"{proto.VERSION}" in _one_line_error(capsys)


def test_target_with_another_configuration_is_refused(tmp_path, pty_device, capsys):
    _, port = pty_device(scenario=MOTOR)  # a board flashed with the motor's configuration
    rc = cli_main(["hil", VDP, "--port", port, "--out", str(tmp_path / "out"), "--cycles",
                   "10"])
    assert rc == 2
    assert "the target runs configuration" in _one_line_error(capsys)


def test_bad_fault_probability(tmp_path, capsys):
    rc = cli_main(["hil", VDP, "--port", "/dev/null", "--out", str(tmp_path), "--corrupt",
                   "1.5"])
    assert rc == 2
    assert "link_faults.corrupt" in _one_line_error(capsys)
