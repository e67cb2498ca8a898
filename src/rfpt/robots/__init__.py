"""Robots: n-joint RFPT control with closed-form, Pinocchio and MuJoCo models (docs/robots.md).

The names of the robot side in one place.  The controller is the one of
``rfpt.controllers`` (``JointController`` is ``rfpt.Controller``, ``JointRFPTConfig`` the
``RFPTConfig`` with the robot defaults), the plants and models live in ``rfpt.plants``,
a robot scenario is an ``rfpt.experiments.Scenario`` whose plant has ``n`` joints
(``load_robot_scenario`` is ``rfpt.load_scenario``), a robot run an ``rfpt.SimulationResult``.
This package adds the benchmark helpers and the arm reproduction.

Pinocchio (``pin``) and MuJoCo (``mujoco``) are the ``robots`` extra; they are imported only
when a ``PinocchioModel`` or a ``MujocoPlant`` is built.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ..analysis._robot_convergence import (
        contracting_gain_limit,
        contraction_matrix,
        convergence_summary,
        model_error_gain_limit,
        response_jacobian,
        rho_along_run,
        spectral_radius,
    )
    from ..controllers import MAX_JOINTS, JointPIDConfig, JointRFPTConfig, SlotineLiConfig
    from ..controllers import Controller as JointController
    from ..experiments import Scenario as RobotScenario
    from ..experiments import load_scenario as load_robot_scenario
    from ..plants._arm2 import Arm2Model, Arm2Parameters, lumped_parameters
    from ..plants._mujoco import MujocoPlant, MujocoWarning
    from ..plants._pinocchio import PinocchioModel, apply_perturbations
    from ..plants._robot_files import ASSETS, asset_path
    from ..plants._robot_plants import Arm2Plant, PinocchioPlant
    from ._loop import (
        CosineTrajectory,
        RobotRun,
        simulate_arm2,
        simulate_arm2_batch,
        simulate_robot,
    )
    from ._tuning import tune_slotine_li

__getattr__, __dir__ = attach(__name__, __file__)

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
    "rho_along_run",
    "simulate_arm2",
    "simulate_arm2_batch",
    "simulate_robot",
    "spectral_radius",
    "tune_slotine_li",
]
