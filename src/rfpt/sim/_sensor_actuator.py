"""The sensor and the actuator of a simulation: ``Sensor`` (seeded noise, quantum) with the
noise bound that keeps eq. 32b finite, and ``Actuator`` (limits, the PWM drive of eq. 34)."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from .. import _validate as check

__all__ = ["NOISE_Z_MAX", "Actuator", "Sensor", "max_noise_sigma"]


NOISE_Z_MAX = 40.0
"""Bound on the magnitude of one standard normal sample of the sensor noise (float64
generators never reach it: P(|z| > 40) < 1e-348)."""


def max_noise_sigma(dt: float) -> float:
    """Largest sensor noise sigma whose samples keep eq. 32b finite: the second backward
    difference of the noise, at most ``4 * NOISE_Z_MAX * sigma / dt**2``, below the largest
    float (``dt`` the control period [s])."""
    return sys.float_info.max / (4.0 * NOISE_Z_MAX) * dt * dt


@dataclass(frozen=True)
class Sensor:
    """Position sensor: seeded Gaussian noise (``noise_sigma``, position units) and an optional
    quantum (encoder resolution, position units per count; 0: none)."""

    noise_sigma: float = 0.0
    quantum: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise_sigma", "quantum"):
            check.number(f"sensor.{name}", getattr(self, name), ge=0.0)

    def pack(self) -> np.ndarray:
        return np.array([self.noise_sigma, self.quantum], dtype=float)


@dataclass(frozen=True)
class Actuator:
    """Actuator on the controller output: limits, and optionally the PWM drive of eq. 34.

    Attributes
    ----------
    u_min, u_max : float
        Limits on the command (the plant receives the clipped value).
    pwm_max : float
        0: no PWM drive.  > 0: the clipped command becomes the signed whole duty
        ``polarity * sign(Q) * min(|Q|, pwm_max)`` of eq. 34 (255 for 8 bit), which the plant
        receives (e.g. a DC motor behind an H-bridge).
    polarity : float
        +1: a positive command drives the plant positively; -1: reversed (docs/conventions.md §3.8).
    dead_band : float
        Duty counts below which the drive outputs nothing (0: none).
    """

    u_min: float = -math.inf
    u_max: float = math.inf
    pwm_max: float = 0.0
    polarity: float = 1.0
    dead_band: float = 0.0

    def __post_init__(self) -> None:
        if not (self.u_min < self.u_max):
            raise ValueError(f"actuator: u_min must be < u_max, got {self.u_min!r}, "
                             f"{self.u_max!r}")
        check.number("actuator.pwm_max", self.pwm_max, ge=0.0)
        check.sign("actuator.polarity", self.polarity)
        check.number("actuator.dead_band", self.dead_band, ge=0.0, le=self.pwm_max)

    def pack(self) -> np.ndarray:
        return np.array([self.u_min, self.u_max, self.pwm_max, self.polarity, self.dead_band],
                        dtype=float)
