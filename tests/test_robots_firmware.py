"""The n-joint C controller (firmware/src/rfpt_mimo.c) against Python: layout, host replay
(gcc + ctypes, bit for bit), the model by function pointer, and the emulated Cortex-M7."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

import numpy as np
import pytest

from rfpt.export._host import HOST_CFLAGS
from rfpt.robots import Arm2Model, JointController, JointRFPTConfig
from rfpt.robots._controller import PJ, SJ, P, S, n_params, n_state
from rfpt.robots._golden import MAGIC, golden_configs, golden_vectors, save_golden_vectors
from rfpt.robots._loop import Arm2Plant, CosineTrajectory

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
FW = __import__("pathlib").Path(__file__).resolve().parents[1] / "firmware"
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))


def test_header_layout_matches_python():
    text = (FW / "include" / "rfpt_mimo.h").read_text()
    defines = {m[0]: int(m[1]) for m in re.findall(r"#define (RFPT_MIMO_\w+) (\d+)\n", text)}
    for layout, prefix in ((P, "RFPT_MIMO_P_"), (PJ, "RFPT_MIMO_PJ_"), (S, "RFPT_MIMO_S_"),
                           (SJ, "RFPT_MIMO_J_")):
        for name, value in layout.constants(prefix).items():
            assert defines[name] == value, name
        assert defines[f"{prefix}SIZE"] == layout.size


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    out = tmp_path_factory.mktemp("mimo") / "librfpt_mimo.so"
    subprocess.run(["gcc", *HOST_CFLAGS, f"-I{FW / 'include'}", str(FW / "src" / "rfpt_mimo.c"),
                    "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.rfpt_mimo_step.argtypes = [dp, dp, dp, dp, dp, dp, dp, ctypes.c_void_p,
                                   ctypes.c_void_p]
    lib.rfpt_mimo_step.restype = ctypes.c_int
    lib.rfpt_mimo_params_size.restype = ctypes.c_size_t
    lib.rfpt_mimo_state_size.restype = ctypes.c_size_t
    lib.rfpt_mimo_params_check.argtypes = [dp]
    lib.rfpt_mimo_params_check.restype = ctypes.c_int
    return lib


def test_params_check_takes_every_python_block_and_names_a_bad_entry(lib):
    """rfpt_mimo_params_check: the rules of JointRFPTConfig on the packed block.  Every config
    of the golden runs passes; one bad entry (a zero highest or a negative gain, an order above
    the maximum, a joint count, B_c, a NaN compartment coefficient, a guard bound) is refused
    with 1 + its index."""
    runs = list(_runs(golden_vectors()))
    for _, p, _ in runs:
        assert lib.rfpt_mimo_params_check(p) == 0
    n, p0, _ = runs[0]
    order = int(p0[P.offset("order")])
    gain = P.size + PJ.offset("gains")
    cases = {gain + order - 1: 0.0, gain + 1: -3.0, P.offset("order"): 6.0,
             P.offset("n_joints"): 0.0, P.offset("b_c"): 0.5,
             P.offset("filter_acc") + 5: float("nan"), P.offset("guards"): 0.0,
             P.size + (n - 1) * PJ.size + PJ.offset("gains"): float("inf")}
    for index, value in cases.items():
        p = p0.copy()
        p[index] = value
        assert lib.rfpt_mimo_params_check(p) == index + 1, (index, value)


def _runs(v):
    i = 0
    while v[i] == MAGIC:
        n, nc, npar = int(v[i + 2]), int(v[i + 3]), int(v[i + 4])
        p = v[i + 8:i + 8 + npar].copy()
        rows = v[i + 8 + npar:i + 8 + npar + nc * (5 * n + 1)].reshape(nc, 5 * n + 1)
        yield n, p, rows
        i += 8 + npar + nc * (5 * n + 1)


def test_host_replay_bit_for_bit(lib):
    runs = list(_runs(golden_vectors()))
    assert len(runs) == len(golden_configs()) == 13
    seen = set()
    for n, p, rows in runs:
        assert lib.rfpt_mimo_params_size(n) == n_params(n) == p.size
        assert lib.rfpt_mimo_state_size(n) == n_state(n)
        s = np.zeros(n_state(n))
        tau = np.zeros(n)
        faults = set()
        for r in rows:
            f = lib.rfpt_mimo_step(p, s, r[:n].copy(), r[n:2 * n].copy(), r[2 * n:3 * n].copy(),
                                   r[3 * n:4 * n].copy(), tau, None, None)
            assert f == int(r[5 * n])
            assert np.array_equal(tau.view(np.uint64), r[4 * n:5 * n].view(np.uint64))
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


MODEL_FN = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.POINTER(ctypes.c_double),
                            ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
                            ctypes.POINTER(ctypes.c_double), ctypes.c_void_p)


def test_model_by_function_pointer(lib):
    model = Arm2Model()  # any model: here the exact arm, evaluated by Python

    @MODEL_FN
    def fn(n, q, dq, ddq, tau, ctx):
        t = model.inverse_dynamics(np.ctypeslib.as_array(q, (n,)),
                                   np.ctypeslib.as_array(dq, (n,)),
                                   np.ctypeslib.as_array(ddq, (n,)))
        for j in range(n):
            tau[j] = t[j]

    cfg = JointRFPTConfig(model="external")
    ctrl = JointController(cfg, model)
    p = cfg.pack()
    s = np.zeros(n_state(2))
    tau_c = np.zeros(2)
    plant = Arm2Plant()
    plant.reset()
    qn, dqn, ddqn = CosineTrajectory().sample(np.arange(300) * 1e-3)
    fp = ctypes.cast(fn, ctypes.c_void_p)
    for k in range(300):
        y = plant.q
        tau_py = ctrl.step(y, qn[k], dqn[k], ddqn[k])
        lib.rfpt_mimo_step(p, s, y.copy(), qn[k].copy(), dqn[k].copy(), ddqn[k].copy(), tau_c,
                           fp, None)
        assert np.array_equal(tau_c, tau_py)
        plant.step(tau_py)
    assert np.max(np.abs(plant.q)) > 0.05


def _qemu_replay(tmp_path, defines: list[str]) -> subprocess.CompletedProcess:
    """Build firmware/target/main_mimo.c with rfpt_mimo.c and the golden vectors for QEMU's
    mps2-an500 (Cortex-M7, double-precision FPU) and run it."""
    vectors = save_golden_vectors(tmp_path / "vectors.bin")
    arch = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
    cflags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffunction-sections",
              "-fdata-sections", "-ffp-contract=off", *defines]
    objs = []
    for src in (FW / "src" / "rfpt_mimo.c", FW / "target" / "main_mimo.c",
                FW / "target" / "startup.c", FW / "target" / "semihost.c"):
        obj = tmp_path / (src.stem + ".o")
        extra = ["-Wdouble-promotion"] if src.name == "rfpt_mimo.c" else []
        subprocess.run(["arm-none-eabi-gcc", *arch, *cflags, *extra, f"-I{FW / 'include'}",
                        f"-I{FW / 'target'}", "-c", str(src), "-o", str(obj)], check=True)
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
def test_qemu_cortex_m7_replay(tmp_path):
    r = _qemu_replay(tmp_path, [])  # no tolerance: exit 0 = every cycle bit-equal
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    lines = [ln for ln in out.splitlines() if ln.startswith("mimo: run")]
    assert len(lines) == 13
    # every run bit-equal, the closed-form arm model's included: its sin/cos are the project's
    # own (rfpt.robots._trig, rfpt_mimo_sincos), not newlib's or glibc's
    assert all("400/400 cycles bit-equal" in ln for ln in lines), lines
    equal, total = map(int, re.search(r"mimo: (\d+) of (\d+) vectors", out).groups())
    assert total == equal == 5200


@pytest.mark.skipif(not HAVE_ARM, reason="arm-none-eabi-gcc or qemu-system-arm absent")
def test_qemu_cortex_m7_float_replay(tmp_path):
    # exit 0: every fault code equal and every torque within the stated tolerance
    r = _qemu_replay(tmp_path, ["-DRFPT_USE_FLOAT", f"-DRFPT_MIMO_TOLERANCE={FLOAT_TOLERANCE}"])
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    m = re.search(r"mimo: (\d+) of (\d+) vectors bit-equal, max relative error (\S+) "
                  r"\(13 runs, float", out)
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
        obj = tmp_path / f"rfpt_mimo_{std}.o"
        subprocess.run(["arm-none-eabi-gcc", *arch, f"-std={std}", "-O2", f"-I{FW / 'include'}",
                        "-c", str(FW / "src" / "rfpt_mimo.c"), "-o", str(obj)], check=True)
        dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], check=True,
                             capture_output=True, text=True).stdout
        counts[std] = len(re.findall(r"\bvf(?:n)?m[as]\.f64\b", dis))
    assert counts["c99"] == 0
    assert counts["gnu99"] > 0  # the check can see fused operations


FLOAT_TOLERANCE = 2e-3
"""The float build's stated tolerance (docs/robots.md): open-loop replay error of the torques
relative to the run's full scale."""


def _build(tmp_path, precision: str):
    out = tmp_path / f"librfpt_mimo_{precision}.so"
    flags = ["-DRFPT_USE_FLOAT"] if precision == "float" else []
    subprocess.run(["gcc", *HOST_CFLAGS, *flags, f"-I{FW / 'include'}",
                    str(FW / "src" / "rfpt_mimo.c"), "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    dtype = np.float32 if precision == "float" else np.float64
    dp = np.ctypeslib.ndpointer(dtype=dtype, flags="C_CONTIGUOUS")
    lib.rfpt_mimo_step.argtypes = [dp, dp, dp, dp, dp, dp, dp, ctypes.c_void_p,
                                   ctypes.c_void_p]
    lib.rfpt_mimo_step.restype = ctypes.c_int
    lib.dtype = dtype
    return lib


@pytest.fixture(scope="module")
def float_lib(tmp_path_factory):
    return _build(tmp_path_factory.mktemp("mimo_float"), "float")


def test_float_build_replay_within_stated_tolerance(float_lib):
    f32 = np.float32
    for n, p, rows in _runs(golden_vectors()):
        pf = p.astype(f32)
        s = np.zeros(n_state(n), f32)
        tau = np.zeros(n, f32)
        err = 0.0
        for r in rows:
            f = float_lib.rfpt_mimo_step(pf, s, *(r[a * n:(a + 1) * n].astype(f32)
                                                  for a in range(4)), tau, None, None)
            assert f == int(r[5 * n])  # every fault code as in double
            err = max(err, float(np.max(np.abs(tau - r[4 * n:5 * n]))))
        full_scale = np.max(np.abs(rows[:, 4 * n:5 * n]))
        assert 1e-9 < err / full_scale <= FLOAT_TOLERANCE  # float rounding shows, bounded


def _closed_loop(lib, cfg, duration: float, sigma: float, seed: int = 1) -> np.ndarray:
    """Steady-state (second half) max tracking error per joint [rad] of the C controller on the
    closed-form arm (Python plant, double)."""
    n_cycles = int(round(duration / cfg.dt))
    plant = Arm2Plant()
    plant.reset()
    rng = np.random.default_rng(seed)
    qn, dqn, ddqn = (a.astype(lib.dtype) for a in
                     CosineTrajectory().sample(np.arange(n_cycles) * cfg.dt))
    p = cfg.pack().astype(lib.dtype)
    s = np.zeros(n_state(2), lib.dtype)
    tau = np.zeros(2, lib.dtype)
    err = np.zeros((n_cycles, 2))
    for k in range(n_cycles):
        err[k] = np.abs(qn[k] - plant.q)
        y = (plant.q + sigma * rng.standard_normal(2)).astype(lib.dtype)
        lib.rfpt_mimo_step(p, s, y, qn[k], dqn[k], ddqn[k], tau, None, None)
        plant.step(tau.astype(float))
    return err[n_cycles // 2:].max(axis=0)


@pytest.mark.parametrize("variant", ["exact_delay", "double_compartment",
                                     "double_compartment_aligned"])
def test_float_build_tracks_like_double_in_closed_loop(float_lib, lib, variant):
    """The replay's error is open-loop accumulation; in the loop the float controller tracks
    the benchmark arm as the double one does (steady-state error within 5 %)."""
    lib.dtype = np.float64
    for deformation, sigma in (("projection", 0.0), ("componentwise", 0.0),
                               ("projection", 1e-4)):
        cfg = JointRFPTConfig(variant=variant, deformation=deformation)
        e_f = _closed_loop(float_lib, cfg, 4.0, sigma)
        e_d = _closed_loop(lib, cfg, 4.0, sigma)
        assert np.all(np.abs(e_f - e_d) <= 0.05 * e_d), (deformation, sigma, e_f, e_d)


EXPORT_MAIN = r"""
#include "rfpt_mimo_config.h"
const RFPT_MIMO_REAL config_params[RFPT_MIMO_CONFIG_PARAMS_SIZE] = RFPT_MIMO_CONFIG_PARAMS;
const int config_n_joints = RFPT_MIMO_CONFIG_N_JOINTS;
const int config_state_size = RFPT_MIMO_CONFIG_STATE_SIZE;
const int config_model_kind = RFPT_MIMO_CONFIG_MODEL_KIND;
const RFPT_MIMO_REAL config_dt = RFPT_MIMO_CONFIG_DT;
"""


@pytest.mark.parametrize("name", ["arm2_benchmark", "arm6_mujoco_pinocchio"])
def test_export_c_robot_header_compiles_to_the_packed_parameters(tmp_path, name):
    from rfpt.cli import main
    from rfpt.export._robot import robot_controller
    from rfpt.robots._scenario import load_robot_scenario

    golden = ["--golden"] if name == "arm2_benchmark" else []
    assert main(["export", "c", name, "--out", str(tmp_path), *golden]) == 0
    cfg = robot_controller(load_robot_scenario(name))
    p = cfg.pack()
    (tmp_path / "config.c").write_text(EXPORT_MAIN)
    for precision, dtype in (("double", np.float64), ("float", np.float32)):
        so = tmp_path / f"lib_{precision}.so"
        flags = ["-DRFPT_USE_FLOAT"] if precision == "float" else []
        subprocess.run(["gcc", *HOST_CFLAGS, *flags, f"-I{FW / 'include'}", f"-I{tmp_path}",
                        str(FW / "src" / "rfpt_mimo.c"), str(tmp_path / "config.c"), "-o",
                        str(so), "-lm"], check=True)
        lib = ctypes.CDLL(str(so))
        ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        got = np.ctypeslib.as_array((ctype * p.size).in_dll(lib, "config_params"))
        want = p.astype(dtype)  # exact literals: the compiler rounds them as numpy does
        assert np.array_equal(got.view(f"u{got.itemsize}"), want.view(f"u{want.itemsize}"))
        assert ctypes.c_int.in_dll(lib, "config_n_joints").value == cfg.n_joints
        assert ctypes.c_int.in_dll(lib, "config_state_size").value == n_state(cfg.n_joints)
        assert ctypes.c_int.in_dll(lib, "config_model_kind").value == (
            1 if cfg.model == "arm2" else 0)
        assert ctype.in_dll(lib, "config_dt").value == dtype(cfg.dt)
    if golden:  # the exported vectors replay bit for bit with the header's parameters
        lib = ctypes.CDLL(str(tmp_path / "lib_double.so"))
        dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        lib.rfpt_mimo_step.argtypes = [dp] * 7 + [ctypes.c_void_p] * 2
        params = np.ctypeslib.as_array((ctypes.c_double * p.size).in_dll(lib, "config_params"))
        ((n, p_file, rows),) = list(_runs(np.fromfile(tmp_path / "vectors.bin", "<f8")))
        assert np.array_equal(p_file, params) and rows.shape == (400, 11)
        s = np.zeros(n_state(n))
        tau = np.zeros(n)
        for r in rows:
            f = lib.rfpt_mimo_step(params.copy(), s, *(r[a * n:(a + 1) * n].copy()
                                                       for a in range(4)), tau, None, None)
            assert f == int(r[5 * n])
            assert np.array_equal(tau.view(np.uint64), r[4 * n:5 * n].view(np.uint64))


@pytest.mark.parametrize("args, message", [
    (["arm2_benchmark", "--pwm-max", "255"], "--pwm-max must be left out"),
    (["arm6_mujoco_pinocchio", "--golden"], "model must be a 2-joint robot"),
    (["SLOTINE", "--golden"], "controller.kind must be 'rfpt' or 'ctc'"),
])
def test_export_c_robot_bad_input_exit_2(tmp_path, capsys, args, message):
    from rfpt.cli import main
    from rfpt.robots._scenario import SCENARIO_DIR

    if args[0] == "SLOTINE":
        text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
        head, rest = text.split("[controller]")
        bad = tmp_path / "slotine.toml"
        bad.write_text(head + '[controller]\nkind = "slotine_li"\nlambda = 16.0\n\n'
                       + rest[rest.index("[trajectory]"):])
        args = [str(bad), *args[1:]]
    assert main(["export", "c", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"rfpt: error: {message}"), err
