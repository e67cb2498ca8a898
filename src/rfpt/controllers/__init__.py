"""Controllers: RFPT adaptive computed torque (four feedback treatments) and baselines."""

from ._adrc import ADRCConfig, adrc_step
from ._api import Controller, ControllerConfig, Fault, controller_kind, register_controller
from ._common import (
    DIAGNOSTIC_NAMES,
    DIVERGENCE_FAULTS,
    FAULT_ADAPTATION_OFF,
    FAULT_DEFORMATION_BOUND,
    FAULT_DEFORMATION_DIVERGING,
    FAULT_IMPLAUSIBLE_MEASUREMENT,
    FAULT_INVALID_PARAMETERS,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    FAULT_REASONS,
    FAULT_SATURATED,
    FAULT_TRACKING_ERROR,
    MAX_SUBSTITUTED,
    N_DIAG,
)
from ._ctc import CTCConfig
from ._dispatch import (
    CONTROLLER_ADRC,
    CONTROLLER_PID,
    CONTROLLER_RFPT,
    CONTROLLER_SMC,
    controller_applied,
    controller_step,
)
from ._guards import Guards
from ._pid import PIDConfig, pid_step
from ._rfpt import VARIANTS, RFPTConfig, pack_rfpt, rfpt_initial_state, rfpt_step
from ._smc import SMCConfig, smc_step

__all__ = [
    "ADRCConfig",
    "CONTROLLER_ADRC",
    "CONTROLLER_PID",
    "CONTROLLER_RFPT",
    "CONTROLLER_SMC",
    "PIDConfig",
    "SMCConfig",
    "adrc_step",
    "pid_step",
    "smc_step",
    "CTCConfig",
    "Controller",
    "ControllerConfig",
    "DIAGNOSTIC_NAMES",
    "DIVERGENCE_FAULTS",
    "FAULT_ADAPTATION_OFF",
    "FAULT_DEFORMATION_BOUND",
    "FAULT_DEFORMATION_DIVERGING",
    "FAULT_IMPLAUSIBLE_MEASUREMENT",
    "FAULT_INVALID_PARAMETERS",
    "FAULT_MEASUREMENT_LOST",
    "FAULT_NONE",
    "FAULT_NONFINITE_MEASUREMENT",
    "FAULT_NONFINITE_OUTPUT",
    "FAULT_REASONS",
    "FAULT_SATURATED",
    "FAULT_TRACKING_ERROR",
    "MAX_SUBSTITUTED",
    "Fault",
    "Guards",
    "N_DIAG",
    "RFPTConfig",
    "VARIANTS",
    "controller_kind",
    "controller_applied",
    "controller_step",
    "pack_rfpt",
    "register_controller",
    "rfpt_initial_state",
    "rfpt_step",
]
