"""The C99 RNEA over the rigid-body table (firmware/src/rfpt_rnea.c) against the compiled Python
one: layout, the exported table, 1,000 UR5 states bit for bit in double (real gcc), the float
build's stated tolerance, the table check, and the vector model hook of the C controller."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from rfpt._validate import ConfigError  # noqa: E402
from rfpt.export._host import HOST_CFLAGS  # noqa: E402
from rfpt.export._rigid_body import render_rnea_table, write_rnea_table  # noqa: E402
from rfpt.plants._rigid_body import (  # noqa: E402
    JOINT_TYPES,
    TABLE_HEAD,
    TABLE_JOINT,
    WORK_JOINT,
    RigidBodyModel,
    RigidBodyTable,
    rnea_batch,
    work_size,
)
from rfpt.plants._urdf import example_robot_data_path, load_urdf  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
FW = __import__("pathlib").Path(__file__).resolve().parents[1] / "firmware"
HAVE_ARM = shutil.which("arm-none-eabi-gcc") is not None

RNEA_FLOAT_TOLERANCE = 1e-6
"""The float build's stated tolerance (docs/firmware.md): largest torque error over the states
relative to their full scale (the largest torque)."""

HARNESS = r"""
#include "rfpt_rnea.h"
#include "table.h"
const RFPT_REAL config_table[RFPT_RNEA_CONFIG_SIZE] = RFPT_RNEA_CONFIG_INIT;
int config_check(void) { return rfpt_rnea_table_check(config_table, RFPT_RNEA_CONFIG_SIZE); }
int batch(long k, const RFPT_REAL *table, const RFPT_REAL *q, const RFPT_REAL *dq,
          const RFPT_REAL *ddq, RFPT_REAL *tau)
{
    long r;
    int n = (int)table[RFPT_RNEA_H_N_JOINTS], s = 0;
    for (r = 0; r < k; ++r)
        s |= rfpt_rnea(table, q + r * n, dq + r * n, ddq + r * n, tau + r * n);
    return s;
}
"""


@pytest.fixture(scope="module")
def ur5():
    """The UR5 with friction, armature and both Coulomb forms (sign, smoothed) switched on."""
    base = load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf")).table()
    return base.replace(damping=[0.5, 0.4, 0.3, 0.2, 0.1, 0.05],
                        coulomb=[2.0, 2.0, 1.0, 0.5, 0.5, 0.2],
                        coulomb_velocity=[0.0, 0.01, 0.0, 0.05, 0.0, 0.1],
                        armature=[0.3, 0.3, 0.2, 0.1, 0.1, 0.05])


def _states(n, k=1000, seed=23):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (k, n))
    dq = rng.uniform(-3.0, 3.0, (k, n))
    dq[:50] = 0.0  # the sign's 0
    dq[50:100, ::2] = 0.0
    return q, dq, rng.uniform(-10.0, 10.0, (k, n))


def _build(tmp_path, table, precision):
    write_rnea_table(table, tmp_path / "table.h", source="UR5 (example-robot-data)")
    (tmp_path / "harness.c").write_text(HARNESS)
    so = tmp_path / f"librnea_{precision}.so"
    flags = ["-DRFPT_USE_FLOAT", "-Wdouble-promotion"] if precision == "float" else []
    subprocess.run(["gcc", *HOST_CFLAGS, *flags, "-DRFPT_WITH_ARM=1", f"-I{FW / 'include'}",
                    f"-I{tmp_path}",
                    str(FW / "src" / "rfpt_rnea.c"), str(FW / "src" / "rfpt.c"),
                    str(tmp_path / "harness.c"), "-o", str(so), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    dtype = np.float32 if precision == "float" else np.float64
    dp = np.ctypeslib.ndpointer(dtype=dtype, flags="C_CONTIGUOUS")
    lib.batch.argtypes = [ctypes.c_long, dp, dp, dp, dp, dp]
    lib.batch.restype = ctypes.c_int
    lib.rfpt_rnea_table_check.argtypes = [dp, ctypes.c_size_t]
    lib.rfpt_rnea_table_check.restype = ctypes.c_int
    lib.dtype = dtype
    return lib


@pytest.fixture(scope="module")
def lib(tmp_path_factory, ur5):
    return _build(tmp_path_factory.mktemp("rnea"), ur5, "double")


def test_header_layout_matches_python():
    text = (FW / "include" / "rfpt_rnea.h").read_text()
    defines = {m[0]: int(m[1]) for m in re.findall(r"#define (RFPT_RNEA_\w+) (-?\d+)", text)}
    for layout, prefix in ((TABLE_HEAD, "RFPT_RNEA_H_"), (TABLE_JOINT, "RFPT_RNEA_J_"),
                           (WORK_JOINT, "RFPT_RNEA_W_")):
        for name, value in layout.constants(prefix).items():
            assert defines[name] == value, name
        assert defines[f"{prefix}SIZE"] == layout.size
    for name, code in JOINT_TYPES.items():
        assert defines[f"RFPT_RNEA_{name.upper()}"] == code


def test_exported_table_compiles_to_the_python_table(lib, ur5):
    got = np.ctypeslib.as_array((ctypes.c_double * ur5.data.size).in_dll(lib, "config_table"))
    assert np.array_equal(got.view(np.uint64), ur5.data.view(np.uint64))
    assert lib.config_check() == 0


def test_host_rnea_bit_equal_to_numba_at_1000_ur5_states(lib, ur5):
    q, dq, ddq = _states(6)
    want = np.zeros_like(q)
    rnea_batch(np.array(ur5.data), q, dq, ddq, want, np.zeros(work_size(6)))  # writable
    got = np.zeros_like(q)
    assert lib.batch(len(q), np.ascontiguousarray(ur5.data), q, dq, ddq, got) == 0
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    # every term is exercised: friction (both Coulomb forms, dq = 0 included) and armature
    bare = np.zeros_like(q)
    rnea_batch(np.array(ur5.without_friction().replace(armature=0.0).data), q, dq, ddq, bare,
               np.zeros(work_size(6)))
    assert np.all(np.median(np.abs(want - bare)[100:], axis=0) > 1e-2)


def test_float_build_within_stated_tolerance(tmp_path, ur5):
    flib = _build(tmp_path, ur5, "float")
    q, dq, ddq = _states(6)
    want = np.zeros_like(q)
    rnea_batch(np.array(ur5.data), q, dq, ddq, want, np.zeros(work_size(6)))  # writable
    f32 = np.float32
    got = np.zeros(q.shape, f32)
    assert flib.batch(len(q), ur5.data.astype(f32), q.astype(f32), dq.astype(f32),
                      ddq.astype(f32), got) == 0
    err = float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
    print(f"float build: max error {err:.3g} of full scale {np.max(np.abs(want)):.4g}")
    assert 1e-9 < err <= RNEA_FLOAT_TOLERANCE  # float rounding shows, bounded


def test_table_check_refuses_bad_tables(lib, ur5):
    def check(data, size=None):
        data = np.ascontiguousarray(data, dtype=np.float64)
        return lib.rfpt_rnea_table_check(data, data.size if size is None else size)

    good = ur5.data.copy()
    assert check(good) == 0
    for index, value, status in [
        (0, 0.0, 1), (0, 17.0, 1), (0, 2.5, 1),  # joint count out of range / not whole
        (4 + 2 * 31, 3.0, 3),  # joint 2's type: none the C side has
        (4 + 3 * 31 + 1, 3.0, 4),  # joint 3's parent: itself
        (4 + 1 * 31 + 1, -2.0, 4),
        (4 + 5 * 31 + 17, float("nan"), 5), (4 + 5 * 31 + 17, -1.0, 5),  # mass
    ]:
        bad = good.copy()
        bad[index] = value
        assert check(bad) == status, (index, value)
    assert check(good, good.size - 1) == 2


def test_export_refuses_a_joint_type_the_c_side_lacks(ur5, tmp_path):
    data = ur5.data.copy()
    data[4 + 2 * 31] = 5.0  # a table built around the checks (the Python table has no such)
    bad = RigidBodyTable(data, ur5.joint_names, ur5.link_names)
    with pytest.raises(ConfigError) as err:
        render_rnea_table(bad)
    assert str(err.value) == ("model.joints[2] must be a joint type the C RNEA computes "
                              "(revolute, prismatic, continuous; joint 'elbow_joint'), got 5")
    assert not (tmp_path / "t.h").exists()


def test_c_controller_with_the_c_rnea_equals_python_with_the_table_model(ur5, tmp_path):
    """The one C core on 6 joints with the C RNEA as its vector model hook (RFPT_MODEL_USER,
    the table as the hook's context) against the Python controller with the table model: the
    exported header carries the table and selects rfpt_rnea_model (nothing hand-written), and
    a block from packed parameters takes the hook and a table from the caller."""
    from rfpt.export import HostController, build_host_library, export_c_header
    from rfpt.robots import JointController, JointRFPTConfig

    cfg = JointRFPTConfig(n_joints=6, model="none", lambda_=8.0, tau=0.005, tau_acc=0.005)
    ctrl = JointController(cfg, RigidBodyModel(ur5))
    header = export_c_header(ctrl.config, tmp_path / "rfpt_config.h")
    assert ".model_fn = rfpt_rnea_model" in header.read_text()
    assert not (tmp_path / "rfpt_user_model.h").exists()
    host = HostController(build_host_library(
        header, "double", tmp_path / "build", extra_sources=(FW / "src" / "rfpt_rnea.c",)))
    s = host.new_state()  # the header's block: the table compiled in
    table = np.ascontiguousarray(ur5.data)
    block = host.block(host.params())
    block.set_model_pointer(ctypes.cast(host._lib.rfpt_rnea_model, ctypes.c_void_p),
                            table.ctypes.data_as(ctypes.c_void_p))
    s_block = host.new_state(block)
    rng = np.random.default_rng(4)
    for k in range(200):
        t = k * 1e-3
        qn = 0.3 * np.sin(2.0 * t + np.arange(6))
        dqn = 0.6 * np.cos(2.0 * t + np.arange(6))
        ddqn = -1.2 * np.sin(2.0 * t + np.arange(6))
        y = qn + 1e-3 * rng.standard_normal(6)
        want = ctrl.step(y, qn, dqn, ddqn)
        for state in (s, s_block):
            tau, _, _ = host.step_n(state, y, qn, dqn, ddqn)
            assert np.array_equal(tau.view(np.uint64), want.view(np.uint64)), k


@pytest.mark.skipif(not HAVE_ARM or shutil.which("arm-none-eabi-objdump") is None,
                    reason="arm-none-eabi toolchain absent")
def test_cortex_m7_build_fits_and_has_no_fused_multiply_add(tmp_path):
    """The figures of docs/firmware.md: -Os text size and the worst stack of rfpt_rnea for a
    6-joint table (RFPT_RNEA_MAX_JOINTS=6)."""
    arch = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
    obj = tmp_path / "rfpt_rnea.o"
    subprocess.run(["arm-none-eabi-gcc", *arch, "-std=c99", "-Os", "-Wall", "-Wextra", "-Werror",
                    "-Wdouble-promotion", "-ffp-contract=off", "-fstack-usage",
                    "-DRFPT_RNEA_MAX_JOINTS=6", f"-I{FW / 'include'}", "-c",
                    str(FW / "src" / "rfpt_rnea.c"), "-o", str(obj)], check=True, cwd=tmp_path)
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], check=True,
                         capture_output=True, text=True).stdout
    assert not re.findall(r"\bvf(?:n)?m[as]\.f64\b", dis)
    size = subprocess.run(["arm-none-eabi-size", str(obj)], check=True, capture_output=True,
                          text=True).stdout.splitlines()[1].split()
    text = int(size[0])
    stack = {ln.split()[0].rsplit(":", 1)[-1]: int(ln.split()[1])
             for ln in (tmp_path / "rfpt_rnea.su").read_text().splitlines()}
    assert 500 < text < 4096
    assert 6 * 30 * 8 <= stack["rfpt_rnea"] < 6 * 30 * 8 + 512  # the scratch and little else
