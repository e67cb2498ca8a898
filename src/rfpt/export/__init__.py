"""Embedded realization: C configuration headers, golden vectors and the host build.

``rfpt export c SCENARIO --out DIR`` writes ``rfpt_config.h`` for the portable C controller in
``firmware/`` (and, with ``--golden``, the golden vectors of the scenario's Python run);
``rfpt export fmu SCENARIO --out DIR`` builds the same controller as a co-simulation FMU
(FMI 2 or 3, ``export_fmu``).
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._closed_loop import closed_loop_errors
    from ._entry import EntrySchedule, record_entry_points, replay_calls
    from ._fmu import FMI_VERSIONS, export_fmu
    from ._golden import (
        CALL_COLUMNS,
        CALL_NAMES,
        CALL_START_FROM,
        CALL_START_FROM_PREV,
        CALL_STEP,
        CALL_TIMED,
        INPUT_COLUMNS,
        PWM_TOLERANCE_FLOAT,
        TOLERANCE_DOUBLE,
        TOLERANCE_FLOAT,
        GoldenVectors,
        load_golden,
        record_golden,
        relative_errors,
        save_golden,
    )
    from ._header import (
        DriveSettings,
        c_literal,
        export_c_header,
        fingerprint,
        header_flags,
        packed_parameters,
        render_c_header,
    )
    from ._host import (
        HostBlock,
        HostController,
        HostState,
        ReplayOutput,
        build_host_library,
        firmware_dir,
    )
    from ._scenario import (
        ENTRY_POINT_SCENARIOS,
        HEADER_NAME,
        drive_of,
        export_golden_set,
        export_scenario,
        firmware_scenarios,
        golden_of,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "CALL_COLUMNS",
    "CALL_NAMES",
    "CALL_START_FROM",
    "CALL_START_FROM_PREV",
    "CALL_STEP",
    "CALL_TIMED",
    "ENTRY_POINT_SCENARIOS",
    "EntrySchedule",
    "FMI_VERSIONS",
    "HEADER_NAME",
    "INPUT_COLUMNS",
    "PWM_TOLERANCE_FLOAT",
    "TOLERANCE_DOUBLE",
    "TOLERANCE_FLOAT",
    "DriveSettings",
    "GoldenVectors",
    "HostBlock",
    "HostController",
    "HostState",
    "ReplayOutput",
    "build_host_library",
    "c_literal",
    "closed_loop_errors",
    "drive_of",
    "export_c_header",
    "export_fmu",
    "export_golden_set",
    "export_scenario",
    "fingerprint",
    "header_flags",
    "firmware_dir",
    "firmware_scenarios",
    "golden_of",
    "load_golden",
    "record_entry_points",
    "packed_parameters",
    "record_golden",
    "relative_errors",
    "render_c_header",
    "replay_calls",
    "save_golden",
]
