"""Shipped scenarios: every one loads, names resolve, unknown names are one-line errors."""

import pytest

from cybhand_drake.cli import main
from cybhand_drake.config import ScenarioConfig
from cybhand_drake.errors import ConfigError
from cybhand_drake.scenarios import resolve_scenario, scenario_path, shipped_scenarios


def test_every_shipped_scenario_loads_and_describes_itself():
    names = shipped_scenarios()
    assert "ideal" in names
    for name, description in names.items():
        assert description, name
        assert isinstance(resolve_scenario(name), ScenarioConfig)


def test_ideal_is_the_default_scenario():
    assert resolve_scenario("ideal") == ScenarioConfig() == resolve_scenario(None)


def test_a_file_resolves_to_itself(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("trajectory:\n  period: 3.0\n")
    assert scenario_path(str(path)) == path
    assert resolve_scenario(str(path)).trajectory.period == 3.0


def test_unknown_name_is_refused_by_name():
    with pytest.raises(ConfigError, match="unknown scenario 'teapot'.*ideal"):
        resolve_scenario("teapot")


def test_cli_lists_scenarios_and_refuses_both_sources(capsys, tmp_path):
    assert main(["scenarios"]) == 0
    assert "ideal" in capsys.readouterr().out
    path = tmp_path / "s.yaml"
    path.write_text("{}\n")
    assert main(["simulate", "--quiet", "--scenario", "ideal", "--config", str(path), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == "cybhand: error: give --scenario or --config, not both"
