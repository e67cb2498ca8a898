"""The C controller in firmware/ against the Python reference: host replay (gcc + ctypes) and
the emulated Cortex-M7 (arm-none-eabi-gcc + QEMU mps2-an500).

Golden vectors come from the shipped van der Pol scenario and the motor scenario of the
firmware set (:func:`rfpt.export.firmware_scenarios`); each replay runs every cycle of the
scenario's run (20 s: 20000 cycles) from a fresh controller state.  The entry-point vectors
(``entry_points_vdp``) name each cycle's call (rfpt_step, rfpt_step_timed, rfpt_start_from,
rfpt_applied): tests/test_firmware_entry_points.py.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rfpt.blocks import discretize_compartments
from rfpt.cli import main as cli_main
from rfpt.controllers import (
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_TRACKING_ERROR,
    CTCConfig,
    RFPTConfig,
)
from rfpt.controllers._rfpt_config import P_JOINTS, P_K_C, PJ_FILTER_ACC
from rfpt.export import (
    CALL_NAMES,
    HEADER_NAME,
    PWM_TOLERANCE_FLOAT,
    TOLERANCE_DOUBLE,
    TOLERANCE_FLOAT,
    DriveSettings,
    HostController,
    build_host_library,
    c_literal,
    closed_loop_errors,
    export_c_header,
    export_golden_set,
    firmware_dir,
    load_golden,
    packed_parameters,
    record_golden,
    relative_errors,
    render_c_header,
)
from rfpt.plants import pwm_signed
from rfpt.sim import Sensor, Trajectory, simulate, van_der_pol_plant

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

QEMU_SCRIPT = firmware_dir() / "run-qemu-tests.sh"
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))
NEEDS_ARM = pytest.mark.skipif(not HAVE_ARM, reason="arm-none-eabi-gcc or qemu-system-arm "
                               "absent (apt-get install gcc-arm-none-eabi "
                               "libnewlib-arm-none-eabi qemu-system-arm)")


@pytest.fixture(scope="session")
def golden_dir(tmp_path_factory) -> Path:
    """Headers and golden vectors of the firmware scenario set."""
    out = tmp_path_factory.mktemp("golden")
    folders = export_golden_set(out)
    assert len(folders) == 6
    return out


@pytest.fixture(scope="session")
def build_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("build")


def _scenario_dirs(golden_dir: Path) -> list[Path]:
    return sorted(p for p in golden_dir.iterdir() if p.is_dir())


def _lib(header: Path, precision: str, build_dir: Path) -> HostController:
    return HostController(build_host_library(header, precision, build_dir))


@pytest.fixture(scope="session", params=["vdp", "motor", "faults_vdp_guarded",
                                        "faults_vdp_bc_sign_error", "entry_points_vdp",
                                        "entry_points_motor"])
def case(request, golden_dir):
    """(folder, golden vectors) of one scenario."""
    dirs = _scenario_dirs(golden_dir)
    prefix = {"vdp": "vdp_", "motor": "motor"}.get(request.param, request.param)
    folder = next(d for d in dirs if d.name.startswith(prefix))
    return folder, load_golden(folder / "golden.npz")


P_FILTER_ACC = P_JOINTS + PJ_FILTER_ACC
"""Joint 0's first acceleration-compartment coefficient in the packed parameters."""


def test_golden_set_covers_both_outputs(golden_dir):
    kinds = {}
    for d in _scenario_dirs(golden_dir):
        if d.name.startswith(("faults_", "entry_points_")):
            continue
        g = load_golden(d / "golden.npz")
        assert g.n >= 10000 and np.all(np.isfinite(g.u))  # whole runs, every cycle
        kinds[d.name] = g.drive
    # one force output (van der Pol, eq. 31 model) and one PWM output (eq. 33-34)
    assert sorted(v is None for v in kinds.values()) == [False, True]
    motor = next(load_golden(d / "golden.npz") for d in _scenario_dirs(golden_dir)
                 if kinds.get(d.name) is not None)
    assert np.any(motor.pwm > 0) and np.any(motor.pwm < 0)
    header = (next(d for d in _scenario_dirs(golden_dir) if kinds.get(d.name)) / HEADER_NAME)
    assert "#define RFPT_CONFIG_PWM_MAX 255" in header.read_text()
    assert "RFPT_CONFIG_POSITION_PER_COUNT" in header.read_text()


def test_golden_set_holds_guarded_fault_sequences(golden_dir):
    """Dropout, stuck, spike, NaN and saturation, and the wrong sign of B_c, with the guards on:
    every guard fault code the Python controller raised is in the vectors the C must match."""
    codes = set()
    for name in ("faults_vdp_guarded", "faults_vdp_bc_sign_error"):
        g = load_golden(golden_dir / name / "golden.npz")
        assert np.all(np.isfinite(g.u))
        codes |= set(np.unique(g.fault).tolist())
    assert {FAULT_NONFINITE_MEASUREMENT, FAULT_MEASUREMENT_LOST, FAULT_IMPLAUSIBLE_MEASUREMENT,
            FAULT_DEFORMATION_BOUND, FAULT_DEFORMATION_DIVERGING, FAULT_TRACKING_ERROR,
            FAULT_ADAPTATION_OFF} <= codes
    bc = load_golden(golden_dir / "faults_vdp_bc_sign_error" / "golden.npz")
    first = int(np.argmax(bc.fault == FAULT_DEFORMATION_BOUND))
    assert 0 < first < 20 and np.all(np.abs(bc.u) < 3000.0)  # flagged within the limits


def test_compiled_parameters_are_the_python_ones(case, build_dir):
    folder, g = case
    d = _lib(folder / HEADER_NAME, "double", build_dir)
    assert d.precision == "double"
    np.testing.assert_array_equal(d.params(), g.params)  # bit for bit
    f = _lib(folder / HEADER_NAME, "float", build_dir)
    assert f.precision == "float"
    np.testing.assert_array_equal(f.params(), g.params.astype(np.float32).astype(float))


def test_double_build_replays_python(case, build_dir):
    folder, g = case
    out = _lib(folder / HEADER_NAME, "double", build_dir).replay(g.inputs, g.drive, g.calls)
    err = relative_errors(g.u, out.u, g.full_scale)
    assert err.max() <= TOLERANCE_DOUBLE
    # element-wise too (where the output is not within rounding of zero)
    big = np.abs(g.u) > 1e-6 * g.full_scale
    assert np.max(np.abs(out.u[big] - g.u[big]) / np.abs(g.u[big])) <= TOLERANCE_DOUBLE
    np.testing.assert_allclose(out.ddq_def, g.ddq_def, rtol=1e-9, atol=1e-9 * g.full_scale)
    np.testing.assert_array_equal(out.fault, g.fault)
    np.testing.assert_array_equal(out.u, g.u)  # bit-equal: the same IEEE operations
    if g.drive is not None:
        np.testing.assert_array_equal(out.pwm, g.pwm)


def test_float_build_within_stated_tolerance(case, build_dir):
    folder, g = case
    out = _lib(folder / HEADER_NAME, "float", build_dir).replay(g.inputs, g.drive, g.calls)
    err = relative_errors(g.u, out.u, g.full_scale)
    assert err.max() <= TOLERANCE_FLOAT
    assert err.max() > 1e-7  # it is a float build: rounding shows
    if g.drive is not None:
        assert np.max(np.abs(out.pwm - g.pwm)) <= PWM_TOLERANCE_FLOAT


@pytest.mark.parametrize("which", ["vdp", "motor"])
def test_float_build_tracks_like_python_in_closed_loop(which, build_dir):
    """The replay's float error is open-loop accumulation: in the loop the plant contracts it."""
    from rfpt.experiments import load_scenario
    from rfpt.export import firmware_scenarios

    refs = firmware_scenarios()
    ref = next(r for r in refs if Path(r).name.startswith("vdp") == (which == "vdp"))
    sc = load_scenario(ref)
    header = export_c_header(sc.controller, build_dir / f"cl-{which}" / HEADER_NAME)
    e_py = closed_loop_errors(sc, None)
    e_c = closed_loop_errors(sc, _lib(header, "double", build_dir))
    np.testing.assert_array_equal(e_c, e_py)  # the same closed loop, bit for bit
    e_f = closed_loop_errors(sc, _lib(header, "float", build_dir))
    # within a millimetre-per-metre of the trajectory, or one encoder count
    bound = max(1e-3 * sc.trajectory.amplitude, sc.sensor.quantum)
    assert np.max(np.abs(e_f - e_py)) <= bound
    half = e_py.size // 2
    assert np.max(np.abs(e_f[half:])) == pytest.approx(np.max(np.abs(e_py[half:])), rel=0.02)


def _tampered_header(folder: Path, tmp: Path, index: int, factor: float) -> Path:
    g = load_golden(folder / "golden.npz")
    p = g.params.copy()
    p[index] *= factor
    header = tmp / HEADER_NAME
    header.write_text(render_c_header(p, source="tampered"))
    return header


@pytest.mark.parametrize("index, factor", [(P_FILTER_ACC, 1 + 1e-6), (P_K_C, 1.001)])
def test_replay_fails_when_c_parameters_differ(case, build_dir, tmp_path, index, factor):
    folder, g = case
    header = _tampered_header(folder, tmp_path, index, factor)
    out = _lib(header, "double", build_dir).replay(g.inputs, g.drive, g.calls)
    assert relative_errors(g.u, out.u, g.full_scale).max() > TOLERANCE_DOUBLE


def test_fault_handling_matches_python(build_dir, tmp_path):
    """NaN/inf samples bridged, a lost measurement held, a huge spike rolled back."""
    cfg = RFPTConfig()
    injected = {300: math.nan, 301: math.inf, 302: math.nan}
    injected.update({k: math.nan for k in range(900, 908)})  # > MAX_SUBSTITUTED: lost
    injected[1500] = 1e300  # finite input, non-finite result: the cycle is rolled back
    res = simulate(van_der_pol_plant(), cfg, Trajectory(), 2.0, sensor=Sensor(5e-4), seed=4,
                   injected=injected)
    g = record_golden(cfg, res, name="faults")
    assert set(np.unique(g.fault)) == {0, 1, 2, 3}
    header = export_c_header(cfg, tmp_path / HEADER_NAME)
    out = _lib(header, "double", build_dir).replay(g.inputs)
    np.testing.assert_array_equal(out.fault, g.fault)
    np.testing.assert_array_equal(out.u, g.u)


CONFIGS = {
    "exact_delay": RFPTConfig(variant="exact_delay"),
    "aligned_tau_acc_order5": RFPTConfig(variant="double_compartment_aligned", order=5,
                                         lambda_=10.0, tau_acc=2e-3),
    "measured_order2_euler": RFPTConfig(derivatives="measured", order=2,
                                        discretization="euler"),
    "ctc": CTCConfig(),
    # the "formerly used" treatment: first-order low-passes and exact delay lines (C builds
    # with the delay line length the header names, RFPT_MAX_DELAY_SAMPLES)
    "lowpass_delay": RFPTConfig(variant="lowpass_delay"),
    "lowpass_delay3_tau_acc": RFPTConfig(variant="lowpass_delay", delay_samples=3, tau=2e-3,
                                         tau_acc=1.5e-3, filter_position=False),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_variant_replays_python(name, build_dir, tmp_path):
    cfg = CONFIGS[name]
    res = simulate(van_der_pol_plant(), cfg, Trajectory(kind="smooth_sine"), 2.0,
                   sensor=Sensor(2e-4), seed=2)
    g = record_golden(cfg, res, name=name)
    header = export_c_header(cfg, tmp_path / HEADER_NAME)
    out = _lib(header, "double", build_dir).replay(g.inputs)
    assert relative_errors(g.u, out.u).max() <= TOLERANCE_DOUBLE
    np.testing.assert_array_equal(out.fault, g.fault)
    np.testing.assert_array_equal(out.u, g.u)  # bit-equal: the same IEEE operations


def test_c_compartment_coefficients_match_python(golden_dir, build_dir):
    lib = _lib(_scenario_dirs(golden_dir)[0] / HEADER_NAME, "double", build_dir)
    for tau, dt in [(1e-3, 1e-3), (5e-3, 1e-3), (2e-3, 1e-4), (1e-2, 5e-3)]:
        c = discretize_compartments(tau, dt, 2, "exact")
        ref = [c.phi[0, 0], c.phi[1, 0], c.phi[1, 1], c.gamma[0], c.gamma[1], 1.0 / tau]
        np.testing.assert_allclose(lib.compartment_coefficients(tau, dt), ref, rtol=1e-14)
    with pytest.raises(ValueError, match="tau"):
        lib.compartment_coefficients(0.0, 1e-3)


def test_c_pwm_mapping_is_eq34_of_python(golden_dir, build_dir):
    lib = _lib(_scenario_dirs(golden_dir)[0] / HEADER_NAME, "double", build_dir)
    values = [0.0, -0.0, 0.4, -0.4, 1.0, 127.9, -127.9, 254.999, 255.0, 255.5, -300.0, 1e12,
              math.inf, -math.inf, math.nan]
    for q in values:
        for polarity in (1, -1):
            assert lib.pwm_signed(q, 255, polarity) == int(pwm_signed(q, 255.0, polarity)), q


def test_header_literals_are_exact_and_input_is_checked():
    for x in (0.1, -1.0, 1e-300, 9e-6, 2.0**-1074):
        assert float.fromhex(c_literal(x)) == x
    p = packed_parameters(RFPTConfig())
    with pytest.raises(ValueError, match=f"{p.size} entries"):
        render_c_header(p[:-1])
    bad = p.copy()
    bad[P_K_C] = math.inf
    with pytest.raises(ValueError, match=f"index {P_K_C} \\(k_c\\)"):
        render_c_header(bad)
    with pytest.raises(ValueError, match="prefix"):
        render_c_header(p, prefix="bad-prefix")
    with pytest.raises(ValueError, match="polarity"):
        DriveSettings(255, 0)
    with pytest.raises(ValueError, match="RFPTConfig or CTCConfig"):
        export_c_header(object(), "x.h")


def test_cli_export_c(tmp_path, capsys):
    assert cli_main(["export", "c", "vdp_exact_delay", "--out", str(tmp_path / "h")]) == 0
    text = (tmp_path / "h" / HEADER_NAME).read_text()
    assert re.search(r"\.variant = 0, \\", text) and "RFPT_CONFIG_INIT" in text
    assert cli_main(["export", "c", "no_such_scenario", "--out", str(tmp_path)]) == 2
    assert cli_main(["export", "c", "vdp_exact_delay", "--out", str(tmp_path / "g"),
                     "--golden", "--cycles", "0"]) == 2
    assert "cycles must be an integer >= 1, got 0" in capsys.readouterr().err


def _run_qemu(vectors: Path, build: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(QEMU_SCRIPT), "--vectors", str(vectors), "--build",
                           str(build), "--verbose"], capture_output=True, text=True,
                          timeout=600)


@NEEDS_ARM
def test_cortex_m7_replay_matches(golden_dir, build_dir):
    proc = _run_qemu(golden_dir, build_dir / "target")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    m = re.match(r"(\d+) vectors matched, max relative error (\S+) \(double (\S+), float (\S+);",
                 last)
    assert m, last
    cycles = sum(load_golden(d / "golden.npz").n for d in _scenario_dirs(golden_dir))
    assert int(m[1]) == 2 * cycles  # every cycle of every scenario, in double and in float
    assert float(m[3]) <= TOLERANCE_DOUBLE and float(m[4]) <= TOLERANCE_FLOAT
    # footprint targets: rfpt_step stack <= 512 B (measured on the target); the whole library
    # (every entry point, rfpt.o) <= 12 KB, no data (what a one-axis firmware links:
    # test_one_axis_firmware_links_small)
    stacks = [int(s) for s in re.findall(r"rfpt_step stack (\d+) B", proc.stdout)]
    assert len(stacks) == 2 * len(_scenario_dirs(golden_dir)) and max(stacks) <= 512
    for size in (build_dir / "target").glob("*/*/size-controller.txt"):
        text, data, bss = map(int, size.read_text().splitlines()[1].split()[:3])
        assert text <= 12288 and data == 0 and bss == 0
    # the entry-point vectors: every call the Python run made, made on the target, none bad
    for name, precision in [(n, p) for n in ("entry_points_vdp", "entry_points_motor")
                            for p in ("double", "float")]:
        g = load_golden(golden_dir / name / "golden.npz")
        made = {CALL_NAMES[c]: int(np.sum(g.calls[:, 0] == c)) for c in CALL_NAMES}
        made["rfpt_applied"] = int(np.sum(~np.isnan(g.calls[:, 3])))
        line = next(x for x in proc.stdout.splitlines()
                    if x.startswith(f"{name} {precision}: "))
        found = {k: int(v) for k, v in re.findall(r"(rfpt_\w+) (\d+) \(", line)}
        assert found == made, line
        if precision == "double":  # bit-equal: the target prints 0 only for exactly 0.0
            assert "vectors matched, max relative error 0," in line, line
        assert re.findall(r"\((\d+) bad", line) == ["0"] * len(CALL_NAMES), line
        call_stacks = [int(b) for b in re.findall(r"(\d+) B\)", line)]
        assert len(call_stacks) == len(CALL_NAMES) + 1 and 0 < min(call_stacks) <= \
            max(call_stacks) <= 512


FOOTPRINT_APP = r"""
#include "rfpt_config.h"
#include "rfpt.h"
static const rfpt_params_t params = RFPT_CONFIG_INIT;
static rfpt_state_t ctrl;
volatile RFPT_REAL sink;
int main(void)
{
    RFPT_REAL q[RFPT_CONFIG_N_JOINTS] = {0}, u[RFPT_CONFIG_N_JOINTS];
    int k;
    if (rfpt_init(&ctrl, &params) != RFPT_OK)
        return 1;
    for (k = 0; k < 10; ++k) {
        q[0] = (RFPT_REAL)k;
        (void)rfpt_step_n(&params, &ctrl, q, NULL, NULL, q, q, q, u);
        sink = u[0];
    }
    return 0;
}
"""


def _linked_controller_bytes(tmp: Path, header: Path, precision: str) -> int:
    """Bytes of the controller's code (rfpt.c's functions) a firmware calling rfpt_init and
    the step links (Cortex-M7, -O2, --gc-sections)."""
    fw = firmware_dir()
    arch = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
    flags = ["-std=c99", "-O2", "-ffunction-sections", "-fdata-sections", "-ffp-contract=off",
             *(["-DRFPT_USE_FLOAT"] if precision == "float" else []),
             *__import__("rfpt.export", fromlist=["header_flags"]).header_flags(header),
             f"-I{fw / 'include'}", f"-I{header.parent}"]
    (tmp / "app.c").write_text(FOOTPRINT_APP)
    for src, obj in ((fw / "src" / "rfpt.c", tmp / "rfpt.o"), (tmp / "app.c", tmp / "app.o")):
        subprocess.run(["arm-none-eabi-gcc", *arch, *flags, "-c", str(src), "-o", str(obj)],
                       check=True)
    elf = tmp / "app.elf"
    subprocess.run(["arm-none-eabi-gcc", *arch, "--specs=nano.specs", "--specs=nosys.specs",
                    "-Wl,--gc-sections", str(tmp / "app.o"), str(tmp / "rfpt.o"), "-lm", "-o",
                    str(elf)], check=True)

    def sizes(path: Path) -> dict[str, int]:
        out = subprocess.run(["arm-none-eabi-nm", "-S", str(path)], check=True,
                             capture_output=True, text=True).stdout
        return {a[3]: int(a[1], 16) for a in (ln.split() for ln in out.splitlines())
                if len(a) == 4 and a[2] in "tT"}

    mine, linked = sizes(tmp / "rfpt.o"), sizes(elf)
    return sum(linked[k] for k in mine if k in linked)


@NEEDS_ARM
@pytest.mark.parametrize("precision", ["double", "float"])
def test_one_axis_firmware_links_small(tmp_path, precision):
    """The one core for 1..n joints keeps a one-axis firmware small: rfpt_init and the step of
    a one-axis build link <= 6 KB of controller code (docs/firmware.md; 4.6 KB measured); the
    arm's 2-joint build <= 7 KB."""
    from rfpt.robots import JointRFPTConfig

    one = export_c_header(RFPTConfig(), tmp_path / "one" / HEADER_NAME)
    arm = export_c_header(JointRFPTConfig(), tmp_path / "arm" / HEADER_NAME)
    assert _linked_controller_bytes(tmp_path / "one", one, precision) <= 6144
    assert _linked_controller_bytes(tmp_path / "arm", arm, precision) <= 7168


@NEEDS_ARM
def test_cortex_m7_replay_fails_when_c_parameters_differ(golden_dir, build_dir, tmp_path):
    for prefix in ("vdp", "entry_points"):
        src = next(d for d in _scenario_dirs(golden_dir) if d.name.startswith(prefix))
        bad = tmp_path / "vectors" / src.name
        bad.mkdir(parents=True)
        shutil.copy(src / "vectors.bin", bad / "vectors.bin")
        _tampered_header(src, bad, P_FILTER_ACC, 1 + 1e-6)
    proc = _run_qemu(tmp_path / "vectors", tmp_path / "target")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = [x for x in proc.stdout.splitlines() if " double: " in x]
    assert len(lines) == 2 and all("MISMATCH" in x for x in lines), proc.stdout
    # on the entry-point vectors, both kinds of step mismatch
    entry = next(x for x in lines if x.startswith("entry_points"))
    bad = {k: int(v) for k, v in re.findall(r"(rfpt_step\w*) \d+ \((\d+) bad", entry)}
    assert bad["rfpt_step"] > 0 and bad["rfpt_step_timed"] > 0, entry
