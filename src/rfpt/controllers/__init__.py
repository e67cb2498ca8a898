"""Controllers: RFPT adaptive computed torque (three feedback treatments) and baselines."""

from ._api import Controller, ControllerConfig, Fault, controller_kind, register_controller
from ._common import (
    DIAGNOSTIC_NAMES,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_OUTPUT,
    FAULT_REASONS,
    MAX_SUBSTITUTED,
    N_DIAG,
)
from ._ctc import CTCConfig
from ._dispatch import CONTROLLER_RFPT, controller_step
from ._rfpt import VARIANTS, RFPTConfig, pack_rfpt, rfpt_initial_state, rfpt_step

__all__ = [
    "CONTROLLER_RFPT",
    "CTCConfig",
    "Controller",
    "ControllerConfig",
    "DIAGNOSTIC_NAMES",
    "FAULT_MEASUREMENT_LOST",
    "FAULT_NONE",
    "FAULT_NONFINITE_MEASUREMENT",
    "FAULT_NONFINITE_OUTPUT",
    "FAULT_REASONS",
    "MAX_SUBSTITUTED",
    "Fault",
    "N_DIAG",
    "RFPTConfig",
    "VARIANTS",
    "controller_kind",
    "controller_step",
    "pack_rfpt",
    "register_controller",
    "rfpt_initial_state",
    "rfpt_step",
]
