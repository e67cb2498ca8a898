"""Logs in: measured runs read into one representation, inspected, and replayed through a
scenario's controller (docs/logs.md).

The readers are the ``logs`` extra (rosbags, mcap, mcap-ros2-support, pyulog); they are
imported only when a log of their format is read.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._adapter import Stepper, controller_stepper
    from ._inspect import inspect_log, render_inspection
    from ._log import GAP_FACTOR, Log, LogError, Topic, stamp_stats
    from ._mapping import LogMapping, Signals, load_mapping, mapping_from_dict, select
    from ._readers import FORMATS, detect_format, read_log
    from ._replay import ReplayResult, replay, write_replay
    from ._timing import TimingFit, fit_timing

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "FORMATS",
    "GAP_FACTOR",
    "Log",
    "LogError",
    "LogMapping",
    "ReplayResult",
    "Signals",
    "Stepper",
    "TimingFit",
    "Topic",
    "controller_stepper",
    "detect_format",
    "fit_timing",
    "inspect_log",
    "load_mapping",
    "mapping_from_dict",
    "read_log",
    "render_inspection",
    "replay",
    "select",
    "stamp_stats",
    "write_replay",
]
