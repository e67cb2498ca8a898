"""Fault report: a scenario under injected sensor, actuator and timing faults (``rfpt faults``).

>>> from rfpt.faults import fault_table                      # doctest: +SKIP
>>> rows, notes = fault_table(load_scenario("motor_double_compartment"))  # doctest: +SKIP
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._report import write_fault_report
    from ._table import (
        BAND_FACTOR,
        FLAG_WINDOW,
        MIN_HOLD,
        SEVERITIES,
        VARIANTS,
        FaultCase,
        evaluate,
        fault_cases,
        fault_table,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = ["BAND_FACTOR", "FLAG_WINDOW", "MIN_HOLD", "SEVERITIES", "VARIANTS", "FaultCase",
           "evaluate", "fault_cases", "fault_table", "write_fault_report"]
