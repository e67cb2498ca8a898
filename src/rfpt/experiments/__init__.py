"""Scenarios as data (one schema for one axis and n joints), the shipped scenario files, and
the paper reproductions."""

from typing import TYPE_CHECKING

from .._lazy import attach

if TYPE_CHECKING:
    from ._scenario import (
        SCENARIO_DIR,
        Scenario,
        apply_overrides,
        load_scenario,
        resolve_paths,
        scenario_from_dict,
        shipped_scenarios,
        translate_legacy,
    )
    from ._toml import BuildContext, ScenarioError, Table
    from ._toml_controllers import CONTROLLERS, register_controller_builder
    from ._toml_plants import PLANTS, register_plant

__getattr__, __dir__ = attach(__name__, __file__)

__all__ = [
    "CONTROLLERS",
    "PLANTS",
    "SCENARIO_DIR",
    "BuildContext",
    "Scenario",
    "ScenarioError",
    "Table",
    "apply_overrides",
    "load_scenario",
    "register_controller_builder",
    "register_plant",
    "resolve_paths",
    "scenario_from_dict",
    "shipped_scenarios",
    "translate_legacy",
]
