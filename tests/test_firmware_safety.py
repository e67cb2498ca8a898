"""The checked C API: rfpt_params_check, rfpt_init, rfpt_set_params; the C library fuzzed under
AddressSanitizer and UndefinedBehaviorSanitizer; small C tests named by behaviour; the Python
layouts against the structs and enums of rfpt.h.

The C programs are firmware/host/fuzz.c and firmware/host/behaviour.c, compiled here with the
host gcc and ``-fsanitize=address,undefined -fno-sanitize-recover=all``: any out-of-bounds
access or undefined behaviour aborts the run with a sanitizer report.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from rfpt.controllers import _common, _guards, _rfpt
from rfpt.export import firmware_dir

FW = firmware_dir()
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer"]
FUZZ_BLOCKS = 100_000
"""Random parameter blocks per CI run (each with a 20-cycle measurement sequence)."""
BEHAVIOURS = [
    "NanBeforeFirstSample", "SixNansInARow", "OrderOutOfRangeRejected", "BcNotUnitRejected",
    "NonFinitePositiveParametersRejected", "UnknownVariantAndModelRejected",
    "GuardBoundsChecked", "StepWithAnotherBlockRefused",
    "SetParamsRejectsBadBlockAndKeepsState", "SetParamsSwitchesBlockAndDropsUnusedIntegrals",
    "ImplausibleJumpBridged", "WrongBcSignFallsBackBeforeSaturating",
    "SaturationFallsBackAndRearms", "ZeroOrNegativeGainRejected", "ExtremeTauCoefficientsRefused",
    "PwmBadArgumentsGiveZero",
]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")


def _build(tmp: Path, source: str, name: str, *defines: str) -> Path:
    exe = tmp / name
    cmd = ["gcc", "-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", *SANITIZE,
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
    """100,000 random parameter blocks (half of them with one invalid field, whose status must
    name that field) and measurement sequences with NaN, inf, 1e300 and jumps."""
    proc = subprocess.run([str(sanitized["fuzz"]), "13", str(FUZZ_BLOCKS), "20"],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr
    m = re.search(r"fuzz: (\d+) blocks \((\d+) accepted, (\d+) rejected\), (\d+) cycles",
                  proc.stdout)
    assert m, proc.stdout
    blocks, accepted, rejected, cycles = map(int, m.groups())
    assert blocks == FUZZ_BLOCKS and cycles == 20 * FUZZ_BLOCKS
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
    text = (FW / "include" / "rfpt.h").read_text()
    assert _struct_fields(text, "rfpt_params_t") == [*_rfpt.FIRMWARE_FIELDS, "model_fn"]
    assert _struct_fields(text, "rfpt_guards_t") == _guards.GUARD_FIELDS.fields
    assert _struct_fields(text, "rfpt_diag_t") == list(_common.DIAGNOSTIC_NAMES)
    assert _struct_fields(text, "rfpt_core_t") == _rfpt.FIRMWARE_STATE_FIELDS
    # array widths too
    for field, width in (("model", _rfpt.PARAMS.width("model")),
                         ("gains", _rfpt.PARAMS.width("gains"))):
        macro = {"model": "RFPT_MAX_MODEL_PARAMS", "gains": "RFPT_MAX_ORDER"}[field]
        assert re.search(rf"{field}\[{macro}\]", text)
        assert int(re.search(rf"#define {macro} (\d+)", text).group(1)) == width


def test_c_fault_enum_covers_every_python_code():
    text = (FW / "include" / "rfpt.h").read_text()
    c_codes = {m.group(1): int(m.group(2))
               for m in re.finditer(r"RFPT_FAULT_([A-Z_]+) = (\d+)", text)}
    py_codes = {name[len("FAULT_"):]: value for name, value in vars(_common).items()
                if name.startswith("FAULT_") and isinstance(value, int)}
    assert c_codes == py_codes
    assert set(py_codes.values()) == set(_common.FAULT_REASONS)
