"""Plants: the controlled systems and the approximate models the controllers use."""

from ._dispatch import MAX_PLANT_STATE as MAX_PLANT_STATE
from ._dispatch import (
    MODEL_AFFINE,
    MODEL_VAN_DER_POL,
    PLANT_DC_MOTOR,
    PLANT_DC_MOTOR_INDUCTIVE,
    PLANT_VAN_DER_POL,
)
from ._dispatch import PLANT_STATE_SIZE as PLANT_STATE_SIZE
from ._dispatch import inverse_model as inverse_model
from ._dispatch import inverse_model_at as inverse_model_at
from ._dispatch import model_acceleration_at as model_acceleration_at
from ._dispatch import plant_derivative as plant_derivative
from ._dispatch import rk4_step as rk4_step
from ._dispatch import rk4_steps as rk4_steps
from ._drive import PWM_MAX, pwm_duty, pwm_signed
from ._model import Model
from ._motor import (
    FIT0185,
    KG_CM,
    RPM,
    MotorDatasheet,
    MotorParameters,
    derive_motor_parameters,
    torsional_stiffness,
)
from ._motor_checks import steady_state
from ._user import (
    FORM_IN_PLACE,
    FORM_RETURNING,
    PLANT_COMPILED,
    PLANT_PYTHON,
    PLANT_STEPPER,
    Stepper,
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
    "FORM_IN_PLACE",
    "FORM_RETURNING",
    "KG_CM",
    "MODEL_AFFINE",
    "MODEL_VAN_DER_POL",
    "PAPER_APPROXIMATE",
    "PAPER_EXACT",
    "PLANT_COMPILED",
    "PLANT_DC_MOTOR",
    "PLANT_DC_MOTOR_INDUCTIVE",
    "PLANT_PYTHON",
    "PLANT_STEPPER",
    "PLANT_VAN_DER_POL",
    "PWM_MAX",
    "RPM",
    "Model",
    "MotorDatasheet",
    "MotorParameters",
    "Stepper",
    "VanDerPolParams",
    "derive_motor_parameters",
    "pwm_duty",
    "pwm_signed",
    "steady_state",
    "torsional_stiffness",
    "van_der_pol_acceleration",
    "van_der_pol_inverse",
]
# Also importable here for rfpt's own use, not public API: the compiled dispatch
# (plant_derivative, rk4_step, rk4_steps, inverse_model, inverse_model_at) and the built-in
# state sizes (MAX_PLANT_STATE, PLANT_STATE_SIZE).
