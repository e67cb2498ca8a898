"""Robots: n-joint RFPT control with closed-form, Pinocchio and MuJoCo models (docs/robots.md).

The controller is the one of :mod:`rfpt.controllers` (``JointController`` is
``rfpt.Controller``, ``JointRFPTConfig`` the ``RFPTConfig`` with the robot defaults); this
package holds the robot plants, models, scenarios and reproductions.

Pinocchio (``pin``) and MuJoCo (``mujoco``) are the ``robots`` extra; they are imported only
when a :class:`PinocchioModel` or a :class:`MujocoPlant` is built.
"""

from ..controllers import MAX_JOINTS, JointPIDConfig, JointRFPTConfig, SlotineLiConfig
from ..controllers import Controller as JointController
from ..plants._arm2 import Arm2Model, Arm2Parameters, lumped_parameters
from ._assets import ASSETS, asset_path
from ._convergence import (
    contracting_gain_limit,
    contraction_matrix,
    convergence_summary,
    model_error_gain_limit,
    response_jacobian,
    rho_along_run,
    spectral_radius,
)
from ._loop import (
    Arm2Plant,
    CosineTrajectory,
    PinocchioPlant,
    RobotRun,
    simulate_arm2,
    simulate_arm2_batch,
    simulate_robot,
)
from ._mujoco import MujocoPlant, MujocoWarning
from ._pinocchio import PinocchioModel, apply_perturbations
from ._scenario import RobotScenario, load_robot_scenario, robot_scenario_from_dict
from ._tuning import tune_slotine_li

__all__ = [
    "ASSETS",
    "MAX_JOINTS",
    "Arm2Model",
    "Arm2Parameters",
    "Arm2Plant",
    "CosineTrajectory",
    "JointController",
    "JointPIDConfig",
    "JointRFPTConfig",
    "MujocoPlant",
    "MujocoWarning",
    "PinocchioModel",
    "PinocchioPlant",
    "RobotRun",
    "RobotScenario",
    "SlotineLiConfig",
    "apply_perturbations",
    "asset_path",
    "contracting_gain_limit",
    "contraction_matrix",
    "convergence_summary",
    "load_robot_scenario",
    "lumped_parameters",
    "model_error_gain_limit",
    "response_jacobian",
    "robot_scenario_from_dict",
    "rho_along_run",
    "simulate_arm2",
    "simulate_arm2_batch",
    "simulate_robot",
    "spectral_radius",
    "tune_slotine_li",
]
