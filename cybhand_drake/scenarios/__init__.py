"""Shipped scenarios: named YAML files next to this module, and how a name or a path becomes a scenario.

``cybhand simulate --scenario NAME_OR_FILE`` and the studies' ``scenario:`` key take a
shipped name (``cybhand scenarios`` lists them) or a path to a scenario file.
"""

from __future__ import annotations

from cybhand_drake.config import ScenarioConfig, load_scenario
from cybhand_drake.shipped import SCENARIOS_DIR, descriptions, scenario_path

__all__ = ["shipped_scenarios", "scenario_path", "resolve_scenario"]


def shipped_scenarios() -> dict[str, str]:
    """Name → one-line description (the file's first comment line) of every shipped scenario."""
    return descriptions(SCENARIOS_DIR)


def resolve_scenario(name_or_path: str | None) -> ScenarioConfig:
    """The scenario of a shipped name or a file; None gives the paper's ideal case.

    Raises:
        ConfigError: an unknown name, a missing file, or invalid contents.
    """
    if name_or_path is None:
        return ScenarioConfig()
    return load_scenario(scenario_path(name_or_path))

