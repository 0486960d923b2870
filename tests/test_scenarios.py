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


def test_a_scenario_takes_its_base_and_changes_only_what_it_names(tmp_path):
    realistic, miscalibrated = resolve_scenario("realistic"), resolve_scenario("miscalibrated")
    assert miscalibrated.uncertainty.link_length_error == 0.03 and miscalibrated.uncertainty.joint_offset_error == 0.02
    assert miscalibrated.sensing == realistic.sensing and miscalibrated.gains == realistic.gains
    assert miscalibrated.uncertainty.object_mass_scale == realistic.uncertainty.object_mass_scale
    occluded = resolve_scenario("miscalibrated_occluded")
    assert occluded.uncertainty == miscalibrated.uncertainty and occluded.seed == miscalibrated.seed
    assert [f.kind for f in occluded.faults] == ["camera_dropout"] and occluded.simulation.duration == 10.0
    # A base by a path relative to the file; a list replaces the base's whole.
    (tmp_path / "a.yaml").write_text("base: occluded.yaml\nfaults: []\ntrajectory: {period: 3.0}\n")
    (tmp_path / "occluded.yaml").write_text("base: miscalibrated_occluded\n")
    mine = resolve_scenario(str(tmp_path / "a.yaml"))
    assert mine.faults == () and mine.trajectory.period == 3.0 and mine.uncertainty == miscalibrated.uncertainty


def test_bases_in_a_circle_or_missing_are_one_line_errors(tmp_path):
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(ConfigError, match="circle"):
        resolve_scenario(str(tmp_path / "a.yaml"))
    (tmp_path / "c.yaml").write_text("base: teapot\n")
    with pytest.raises(ConfigError, match="unknown scenario 'teapot'"):
        resolve_scenario(str(tmp_path / "c.yaml"))
    (tmp_path / "d.yaml").write_text("base: [1, 2]\n")
    with pytest.raises(ConfigError, match="base must be a scenario name or file"):
        resolve_scenario(str(tmp_path / "d.yaml"))
