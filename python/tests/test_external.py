"""ExternalPlantLoop: the operator's loop around a road another program simulates, checked
against a second method: fed what a rampguard run's road delivered (the readings, q_s and the
true mode at every step), it decides exactly as the run did; its run directory feeds the
monitor, which decides as the loop did."""

import json

import pytest

import rampguard
from rampguard import ExternalPlantLoop, Monitor, Simulation

from conftest import scenario as fast


def drive(sc, seed=3):
    """The run's samples and the external loop's answers to them."""
    sc.set("seed", seed)
    sim = Simulation(sc, seed=seed)
    ext = ExternalPlantLoop(sc)
    pairs = []
    while True:
        s = sim.step()
        if s is None:
            break
        out = ext.step(s["y_meas"], s["q_s"], s["readings"], s["alpha"])
        pairs.append((s, out))
    return sim, ext, pairs


def test_reproduces_the_run_commands_and_residuals():
    sc = fast("fdi", numerics__t_end=450.0)
    sim, ext, pairs = drive(sc)
    assert ext.done and len(pairs) == ext.steps + 1
    for s, out in pairs:
        for k in ("t", "sigma", "sigma_applied", "u_nominal", "u_applied", "q_in", "r", "alarm"):
            assert out[k] == s[k], (k, s["t"])
    assert ext.alarms == sim.alarms and ext.alarms
    assert ext.effective_time == sim.summary()["attack"]["effective_s"]


def test_run_directory_feeds_the_monitor(tmp_path):
    sc = fast("fdi", numerics__t_end=450.0)
    _, ext, _ = drive(sc)
    alarms = ext.alarms
    te = ext.effective_time
    summary = ext.finish(tmp_path, causal_bound=te + 10.0)
    det = summary["detection"]
    assert det["causal_bound"] == "measured" and det["earliest_visible_s"] == te + 10.0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    lines = (tmp_path / "inputs.jsonl").read_text().splitlines()
    mon = Monitor(rampguard.Scenario.load(str(tmp_path / "scenario.toml")))
    for line in lines:
        mon.push(line)
    assert mon.alarms == alarms
    with pytest.raises(RuntimeError):
        ext.step(0.9, 0.9, [0.9], 1)


def test_undelivered_readings_and_bad_input():
    sc = fast("fdi-sensors", numerics__t_end=400.0)
    ext = ExternalPlantLoop(sc)
    assert ext.channels == ["flow_100m", "speed_100m", "flow_1000m"]
    out = ext.step(0.9, 0.8, {"flow_1000m": 0.9}, 3)
    assert out["t"] == 0.0 and out["q_in"] == pytest.approx(0.8 + out["u_applied"])
    # q_s not delivered: the last one is held
    out = ext.step(0.9, None, [None, None, 0.9], 3)
    assert out["t"] == pytest.approx(ext.dt) and out["q_in"] == pytest.approx(0.8 + out["u_applied"])
    with pytest.raises(rampguard.ScenarioError, match="readings"):
        ext.step(0.9, 0.9, [0.9], 3)
    with pytest.raises(KeyError, match="flow_5m"):
        ext.step(0.9, 0.9, {"flow_5m": 1.0}, 3)
    with pytest.raises(rampguard.ScenarioError, match="mode"):
        ext.step(0.9, 0.9, [None, None, None], 7)
