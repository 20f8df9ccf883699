"""Scenarios: presets, TOML, files, `set` with the paths of --set, ScenarioError.problems."""

import pytest

import rampguard
from rampguard import Scenario, ScenarioError

from conftest import cli


def test_presets_are_the_command_line_presets():
    names = rampguard.presets()
    assert names[0] == "fdi-sensors"  # the command line's default first
    listed = [line.split()[0] for line in cli("presets").stdout.splitlines() if line.strip()]
    assert names == listed
    for n in names:
        assert Scenario.preset(n).name == n


def test_toml_text_and_files_round_trip(tmp_path):
    sc = Scenario.preset("dos")
    text = sc.to_toml()
    assert Scenario.from_toml(text) == sc
    path = tmp_path / "dos.toml"
    path.write_text(cli("presets", "dos").stdout)
    assert Scenario.load(str(path)) == sc
    assert Scenario.load(path) == sc


def test_set_takes_the_paths_of_the_command_line():
    sc = Scenario.preset("fdi")
    sc.set("numerics.dx", 10)
    sc.set("modes[1].v_f", 30.5)
    sc.set("control.gains", [1.5, 1.5, 1.2])
    sc.set("attack.kind", "none")
    sc.set("decision", {"rule": "cusum", "h": 0.4})
    assert sc.get("numerics.dx") == 10.0
    assert sc.get("modes[1].v_f") == 30.5
    assert sc.get("control.gains") == [1.5, 1.5, 1.2]
    assert sc.get("attack.kind") == "none"
    assert sc.get("decision.rule") == "cusum"
    assert sc.get("decision.h") == 0.4
    # the same scenario as `--set` builds: print it through the CLI and parse it back
    toml = cli("presets", "fdi").stdout
    ref = Scenario.from_toml(toml)
    ref.set("numerics.dx", 10.0)
    assert ref.get("numerics") == sc.get("numerics")
    sc.seed = 2**64 - 1
    assert Scenario.from_toml(sc.to_toml()).seed == 2**64 - 1


def test_problems_name_path_value_and_rule():
    sc = Scenario.preset("fdi")
    sc.set("numerics.dx", -1)
    sc.set("modes[0].v_f", float("nan"))
    with pytest.raises(ScenarioError) as e:
        sc.validate()
    paths = {p[0]: p for p in e.value.problems}
    assert "numerics.dx" in paths and "modes[0].v_f" in paths
    path, value, rule = paths["numerics.dx"]
    assert value == "-1.0" and "> 0" in rule
    assert all(len(p) == 3 for p in e.value.problems)
    # running it raises the same
    with pytest.raises(ScenarioError) as e2:
        rampguard.run(sc)
    assert e2.value.problems == e.value.problems


def test_bad_paths_values_and_texts_raise_scenario_error():
    sc = Scenario.preset("fdi")
    with pytest.raises(ScenarioError) as e:
        sc.set("numerics.nope", 3)
    assert e.value.problems[0][0] == "numerics.nope"
    with pytest.raises(ScenarioError) as e:
        sc.set("modes[9].v_f", 3)
    assert e.value.problems[0][0] == "modes[9].v_f"
    with pytest.raises(ScenarioError) as e:
        sc.set("numerics.dx", "ten")
    assert e.value.problems[0][0] == "numerics.dx"
    assert sc.get("numerics.dx") == 2.5, "a refused set leaves the scenario as it was"
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml("[numerics]\ndx = = 3\n")
    assert "line 2" in str(e.value)
    with pytest.raises(ScenarioError) as e:
        Scenario.preset("nope")
    assert "fdi" in str(e.value)
    with pytest.raises(ValueError):
        sc.set("numerics.dx", object())
    with pytest.raises(KeyError):
        sc.get("attack.target_modes")
