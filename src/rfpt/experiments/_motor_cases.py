"""The cases of the DC motor reproduction (paper §4.2; ``rfpt.experiments.reproduce_motor``):
the paper's numbers, the variants, loads, the assumed realistic MCU timing and the timing
study; running them into metrics rows, and the rows' statistics."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .._progress import start_bar
from ..controllers import Guards
from ..sim._loop import M_MISSED_CYCLES
from ._scenario import Scenario, load_scenario

__all__ = ["LOADS", "PAPER", "REALISTIC_TIMING", "STUDY", "VARIANTS", "case_scenario", "run_cases"]


PAPER = {
    "source": "Varga, Horvath, Tar, Actuators 2025, 14, 490, §4.2, Figs. 9-10 (measured)",
    "unloaded": {"steady_state_max_error": 0.002},
    "spring": {"steady_state_max_error": 0.003, "spring_stiffness_n_per_mm": 0.822},
    "encoder_resolution_rad": 0.00075,
    "controller": {"tau_s": 0.005, "dt_s": 0.001, "lambda_per_s": 15.0, "k_c": 1.0e6,
                   "b_c": 1.0, "a_c": 0.6e-6, "model": "Q = ddq_def (eq. 33)"},
    "motor_table_2": {"no_load_speed_rpm": 83.0, "no_load_current_a": 0.35,
                      "stall_torque_kg_cm": 45.0, "stall_current_a": 7.0, "gear_ratio": 131,
                      "encoder_cpr": 2096},
}
"""The paper's numbers: measured steady-state max errors [rad] and the settings of §4.2."""


VARIANTS = ("exact_delay", "double_compartment", "double_compartment_aligned")


STUDY_VARIANTS = ("exact_delay", "double_compartment")


LABELS = {
    "exact_delay": "exact delay (raw eq. 32)",
    "double_compartment": "double compartment (paper)",
    "double_compartment_aligned": "double compartment, aligned nominal",
}


COLORS = {"exact_delay": "C3", "double_compartment": "C0", "double_compartment_aligned": "C2"}


LOADS = {"none": "motor_double_compartment", "spring": "motor_double_compartment_spring"}


REALISTIC_TIMING = {"jitter": "uniform", "jitter_scale": 5.0e-5, "jitter_model": "timer",
                    "read_latency": 1.0e-4, "output_latency": 2.0e-4,
                    "miss_probability": 1.0e-3}
"""The assumed 'realistic MCU' timing (as in ``motor_double_compartment_spring_jitter``)."""


STUDY = (
    ("jitter (uniform, timer), nominal dt", "jitter_scale",
     [0.0, 5.0e-5, 1.0e-4, 2.0e-4, 4.0e-4],
     lambda v: {"jitter": "uniform" if v else "none", "jitter_scale": v}),
    ("jitter (uniform, timer), measured dt", "jitter_scale",
     [1.0e-4, 4.0e-4],
     lambda v: {"jitter": "uniform", "jitter_scale": v, "controller_dt": "measured"}),
    ("encoder read latency", "read_latency", [1.0e-4, 2.5e-4, 5.0e-4],
     lambda v: {"read_latency": v}),
    ("output (computation-to-PWM) latency", "output_latency", [1.0e-4, 2.5e-4, 5.0e-4],
     lambda v: {"output_latency": v}),
    ("missed cycles", "miss_probability", [1.0e-3, 1.0e-2, 5.0e-2],
     lambda v: {"miss_probability": v}),
)
"""The timing study: (effect, parameter, levels, timing table for a level)."""


def case_scenario(variant: str, load: str, timing: dict[str, Any] | None = None,
                  duration: float | None = None, **overrides: Any) -> Scenario:
    """The shipped motor scenario of a load case with the variant and timing set."""
    ov: dict[str, Any] = {"controller.variant": variant}
    for k, v in (timing or {}).items():
        ov[f"timing.{k}"] = v
    if duration is not None:
        ov["duration"] = duration
    ov.update(overrides)
    sc = load_scenario(LOADS[load]).with_overrides(ov)
    # the paper's controller: no runtime guards (the shipped ones are calibrated for one
    # variant and timing, docs/guards.md)
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller,
                                                                  guards=Guards()))


def _row(sc: Scenario, res, load: str, seed: int | None, group: str) -> dict[str, Any]:
    m = res.metrics()
    u = np.abs(res.u_applied)
    half = len(u) // 2
    return {"variant": sc.controller.variant, "noise_sigma": sc.sensor.noise_sigma,
            "seed": seed, "max_error": m.max_error,
            "steady_state_max_error": m.steady_state_max_error, "load": load,
            "timing": sc.timing.effects(), "group": group, "rms_error": m.rms_error,
            "diverged": m.diverged, "b_c": sc.controller.b_c, "polarity": sc.actuator.polarity,
            "steady_state_saturated_fraction": float(np.mean(u[half:] >= sc.actuator.pwm_max)),
            "missed_cycles": int(res.metrics_array[M_MISSED_CYCLES])}


def _run(sc: Scenario, load: str, seeds: list[int | None], group: str, rows: list,
         bar: Any = None) -> Any:
    first = None
    for seed in seeds:
        res = sc.simulate(seed=0 if seed is None else seed)
        if bar is not None:
            bar.update(1)
        rows.append(_row(sc, res, load, seed, group))
        if first is None:
            first = res
    return first


def run_cases(n_seeds: int, duration: float | None = None) -> tuple[list[dict[str, Any]],
                                                                     dict[Any, Any]]:
    """Every case; returns the metrics rows and example runs for the figures."""
    rows: list[dict[str, Any]] = []
    examples: dict[Any, Any] = {}
    seeds: list[int | None] = list(range(1, n_seeds + 1))
    n_study = sum(len(STUDY_VARIANTS) * (n_seeds if any(
        k in timing_of(level) for k in ("jitter_scale", "miss_probability")) and level else 1)
        for _, _, levels, timing_of in STUDY for level in levels)
    bar = start_bar(len(LOADS) * len(VARIANTS) * (1 + n_seeds) + 2 + n_study,
                    "reproduce motor", unit="run")
    for load in LOADS:
        for variant in VARIANTS:
            sc = case_scenario(variant, load, duration=duration)
            examples[("ideal", load, variant)] = _run(sc, load, [None], "ideal", rows, bar)
            sc = case_scenario(variant, load, REALISTIC_TIMING, duration=duration)
            examples[("realistic", load, variant)] = _run(sc, load, seeds, "realistic", rows,
                                                          bar)
    for polarity in (1, -1):  # the paper's B_c = +1 with either drive polarity
        sc = case_scenario("double_compartment", "none", duration=duration,
                           **{"controller.b_c": 1, "actuator.polarity": polarity})
        examples[("paper_bc", polarity)] = _run(sc, "none", [None], "paper_b_c", rows, bar)
    for _, _, levels, timing_of in STUDY:
        for level in levels:
            timing = timing_of(level)
            random = any(k in timing for k in ("jitter_scale", "miss_probability")) and level
            for variant in STUDY_VARIANTS:
                sc = case_scenario(variant, "none", timing, duration=duration)
                _run(sc, "none", seeds if random else [None], "study", rows, bar)
    bar.close()
    return rows, examples


def _stats(values: list[float]) -> dict[str, float]:
    v = np.array(values, dtype=float)
    return {"n": int(v.size), "median": float(np.median(v)), "min": float(v.min()),
            "max": float(v.max())}


def _select(rows, **kw) -> list[dict[str, Any]]:
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def _study_errors(rows, variant: str, timing: dict[str, Any]) -> list[float]:
    """Steady-state max errors of the timing study's runs of ``variant`` with ``timing``."""
    return [r["steady_state_max_error"]
            for r in _select(rows, group="study", variant=variant, timing=timing)]


def _fmt(s: dict[str, float], digits: int = 4) -> str:
    if s["n"] == 1:
        return f"{s['median']:.{digits}f}"
    return f"{s['median']:.{digits}f} [{s['min']:.{digits}f}–{s['max']:.{digits}f}]"


def _effects_of(timing: dict[str, Any]) -> dict[str, Any]:
    """The ``effects()`` dictionary a ``[timing]`` table produces (to match study rows)."""
    from ..sim import Timing

    return Timing(**timing).effects()
