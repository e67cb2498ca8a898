"""`rfpt export c` of a URDF robot in one command: the UR5 of example-robot-data with a perturbed
Pinocchio model (a test-local scenario).  The header carries the rigid-body table (the vector
model's parameters) and selects the firmware's RNEA as the model; the golden vectors of the
scenario's loop with the table model replay bit for bit in double on the host (gcc) and on the
emulated Cortex-M7 (QEMU mps2-an500), the float build within its stated share of full scale;
`--report` prints the text size and worst stack of a real Cortex-M7 build; a joint type the C
side lacks is refused at export."""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from _ur5 import UR5, write_ur5_scenario  # noqa: E402
from rfpt.cli import main  # noqa: E402
from rfpt.export import HostController, build_host_library  # noqa: E402
from rfpt.export._host import firmware_dir  # noqa: E402
from rfpt.export._robot_golden import MAGIC, URDF_FLOAT_TOLERANCE  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
FW = firmware_dir()
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "arm-none-eabi-size"))
HAVE_QEMU = HAVE_ARM and shutil.which("qemu-system-arm") is not None
CYCLES = 400



HARNESS = r"""
#include "rfpt_config.h"
static const rfpt_params_t config = RFPT_CONFIG_INIT;
const RFPT_REAL *config_table(void) { return config.vector_model; }
int config_table_size(void) { return RFPT_CONFIG_MODEL_TABLE_SIZE; }
int config_table_check(void)
{
    return rfpt_rnea_table_check(config_table(), RFPT_CONFIG_MODEL_TABLE_SIZE);
}
"""

def _scenario(folder: Path, model_urdf: Path = UR5) -> Path:
    return write_ur5_scenario(folder, model_urdf)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """One `rfpt export c SCENARIO --out DIR --golden --report`: the folder and what it
    printed."""
    tmp = tmp_path_factory.mktemp("ur5")
    toml = _scenario(tmp)
    out = tmp / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = main(["export", "c", str(toml), "--out", str(out), "--golden", "--report"])
    assert rc == 0
    return toml, out, printed.getvalue()


def _rows(out: Path):
    v = np.fromfile(out / "vectors.bin", "<f8")
    assert v[0] == MAGIC
    n, nc, npar = int(v[2]), int(v[3]), int(v[4])
    rows = v[8 + npar:8 + npar + nc * (5 * n + 1)].reshape(nc, 5 * n + 1)
    assert v[8 + npar + nc * (5 * n + 1):].tolist() == [0.0]  # one run, then the end word
    return n, v[8:8 + npar], rows


@pytest.fixture(scope="module")
def hosts(exported, tmp_path_factory):
    """The host builds (double, float) of the exported header with the firmware's RNEA and
    nothing hand-written."""
    _, out, _ = exported
    build = tmp_path_factory.mktemp("host")
    (build / "harness.c").write_text(HARNESS)
    return {p: HostController(build_host_library(
        out / "rfpt_config.h", p, build / p,
        extra_sources=(FW / "src" / "rfpt_rnea.c", build / "harness.c")))
        for p in ("double", "float")}


def test_header_carries_the_perturbed_table_and_selects_the_c_rnea(exported, hosts):
    from rfpt.experiments import load_scenario
    from rfpt.export._rigid_body import model_table
    from rfpt.plants._urdf import load_urdf

    toml, out, printed = exported
    text = (out / "rfpt_config.h").read_text()
    assert '#include "rfpt_rnea.h"' in text
    assert ".model_fn = rfpt_rnea_model, .model_ctx = NULL" in text
    assert ('#define RFPT_CONFIG_CFLAGS "-DRFPT_MAX_JOINTS=6 -DRFPT_MAX_MODEL_SIZE=190 '
            '-DRFPT_RNEA_MAX_JOINTS=6"') in text
    assert '#define RFPT_CONFIG_SOURCES "src/rfpt_rnea.c"' in text
    assert not (out / "rfpt_user_model.h").exists()  # nothing for the user to write
    assert {p.name for p in out.iterdir()} >= {"rfpt_config.h", "vectors.bin", "report.json"}
    assert str(out / "rfpt_config.h") in printed.splitlines()
    # the compiled table (the block's vector model) is the perturbed model's, bit for bit, and
    # passes the C check
    want = model_table(load_scenario(toml).controller.model).data
    lib = ctypes.CDLL(str(hosts["double"].path))
    lib.config_table.restype = ctypes.POINTER(ctypes.c_double)
    got = np.ctypeslib.as_array(lib.config_table(), (lib.config_table_size(),))
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    assert lib.config_table_check() == 0
    base = load_urdf(UR5).table().data
    assert got.size == base.size and not np.array_equal(got, base)  # perturbed (payload ...)
    assert hosts["double"].check() == 0 and hosts["float"].check() == 0


def test_host_replay_bit_equal_in_double(exported, hosts):
    _, out, _ = exported
    n, p, rows = _rows(out)
    host = hosts["double"]
    assert n == 6 and rows.shape == (CYCLES, 31)
    assert np.array_equal(p, host.params())  # the header's block is the golden run's
    s = host.new_state()  # the compiled block: its hook is rfpt_rnea_model on the table
    for r in rows:
        u, f, _ = host.step_n(s, *(r[a * n:(a + 1) * n] for a in range(4)))
        assert f == int(r[5 * n])
        assert np.array_equal(u.view(np.uint64), r[4 * n:5 * n].view(np.uint64))
    tau = rows[:, 4 * n:5 * n]
    assert np.max(np.abs(tau)) > 20.0  # the model's gravity torques, not deformed accelerations


def test_host_float_build_within_stated_tolerance(exported, hosts):
    _, out, _ = exported
    n, _, rows = _rows(out)
    s = hosts["float"].new_state()
    err = 0.0
    for r in rows:
        u, f, _ = hosts["float"].step_n(s, *(r[a * n:(a + 1) * n].astype(np.float32)
                                              for a in range(4)))
        assert f == int(r[5 * n])
        err = max(err, float(np.max(np.abs(u - r[4 * n:5 * n]))))
    share = err / np.max(np.abs(rows[:, 4 * n:5 * n]))
    print(f"UR5 float build: max error {share:.3g} of full scale")
    assert 1e-9 < share <= URDF_FLOAT_TOLERANCE


def _qemu_line(out: str) -> re.Match:
    m = re.search(r"ur5: (\d+) of (\d+) vectors bit-equal, max relative error (\S+), "
                  r"rfpt_step_n stack (\d+) B \(1 runs, (\w+), qemu mps2-an500", out)
    assert m, out
    return m


@pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_qemu_cortex_m7_replay_double_bit_equal_and_float_within_tolerance(exported,
                                                                         tmp_path):
    from rfpt.export._target import build_replay, run_qemu

    _, out, _ = exported
    report = json.loads((out / "report.json").read_text())
    for precision, defines in (("double", ()),
                               ("float", (f"-DRFPT_JOINTS_TOLERANCE={URDF_FLOAT_TOLERANCE}",))):
        elf = build_replay(out, precision, tmp_path / precision, defines, label="ur5")
        r = run_qemu(elf, timeout=120)
        text = r.stdout + r.stderr
        assert r.returncode == 0, text
        m = _qemu_line(text)
        assert m[5] == precision and int(m[2]) == CYCLES
        stack = int(m[4])
        static = next(x["stack"] for x in report if x["precision"] == precision)
        scratch = 6 * 30 * (8 if precision == "double" else 4)  # rfpt_rnea's work array
        assert scratch < stack <= static + 256  # the static figure bounds the measured one
        if precision == "double":
            assert int(m[1]) == CYCLES and m[3] == "0"
        else:
            assert 1e-9 < float(m[3]) <= URDF_FLOAT_TOLERANCE


@pytest.mark.skipif(not HAVE_ARM, reason="arm-none-eabi toolchain absent")
def test_report_prints_size_and_stack_of_a_real_build(exported, tmp_path):
    from rfpt.export._target import compile_controller

    _, out, printed = exported
    lines = {m[1]: m for m in re.finditer(
        r"Cortex-M7 .*?, (double|float): text (\d+) B \(rfpt\.o (\d+) \+ rfpt_rnea\.o (\d+)\); "
        r"worst stack of rfpt_step_n (\d+) B \((.*)\)", printed)}
    assert set(lines) == {"double", "float"}, printed
    report = {x["precision"]: x for x in json.loads((out / "report.json").read_text())}
    for precision, m in lines.items():
        objs = compile_controller(out / "rfpt_config.h", precision, tmp_path / precision)
        sizes = {}
        for obj in objs:
            row = subprocess.run(["arm-none-eabi-size", str(obj)], check=True,
                                 capture_output=True, text=True).stdout.splitlines()[1]
            sizes[obj.name] = int(row.split()[0])
        assert int(m[3]) == sizes["rfpt.o"] and int(m[4]) == sizes["rfpt_rnea.o"]
        assert int(m[2]) == sizes["rfpt.o"] + sizes["rfpt_rnea.o"] == report[precision]["text"]
        # the chain goes through the model hook into the RNEA; each frame is -fstack-usage's
        su = {}
        for obj in objs:
            for ln in obj.with_suffix(".su").read_text().splitlines():
                where, size, _ = ln.split("\t")
                su[where.rsplit(":", 1)[-1].split(".")[0]] = int(size)
        chain = [(f, int(b)) for f, b in (x.rsplit(" ", 1) for x in m[6].split(" > "))]
        assert [f for f, _ in chain[:4]] == ["rfpt_step_n", "step", "rfpt_rnea_model",
                                             "rfpt_rnea"]
        assert all(su[f] == b for f, b in chain)
        assert int(m[5]) == sum(b for _, b in chain) == report[precision]["stack"]
        assert su["rfpt_rnea"] >= 6 * 30 * (8 if precision == "double" else 4)


def test_a_joint_type_the_c_side_lacks_is_refused_at_export(tmp_path, capsys):
    bad = tmp_path / "ur5_planar.urdf"
    bad.write_text(UR5.read_text().replace('<joint name="elbow_joint" type="revolute">',
                                           '<joint name="elbow_joint" type="planar">'))
    assert 'type="planar"' in bad.read_text()
    toml = _scenario(tmp_path, model_urdf=bad)
    assert main(["export", "c", str(toml), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rfpt: error: controller.model.urdf must be a "
                                               "robot of revolute, continuous, prismatic"), err
    assert "'elbow_joint' is 'planar'" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_run_qemu_tests_script_replays_the_ur5_vectors(exported, tmp_path):
    """firmware/run-qemu-tests.sh on a folder of the UR5's export: the n-joint vectors in
    double (bit-equal) and float (within URDF_FLOAT_TOLERANCE, the script's default)."""
    _, out, _ = exported
    script = FW / "run-qemu-tests.sh"
    assert float(re.search(r"^JOINTS_TOLERANCE=(\S+)$", script.read_text(), re.M)[1]) == \
        URDF_FLOAT_TOLERANCE
    vectors = tmp_path / "vectors"
    shutil.copytree(out, vectors / "ur5_table_model")
    proc = subprocess.run(["bash", str(script), "--vectors", str(vectors), "--build",
                           str(tmp_path / "build"), "--verbose"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    m = re.match(r"(\d+) vectors matched, max relative error \S+ \(double (\S+), float "
                 r"(\S+); 1 scenarios", last)
    assert m, last
    assert int(m[1]) == 2 * CYCLES and m[2] == "0"
    assert 1e-9 < float(m[3]) <= URDF_FLOAT_TOLERANCE
    for precision in ("double", "float"):
        assert re.search(rf"ur5_table_model: \d+ of {CYCLES} vectors bit-equal, .*"
                         rf"\(1 runs, {precision}, qemu", proc.stdout), proc.stdout
