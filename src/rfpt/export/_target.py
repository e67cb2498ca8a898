"""The Cortex-M7 build of an exported configuration: the replay program for QEMU's mps2-an500
and the code size and worst stack of the control step (``rfpt export c --report``).

One set of flags for both (``TARGET_ARCH``, ``TARGET_CFLAGS``: ISO C99, no fused multiply-add,
as the golden vectors need).  The sources are ``firmware/src/rfpt.c`` and those the header names
(``RFPT_CONFIG_SOURCES``: ``src/rfpt_rnea.c`` when the model is the rigid-body table), built
with the limits it names (``RFPT_CONFIG_CFLAGS``).

Worst stack: GCC's ``-fcallgraph-info=su`` writes each function's frame and its calls; the
worst path from the step (``rfpt_step_n``, one axis ``rfpt_step``) is the largest sum of the
frames along a call chain, the indirect call (the model hook) taken as the header's hook
(``rfpt_rnea_model``).  The C library functions on the path (``tanh``, ``sqrt``, ...; compiled
elsewhere) are named, not counted; the replay on QEMU measures the whole depth by painting
the stack (``firmware/target/main.c``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from .. import _validate as check
from ._header import header_flags
from ._host import Precision, firmware_dir

TARGET_ARCH = ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb")
"""The Cortex-M7 with its double-precision FPU (QEMU mps2-an500)."""

TARGET_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffunction-sections",
                 "-fdata-sections", "-ffp-contract=off")
"""Compiler flags of the target build (as ``firmware/run-qemu-tests.sh``)."""

TARGET = "Cortex-M7 (arm-none-eabi-gcc, -mfpu=fpv5-d16 hard float; QEMU mps2-an500)"
"""What the figures are of."""

CC = "arm-none-eabi-gcc"
SIZE = "arm-none-eabi-size"
QEMU = "qemu-system-arm"


def config_sources(header: str | Path) -> list[Path]:
    """The controller sources of a configuration: ``src/rfpt.c`` and those the header names
    (``PREFIX_SOURCES``, relative to ``firmware/``)."""
    fw = firmware_dir()
    m = re.search(r'#define [A-Z][A-Z0-9_]*_SOURCES "([^"]*)"', Path(header).read_text())
    return [fw / "src" / "rfpt.c", *(fw / s for s in (m.group(1).split() if m else []))]


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise RuntimeError(f"target build failed ({' '.join(cmd)}):\n{proc.stderr}")
    return proc.stdout


def _need(*tools: str) -> None:
    for tool in tools:
        if shutil.which(tool) is None:
            raise FileNotFoundError(f"{tool} not found (apt-get install gcc-arm-none-eabi "
                                    "libnewlib-arm-none-eabi qemu-system-arm)")


def _defines(header: Path, precision: Precision) -> list[str]:
    check.choice("precision", precision, ("double", "float"))
    return header_flags(header) + (["-DRFPT_USE_FLOAT"] if precision == "float" else [])


def compile_controller(header: str | Path, precision: Precision, build_dir: str | Path,
                       extra_flags: tuple[str, ...] = ()) -> list[Path]:
    """Compile the controller sources of ``header`` for the target (``-fstack-usage``,
    ``-fcallgraph-info=su`` beside each object); returns the objects."""
    _need(CC)
    header = Path(header)
    out = Path(build_dir)
    out.mkdir(parents=True, exist_ok=True)
    fw = firmware_dir()
    objs = []
    for src in config_sources(header):
        obj = out / f"{src.stem}.o"
        _run([CC, *TARGET_ARCH, *TARGET_CFLAGS, "-Wdouble-promotion", "-fstack-usage",
              "-fcallgraph-info=su", *_defines(header, precision), *extra_flags,
              f"-I{fw / 'include'}", f"-I{header.parent}", "-c", str(src), "-o", str(obj)],
             cwd=out)
        objs.append(obj)
    return objs


def build_replay(folder: str | Path, precision: Precision, build_dir: str | Path,
                 defines: tuple[str, ...] = (), label: str = "scenario") -> Path:
    """The replay program (``firmware/target/main.c``) of an exported folder
    (``rfpt_config.h``, its companion headers, ``vectors.bin``) as an ELF for QEMU."""
    _need(CC)
    folder = Path(folder)
    header = folder / "rfpt_config.h"
    out = Path(build_dir)
    fw = firmware_dir()
    objs = compile_controller(header, precision, out, (f'-DRFPT_SCENARIO_LABEL="{label}"',
                                                       *defines))
    for src in (fw / "target" / "main.c", fw / "target" / "startup.c",
                fw / "target" / "semihost.c"):
        obj = out / f"{src.stem}.o"
        _run([CC, *TARGET_ARCH, *TARGET_CFLAGS, *_defines(header, precision),
              f'-DRFPT_SCENARIO_LABEL="{label}"', *defines, f"-I{fw / 'include'}",
              f"-I{fw / 'target'}", f"-I{folder}", "-c", str(src), "-o", str(obj)])
        objs.append(obj)
    vec = out / "vectors.o"
    _run([CC, *TARGET_ARCH, f'-DVECTORS_BIN="{(folder / "vectors.bin").resolve()}"', "-c",
          str(fw / "target" / "vectors.S"), "-o", str(vec)])
    elf = out / "replay.elf"
    _run([CC, *TARGET_ARCH, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs",
          "-T", str(fw / "target" / "mps2_an500.ld"), "-Wl,--gc-sections",
          *map(str, objs), str(vec), "-lm", "-o", str(elf)])
    return elf


def run_qemu(elf: str | Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """Run a replay ELF on QEMU's mps2-an500 (semihosting: its lines and its exit code)."""
    _need(QEMU)
    return subprocess.run([QEMU, "-M", "mps2-an500", "-nographic", "-monitor", "none",
                           "-serial", "none", "-semihosting-config", "enable=on,target=native",
                           "-kernel", str(elf)], capture_output=True, text=True,
                          timeout=timeout)


# --- code size and worst stack -----------------------------------------------------------------
_NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"\\]+)(?:\\n[^"\\]*)*?'
                   r'(?:\\n(\d+) bytes \((\w+(?:,\w+)?)\))?"')
_EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
INDIRECT = "__indirect_call"


def _call_graph(ci_files: list[Path]) -> tuple[dict[str, tuple[str, int | None]],
                                               dict[str, set[str]]]:
    """Frames ``{title: (function, bytes or None)}`` and calls ``{title: {title}}`` of the
    ``.ci`` files; a global function is one node across the files (its title is its name)."""
    frames: dict[str, tuple[str, int | None]] = {}
    calls: dict[str, set[str]] = {}
    for ci in ci_files:
        text = ci.read_text()
        for title, name, size, _kind in _NODE.findall(text):
            known = frames.get(title, (name, None))[1]
            frames[title] = (name.split(".")[0], int(size) if size else known)
        for src, dst in _EDGE.findall(text):
            calls.setdefault(src, set()).add(dst)
    return frames, calls


def worst_stack(ci_files: list[Path], entry: str, hook: str | None = None
                ) -> tuple[int, list[tuple[str, int]], list[str]]:
    """Worst stack [B] of ``entry`` over the call graph of ``ci_files`` (module docstring):
    the total, the path (function, frame bytes) and the functions without a frame in the
    graph (library code: not counted)."""
    frames, calls = _call_graph(ci_files)
    if entry not in frames:
        raise RuntimeError(f"{entry} is not in the call graph of {[str(f) for f in ci_files]}")
    memo: dict[str, tuple[int, list[tuple[str, int]]]] = {}
    uncounted: set[str] = set()

    def cost(title: str, seen: frozenset) -> tuple[int, list[tuple[str, int]]]:
        if title == INDIRECT:
            return cost(hook, seen) if hook in frames else (0, [])
        if title in memo:
            return memo[title]
        if title in seen:
            raise RuntimeError(f"recursion through {title} in the call graph")
        name, size = frames.get(title, (title, None))
        if size is None:
            uncounted.add(name)
            return 0, []
        best: tuple[int, list[tuple[str, int]]] = (0, [])
        for t in calls.get(title, ()):
            c = cost(t, seen | {title})
            if c[0] > best[0]:
                best = c
        memo[title] = (size + best[0], [(name, size), *best[1]])
        return memo[title]

    total, path = cost(entry, frozenset())
    return total, path, sorted(uncounted)


@dataclass(frozen=True)
class FirmwareReport:
    """Code size and worst stack of the control step of one target build.

    Attributes
    ----------
    precision : str
        ``RFPT_REAL``.
    sizes : dict
        ``{object: (text, data, bss)}`` [B] of each controller source (``arm-none-eabi-size``).
    entry : str
        The step function (``rfpt_step_n``, one axis ``rfpt_step``).
    stack : int
        Worst stack [B] of the step over the static call graph (``worst_stack``).
    path : list of (str, int)
        That call chain: function and frame [B].
    uncounted : list of str
        Library functions reachable from the step (not counted).
    compiler : str
        ``arm-none-eabi-gcc --version``'s first line.
    flags : tuple of str
        The compiler flags.
    """

    precision: str
    sizes: dict
    entry: str
    stack: int
    path: list
    uncounted: list
    compiler: str
    flags: tuple = field(default=())

    @property
    def text(self) -> int:
        """Text [B] of the controller sources together."""
        return sum(s[0] for s in self.sizes.values())

    def lines(self) -> list[str]:
        """The report as text lines."""
        objs = " + ".join(f"{name} {s[0]}" for name, s in self.sizes.items())
        chain = " > ".join(f"{f} {b}" for f, b in self.path)
        out = [f"{TARGET}, {self.precision}: text {self.text} B ({objs}); "
               f"worst stack of {self.entry} {self.stack} B ({chain})"]
        if self.uncounted:
            out.append(f"  not counted (C library): {', '.join(self.uncounted)}")
        return out

    def to_dict(self) -> dict:
        """A JSON-ready dictionary of the figures."""
        return {"target": TARGET, "precision": self.precision, "compiler": self.compiler,
                "flags": list(self.flags), "text": self.text,
                "sizes": {k: dict(zip(("text", "data", "bss"), v, strict=True))
                          for k, v in self.sizes.items()},
                "entry": self.entry, "stack": self.stack,
                "path": [list(p) for p in self.path], "uncounted": list(self.uncounted)}


def firmware_report(header: str | Path, precision: Precision = "double",
                    build_dir: str | Path | None = None) -> FirmwareReport:
    """Build the controller sources of ``header`` for the Cortex-M7 and report the text size of
    each object and the worst stack of the step (with the header's model hook).

    Raises
    ------
    FileNotFoundError
        The arm-none-eabi toolchain is absent.
    """
    _need(CC, SIZE)
    header = Path(header)
    text = header.read_text()
    m = re.search(r"#define [A-Z][A-Z0-9_]*_N_JOINTS (\d+)", text)
    entry = "rfpt_step_n" if m and int(m.group(1)) > 1 else "rfpt_step"
    hook = re.search(r"\.model_fn = (\w+)", text)
    with tempfile.TemporaryDirectory(prefix="rfpt-report-") as tmp:
        out = Path(build_dir) if build_dir is not None else Path(tmp)
        objs = compile_controller(header, precision, out)
        sizes = {}
        for obj in objs:
            row = _run([SIZE, str(obj)]).splitlines()[1].split()
            sizes[obj.stem + ".o"] = (int(row[0]), int(row[1]), int(row[2]))
        total, path, uncounted = worst_stack(
            [o.with_suffix(".ci") for o in objs], entry,
            hook.group(1) if hook and hook.group(1) != "NULL" else None)
    compiler = _run([CC, "--version"]).splitlines()[0]
    flags = (*TARGET_ARCH, *TARGET_CFLAGS, *_defines(header, precision))
    return FirmwareReport(precision, sizes, entry, total, path, uncounted, compiler, flags)
