"""Guard calibration: every runtime-guard bound from the healthy runs of a scenario.

``rfpt calibrate SCENARIO.toml --seeds N --out DIR`` runs the healthy scenario over ``N``
seeds in the batch engine, takes each guarded signal's extreme over every cycle of every seed,
applies the stated margin (``RULES``) and writes the scenario back with a
``[controller.guards]`` table whose comments say how each bound was derived, plus
``calibration.json`` (docs/guards.md, "Calibrated guards").

``rfpt setup SCENARIO --out DIR`` picks a robot's per-joint Lambda, tau, tau_acc and the variant
within its torque limits from the noise-propagation equation (``noise_gains``,
``noise_torque``; docs/robots.md §5) and writes the scenario with them; with ``--log LOG`` or
``--probe SECONDS`` it ranks under the per-joint model error identified from a recorded run
(``model_error_from_log``, ``probe_run``).
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._calibrate import (
        CALIBRATION_SEEDS_START,
        DEFORMATION_MARGIN,
        ERROR_MARGIN,
        GROWTH_CYCLES,
        GROWTH_FLOOR_FRACTION,
        JUMP_MARGIN,
        REARM_TIME_CONSTANTS,
        RULES,
        SATURATED_CYCLES_MIN,
        U_MARGIN,
        Calibration,
        calibrate,
        guards_table,
        write_calibration,
    )
    from ._setup import (
        DESIGN_MARGIN,
        MODEL_ERROR,
        PEAK_TORQUE_SHARE,
        SATURATION_WARN_SHARE,
        SETUP_RULE,
        TORQUE_SHARE,
        JointLoop,
        SetupResult,
        loop_matrices,
        noise_gains,
        noise_statistics,
        noise_torque,
        peak_factor,
        peak_level,
        saturated_share,
        setup_rule,
        setup_scenario,
        setup_text,
        torque_limits,
        unmodelled_friction,
    )
    from ._setup_model_error import (
        PROBE_SEED_OFFSET,
        JointRange,
        joint_ranges,
        model_error_from_log,
        probe_run,
        stability_responses,
    )

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "CALIBRATION_SEEDS_START",
    "Calibration",
    "DEFORMATION_MARGIN",
    "DESIGN_MARGIN",
    "ERROR_MARGIN",
    "GROWTH_CYCLES",
    "GROWTH_FLOOR_FRACTION",
    "JUMP_MARGIN",
    "JointLoop",
    "JointRange",
    "MODEL_ERROR",
    "PEAK_TORQUE_SHARE",
    "PROBE_SEED_OFFSET",
    "REARM_TIME_CONSTANTS",
    "RULES",
    "SATURATED_CYCLES_MIN",
    "SATURATION_WARN_SHARE",
    "SETUP_RULE",
    "SetupResult",
    "TORQUE_SHARE",
    "U_MARGIN",
    "calibrate",
    "guards_table",
    "joint_ranges",
    "loop_matrices",
    "model_error_from_log",
    "noise_gains",
    "noise_statistics",
    "noise_torque",
    "peak_factor",
    "peak_level",
    "probe_run",
    "saturated_share",
    "setup_rule",
    "setup_scenario",
    "setup_text",
    "stability_responses",
    "torque_limits",
    "unmodelled_friction",
    "write_calibration",
]
