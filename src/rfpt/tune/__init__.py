"""Tuning on optuna: ``rfpt tune`` (studies in a SQLite database, resumable, parallel).

See ``docs/tuning.md``.
"""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._problem import (
        DEFAULT_OBJECTIVES,
        HELD_OUT_SEEDS,
        OBJECTIVES,
        TRAINING_SEEDS,
        Problem,
        draw_mismatch,
        g_prime_margin,
        make_problem,
        parse_objectives,
        response_slope_range,
    )
    from ._report import best_trial, pareto_mask, pareto_trials, tuned_document
    from ._space import PARAMETERS, ParamRange, default_ranges, parse_range, search_space
    from ._study import make_sampler, minimize, open_storage, open_study, split_trials
    from ._tune import make_objective, tune_scenario

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "DEFAULT_OBJECTIVES",
    "HELD_OUT_SEEDS",
    "OBJECTIVES",
    "PARAMETERS",
    "ParamRange",
    "Problem",
    "TRAINING_SEEDS",
    "best_trial",
    "default_ranges",
    "draw_mismatch",
    "g_prime_margin",
    "make_objective",
    "make_problem",
    "make_sampler",
    "minimize",
    "open_storage",
    "open_study",
    "pareto_mask",
    "pareto_trials",
    "parse_objectives",
    "parse_range",
    "response_slope_range",
    "search_space",
    "split_trials",
    "tune_scenario",
    "tuned_document",
]
