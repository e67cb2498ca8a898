"""Scenarios as data, the shipped scenario files, and the paper reproductions."""

from ._scenario import (
    CONTROLLERS,
    PLANTS,
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    Table,
    apply_overrides,
    load_scenario,
    register_controller_builder,
    register_plant,
    resolve_paths,
    scenario_from_dict,
    shipped_scenarios,
)

__all__ = [
    "CONTROLLERS",
    "PLANTS",
    "SCENARIO_DIR",
    "Scenario",
    "ScenarioError",
    "Table",
    "apply_overrides",
    "resolve_paths",
    "load_scenario",
    "register_controller_builder",
    "register_plant",
    "scenario_from_dict",
    "shipped_scenarios",
]
