"""Plants: the controlled systems and the approximate models the controllers use."""

from ._dispatch import (
    MAX_PLANT_STATE,
    MODEL_AFFINE,
    MODEL_VAN_DER_POL,
    PLANT_DC_MOTOR,
    PLANT_DC_MOTOR_INDUCTIVE,
    PLANT_STATE_SIZE,
    PLANT_VAN_DER_POL,
    inverse_model,
    plant_derivative,
    rk4_step,
)
from ._drive import PWM_MAX, pwm_duty, pwm_signed
from ._motor import (
    FIT0185,
    KG_CM,
    RPM,
    MotorDatasheet,
    MotorParameters,
    derive_motor_parameters,
    steady_state,
    torsional_stiffness,
)
from ._vdp import (
    PAPER_APPROXIMATE,
    PAPER_EXACT,
    VanDerPolParams,
    van_der_pol_acceleration,
    van_der_pol_inverse,
)

__all__ = [
    "FIT0185",
    "KG_CM",
    "RPM",
    "MotorDatasheet",
    "MotorParameters",
    "PLANT_DC_MOTOR",
    "PLANT_DC_MOTOR_INDUCTIVE",
    "derive_motor_parameters",
    "steady_state",
    "torsional_stiffness",
    "MAX_PLANT_STATE",
    "MODEL_AFFINE",
    "MODEL_VAN_DER_POL",
    "PAPER_APPROXIMATE",
    "PWM_MAX",
    "PAPER_EXACT",
    "PLANT_STATE_SIZE",
    "PLANT_VAN_DER_POL",
    "VanDerPolParams",
    "inverse_model",
    "plant_derivative",
    "pwm_duty",
    "pwm_signed",
    "rk4_step",
    "van_der_pol_acceleration",
    "van_der_pol_inverse",
]
