"""Builds of the link: the QEMU mps2-an500 image, the host library (ctypes) and the fuzzer.

Each build goes into a folder named by a hash of its sources, header and flags, so that a
build is reused while nothing changed and never collides with one already loaded.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import Literal

from .. import _validate as check
from ..export import firmware_dir, header_flags
from ..export._target import config_sources

Precision = Literal["double", "float"]

ARM_ARCH = ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb")
"""Cortex-M7 with the double-precision FPU (QEMU ``mps2-an500``)."""
ARM_CFLAGS = ("-std=c99", "-O2", "-g", "-Wall", "-Wextra", "-Werror", "-ffunction-sections",
              "-fdata-sections", "-ffp-contract=off")
HOST_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic",
               "-ffp-contract=off", "-fPIC", "-shared")
FUZZ_CFLAGS = ("-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", "-pedantic",
               "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
               "-fno-omit-frame-pointer")
"""The fuzzer's flags: AddressSanitizer and UndefinedBehaviorSanitizer, any report fatal."""


def need_tool(name: str, package: str) -> str:
    """Path of the program ``name``; a one-line ``FileNotFoundError`` naming the Debian
    package when it is not installed."""
    path = shutil.which(name)
    if path is None:
        raise FileNotFoundError(f"{name} not found on PATH (apt-get install {package})")
    return path


def _key(files: list[Path], flags: list[str]) -> str:
    h = hashlib.sha256()
    for f in files:
        h.update(f.read_bytes())
    h.update(" ".join(flags).encode())
    return h.hexdigest()[:16]


def _run(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed ({' '.join(cmd)}):\n{proc.stderr}")


def _precision_flags(precision: str) -> list[str]:
    check.choice("precision", precision, ("double", "float"))
    return ["-DRFPT_USE_FLOAT"] if precision == "float" else []


def build_target(header: str | Path, precision: Precision, build_dir: str | Path) -> Path:
    """The PIL image for QEMU ``mps2-an500``: ``firmware/pil/main.c``, the link and the
    controller with ``header`` (an ``rfpt_config.h`` of one axis or a robot's n joints, built
    with the limits it names), linked with the start-up code and the linker script of
    ``firmware/target/``; the sources the header names (``RFPT_CONFIG_SOURCES``: the rigid-body
    table's RNEA of a URDF robot) are compiled in.  Returns the ELF file."""
    cc = need_tool("arm-none-eabi-gcc", "gcc-arm-none-eabi libnewlib-arm-none-eabi")
    fw = firmware_dir()
    header = Path(header)
    # the controller's sources: rfpt.c and those the header names (a URDF robot's rigid-body
    # table: src/rfpt_rnea.c, its model)
    sources = [*config_sources(header), fw / "link" / "rfpt_link.c", fw / "pil" / "main.c",
               fw / "target" / "startup.c", fw / "target" / "semihost.c"]
    flags = [*ARM_ARCH, *ARM_CFLAGS, *_precision_flags(precision), *header_flags(header)]
    deps = [*sources, fw / "include" / "rfpt.h", fw / "include" / "rfpt_rnea.h",
            fw / "link" / "rfpt_link.h", fw / "target" / "mps2_an500.ld", header]
    out = Path(build_dir) / f"pil-{precision}-{_key(deps, flags)}"
    elf = out / "pil.elf"
    if elf.is_file():
        return elf
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(header, out / "rfpt_config.h")
    inc = [f"-I{fw / 'include'}", f"-I{fw / 'link'}", f"-I{fw / 'target'}", f"-I{out}"]
    objs = []
    for src in sources:
        obj = out / (src.stem + ".o")
        _run([cc, *flags, *inc, "-c", str(src), "-o", str(obj)], "target build")
        objs.append(str(obj))
    tmp = out / f".pil.{os.getpid()}.elf"
    _run([cc, *ARM_ARCH, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", "-T",
          str(fw / "target" / "mps2_an500.ld"), "-Wl,--gc-sections",
          f"-Wl,-Map={out / 'pil.map'}", *objs, "-lm", "-o", str(tmp)], "target link")
    os.replace(tmp, elf)
    return elf


def build_host_link(header: str | Path, precision: Precision, build_dir: str | Path, *,
                    extra_flags: tuple[str, ...] = ()) -> Path:
    """Shared library of the link and the controller for the host (``firmware/link/
    host_link.c``): the codecs and the device simulator, loaded through ctypes;
    ``extra_flags`` go to the compiler (e.g. ``-DRFPT_LINK_VERSION=9``).  ``header`` is the
    scenario's ``rfpt_config.h`` (one axis or n joints, with the sources it names; the device
    runs its controller)."""
    cc = need_tool("gcc", "gcc")
    fw = firmware_dir()
    header = Path(header)
    sources = [*config_sources(header), fw / "link" / "rfpt_link.c", fw / "link" / "host_link.c"]
    flags = [*HOST_CFLAGS, *_precision_flags(precision), *header_flags(header), *extra_flags]
    deps = [*sources, fw / "include" / "rfpt.h", fw / "include" / "rfpt_rnea.h",
            fw / "link" / "rfpt_link.h", header]
    out = Path(build_dir) / f"link-{precision}-{_key(deps, flags)}"
    lib = out / "libpil_host.so"
    if lib.is_file():
        return lib
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(header, out / "rfpt_config.h")
    tmp = out / f".libpil_host.{os.getpid()}.so"
    _run([cc, *flags, f"-I{fw / 'include'}", f"-I{fw / 'link'}", f"-I{out}",
          *map(str, sources), "-o", str(tmp), "-lm"], "host link build")
    os.replace(tmp, lib)
    return lib


def build_fuzzer(header: str | Path, build_dir: str | Path, *, sanitize: bool = True) -> Path:
    """The frame-parser fuzzer (``firmware/link/fuzz_link.c``) under AddressSanitizer and
    UndefinedBehaviorSanitizer (``FUZZ_CFLAGS``); with ``sanitize=False`` the optimized
    build (``HOST_CFLAGS`` without ``-shared``) for the long measurement of the frame check
    (``fuzz_link --corrupt``)."""
    cc = need_tool("gcc", "gcc")
    fw = firmware_dir()
    header = Path(header)
    sources = [*config_sources(header), fw / "link" / "rfpt_link.c", fw / "link" / "fuzz_link.c"]
    flags = (list(FUZZ_CFLAGS) if sanitize else
             [f for f in HOST_CFLAGS if f not in ("-fPIC", "-shared")]) + header_flags(header)
    deps = [*sources, fw / "include" / "rfpt.h", fw / "link" / "rfpt_link.h", header]
    out = Path(build_dir) / f"fuzz-{_key(deps, flags)}"
    exe = out / "fuzz_link"
    if exe.is_file():
        return exe
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(header, out / "rfpt_config.h")
    tmp = out / f".fuzz_link.{os.getpid()}"
    _run([cc, *flags, f"-I{fw / 'include'}", f"-I{fw / 'link'}", f"-I{out}",
          *map(str, sources), "-o", str(tmp), "-lm"], "fuzzer build")
    os.replace(tmp, exe)
    return exe
