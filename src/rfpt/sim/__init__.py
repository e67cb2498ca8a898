"""Sampled-data simulation: plants, sensor, actuator, timing, faults, single runs
(``simulate``) and batches (``simulate_batch``), and their results."""

from ._batch import BatchResult, RunSpec, simulate_batch
from ._faults import FAULT_KINDS, FaultError, Faults, InjectedFault
from ._faults import N_FAULT_FIELDS as N_FAULT_FIELDS
from ._kernel import closed_loop as closed_loop
from ._loop import LOG_COLUMNS
from ._loop import N_LOG as N_LOG
from ._loop import N_METRICS as N_METRICS
from ._loop import N_TIMING as N_TIMING
from ._loop import measure as measure
from ._loop import saturate as saturate
from ._plant import Plant, arm2_plant, dc_motor_plant, table_plant, van_der_pol_plant
from ._result import COLUMN_DOCS, COLUMNS, FaultEvent, Metrics, SimulationResult
from ._result import metrics_from_array as metrics_from_array
from ._sensor_actuator import Actuator, Sensor
from ._simulate import controller_dt_index as controller_dt_index
from ._simulate import simulate
from ._timing import Timing
from ._trajectory import Trajectory
from ._trajectory import nominal as nominal

__all__ = [
    "Actuator",
    "BatchResult",
    "COLUMNS",
    "COLUMN_DOCS",
    "FAULT_KINDS",
    "FaultError",
    "FaultEvent",
    "Faults",
    "InjectedFault",
    "LOG_COLUMNS",
    "Metrics",
    "Plant",
    "RunSpec",
    "Sensor",
    "SimulationResult",
    "Timing",
    "Trajectory",
    "arm2_plant",
    "dc_motor_plant",
    "simulate",
    "simulate_batch",
    "table_plant",
    "van_der_pol_plant",
]
# Also importable here for rfpt's own use, not public API: closed_loop, measure, saturate,
# nominal, N_LOG, N_METRICS, N_TIMING, N_FAULT_FIELDS, controller_dt_index, metrics_from_array.
