"""`rfpt pil` and `rfpt hil` of a URDF robot: the UR5 (example-robot-data) with a perturbed
Pinocchio model, whose rigid-body table the firmware carries with its RNEA
(firmware/src/rfpt_rnea.c linked in from the header's RFPT_CONFIG_SOURCES).

- QEMU mps2-an500 (Cortex-M7), double: every command bit-equal to the one loop
  (rfpt.simulate with the table model, the firmware's controller).
- The float build in the closed loop (the host build of the same firmware behind a
  pseudo-terminal, `rfpt hil`): every joint's command within the stated share of its torque
  limit of the double Python loop (docs/firmware.md,
  rfpt.export._robot_golden.URDF_FLOAT_CLOSED_LOOP_SHARE)."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from _ur5 import UR5, write_ur5_scenario  # noqa: E402
from rfpt.cli import main  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.export._robot_golden import URDF_FLOAT_CLOSED_LOOP_SHARE  # noqa: E402

HAVE_GCC = shutil.which("gcc") is not None
HAVE_QEMU = shutil.which("arm-none-eabi-gcc") is not None and \
    shutil.which("qemu-system-arm") is not None
CYCLES = 400



def _effort_limits():
    import pinocchio

    return np.asarray(pinocchio.buildModelFromUrdf(str(UR5)).effortLimit, dtype=float)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    return write_ur5_scenario(tmp_path_factory.mktemp("ur5pil"))


@pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_pil_on_qemu_runs_the_table_model_bit_for_bit(scenario_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["pil", str(scenario_file), "--out", str(out), "--cycles", str(CYCLES)]) == 0
    s = json.loads((out / "pil.json").read_text())
    assert s["mode"] == "pil-lockstep" and s["n_joints"] == 6
    assert s["target"]["precision"] == "double" and s["target"]["n_joints"] == 6
    assert s["cycles"] == CYCLES and s["frames_lost"] == 0 and not s["stopped"]
    assert s["commands_bit_equal"] is True and s["max_abs_deviation_vs_simulation"] == 0.0
    assert s["metrics"] == s["reference_metrics"]
    header = (out / "target" / "rfpt_config.h").read_text()
    assert '#define RFPT_CONFIG_SOURCES "src/rfpt_rnea.c"' in header
    with open(out / "ur5_table_model.csv") as f:
        columns = f.readline().strip().split(",")
    series = np.genfromtxt(out / "ur5_table_model.csv", delimiter=",", skip_header=1)
    u = series[:, columns.index("u_applied[1]")]
    assert np.max(np.abs(u)) > 20.0  # the table's gravity torques [N m]


def _hil(scenario_file, tmp_path, precision: str) -> dict:
    """`rfpt hil` over a pseudo-terminal with the host build (``precision``) of the
    firmware's link and controller on the other end; its pil.json."""
    from rfpt.export import export_scenario
    from rfpt.pil import DeviceSimulator, build_host_link

    header = export_scenario(load_scenario(scenario_file), tmp_path / "hdr")["header"]
    lib = build_host_link(header, precision, tmp_path / "build")
    master, slave = os.openpty()
    out = tmp_path / f"hil-{precision}"
    try:
        with DeviceSimulator(lib, master, n_joints=6) as dev:
            assert main(["hil", str(scenario_file), "--port", os.ttyname(slave), "--baud",
                         "921600", "--out", str(out), "--cycles", str(CYCLES)]) == 0
            assert dev.counters()["frames"] == CYCLES
    finally:
        os.close(master)
        os.close(slave)
    return json.loads((out / "pil.json").read_text())


@pytest.mark.skipif(not HAVE_GCC, reason="host C compiler absent")
def test_float_firmware_in_closed_loop_within_stated_share_of_torque_limit(scenario_file,
                                                                          tmp_path):
    d = _hil(scenario_file, tmp_path, "double")
    assert d["commands_bit_equal"] is True and d["max_abs_deviation_vs_simulation"] == 0.0
    f = _hil(scenario_file, tmp_path, "float")
    assert f["frames_lost"] == 0 and f["cycles"] == CYCLES and not f["stopped"]
    assert f["commands_bit_equal"] is False  # the float build is another computation
    share = np.asarray(f["max_abs_command_deviation_per_joint"]) / _effort_limits()
    print("UR5 float firmware, closed loop: max |du| / torque limit per joint",
          np.array2string(share, precision=3),
          f"tracking {f['metrics']['max_error']:.6g} vs {d['metrics']['max_error']:.6g} rad")
    assert share.shape == (6,) and np.all(share > 0)
    assert np.max(share) <= URDF_FLOAT_CLOSED_LOOP_SHARE
    # the tracking the float build achieves is the double one's (to 1 % of its error)
    assert f["metrics"]["max_error"] == pytest.approx(d["metrics"]["max_error"], rel=1e-2)
