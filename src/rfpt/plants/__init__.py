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
from ._rigid_body_layout import JOINT_CONTINUOUS, JOINT_PRISMATIC, JOINT_REVOLUTE, MAX_TABLE_JOINTS
from ._rigid_body_model import RigidBodyModel
from ._rigid_body_pinocchio import pinocchio_configuration, table_from_pinocchio, table_of_model
from ._rigid_body_table import RigidBodyTable
from ._rk4_stiffness import (
    RK4_REAL_AXIS_BOUND,
    RK4_STIFFNESS_MARGIN,
    Rk4Stiffness,
    damping_rate,
    rk4_stiffness,
    rk4_substeps_for_rate,
)
from ._rnea import coulomb_shape
from ._urdf import UrdfNote, UrdfRobot, example_robot_data_path, load_urdf, package_folders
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
    "JOINT_CONTINUOUS",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "MAX_TABLE_JOINTS",
    "RK4_REAL_AXIS_BOUND",
    "RK4_STIFFNESS_MARGIN",
    "RigidBodyModel",
    "RigidBodyTable",
    "Rk4Stiffness",
    "UrdfNote",
    "UrdfRobot",
    "coulomb_shape",
    "damping_rate",
    "example_robot_data_path",
    "load_urdf",
    "package_folders",
    "pinocchio_configuration",
    "rk4_stiffness",
    "rk4_substeps_for_rate",
    "table_from_pinocchio",
    "table_of_model",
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
# state sizes (MAX_PLANT_STATE, PLANT_STATE_SIZE).  The rigid-body table's compiled kernels
# (rnea_into, crba_into, forward_dynamics_into and their batches) are in
# rfpt.plants._rigid_body (from rfpt.plants._rnea and rfpt.plants._crba).
