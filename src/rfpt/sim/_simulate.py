"""Python entry point of the compiled closed loop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers import ControllerConfig, controller_kind
from ..plants import PLANT_STATE_SIZE
from ._loop import N_LOG, N_METRICS, N_TIMING, closed_loop
from ._result import SimulationResult
from ._trajectory import Trajectory


@dataclass(frozen=True)
class Sensor:
    """Position sensor: seeded Gaussian noise (``noise_sigma``, position units) and an optional
    quantum (encoder resolution, position units per count; 0: none)."""

    noise_sigma: float = 0.0
    quantum: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise_sigma", "quantum"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0:
                raise ValueError(f"sensor.{name} must be a finite number >= 0, got {v!r}")

    def pack(self) -> np.ndarray:
        return np.array([self.noise_sigma, self.quantum], dtype=float)


@dataclass(frozen=True)
class Actuator:
    """Actuator limits on the controller output (the plant receives the clipped value)."""

    u_min: float = -math.inf
    u_max: float = math.inf

    def __post_init__(self) -> None:
        if not (self.u_min < self.u_max):
            raise ValueError(f"actuator: u_min must be < u_max, got {self.u_min!r}, "
                             f"{self.u_max!r}")

    def pack(self) -> np.ndarray:
        return np.array([self.u_min, self.u_max], dtype=float)


@dataclass(frozen=True)
class Plant:
    """A plant: its kind code, parameter array and initial state."""

    kind: int
    params: np.ndarray
    x0: np.ndarray
    name: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        size = PLANT_STATE_SIZE.get(self.kind)
        if size is None:
            raise ValueError(f"unknown plant kind {self.kind!r}")
        if np.asarray(self.x0).shape != (size,):
            raise ValueError(f"plant {self.name!r}: x0 must have {size} entries, got "
                             f"{np.asarray(self.x0).shape}")


def van_der_pol_plant(k: float = 150.0, a: float = 1.2, b1: float = 1.5, b2: float = 2.5,
                      m: float = 1.5, q0: float = 0.0, dq0: float = 0.0) -> Plant:
    """The van der Pol oscillator of eq. 31 (defaults: Table 1, exact values), at rest."""
    from ..plants import PLANT_VAN_DER_POL

    for name, v in (("k", k), ("a", a), ("b1", b1), ("b2", b2), ("m", m)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"plant.{name} must be a finite number, got {v!r}")
    if m <= 0:
        raise ValueError(f"plant.m must be > 0 [kg], got {m!r}")
    return Plant(PLANT_VAN_DER_POL, np.array([k, a, b1, b2, m], dtype=float),
                 np.array([q0, dq0], dtype=float), name="van_der_pol",
                 info={"k": k, "a": a, "b1": b1, "b2": b2, "m": m})


def simulate(plant: Plant, controller: ControllerConfig, trajectory: Trajectory,
             duration: float, *, sensor: Sensor | None = None, actuator: Actuator | None = None,
             seed: int = 0, substeps: int = 4, injected: dict[int, float] | None = None,
             error_bound: float = 1.0e6, log_every: int = 1) -> SimulationResult:
    """Run one sampled-data closed loop in compiled code.

    Parameters
    ----------
    plant : Plant
        E.g. :func:`van_der_pol_plant`.
    controller : RFPTConfig or CTCConfig
        Its ``dt`` is the control period.
    trajectory : Trajectory
        Nominal trajectory.
    duration : float
        Simulated time [s]; ``round(duration / dt)`` control cycles.
    sensor, actuator : optional
        Noise/quantization and output limits (default: ideal).
    seed : int
        Seed of the sensor noise (same seed, same run).
    substeps : int
        RK4 sub-steps per control period.
    injected : dict, optional
        ``{cycle: value}``: replace the sampled position at those cycles (fault injection).
    error_bound : float
        A tracking error beyond it (or a non-finite state) marks the run diverged and stops it.
    log_every : int
        Keep every ``log_every``-th cycle in the time series (metrics use every cycle).
    """
    sensor = sensor or Sensor()
    actuator = actuator or Actuator()
    dt = float(controller.dt)
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not math.isfinite(
            duration) or duration <= 0:
        raise ValueError(f"duration must be a finite number > 0 [s], got {duration!r}")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    if not (isinstance(seed, int | np.integer) and 0 <= seed < 2**32):
        raise ValueError(f"seed must be an integer in [0, 2**32), got {seed!r}")
    n_steps = int(round(duration / dt))
    kind, size = controller_kind(controller)
    params = controller.pack()
    state = np.zeros(size)
    x = np.array(plant.x0, dtype=float)
    steps = np.array(sorted(injected), dtype=np.int64) if injected else np.zeros(0, np.int64)
    values = np.array([injected[int(s)] for s in steps], dtype=float) if injected else \
        np.zeros(0)
    if not (isinstance(log_every, int) and log_every >= 1):
        raise ValueError(f"log_every must be an integer >= 1, got {log_every!r}")
    log = np.full(((n_steps + log_every - 1) // log_every, N_LOG), np.nan)
    metrics = np.zeros(N_METRICS)
    timing = np.zeros(N_TIMING)
    closed_loop(plant.kind, plant.params, x, kind, params, state, trajectory.pack(),
                sensor.pack(), actuator.pack(), timing, dt, n_steps, substeps, int(seed), steps,
                values, float(error_bound), log, log_every, metrics)
    meta = {"plant": plant.name, "controller": type(controller).__name__,
            "variant": getattr(controller, "variant", "ctc"), "dt": dt, "seed": int(seed),
            "noise_sigma": sensor.noise_sigma, "duration": float(duration)}
    return SimulationResult(log, metrics, meta)
