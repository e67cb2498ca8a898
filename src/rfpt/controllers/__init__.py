"""Controllers: RFPT adaptive computed torque for one axis or n joints (four feedback
treatments, two deformation forms) and the baselines."""

from ._adrc import ADRCConfig, adrc_step
from ._api import Controller, ControllerConfig, Fault, controller_joints, controller_kind
from ._common import (
    DIAGNOSTIC_NAMES,
    DIVERGENCE_FAULTS,
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_IMPLAUSIBLE_NOMINAL,
    FAULT_IMPLAUSIBLE_SPACING,
    FAULT_INVALID_PARAMETERS,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_NOMINAL,
    FAULT_NONFINITE_OUTPUT,
    FAULT_REASONS,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    MAX_SUBSTITUTED,
    N_DIAG,
    SPACING_RATIO,
)
from ._ctc import CTCConfig
from ._dispatch import (
    CONTROLLER_ADRC,
    CONTROLLER_PID,
    CONTROLLER_RFPT,
    CONTROLLER_SLOTINE_LI,
    CONTROLLER_SMC,
    controller_applied,
    controller_step,
)
from ._guards import Guards
from ._joints import JointsConfig
from ._pid import PIDConfig, pid_step
from ._rfpt import rfpt_step
from ._rfpt_config import JointRFPTConfig, RFPTConfig, pack_rfpt
from ._rfpt_layout import MAX_JOINTS, VARIANTS, rfpt_initial_state
from ._slotine_li import JointPIDConfig, SlotineLiConfig
from ._smc import SMCConfig, smc_step

__all__ = [
    "ADRCConfig",
    "CONTROLLER_ADRC",
    "CONTROLLER_PID",
    "CONTROLLER_RFPT",
    "CONTROLLER_SLOTINE_LI",
    "CONTROLLER_SMC",
    "CTCConfig",
    "Controller",
    "ControllerConfig",
    "DIAGNOSTIC_NAMES",
    "DIVERGENCE_FAULTS",
    "FAULT_ADAPTATION_OFF",
    "FAULT_DEFORMATION_BOUND",
    "FAULT_DEFORMATION_DIVERGING",
    "FAULT_IMPLAUSIBLE_MEASUREMENT",
    "FAULT_IMPLAUSIBLE_NOMINAL",
    "FAULT_IMPLAUSIBLE_SPACING",
    "FAULT_INVALID_PARAMETERS",
    "FAULT_MEASUREMENT_LOST",
    "FAULT_NONE",
    "FAULT_NONFINITE_MEASUREMENT",
    "FAULT_NONFINITE_NOMINAL",
    "FAULT_NONFINITE_OUTPUT",
    "FAULT_REASONS",
    "FAULT_SATURATED",
    "FAULT_TRACKING_ERROR",
    "Fault",
    "Guards",
    "JointPIDConfig",
    "JointsConfig",
    "JointRFPTConfig",
    "MAX_JOINTS",
    "MAX_SUBSTITUTED",
    "N_DIAG",
    "PIDConfig",
    "RFPTConfig",
    "SMCConfig",
    "SPACING_RATIO",
    "SlotineLiConfig",
    "VARIANTS",
    "adrc_step",
    "controller_applied",
    "controller_joints",
    "controller_kind",
    "controller_step",
    "pack_rfpt",
    "pid_step",
    "rfpt_initial_state",
    "rfpt_step",
    "smc_step",
]
