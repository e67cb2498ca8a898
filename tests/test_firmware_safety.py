"""The checked C API: rfpt_params_check, rfpt_init, rfpt_set_params; the C library fuzzed under
AddressSanitizer and UndefinedBehaviorSanitizer with n-joint blocks; small C tests named by
behaviour; the Python layouts against the structs, enums and layout macros of rfpt.h.

The C programs are firmware/host/fuzz.c and firmware/host/behaviour.c, compiled here with the
host gcc, ``-fsanitize=address,undefined -fno-sanitize-recover=all`` and the limits
``LIMITS`` (4 joints, delay lines of 16 samples): any out-of-bounds access or undefined
behaviour aborts the run with a sanitizer report.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from rfpt.controllers import _common, _guards, _rfpt_config
from rfpt.export import firmware_dir
from rfpt.export._header import COMPARTMENT_FIELDS, LOWPASS_FIELDS, layout_macros

FW = firmware_dir()
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer"]
FUZZ_BLOCKS = 100_000
"""Random parameter blocks per CI run (each with a 20-cycle measurement sequence)."""
MAX_JOINTS = 4
LIMITS = [f"-DRFPT_MAX_JOINTS={MAX_JOINTS}", "-DRFPT_MAX_DELAY_SAMPLES=16"]
"""The limits of the sanitized builds: n-joint blocks up to 4 joints, lowpass_delay lines."""
BEHAVIOURS = [
    "NanBeforeFirstSample", "SixNansInARow", "OrderOutOfRangeRejected", "BcNotUnitRejected",
    "NonFinitePositiveParametersRejected", "UnknownVariantAndModelRejected",
    "GuardBoundsChecked", "StepWithAnotherBlockRefused",
    "SetParamsRejectsBadBlockAndKeepsState", "SetParamsSwitchesBlockAndDropsUnusedIntegrals",
    "ImplausibleJumpBridged", "UnusableSpacingBridged", "WrongBcSignFallsBackBeforeSaturating",
    "SaturationFallsBackAndRearms", "ZeroOrNegativeGainRejected", "ExtremeTauCoefficientsRefused",
    "PwmBadArgumentsGiveZero",
    # n joints
    "NJointOrderAndJointCountRefused", "NJointBadJointBlockNamed", "ModelKindsChecked",
    "OneAxisCallsRefuseAnNJointBlock", "SetParamsKeepsTheJointCount",
    "NanOnOneJointBridgesThatJoint", "PackUnpackRoundTrip", "AntiWindupOnlyWhenSwitchedOn",
]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")


def _build(tmp: Path, source: str, name: str, *defines: str) -> Path:
    exe = tmp / name
    cmd = ["gcc", "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", *SANITIZE, *LIMITS,
           *defines, f"-I{FW / 'include'}", f"-I{FW / 'host'}", str(FW / "src" / "rfpt.c"),
           str(FW / "host" / source), "-lm", "-o", str(exe)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 and "sanitize" in proc.stderr:
        pytest.skip(f"gcc cannot build with the sanitizers: {proc.stderr.strip()[:200]}")
    assert proc.returncode == 0, proc.stderr
    return exe


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "abort_on_error=0:halt_on_error=1:detect_leaks=1"
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    return env


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("sanitized")
    return {"fuzz": _build(tmp, "fuzz.c", "fuzz"),
            "unchecked": _build(tmp, "fuzz.c", "fuzz_unchecked", "-DRFPT_FUZZ_UNCHECKED"),
            "behaviour": _build(tmp, "behaviour.c", "behaviour")}


def test_c_sanitizer_fuzz_finds_nothing(sanitized):
    """100,000 random parameter blocks of 1..4 joints (half of them with one invalid field,
    whose status must name that field: order 6 or 40, 0 or 5 joints among them) and measurement
    sequences with NaN, inf, 1e300 and jumps."""
    proc = subprocess.run([str(sanitized["fuzz"]), "13", str(FUZZ_BLOCKS), "20"],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr
    m = re.search(r"fuzz: (\d+) blocks \((\d+) accepted, (\d+) rejected\), (\d+) cycles, "
                  r"(\d+) joints max", proc.stdout)
    assert m, proc.stdout
    blocks, accepted, rejected, cycles, joints = map(int, m.groups())
    assert blocks == FUZZ_BLOCKS and cycles == 20 * FUZZ_BLOCKS and joints == MAX_JOINTS
    assert accepted > 0.4 * blocks and rejected > 0.4 * blocks


def test_c_sanitizer_reports_an_unchecked_order(sanitized):
    """The fuzzer finds the bug the check prevents: armed without rfpt_params_check, an order
    above RFPT_MAX_ORDER indexes past gains[] and integrals[]."""
    proc = subprocess.run([str(sanitized["unchecked"]), "13", "20000", "20"],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.returncode != 0
    assert "runtime error" in proc.stderr or "AddressSanitizer" in proc.stderr
    assert "rfpt.c" in proc.stderr


def test_behaviour_list_is_complete(sanitized):
    proc = subprocess.run([str(sanitized["behaviour"]), "--list"], capture_output=True,
                          text=True, env=_env())
    assert proc.stdout.split() == BEHAVIOURS


@pytest.mark.parametrize("name", BEHAVIOURS)
def test_c_sanitizer_behaviour(sanitized, name):
    proc = subprocess.run([str(sanitized["behaviour"]), name], capture_output=True, text=True,
                          env=_env(), timeout=60)
    assert proc.returncode == 0, proc.stderr


def _struct_fields(text: str, name: str) -> list[str]:
    """Member names of ``typedef struct { ... } name;`` in declaration order."""
    m = re.search(r"typedef struct \{([^{}]*)\}\s*" + name + ";", text)
    assert m, name
    body = re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S)
    out = []
    for decl in body.split(";"):
        decl = decl.strip()
        if not decl:
            continue
        words = re.sub(r"\[[^\]]*\]", "", decl)
        names = [w.strip() for w in words.split(",")]
        first = names[0].split()[-1].lstrip("*")
        out += [first] + [n.lstrip("*") for n in names[1:]]
    return out


def test_python_layouts_match_rfpt_h():
    """Every struct of rfpt.h follows its Python layout field by field (one definition: the
    Layouts of rfpt.controllers._rfpt_config and _guards), and the header's layout macros are
    the rendering of those layouts."""
    c = _rfpt_config
    text = (FW / "include" / "rfpt.h").read_text()
    assert _struct_fields(text, "rfpt_params_t") == [
        "struct_size", *c.PARAMS.fields, "joint", "vector_model", "model_fn", "model_ctx"]
    assert _struct_fields(text, "rfpt_joint_params_t") == c.JOINT_PARAMS.fields
    assert _struct_fields(text, "rfpt_guards_t") == _guards.GLOBAL_GUARDS.fields
    assert _struct_fields(text, "rfpt_joint_guards_t") == _guards.JOINT_GUARDS.fields
    assert _struct_fields(text, "rfpt_compartment_t") == list(COMPARTMENT_FIELDS)
    assert _struct_fields(text, "rfpt_lowpass_t") == list(LOWPASS_FIELDS)
    assert _struct_fields(text, "rfpt_diag_t") == list(_common.DIAGNOSTIC_NAMES)
    assert _struct_fields(text, "rfpt_joint_state_t") == [
        "diag", *c.JOINT_STATE.fields[_common.N_DIAG:]]
    assert _struct_fields(text, "rfpt_global_state_t") == c.STATE.fields
    assert _struct_fields(text, "rfpt_delays_t") == c.DELAYS.fields
    assert _struct_fields(text, "rfpt_core_t") == ["joint", "global", "delays"]
    assert _struct_fields(text, "rfpt_state_t") == ["core", "scratch", "backup", "armed"]
    # array widths too
    macros = {m[0]: int(m[1]) for m in re.findall(r"#define (RFPT_\w+) (\d+)", text)}
    for field, macro, width in (
            ("model", "RFPT_MAX_MODEL_PARAMS", c.JOINT_PARAMS.width("model")),
            ("gains", "RFPT_MAX_ORDER", c.JOINT_PARAMS.width("gains")),
            ("hist", "RFPT_HISTORY", c.JOINT_STATE.width("hist"))):
        assert re.search(rf"{field}\[{macro}\]", text)
        assert macros[macro] == width
    assert re.search(r"integrals\[RFPT_MAX_ORDER - 2\]", text)
    assert c.JOINT_STATE.width("integrals") == macros["RFPT_MAX_ORDER"] - 2
    assert re.search(r"hist_dt\[RFPT_HISTORY - 1\]", text)
    assert c.STATE.width("hist_dt") == macros["RFPT_HISTORY"] - 1
    assert macros["RFPT_MAX_SUBSTITUTED"] == _common.MAX_SUBSTITUTED
    assert macros["RFPT_SPACING_RATIO"] == _common.SPACING_RATIO
    assert macros["RFPT_MODEL_INVERSION_ITERATIONS"] == c.MODEL_INVERSION_ITERATIONS
    tol = re.search(r"#else\n#define RFPT_MODEL_INVERSION_TOLERANCE (\S+)\n#endif", text)
    assert tol and float(tol.group(1)) == c.MODEL_INVERSION_TOLERANCE  # the double build's
    # the delay lines hold MAX_DELAY_SAMPLES + 1 entries in Python (the position last)
    assert c.DELAYS.width("delay_q") == c.MAX_DELAY_SAMPLES + 1
    assert "delay_q[RFPT_MAX_DELAY_SAMPLES + 1]" in text
    # the scratch of a model call: (N_SCRATCH + 4) n + n^2 (rfpt_config.scratch_size)
    assert "(8 * RFPT_MAX_JOINTS + RFPT_MAX_JOINTS * RFPT_MAX_JOINTS)" in text
    assert all(c.scratch_size(n) == 8 * n + n * n for n in (1, 2, 7))
    # the layout macros: exactly the rendering of the Python layouts
    assert layout_macros() in text


def test_c_enums_match_python_codes():
    """Variants, deformations, sigmoids, derivative sources and model kinds: the Python
    codes."""
    c = _rfpt_config
    text = (FW / "include" / "rfpt.h").read_text()

    def enum(prefix: str) -> dict[str, int]:
        return {m[0].lower(): int(m[1]) for m in re.findall(rf"RFPT_{prefix}_([A-Z_0-9]+) = (\d+)",
                                                             text)}

    assert enum("VARIANT") == c.VARIANTS
    assert enum("DEFORMATION") == c.DEFORMATIONS
    assert enum("SIGMOID") == c.SIGMOIDS
    assert enum("DERIVATIVES") == {"backward": 0, "measured": 1}
    assert {k: v for k, v in enum("MODEL").items()} == c.MODEL_KINDS
    assert enum("JOINT_MODEL") == c.JOINT_MODELS


def test_c_fault_enum_covers_every_python_code():
    text = (FW / "include" / "rfpt.h").read_text()
    c_codes = {m.group(1): int(m.group(2))
               for m in re.finditer(r"RFPT_FAULT_([A-Z_]+) = (\d+)", text)}
    py_codes = {name[len("FAULT_"):]: value for name, value in vars(_common).items()
                if name.startswith("FAULT_") and isinstance(value, int)}
    assert c_codes == py_codes
    assert set(py_codes.values()) == set(_common.FAULT_REASONS)
