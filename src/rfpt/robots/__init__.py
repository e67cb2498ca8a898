"""Robots: n-joint RFPT control with closed-form, Pinocchio and MuJoCo models (docs/robots.md)."""

from ._arm2 import Arm2Model, Arm2Parameters, lumped_parameters
from ._controller import MAX_JOINTS, JointController, JointRFPTConfig, joint_rfpt_step

__all__ = [
    "MAX_JOINTS",
    "Arm2Model",
    "Arm2Parameters",
    "JointController",
    "JointRFPTConfig",
    "joint_rfpt_step",
    "lumped_parameters",
]
