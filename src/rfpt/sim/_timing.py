"""Digital-controller timing effects of the sampled-data loop (paper §1, §2.3: the effects the
paper's simulations assumed away).

Each effect is switchable and seeded; all off (the default, an all-zero ``timing`` array) is
the ideal fixed-cycle loop, bit for bit.

- **Cycle-time jitter.**  ``model = "timer"``: a timer ticks every ``dt`` and the control task
  of cycle ``k`` runs at ``t_k = k dt + eps_k`` (release jitter; no drift), ``eps_0 = 0``.
  ``model = "free_running"``: each cycle lasts ``dt + eps_k`` (a loop that waits ``dt`` after
  its work; the instants drift like a random walk).  ``eps_k`` are i.i.d.: ``uniform`` on
  ``[-scale, scale]`` or ``normal`` with standard deviation ``scale``.  Timer offsets are
  clipped to ``+-0.45 dt`` and free-running periods to at least ``0.1 dt``, so that cycles
  keep their order.
- **The controller's dt.**  ``controller_dt = "nominal"``: the controller believes it runs at
  ``k dt`` with period ``dt`` (trajectory evaluated at ``k dt``).  ``"measured"``: it reads a
  clock; the trajectory is evaluated at the true instant, and before each cycle the mean
  realized period over the eq. 32b stencil, ``(t_k - t_{k-3}) / 3`` over the executed
  cycles, is written into a private copy of the controller's parameter array at index
  ``dt_index``.  RFPT/CTC instead receive each sample's own spacing ``t_k - t_{k-1}`` and
  keep the spacings of their eq. 32 history: eq. 32a is evaluated on the unequally spaced
  samples (``rfpt.blocks.backward_velocity_unequal``), eq. 32b stays per nominal cycle
  (docs/conventions.md §3.11: eq. 32b's own unequal-spacing weights,
  ``rfpt.blocks.backward_acceleration_unequal``, turn quantization error into
  low-frequency acceleration error); the error integral and the compartments keep the
  nominal ``dt``, as a firmware with precomputed coefficients does (integrating over the
  measured spacing was measured worse on the jittered motor).  (Eq. 32 with one dt for
  unequal samples -- the latest period alone -- makes the loop far worse: eq. 32b divided by
  a squared period that fluctuates from cycle to cycle; the mean period over the stencil,
  which the other controllers get, does not correct the spacing.)
- **Encoder read latency.**  The encoder counts in interrupts, so the count is always that of
  the true shaft angle; the control task reads it ``read_latency`` before its instant: the
  sample of cycle ``k`` is the angle at ``t_k - read_latency``.
- **Output latency.**  The new output is applied ``output_latency`` after ``t_k`` (the old
  one stays until then).
- **Missed cycles (overruns).**  With probability ``miss_probability`` a cycle (not the first)
  is skipped: no sample is used, the controller does not run, the old output stays.

The plant is integrated with the input held between events (apply, sample, cycle instants):
the RK4 sub-steps are split at the events, each piece in equal sub-steps no longer than
``dt / n_sub``, so the integration stays exact with respect to the zero-order hold.

The timing effects draw from their own seeded generator (SplitMix64), not from the sensor's
stream: switching an effect on leaves the sensor noise of a seed unchanged (common random
numbers for comparisons).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from .. import _validate as check

# --- layout of the timing array (N_TIMING = 8 entries) ---------------------------------------
T_JITTER_KIND = 0
"""0: none, 1: uniform on [-scale, scale], 2: normal with standard deviation scale."""
T_JITTER_SCALE = 1
"""Jitter scale [s]."""
T_JITTER_MODEL = 2
"""0: timer (instants k dt + eps), 1: free running (periods dt + eps)."""
T_MEASURED_DT = 3
"""0: the controller uses the nominal dt and k dt; 1: the measured mean period and true time."""
T_DT_INDEX = 4
"""Index of ``dt`` in the controller's parameter array (read when ``T_MEASURED_DT`` is 1)."""
T_READ_LATENCY = 5
"""Encoder read latency [s]: the sample is the angle at ``t_k - read_latency``."""
T_OUTPUT_LATENCY = 6
"""Computation-to-PWM latency [s]: the output is applied at ``t_k + output_latency``."""
T_MISS_PROBABILITY = 7
"""Probability that a cycle is skipped (old output held)."""
N_TIMING = 8

JITTER_NONE = 0
JITTER_UNIFORM = 1
JITTER_NORMAL = 2
JITTER_KINDS = {"none": JITTER_NONE, "uniform": JITTER_UNIFORM, "normal": JITTER_NORMAL}
MODEL_TIMER = 0
MODEL_FREE_RUNNING = 1
JITTER_MODELS = {"timer": MODEL_TIMER, "free_running": MODEL_FREE_RUNNING}
TIMER_OFFSET_LIMIT = 0.45
"""Timer offsets are clipped to this fraction of dt."""
FREE_RUNNING_MIN_PERIOD = 0.1
"""Free-running periods are at least this fraction of dt."""


@dataclass(frozen=True)
class Timing:
    """Digital-controller timing effects (see the module docstring); defaults: all off.

    Attributes
    ----------
    jitter : {"none", "uniform", "normal"}
        Distribution of the cycle-time jitter ``eps``.
    jitter_scale : float
        Half-width (uniform) or standard deviation (normal) of ``eps`` [s].
    jitter_model : {"timer", "free_running"}
        Whether ``eps`` offsets the instants from a timer's ticks or lengthens the periods.
    controller_dt : {"nominal", "measured"}
        Whether the controller uses the nominal ``dt`` and ``k dt`` or the measured ones.
    read_latency : float
        Encoder read before the control instant [s], in ``[0, dt)``.
    output_latency : float
        Delay from the control instant to the new PWM output [s], in ``[0, dt)``.
    miss_probability : float
        Probability in ``[0, 1)`` that a cycle is skipped.
    """

    jitter: Literal["none", "uniform", "normal"] = "none"
    jitter_scale: float = 0.0
    jitter_model: Literal["timer", "free_running"] = "timer"
    controller_dt: Literal["nominal", "measured"] = "nominal"
    read_latency: float = 0.0
    output_latency: float = 0.0
    miss_probability: float = 0.0

    def __post_init__(self) -> None:
        check.choice("timing.jitter", self.jitter, JITTER_KINDS)
        check.choice("timing.jitter_model", self.jitter_model, JITTER_MODELS)
        check.choice("timing.controller_dt", self.controller_dt, ("nominal", "measured"))
        for name in ("jitter_scale", "read_latency", "output_latency"):
            check.number(f"timing.{name}", getattr(self, name), ge=0.0)  # s
        check.number("timing.miss_probability", self.miss_probability, ge=0.0, lt=1.0)

    @property
    def active(self) -> bool:
        """Whether any effect is switched on."""
        return self.effects() != {}

    def effects(self) -> dict[str, object]:
        """The effects switched on, by name (empty: the ideal fixed-cycle loop)."""
        out: dict[str, object] = {}
        if self.jitter != "none":
            out.update(jitter=self.jitter, jitter_scale=self.jitter_scale,
                       jitter_model=self.jitter_model)
        if self.controller_dt != "nominal":
            out["controller_dt"] = self.controller_dt
        for name in ("read_latency", "output_latency", "miss_probability"):
            if getattr(self, name) > 0:
                out[name] = getattr(self, name)
        return out

    def check(self, dt: float) -> None:
        """Check the latencies against the control period ``dt`` [s]."""
        for name in ("read_latency", "output_latency"):
            v = getattr(self, name)
            if v >= dt:
                raise ValueError(f"timing.{name} must be shorter than the control period "
                                 f"dt = {dt:g} s, got {v!r}")

    def pack(self, dt_index: int = -1) -> np.ndarray:
        """The loop's ``timing`` array; ``dt_index``: where the controller keeps its ``dt``."""
        a = np.zeros(N_TIMING)
        a[T_JITTER_KIND] = JITTER_KINDS[self.jitter]
        a[T_JITTER_SCALE] = self.jitter_scale
        a[T_JITTER_MODEL] = JITTER_MODELS[self.jitter_model]
        a[T_MEASURED_DT] = 1.0 if self.controller_dt == "measured" else 0.0
        a[T_DT_INDEX] = float(dt_index) if self.controller_dt == "measured" else 0.0
        a[T_READ_LATENCY] = self.read_latency
        a[T_OUTPUT_LATENCY] = self.output_latency
        a[T_MISS_PROBABILITY] = self.miss_probability
        return a


# --- seeded generator of the timing effects (SplitMix64) --------------------------------------
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TIMING_STREAM = np.uint64(0x7431D1C0FFEE)


@njit(cache=True, error_model="numpy")
def rng_seed(state: np.ndarray, seed: int) -> None:
    """Seed the timing generator ``state`` (uint64 array of one entry) from a run's seed."""
    state[0] = np.uint64(seed) ^ _TIMING_STREAM


@njit(cache=True, error_model="numpy")
def rng_uniform(state: np.ndarray) -> float:
    """Next uniform number in [0, 1) of the SplitMix64 generator ``state`` (53 bits)."""
    state[0] += _GOLDEN
    z = state[0]
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * (1.0 / 9007199254740992.0)


@njit(cache=True, error_model="numpy")
def rng_normal(state: np.ndarray) -> float:
    """Next standard normal number (Box-Muller, one of the pair)."""
    u1 = 1.0 - rng_uniform(state)  # (0, 1]
    u2 = rng_uniform(state)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, error_model="numpy")
def draw_jitter(kind: int, scale: float, state: np.ndarray) -> float:
    """One jitter value ``eps`` [s] of the configured distribution (0 for ``JITTER_NONE``)."""
    if kind == JITTER_UNIFORM:
        return scale * (2.0 * rng_uniform(state) - 1.0)
    if kind == JITTER_NORMAL:
        return scale * rng_normal(state)
    return 0.0
