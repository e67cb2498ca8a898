"""Open-loop checks of the DC motor model against its datasheet (steady speed, current,
torque), integrated with the plant dispatch.

Kept apart from ``rfpt.plants._motor`` so that the dispatch (which calls the motor's
right-hand side) and the motor model do not import each other.
"""

from __future__ import annotations

import numpy as np

from ._dispatch import PLANT_DC_MOTOR, PLANT_DC_MOTOR_INDUCTIVE, rk4_step
from ._motor import MotorParameters, bridge_voltage, quasi_static_current


# --- checks against the datasheet (open loop) -------------------------------------------------
def steady_state(params: MotorParameters, duty: float, *, blocked: bool = False,
                 duration: float = 3.0, h: float = 2.5e-4) -> dict[str, float]:
    """Run the motor open loop at a constant duty until it settles (the plant's own RK4).

    Parameters
    ----------
    params : MotorParameters
    duty : float
        Signed PWM duty held (``pwm_max``: full supply voltage).
    blocked : bool
        Hold the shaft at rest at the spring's rest angle (a stall test).
    duration, h : float
        Simulated time and RK4 step [s].

    Returns
    -------
    dict
        ``speed`` [rad/s], ``current`` [A] and ``torque`` [N m], the motor's electromagnetic
        output torque ``k_t i`` (at stall: the stall torque).
    """
    p = params.pack()
    inductive = params.inductance > 0
    kind = PLANT_DC_MOTOR_INDUCTIVE if inductive else PLANT_DC_MOTOR
    x = np.zeros(3 if inductive else 2)
    x[0] = params.spring_rest_angle
    for j in range(int(round(duration / h))):
        rk4_step(kind, p, x, float(duty), j * h, h)
        if blocked:
            x[0] = params.spring_rest_angle
            x[1] = 0.0
    v = bridge_voltage(p, float(duty))
    i = x[2] if inductive else quasi_static_current(p, v, x[1])
    return {"speed": float(x[1]), "current": float(i),
            "torque": float(params.torque_constant * i)}
