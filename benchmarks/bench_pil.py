"""Processor in the loop on QEMU mps2-an500: cycles per second and round-trip times in
lockstep and in real time (van der Pol), and lockstep for the 2-joint arm.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_pil.py [--cycles 5000] [--json PATH]

or through ``benchmarks/run.py --only pil`` (the same keys in its JSON).  ``run()`` returns
the figures as a dict (keys ``pil_*``).  Needs arm-none-eabi-gcc and qemu-system-arm.
``pil_*_cycles_per_s`` counts the loop alone (no build, boot or reference run); the round
trips are host send to host arrival, through QEMU's emulated UART.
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
ROBOT_SCENARIO = "arm2_benchmark"


def run(cycles: int = 5000, robot: bool = True) -> dict:
    """Lockstep and real-time PIL runs of the van der Pol scenario, ``cycles`` each, and with
    ``robot`` a lockstep run of the 2-joint arm (``ROBOT_SCENARIO``, the n-joint target)."""
    sc = load_scenario(SCENARIO)
    out: dict = {"pil_scenario": SCENARIO, "pil_cycles": cycles,
                 "pil_loadavg_at_start": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, realtime in (("lockstep", False), ("realtime", True)):
            t0 = time.perf_counter()
            r = run_pil(sc, os.path.join(tmp, mode), cycles=cycles, realtime=realtime)
            s = r.summary()
            out[f"pil_{mode}_wall_s"] = time.perf_counter() - t0
            out[f"pil_{mode}_cycles_per_s"] = s["cycles_per_second"]
            for key in ("rtt_us_median", "rtt_us_p99", "rtt_us_max", "frames_lost",
                        "crc_errors", "max_rel_deviation_vs_simulation",
                        "target_cycle_us_median", "deadline_misses", "busy_skips"):
                out[f"pil_{mode}_{key}"] = s[key]
            if realtime:
                out["pil_realtime_start_jitter_us_p99"] = s.get("start_jitter_us_p99")
        if robot:
            t0 = time.perf_counter()
            r = run_pil(load_scenario(ROBOT_SCENARIO), os.path.join(tmp, "arm2"),
                        cycles=cycles)
            s = r.summary()
            out["pil_arm2_scenario"] = ROBOT_SCENARIO
            out["pil_arm2_lockstep_wall_s"] = time.perf_counter() - t0
            out["pil_arm2_lockstep_cycles_per_s"] = s["cycles_per_second"]
            for key in ("rtt_us_median", "rtt_us_p99", "frames_lost",
                        "max_abs_deviation_vs_simulation", "commands_bit_equal",
                        "target_cycle_us_median"):
                out[f"pil_arm2_lockstep_{key}"] = s[key]
    out["pil_loadavg"] = os.getloadavg()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--no-robot", action="store_true", help="leave out the 2-joint arm run")
    ap.add_argument("--json", help="write the figures to this JSON file")
    args = ap.parse_args()
    res = run(args.cycles, robot=not args.no_robot)
    for k, v in res.items():
        print(f"{k}: {v}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
