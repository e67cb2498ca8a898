"""Identification from a log (docs/logs.md): one-axis models (affine with friction, the van der
Pol of eq. 31, the DC motor) and robots (Pinocchio's joint-torque regressor with friction and
armature, base parameters, physically consistent values), the sensor noise, the timing and the
transport delay; the identified scenario.

Pinocchio is the ``robots`` extra, imported only for robots.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._axis import AxisIdentification, identify_axis
    from ._excitation import FourierTrajectory, excitation_trajectory
    from ._lsq import LinearFit, RankDeficient, linear_fit
    from ._model_error import ModelErrorEstimate, estimate_model_error
    from ._models import (
        COULOMB_SPEED,
        MODEL_COLUMNS,
        affine_friction_inverse,
        affine_friction_rhs,
        motor_pwm_inverse,
        regressor,
    )
    from ._robot import (
        BaseParameters,
        IdentifiedRobotModel,
        RobotIdentification,
        RobotRegressor,
        base_parameters,
        identify_robot,
    )
    from ._signals import Filtered, Noise, filtered_signals, sensor_noise
    from ._write import axis_scenario, identified_urdf, robot_scenario

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "COULOMB_SPEED",
    "MODEL_COLUMNS",
    "AxisIdentification",
    "BaseParameters",
    "Filtered",
    "FourierTrajectory",
    "IdentifiedRobotModel",
    "LinearFit",
    "ModelErrorEstimate",
    "Noise",
    "RankDeficient",
    "RobotIdentification",
    "RobotRegressor",
    "affine_friction_inverse",
    "affine_friction_rhs",
    "axis_scenario",
    "base_parameters",
    "estimate_model_error",
    "excitation_trajectory",
    "filtered_signals",
    "identified_urdf",
    "identify_axis",
    "identify_robot",
    "linear_fit",
    "motor_pwm_inverse",
    "regressor",
    "robot_scenario",
    "sensor_noise",
]
