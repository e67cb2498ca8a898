"""Processor in the loop on QEMU mps2-an500: round-trip times in lockstep and in real time.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_pil.py [--cycles 5000] [--json PATH]

``run()`` returns the figures as a dict (keys ``pil_*``) for a benchmark runner.  Needs
arm-none-eabi-gcc and qemu-system-arm.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

from rfpt.experiments import load_scenario
from rfpt.pil import run_pil

SCENARIO = "vdp_double_compartment_noisy"


def run(cycles: int = 5000) -> dict:
    """Lockstep and real-time PIL runs of the van der Pol scenario, ``cycles`` each."""
    sc = load_scenario(SCENARIO)
    out: dict = {"pil_scenario": SCENARIO, "pil_cycles": cycles}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, realtime in (("lockstep", False), ("realtime", True)):
            t0 = time.perf_counter()
            r = run_pil(sc, os.path.join(tmp, mode), cycles=cycles, realtime=realtime)
            s = r.summary()
            out[f"pil_{mode}_wall_s"] = time.perf_counter() - t0
            for key in ("rtt_us_median", "rtt_us_p99", "rtt_us_max", "frames_lost",
                        "crc_errors", "max_rel_deviation_vs_simulation",
                        "target_cycle_us_median", "deadline_misses", "busy_skips"):
                out[f"pil_{mode}_{key}"] = s[key]
            if realtime:
                out["pil_realtime_start_jitter_us_p99"] = s.get("start_jitter_us_p99")
    out["pil_loadavg"] = os.getloadavg()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args()
    res = run(args.cycles)
    for k, v in res.items():
        print(f"{k}: {v}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
