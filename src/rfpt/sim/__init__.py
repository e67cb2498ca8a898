"""Sampled-data simulation: the compiled closed loop, its inputs and its results."""

from ._faults import FAULT_KINDS, N_FAULT_FIELDS, FaultError, Faults, InjectedFault
from ._kernel import closed_loop
from ._loop import LOG_COLUMNS, N_LOG, N_METRICS, N_TIMING, measure, saturate
from ._result import COLUMN_DOCS, COLUMNS, FaultEvent, Metrics, SimulationResult, metrics_from_array
from ._simulate import (
    Actuator,
    Plant,
    Sensor,
    controller_dt_index,
    dc_motor_plant,
    simulate,
    van_der_pol_plant,
)
from ._timing import Timing
from ._trajectory import Trajectory, nominal

__all__ = [
    "Actuator",
    "COLUMNS",
    "COLUMN_DOCS",
    "FAULT_KINDS",
    "FaultError",
    "Faults",
    "InjectedFault",
    "N_FAULT_FIELDS",
    "FaultEvent",
    "LOG_COLUMNS",
    "Metrics",
    "N_LOG",
    "N_METRICS",
    "N_TIMING",
    "Plant",
    "Sensor",
    "SimulationResult",
    "Timing",
    "Trajectory",
    "controller_dt_index",
    "dc_motor_plant",
    "closed_loop",
    "measure",
    "nominal",
    "saturate",
    "simulate",
    "metrics_from_array",
    "van_der_pol_plant",
]
