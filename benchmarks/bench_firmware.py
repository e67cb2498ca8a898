"""Firmware footprint and cost: Cortex-M7 code size and stack, host ns per control cycle.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_firmware.py [--repeats 20] [--json PATH]

``run()`` returns the figures as a dict (for a benchmark runner).  Targets (issue #7): controller
text <= 8 KB on the Cortex-M7, no heap, stack <= 512 B, <= 100 ns per cycle (double, host).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from rfpt.export import (
    HEADER_NAME,
    HostController,
    build_host_library,
    export_golden_set,
    firmware_dir,
    load_golden,
)

LIBM_DEPENDENCIES = {"double": ("tanh", "expm1", "memcpy", "memset"),
                     "float": ("tanhf", "expm1f", "memcpy", "memset")}
"""Library functions rfpt_step pulls in on the target (tanh of eq. 15; newlib's tanh calls
expm1; the state copy and rfpt_init)."""


def _symbol_sizes(elf: Path, names: tuple[str, ...]) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] in names:
            sizes[parts[3]] = int(parts[1], 16)
    return sizes


def target_footprint(vectors: Path, build: Path) -> dict:
    """Build and run the QEMU replay; code size, stack and replay result per precision."""
    script = firmware_dir() / "run-qemu-tests.sh"
    proc = subprocess.run(["bash", str(script), "--vectors", str(vectors), "--build",
                           str(build), "--verbose"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"QEMU replay failed:\n{proc.stdout}{proc.stderr}")
    result: dict = {"summary": proc.stdout.strip().splitlines()[-1]}
    stacks = {}
    by_call: dict = {}  # entry-point vectors: the deepest stack of each call, measured alone
    for m in re.finditer(r"^(\S+) (double|float): .*rfpt_step stack (\d+) B(.*)$", proc.stdout,
                         re.M):
        stacks[m[2]] = max(stacks.get(m[2], 0), int(m[3]))
        for name, b in re.findall(r"(rfpt_\w+) \d+ \((?:\d+ bad, )?(\d+) B\)", m[4]):
            by_call.setdefault(m[2], {})[name] = max(by_call.get(m[2], {}).get(name, 0),
                                                     int(b))
    for precision in ("double", "float"):
        out = next(build.glob(f"*/{precision}"))
        text, data, bss = map(int, (out / "size-controller.txt").read_text().splitlines()[1]
                              .split()[:3])
        su = (out / "rfpt.su").read_text()
        # rfpt_step is a thin wrapper of the shared cycle `step` (also rfpt_step_timed's)
        frame = int(re.search(r":rfpt_step\s+(\d+)", su)[1]) + \
            max((int(b) for b in re.findall(r":step(?:\.part\.\d+)?\s+(\d+)", su)), default=0)
        deps = _symbol_sizes(out / "replay.elf", LIBM_DEPENDENCIES[precision])
        result[precision] = {"text": text, "data": data, "bss": bss,
                             "library_text": deps, "text_with_library": text + sum(deps.values()),
                             "rfpt_step_frame": frame, "stack_measured": stacks[precision],
                             "stack_by_call": by_call.get(precision, {})}
    return result


def host_cost(vectors: Path, build: Path, repeats: int) -> dict:
    """Best ns per control cycle of the host build, per scenario and precision."""
    out: dict = {}
    for folder in sorted(p for p in vectors.iterdir() if p.is_dir()):
        g = load_golden(folder / "golden.npz")
        if g.calls is not None:  # entry-point vectors: a call per cycle, not a cost run
            continue
        out[folder.name] = {}
        for precision in ("double", "float"):
            lib = HostController(build_host_library(folder / HEADER_NAME, precision, build))
            out[folder.name][precision] = lib.best_replay_ns(g.inputs, repeats) / g.n
    return out


def run(repeats: int = 20) -> dict:
    """All figures of this benchmark."""
    with tempfile.TemporaryDirectory() as tmp:
        vectors = Path(tmp) / "vectors"
        export_golden_set(vectors)
        figures: dict = {"host_ns_per_cycle": host_cost(vectors, Path(tmp) / "host", repeats),
                         "cpu": _cpu_name()}
        if shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm"):
            figures["cortex_m7"] = target_footprint(vectors, Path(tmp) / "target")
        return figures


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20, help="replays per measurement (best)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    figures = run(args.repeats)
    print(f"host CPU: {figures['cpu']}")
    for name, d in figures["host_ns_per_cycle"].items():
        print(f"  {name:32s} double {d['double']:6.1f} ns/cycle   float {d['float']:6.1f} "
              f"ns/cycle")
    m7 = figures.get("cortex_m7")
    if m7:
        print(f"Cortex-M7 (-O2): {m7['summary']}")
        for p in ("double", "float"):
            f = m7[p]
            lib = ", ".join(f"{k} {v}" for k, v in f["library_text"].items())
            print(f"  {p:6s} rfpt.o text {f['text']} data {f['data']} bss {f['bss']} B; "
                  f"with library ({lib}) {f['text_with_library']} B; rfpt_step frame "
                  f"{f['rfpt_step_frame']} B, measured stack {f['stack_measured']} B")
            if f["stack_by_call"]:
                calls = ", ".join(f"{k} {v} B" for k, v in f["stack_by_call"].items())
                print(f"         measured stack per call: {calls}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
