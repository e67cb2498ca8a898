"""Reproduction of the DC motor experiment in simulation (paper §4.2, Figs. 8-10, Table 2),
with the digital-controller effects the paper could not simulate.

Runs the shipped motor scenarios (FIT0185 from Table 2, quadrature encoder of 8384 counts per
revolution, 8-bit PWM through an H-bridge, quasi model-free RFPT of eq. 33 with τ = 5 δt,
Λ = 15 s⁻¹, K_c = 1e6, A_c = 0.6/K_c), unloaded and with the 0.822 N/mm spring, for the exact
delay, the double compartment and the time-aligned double compartment:

- the ideal fixed cycle (deterministic: the encoder is noise-free, so no seed);
- a "realistic MCU" timing (jitter, read and output latency, rare overruns; several seeds);
- the B_c sign / drive polarity question (docs/conventions.md §3.8);
- a study of the steady-state error against jitter, latencies and missed cycles.

Writes figures in the manner of Figs. 8, 9 and 10, ``metrics.json`` and ``report.md``.
Nothing is tuned to the paper's numbers.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from .._output import check_out, output_folder, write_json
from .._validate import fits_in_memory
from ..sim._simulate import log_bytes
from ._motor_cases import LOADS, PAPER, run_cases
from ._motor_figures import figure_8, figure_9, figure_study
from ._motor_report import write_report
from ._scenario import load_scenario


def reproduce_motor(out: Path, n_seeds: int = 5, duration: float | None = None) -> dict:
    """Run the motor reproduction and write figures, ``metrics.json`` and ``report.md``.

    Parameters
    ----------
    out : Path
        Output folder (created).
    n_seeds : int
        Seeds per case where randomness enters (the timing effects), >= 1.
    duration : float, optional
        Simulated time per run [s]; default: the scenarios' 20 s.
    """
    if n_seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_seeds}")
    if duration is not None and not (math.isfinite(duration) and duration >= 0.1):
        raise ValueError(f"--duration must be >= 0.1 s, got {duration}")
    base = load_scenario(LOADS["none"])
    dur = float(duration if duration is not None else base.duration)
    n_cycles = int(round(dur / base.controller.dt))
    fits_in_memory("--duration", dur, len(LOADS) * 4 * log_bytes(n_cycles),
                   f"the time series of the runs it keeps, {n_cycles} cycles each")
    check_out(out)
    t0 = time.perf_counter()
    rows, ex = run_cases(n_seeds, duration)
    metrics = {"paper": PAPER, "cases": rows}
    pwm = base.actuator.pwm_max
    with output_folder(out, command="rfpt reproduce motor") as folder:
        write_json(folder / "metrics.json", metrics, indent=2)
        figure_8(ex[("ideal", "none", "double_compartment")], folder / "fig8_unloaded.png",
                 "Fig. 8 (simulation): RFPT + double compartment, FIT0185 model, no load")
        figure_9(ex[("ideal", "none", "double_compartment")], folder / "fig9_unloaded.png",
                 "Fig. 9 (simulation): no load", pwm)
        figure_9(ex[("ideal", "spring", "double_compartment")], folder / "fig10_spring.png",
                 "Fig. 10 (simulation): spring load k = 0.822 N/mm", pwm)
        figure_9(ex[("realistic", "spring", "double_compartment")],
                 folder / "fig10_spring_realistic_timing.png",
                 "Fig. 10 with realistic MCU timing (jitter, latencies, overruns; seed 1)", pwm)
        figure_study(rows, folder / "timing_study.png")
        write_report(rows, n_seeds, time.perf_counter() - t0, folder / "report.md", dur)
    print(f"rfpt reproduce motor: {len(rows)} runs; wrote {out / 'metrics.json'}, "
          f"{out / 'report.md'} and 5 figures in {time.perf_counter() - t0:.1f} s")
    return metrics
