"""The one C core (firmware/src/rfpt.c) on n joints against Python: the parameter check of
n-joint blocks, host replay of the arm's golden vectors (gcc + ctypes, bit for bit), the vector
model hook, the emulated Cortex-M7 (the one target program, firmware/target/main.c), the float
build, and `rfpt export c` of robot scenarios."""

from __future__ import annotations

import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from rfpt.controllers._rfpt_config import (
    P_B_C,
    P_GUARDS,
    P_JOINTS,
    P_N,
    P_ORDER,
    PJ_FILTER_ACC,
    PJ_GAINS,
    PJ_SIZE,
)
from rfpt.export import HostController, build_host_library, export_c_header, packed_parameters
from rfpt.export._robot_golden import MAGIC, golden_configs, golden_vectors, save_golden_vectors
from rfpt.robots import Arm2Model, JointController, JointRFPTConfig
from rfpt.robots._loop import Arm2Plant, CosineTrajectory

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
FW = __import__("pathlib").Path(__file__).resolve().parents[1] / "firmware"
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))
RFPT_ERR_ORDER, RFPT_ERR_B_C, RFPT_ERR_COEFFICIENTS, RFPT_ERR_GUARDS, RFPT_ERR_GAINS = \
    3, 5, 11, 12, 15
RFPT_ERR_JOINTS = 16


@pytest.fixture(scope="module")
def arm_header(tmp_path_factory):
    """The configuration header of the benchmark arm's controller (2 joints: it sets the
    build's RFPT_MAX_JOINTS)."""
    return export_c_header(JointRFPTConfig(), tmp_path_factory.mktemp("arm") / "rfpt_config.h")


@pytest.fixture(scope="module")
def lib(arm_header, tmp_path_factory):
    return HostController(build_host_library(arm_header, "double",
                                             tmp_path_factory.mktemp("build")))


@pytest.fixture(scope="module")
def float_lib(arm_header, tmp_path_factory):
    return HostController(build_host_library(arm_header, "float",
                                             tmp_path_factory.mktemp("build_float")))


def _runs(v):
    i = 0
    while v[i] == MAGIC:
        n, nc, npar = int(v[i + 2]), int(v[i + 3]), int(v[i + 4])
        p = v[i + 8:i + 8 + npar].copy()
        rows = v[i + 8 + npar:i + 8 + npar + nc * (5 * n + 1)].reshape(nc, 5 * n + 1)
        yield n, p, rows
        i += 8 + npar + nc * (5 * n + 1)


@pytest.fixture(scope="module")
def runs():
    return list(_runs(golden_vectors()))


def test_params_check_takes_every_python_block_and_names_a_bad_entry(lib, runs):
    """rfpt_params_check on n-joint blocks: the rules of RFPTConfig.  Every config of the golden
    runs passes; one bad entry (a zero highest or a negative gain of one joint, an order of 6 or
    40, 0 or 3 joints in a build for 2, B_c, a NaN compartment coefficient of the last joint, a
    guard bound) is refused with the field's status and the joint."""
    for _, p, _ in runs:
        assert lib.block(p).check() == (0, -1)
    n, p0, _ = runs[0]
    order = int(p0[P_ORDER])
    last = P_JOINTS + (n - 1) * PJ_SIZE
    cases = {(P_JOINTS + PJ_GAINS + order - 1, 0.0): (RFPT_ERR_GAINS, 0),
             (last + PJ_GAINS + 1, -3.0): (RFPT_ERR_GAINS, n - 1),
             (P_ORDER, 6.0): (RFPT_ERR_ORDER, -1), (P_ORDER, 40.0): (RFPT_ERR_ORDER, -1),
             (P_B_C, 0.5): (RFPT_ERR_B_C, -1),
             (last + PJ_FILTER_ACC + 5, math.nan): (RFPT_ERR_COEFFICIENTS, n - 1),
             (P_GUARDS, 0.0): (RFPT_ERR_GUARDS, -1)}
    for (index, value), want in cases.items():
        p = p0.copy()
        p[index] = value
        block = lib.block(p)
        assert block.status == 0 and block.check() == want, (index, value)
    for joints in (0, 3):  # the array no longer has that joint count's length: unpack says so
        p = p0.copy()
        p[P_N] = joints
        assert lib.block(p).status == RFPT_ERR_JOINTS


def test_host_replay_bit_for_bit(lib, runs):
    assert len(runs) == len(golden_configs()) == 13
    seen = set()
    for n, p, rows in runs:
        block = lib.block(p)
        np.testing.assert_array_equal(lib.pack(block), p)  # the packed layout, both ways
        s = lib.new_state(block)
        faults = set()
        for r in rows:
            u, f, _ = lib.step_n(s, r[:n], r[n:2 * n], r[2 * n:3 * n], r[3 * n:4 * n])
            assert f == int(r[5 * n])
            assert np.array_equal(u.view(np.uint64), r[4 * n:5 * n].view(np.uint64))
            faults.add(f)
        assert {0, 3} <= faults  # healthy, lost
        seen |= faults
    # bridged, runaway deformation caught, growth, tracking error, saturation, adaptation off
    assert {1, 5, 6, 7, 8, 9} <= seen


def test_tracking_error_guard_waits_after_a_rearm():
    cfg = golden_configs()[10]
    assert cfg.guards.max_error == 2e-3
    ((n, _, rows),) = list(_runs(golden_vectors([cfg])))
    fault = rows[:, 5 * n].astype(int)
    error = np.max(np.abs(rows[:, n:2 * n] - rows[:, :n]), axis=1)  # exact delay: e = q_N - q
    rearmed = [k for k in range(1, len(rows)) if fault[k - 1] == 9 and fault[k] != 9]
    assert len(rearmed) >= 2 and 7 in fault
    # re-armed with |e| still beyond the bound, and no tracking-error trip on that cycle
    assert any(error[k] > 2.0 * cfg.guards.max_error and fault[k] == 0 for k in rearmed)


def test_vector_model_hook(lib):
    """A robot model called in Python is the vector model hook in C (RFPT_MODEL_USER): here the
    exact arm evaluated by Python through a ctypes callback; the C and the Python controller
    give the same torques bit for bit, anti-windup (Newton's inverse on the hook) included."""
    model = Arm2Model()

    def hook(p, n, ddq, dq, q, u, ctx):
        t = model.inverse_dynamics(np.ctypeslib.as_array(q, (n,)),
                                   np.ctypeslib.as_array(dq, (n,)),
                                   np.ctypeslib.as_array(ddq, (n,)))
        for j in range(n):
            u[j] = t[j]

    cfg = JointRFPTConfig(model="none", anti_windup=True)
    ctrl = JointController(cfg, model)
    block = lib.block(packed_parameters(ctrl.config))
    block.set_model(hook)
    assert block.check() == (0, -1)
    s = lib.new_state(block)
    plant = Arm2Plant()
    plant.reset()
    qn, dqn, ddqn = CosineTrajectory().sample(np.arange(300) * 1e-3)
    applied = 0
    for k in range(300):
        y = plant.q
        tau_py = ctrl.step(y, qn[k], dqn[k], ddqn[k])
        tau_c, _, _ = lib.step_n(s, y, qn[k], dqn[k], ddqn[k])
        assert np.array_equal(tau_c, tau_py), k
        tau = np.clip(tau_py, -8.0, 8.0)  # a saturating actuator: the applied torques
        if np.any(tau != tau_py):
            applied += 1
        ctrl.applied(tau)
        lib.applied(s, tau)
        plant.step(tau)
    assert applied > 10 and np.max(np.abs(plant.q)) > 0.05


def _qemu_replay(tmp_path, arm_header, defines: list[str]) -> subprocess.CompletedProcess:
    """Build the one target program (firmware/target/main.c) with rfpt.c for 2 joints and the
    arm's golden vectors for QEMU's mps2-an500 (Cortex-M7, double-precision FPU) and run it."""
    vectors = save_golden_vectors(tmp_path / "vectors.bin")
    arch = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
    cflags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffunction-sections",
              "-fdata-sections", "-ffp-contract=off", '-DRFPT_SCENARIO_LABEL="arm2"',
              "-DRFPT_MAX_JOINTS=2", *defines]
    objs = []
    for src in (FW / "src" / "rfpt.c", FW / "target" / "main.c",
                FW / "target" / "startup.c", FW / "target" / "semihost.c"):
        obj = tmp_path / (src.stem + ".o")
        extra = ["-Wdouble-promotion"] if src.name == "rfpt.c" else []
        subprocess.run(["arm-none-eabi-gcc", *arch, *cflags, *extra, f"-I{FW / 'include'}",
                        f"-I{FW / 'target'}", f"-I{arm_header.parent}", "-c", str(src), "-o",
                        str(obj)], check=True)
        objs.append(str(obj))
    subprocess.run(["arm-none-eabi-gcc", *arch, f'-DVECTORS_BIN="{vectors}"', "-c",
                    str(FW / "target" / "vectors.S"), "-o", str(tmp_path / "vectors.o")],
                   check=True)
    elf = tmp_path / "replay.elf"
    subprocess.run(["arm-none-eabi-gcc", *arch, "-nostartfiles", "--specs=nano.specs",
                    "--specs=nosys.specs", "-T", str(FW / "target" / "mps2_an500.ld"),
                    "-Wl,--gc-sections", *objs, str(tmp_path / "vectors.o"), "-lm", "-o",
                    str(elf)], check=True)
    return subprocess.run(["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor",
                           "none", "-serial", "none", "-semihosting-config",
                           "enable=on,target=native", "-kernel", str(elf)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(not HAVE_ARM, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_qemu_cortex_m7_replay(tmp_path, arm_header):
    r = _qemu_replay(tmp_path, arm_header, [])  # no tolerance: exit 0 = every cycle bit-equal
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    lines = [ln for ln in out.splitlines() if ln.startswith("arm2: run")]
    assert len(lines) == 13
    # every run bit-equal, the closed-form arm model's included: its sin/cos are the project's
    # own (rfpt._trig, rfpt_sincos), not newlib's or glibc's
    assert all("(2 joints): 400/400 cycles bit-equal" in ln for ln in lines), lines
    m = re.search(r"arm2: (\d+) of (\d+) vectors bit-equal, max relative error 0, "
                  r"rfpt_step_n stack (\d+) B", out)
    assert m and int(m[1]) == int(m[2]) == 5200, out
    assert 0 < int(m[3]) <= 1024


@pytest.mark.skipif(not HAVE_ARM, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_qemu_cortex_m7_float_replay(tmp_path, arm_header):
    # exit 0: every fault code equal and every torque within the stated tolerance
    r = _qemu_replay(tmp_path, arm_header, ["-DRFPT_USE_FLOAT",
                                            f"-DRFPT_JOINTS_TOLERANCE={FLOAT_TOLERANCE}"])
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    m = re.search(r"arm2: (\d+) of (\d+) vectors bit-equal, max relative error (\S+), "
                  r"rfpt_step_n stack \d+ B \(13 runs, float", out)
    assert m and int(m[2]) == 5200, out
    assert 1e-9 < float(m[3]) <= FLOAT_TOLERANCE


@pytest.mark.skipif(not HAVE_ARM or shutil.which("arm-none-eabi-objdump") is None,
                    reason="arm-none-eabi toolchain absent")
def test_cortex_m7_build_has_no_fused_multiply_add(tmp_path):
    # bit-equality needs a * b + c rounded twice, as numba does: ISO C99 mode turns GCC's
    # contraction off (GNU mode would fuse dozens of operations into vfma/vfms)
    arch = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
    counts = {}
    for std in ("c99", "gnu99"):
        obj = tmp_path / f"rfpt_{std}.o"
        subprocess.run(["arm-none-eabi-gcc", *arch, f"-std={std}", "-O2", "-DRFPT_MAX_JOINTS=2",
                        f"-I{FW / 'include'}", "-c", str(FW / "src" / "rfpt.c"), "-o",
                        str(obj)], check=True)
        dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], check=True,
                             capture_output=True, text=True).stdout
        counts[std] = len(re.findall(r"\bvf(?:n)?m[as]\.f64\b", dis))
    assert counts["c99"] == 0
    assert counts["gnu99"] > 0  # the check can see fused operations


FLOAT_TOLERANCE = 2e-3
"""The float build's stated tolerance (docs/robots.md): open-loop replay error of the torques
relative to the run's full scale."""


def test_float_build_replay_within_stated_tolerance(float_lib, runs):
    assert float_lib.precision == "float"
    for n, p, rows in runs:
        s = float_lib.new_state(float_lib.block(p))  # parameters rounded to float once
        err = 0.0
        for r in rows:
            u, f, _ = float_lib.step_n(s, *(r[a * n:(a + 1) * n].astype(np.float32)
                                            for a in range(4)))
            assert f == int(r[5 * n])  # every fault code as in double
            err = max(err, float(np.max(np.abs(u - r[4 * n:5 * n]))))
        full_scale = np.max(np.abs(rows[:, 4 * n:5 * n]))
        assert 1e-9 < err / full_scale <= FLOAT_TOLERANCE  # float rounding shows, bounded


def _closed_loop(lib, cfg, duration: float, sigma: float, seed: int = 1) -> np.ndarray:
    """Steady-state (second half) max tracking error per joint [rad] of the C controller on the
    closed-form arm (Python plant, double)."""
    dtype = np.float32 if lib.precision == "float" else np.float64
    n_cycles = int(round(duration / cfg.dt))
    plant = Arm2Plant()
    plant.reset()
    rng = np.random.default_rng(seed)
    qn, dqn, ddqn = (a.astype(dtype) for a in
                     CosineTrajectory().sample(np.arange(n_cycles) * cfg.dt))
    s = lib.new_state(lib.block(cfg.pack()))
    err = np.zeros((n_cycles, 2))
    for k in range(n_cycles):
        err[k] = np.abs(qn[k] - plant.q)
        y = (plant.q + sigma * rng.standard_normal(2)).astype(dtype)
        tau, _, _ = lib.step_n(s, y, qn[k], dqn[k], ddqn[k])
        plant.step(tau)
    return err[n_cycles // 2:].max(axis=0)


@pytest.mark.parametrize("variant", ["exact_delay", "double_compartment",
                                     "double_compartment_aligned"])
def test_float_build_tracks_like_double_in_closed_loop(float_lib, lib, variant):
    """The replay's error is open-loop accumulation; in the loop the float controller tracks
    the benchmark arm as the double one does (steady-state error within 5 %)."""
    for deformation, sigma in (("projection", 0.0), ("componentwise", 0.0),
                               ("projection", 1e-4)):
        cfg = JointRFPTConfig(variant=variant, deformation=deformation)
        e_f = _closed_loop(float_lib, cfg, 4.0, sigma)
        e_d = _closed_loop(lib, cfg, 4.0, sigma)
        assert np.all(np.abs(e_f - e_d) <= 0.05 * e_d), (deformation, sigma, e_f, e_d)


@pytest.mark.parametrize("name", ["arm2_benchmark", "arm6_mujoco_pinocchio"])
def test_export_c_robot_header_compiles_to_the_packed_parameters(tmp_path, name):
    """`rfpt export c` of a robot scenario: one rfpt_config.h of the one core (the arm model
    built in; Pinocchio's model: its rigid-body table and the firmware's RNEA as the vector
    model hook), compiled in double and float to the packed parameters bit for bit; the arm's
    golden vectors replay on the header's block."""
    from rfpt.cli import main
    from rfpt.export._scenario import controller_of
    from rfpt.robots import load_robot_scenario

    golden = ["--golden"] if name == "arm2_benchmark" else []
    assert main(["export", "c", name, "--out", str(tmp_path), *golden]) == 0
    cfg = controller_of(load_robot_scenario(name))
    p = packed_parameters(cfg)
    text = (tmp_path / "rfpt_config.h").read_text()
    assert f"#define RFPT_CONFIG_N_JOINTS {cfg.n_joints}" in text
    rnea = " -DRFPT_MAX_MODEL_SIZE=190 -DRFPT_RNEA_MAX_JOINTS=6" \
        if name == "arm6_mujoco_pinocchio" else ""  # the table as the vector model
    assert f'#define RFPT_CONFIG_CFLAGS "-DRFPT_MAX_JOINTS={cfg.n_joints}{rnea}"' in text
    extra = ()
    if name == "arm6_mujoco_pinocchio":
        assert ".model_fn = rfpt_rnea_model" in text
        assert not (tmp_path / "rfpt_user_model.h").exists()
        extra = (FW / "src" / "rfpt_rnea.c",)
    for precision, dtype in (("double", np.float64), ("float", np.float32)):
        host = HostController(build_host_library(tmp_path / "rfpt_config.h", precision,
                                                 tmp_path / "build", extra_sources=extra))
        assert host.n_joints == cfg.n_joints and host.max_joints == cfg.n_joints
        assert host.check() == 0
        want = p.astype(dtype).astype(float)  # exact literals: rounded as numpy does
        assert np.array_equal(host.params().view(np.uint64), want.view(np.uint64))
    if golden:  # the exported vectors replay bit for bit on the header's block
        host = HostController(build_host_library(tmp_path / "rfpt_config.h", "double",
                                                 tmp_path / "build"))
        ((n, p_file, rows),) = list(_runs(np.fromfile(tmp_path / "vectors.bin", "<f8")))
        assert np.array_equal(p_file, host.params()) and rows.shape == (400, 11)
        s = host.new_state()
        for r in rows:
            u, f, _ = host.step_n(s, *(r[a * n:(a + 1) * n] for a in range(4)))
            assert f == int(r[5 * n])
            assert np.array_equal(u.view(np.uint64), r[4 * n:5 * n].view(np.uint64))


@pytest.mark.parametrize("args, message", [
    (["arm2_benchmark", "--pwm-max", "255"], "--pwm-max must be left out"),
    (["arm2_benchmark", "--entry-points"], "--entry-points must be left out"),
    (["MEASURED", "--golden"], "controller.derivatives must be 'backward_difference'"),
    (["SLOTINE", "--golden"], "controller.kind must be 'rfpt' or 'ctc'"),
])
def test_export_c_robot_bad_input_exit_2(tmp_path, capsys, args, message):
    from rfpt.cli import main
    from rfpt.experiments import SCENARIO_DIR

    if args[0] == "MEASURED":  # the robot golden rows carry sampled positions only
        text = (SCENARIO_DIR / "arm6_mujoco_pinocchio.toml").read_text()
        bad = tmp_path / "measured.toml"
        bad.write_text(text.replace("order = 3\n", 'order = 3\nderivatives = "measured"\n'))
        assert 'derivatives = "measured"' in bad.read_text()
        args = [str(bad), *args[1:]]
    if args[0] == "SLOTINE":
        text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
        head, rest = text.split("[controller]")
        bad = tmp_path / "slotine.toml"
        bad.write_text(head + '[controller]\nkind = "slotine_li"\nlambda = 16.0\ndt = 0.001\n\n'
                       + rest[rest.index("[trajectory]"):])
        args = [str(bad), *args[1:]]
    assert main(["export", "c", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"rfpt: error: {message}"), err
