"""PWM drive mapping of the DC motor experiment (eq. 34).

The quasi model-free controller's output ``Q`` (eq. 33) becomes an 8-bit duty ``min(|Q|, 255)``
with direction ``sign(Q)``; ``polarity`` (+1 or -1) says whether a positive command drives the
motor in the positive direction (docs/conventions.md §3.8).
"""

from __future__ import annotations

import math

from numba import njit

PWM_MAX = 255
"""Largest duty of an 8-bit PWM (eq. 34)."""


@njit(cache=True, error_model="numpy")
def pwm_duty(q_cmd: float, pwm_max: float) -> float:
    """Duty of eq. 34: ``min(|Q|, pwm_max)`` truncated to a whole count (0 for a NaN command)."""
    if not math.isfinite(q_cmd):
        return 0.0 if math.isnan(q_cmd) else pwm_max
    return math.floor(min(abs(q_cmd), pwm_max))


@njit(cache=True, error_model="numpy")
def pwm_signed(q_cmd: float, pwm_max: float, polarity: float) -> float:
    """Signed duty ``polarity * sign(Q) * pwm_duty(Q)`` in ``[-pwm_max, pwm_max]`` (eq. 34)."""
    if math.isnan(q_cmd):
        return 0.0
    sign = 1.0 if q_cmd >= 0.0 else -1.0
    return polarity * sign * pwm_duty(q_cmd, pwm_max)
