"""The browser tuning page (``rfpt app``): sliders for the RFPT gains, filters, noise and model
mismatch; every change reruns the compiled simulation and redraws the tracking error, the
control input, the deformed vs desired acceleration, ``G'`` along the run and the compartment
filter's Bode plot; "save scenario" downloads the settings as a scenario TOML.

Panel and Bokeh (the ``app`` extra) are imported only by ``TuningPage`` and ``serve``.
See ``docs/app.md``.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._page import SLIDERS, TuningPage, build_page
    from ._serve import DEFAULT_SCENARIO, check_port, serve
    from ._session import MAX_POINTS, MODEL_INERTIA, VARIANTS, PlotData, Settings, TuningSession

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "DEFAULT_SCENARIO",
    "MAX_POINTS",
    "MODEL_INERTIA",
    "PlotData",
    "SLIDERS",
    "Settings",
    "TuningPage",
    "TuningSession",
    "VARIANTS",
    "build_page",
    "check_port",
    "serve",
]
