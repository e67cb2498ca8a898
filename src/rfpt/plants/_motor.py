"""DC gear motor behind an H-bridge, with an optional spring load (paper §4.2, Table 2).

The experiment's FIT0185 12 V gear motor (1:131) is modelled at the **output shaft**; the
plant's input is the signed 8-bit PWM duty ``u`` that the drive of eq. 34 produces (see
``rfpt.plants.pwm_signed``).  A BTS7960-like H-bridge from a supply ``U_s`` averages the
PWM to the armature voltage (the PWM period, tens of microseconds, is far below every time
constant here)::

    v = U_s * u / u_max                                         (averaged H-bridge)
    i = (v - k_e w) / R                      quasi-static current (L = 0), or
    L di/dt = v - R i - k_e w                with the armature inductance
    J dw/dt = k_t i - b w - T_c tanh(w / w_c) - k_spring (q - q_rest)
    dq/dt = w

``q`` [rad] and ``w`` [rad/s] are the output angle and speed, ``i`` [A] the armature
current.  ``k_e`` [V s/rad] and ``k_t`` [N m/A] are the back-EMF and torque constants
reflected to the output shaft (``k_t < k_e`` because the gearbox loses torque: their ratio is
the gearbox efficiency), ``J`` [kg m^2] the rotor inertia times the squared gear ratio plus
the load's inertia, ``b`` [N m s/rad] viscous and ``T_c`` [N m] Coulomb friction.  The
Coulomb term is smoothed by ``tanh(w / w_c)`` so that the right-hand side is smooth for RK4
(a sign function would make RK4 chatter around ``w = 0``); below ``|w| ~ w_c`` it acts like
a viscous friction ``T_c / w_c``.  Stiction (break-away torque above ``T_c``) is not modelled.

The spring of §4.2 (k = 0.822 N/mm) acts on a lever arm ``r`` on the shaft; for the small
angles of the experiment it is linearized to a torsional stiffness ``k_spring = k r^2``
[N m/rad].

Parameters come from the datasheet (Table 2) through ``derive_motor_parameters`` for a
linear motor at the rated voltage: ``R = U_N / I_s``, ``k_e = (U_N - R I_0) / w_0``,
``k_t = T_s / I_s`` (at stall the smooth friction vanishes), and the no-load friction torque
``k_t I_0`` split into a Coulomb part (fraction ``coulomb_fraction``) and a viscous part at
``w_0``.  By construction the model then runs at exactly the datasheet's no-load speed and
current, and delivers its stall torque at its stall current.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

# --- flat parameter layout of the compiled plant ---------------------------------------------
MP_RESISTANCE = 0
MP_INDUCTANCE = 1
MP_BACK_EMF = 2
MP_TORQUE_CONSTANT = 3
MP_INERTIA = 4
MP_VISCOUS = 5
MP_COULOMB = 6
MP_COULOMB_SPEED = 7
MP_SPRING = 8
MP_SPRING_REST = 9
MP_SUPPLY = 10
MP_PWM_MAX = 11
N_MOTOR_PARAMS = 12

KG_CM = 9.80665e-2
"""One kilogram-force centimetre in N m (the datasheet's torque unit)."""
RPM = 2.0 * math.pi / 60.0
"""One revolution per minute in rad/s."""


class MotorDatasheet(NamedTuple):
    """Manufacturer's values of a gear motor, SI (paper Table 2 for the FIT0185).

    Attributes
    ----------
    rated_voltage : float
        Operating voltage ``U_N`` [V].
    no_load_speed : float
        Output no-load speed ``w_0`` at ``U_N`` [rad/s].
    no_load_current : float
        No-load current ``I_0`` [A].
    stall_torque : float
        Output stall torque ``T_s`` at ``U_N`` [N m].
    stall_current : float
        Stall current ``I_s`` [A].
    gear_ratio : float
        Motor revolutions per output revolution.
    """

    rated_voltage: float
    no_load_speed: float
    no_load_current: float
    stall_torque: float
    stall_current: float
    gear_ratio: float


FIT0185 = MotorDatasheet(rated_voltage=12.0, no_load_speed=83.0 * RPM, no_load_current=0.350,
                         stall_torque=45.0 * KG_CM, stall_current=7.0, gear_ratio=131.0)
"""Table 2: FIT0185 12 V gear motor (83 RPM, 350 mA, 45 kg cm, 7 A, 1:131)."""


class MotorParameters(NamedTuple):
    """Parameters of the motor model at the output shaft (SI), see the module docstring."""

    resistance: float
    """Armature resistance ``R`` [ohm]."""
    inductance: float
    """Armature inductance ``L`` [H]; 0: quasi-static current."""
    back_emf_constant: float
    """``k_e`` at the output shaft [V s/rad]."""
    torque_constant: float
    """``k_t`` at the output shaft [N m/A] (includes the gearbox efficiency)."""
    inertia: float
    """Total inertia at the output shaft ``J`` [kg m^2]."""
    viscous_friction: float
    """``b`` [N m s/rad]."""
    coulomb_friction: float
    """``T_c`` [N m]."""
    coulomb_speed: float
    """Smoothing speed ``w_c`` of the Coulomb friction [rad/s]."""
    spring_stiffness: float
    """Torsional stiffness of the load ``k_spring`` [N m/rad]; 0: unloaded."""
    spring_rest_angle: float
    """Angle at which the spring exerts no torque [rad]."""
    supply_voltage: float
    """H-bridge supply ``U_s`` [V]."""
    pwm_max: float
    """Full-scale PWM duty (255 for 8 bit, eq. 34)."""

    def pack(self) -> np.ndarray:
        """The flat parameter array of the compiled plant (layout ``MP_*``)."""
        return np.array(self, dtype=float)


def torsional_stiffness(spring_rate: float, lever_arm: float) -> float:
    """Torsional stiffness [N m/rad] of a linear spring ``spring_rate`` [N/m] on a lever arm
    ``lever_arm`` [m], linearized for small angles: ``k r^2``."""
    return spring_rate * lever_arm * lever_arm


def derive_motor_parameters(datasheet: MotorDatasheet = FIT0185, *, rotor_inertia: float,
                            load_inertia: float = 0.0, inductance: float = 0.0,
                            coulomb_fraction: float = 0.5, coulomb_speed: float = 0.02,
                            spring_stiffness: float = 0.0, spring_rest_angle: float = 0.0,
                            supply_voltage: float | None = None,
                            pwm_max: float = 255.0) -> MotorParameters:
    """Motor model parameters from a datasheet (linear motor at the rated voltage).

    Parameters
    ----------
    datasheet : MotorDatasheet
        Default: the FIT0185 of Table 2.
    rotor_inertia : float
        Motor-side rotor inertia [kg m^2]; reflected to the output by ``gear_ratio**2``.
    load_inertia : float
        Inertia of the gearbox output, hub and load at the output shaft [kg m^2].
    inductance : float
        Armature inductance [H] (0: quasi-static current).
    coulomb_fraction : float
        Share of the no-load friction torque ``k_t I_0`` that is Coulomb friction, in [0, 1];
        the rest is viscous at the no-load speed.
    coulomb_speed : float
        Smoothing speed ``w_c`` of the Coulomb friction [rad/s], > 0.
    spring_stiffness : float
        Torsional load stiffness [N m/rad] (see ``torsional_stiffness``).
    spring_rest_angle : float
        Angle of zero spring torque [rad].
    supply_voltage : float, optional
        H-bridge supply [V]; default: the rated voltage.
    pwm_max : float
        Full-scale duty.

    Raises
    ------
    ValueError
        If a value is out of range or the datasheet is inconsistent (``k_e <= 0``).
    """
    ds = datasheet
    for name in ds._fields:
        v = getattr(ds, name)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"datasheet.{name} must be a finite number > 0, got {v!r}")
    if ds.no_load_current >= ds.stall_current:
        raise ValueError(f"datasheet.no_load_current must be < stall_current "
                         f"({ds.stall_current!r} A), got {ds.no_load_current!r}")
    checks = (("rotor_inertia", rotor_inertia, False), ("load_inertia", load_inertia, True),
              ("inductance", inductance, True), ("coulomb_speed", coulomb_speed, False),
              ("spring_stiffness", spring_stiffness, True), ("pwm_max", pwm_max, False))
    for name, v, zero_ok in checks:
        if not (math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
            raise ValueError(f"{name} must be a finite number {'>=' if zero_ok else '>'} 0, "
                             f"got {v!r}")
    if not (0.0 <= coulomb_fraction <= 1.0):
        raise ValueError(f"coulomb_fraction must be in [0, 1], got {coulomb_fraction!r}")
    supply = ds.rated_voltage if supply_voltage is None else supply_voltage
    if not (math.isfinite(supply) and supply > 0):
        raise ValueError(f"supply_voltage must be a finite number > 0 [V], got {supply!r}")
    resistance = ds.rated_voltage / ds.stall_current
    k_e = (ds.rated_voltage - resistance * ds.no_load_current) / ds.no_load_speed
    k_t = ds.stall_torque / ds.stall_current
    friction_no_load = k_t * ds.no_load_current
    t_c = coulomb_fraction * friction_no_load
    # tanh(w0 / wc) is not exactly 1: put the remainder into the viscous part so that the
    # friction at the no-load speed is exactly k_t I_0.
    b = (friction_no_load - t_c * math.tanh(ds.no_load_speed / coulomb_speed)) / \
        ds.no_load_speed
    inertia = rotor_inertia * ds.gear_ratio**2 + load_inertia
    return MotorParameters(resistance=resistance, inductance=inductance, back_emf_constant=k_e,
                           torque_constant=k_t, inertia=inertia, viscous_friction=b,
                           coulomb_friction=t_c, coulomb_speed=coulomb_speed,
                           spring_stiffness=spring_stiffness,
                           spring_rest_angle=spring_rest_angle, supply_voltage=supply,
                           pwm_max=pwm_max)


# --- the equations (compiled) -----------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def bridge_voltage(p: np.ndarray, duty: float) -> float:
    """Average armature voltage [V] of the H-bridge for a signed duty: ``U_s duty / u_max``."""
    return p[MP_SUPPLY] * duty / p[MP_PWM_MAX]


@njit(cache=True, error_model="numpy")
def quasi_static_current(p: np.ndarray, voltage: float, speed: float) -> float:
    """Armature current [A] with the inductance neglected: ``(v - k_e w) / R``."""
    return (voltage - p[MP_BACK_EMF] * speed) / p[MP_RESISTANCE]


@njit(cache=True, error_model="numpy")
def current_rate(p: np.ndarray, voltage: float, speed: float, current: float) -> float:
    """``di/dt`` [A/s] of the armature circuit: ``(v - R i - k_e w) / L``."""
    return (voltage - p[MP_RESISTANCE] * current - p[MP_BACK_EMF] * speed) / p[MP_INDUCTANCE]


@njit(cache=True, error_model="numpy")
def friction_torque(p: np.ndarray, speed: float) -> float:
    """Friction torque [N m] at the output: ``b w + T_c tanh(w / w_c)`` (smoothed Coulomb)."""
    return p[MP_VISCOUS] * speed + p[MP_COULOMB] * math.tanh(speed / p[MP_COULOMB_SPEED])


@njit(cache=True, error_model="numpy")
def spring_torque(p: np.ndarray, angle: float) -> float:
    """Restoring torque [N m] of the linearized spring load: ``k_spring (q - q_rest)``."""
    return p[MP_SPRING] * (angle - p[MP_SPRING_REST])


@njit(cache=True, error_model="numpy")
def shaft_acceleration(p: np.ndarray, angle: float, speed: float, current: float) -> float:
    """Output-shaft acceleration [rad/s^2]: ``(k_t i - friction - spring) / J``."""
    return (p[MP_TORQUE_CONSTANT] * current - friction_torque(p, speed)
            - spring_torque(p, angle)) / p[MP_INERTIA]


@njit(cache=True, error_model="numpy", inline="always")
def motor_rhs(p: np.ndarray, inductive: bool, angle: float, speed: float, current: float,
              duty: float) -> tuple[float, float, float]:
    """State derivative of the motor under a held duty: ``(dq, dw, di)``.

    State ``[q, w]`` with the quasi-static current (``L = 0``, ``di`` returned as 0) or
    ``[q, w, i]`` (``inductive``).
    """
    v = bridge_voltage(p, duty)
    if inductive:
        return (speed, shaft_acceleration(p, angle, speed, current),
                current_rate(p, v, speed, current))
    return speed, shaft_acceleration(p, angle, speed, quasi_static_current(p, v, speed)), 0.0
