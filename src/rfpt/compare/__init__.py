"""Fair side-by-side comparison of RFPT with the controllers users would pick instead.

``rfpt compare --plant vdp --out DIR`` tunes every controller by one procedure
(``rfpt.compare._tuning``), runs all of them on the same scenarios and noise seeds and
writes ``DIR/comparison.json``, ``DIR/report.md`` and overlay plots of the tracking errors.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._compare import run_comparison
    from ._roster import CONTROLLER_NAMES, PlantContext, plant_context, roster
    from ._runner import EVALUATION_SEEDS, draw_plants, monte_carlo
    from ._tuning import DEFAULT_BUDGET, TRAINING_SEEDS, TuningResult, training_cost, tune

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "CONTROLLER_NAMES",
    "DEFAULT_BUDGET",
    "EVALUATION_SEEDS",
    "PlantContext",
    "TRAINING_SEEDS",
    "TuningResult",
    "draw_plants",
    "monte_carlo",
    "plant_context",
    "roster",
    "run_comparison",
    "training_cost",
    "tune",
]
