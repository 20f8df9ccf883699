"""rampguard.Monitor: fed a run's inputs.jsonl (dicts or lines), it raises the run's alarms;
bad records raise RecordError with the field and line, and the monitor goes on."""

import json

import pytest

import rampguard
from rampguard import Monitor, RecordError, Scenario

from conftest import FAST, scenario as fast, cli, load_json, sets


def test_pushing_the_runs_inputs_raises_its_alarms(fdi_run_dir):
    alarms = load_json(fdi_run_dir / "summary.json")["detection"]["alarms"]
    assert len(alarms) > 3
    lines = (fdi_run_dir / "inputs.jsonl").read_text().splitlines()
    for as_dict in (True, False):
        m = Monitor(fast())
        raised = []
        for line in lines:
            d = m.push(json.loads(line) if as_dict else line)
            if d is None:
                assert "rampguard" in line  # the header
                continue
            if d["event"] == "raised":
                raised.append(d["t"])
        assert raised == alarms
        assert m.alarms == alarms
        c = m.counts
        assert c["records"] == len(lines) - 1 and c["refused"] == 0


def test_the_monitor_line_by_line_equals_the_command_line(fdi_run_dir):
    out = cli("monitor", "fdi", "--every", "--input", str(fdi_run_dir / "inputs.jsonl"),
              *sets(*FAST)).stdout.splitlines()
    m = Monitor(fast(), residuals=True)
    mine = [m.push(line) for line in (fdi_run_dir / "inputs.jsonl").read_text().splitlines()]
    mine = [d for d in mine if d is not None]
    assert mine == [json.loads(l) for l in out[:-1]]
    assert json.loads(out[-1]) == {**m.counts, "decisions": len(mine)}


def test_bad_records_raise_record_error_and_the_monitor_goes_on():
    m = Monitor(fast(numerics__sample_dt=0.5))
    ok = {"t": 0.0, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96, "flow_1000m": 0.95}
    assert m.push(ok)["event"] == "start"
    cases = [
        ({"t": 0.5, "sigma": 3, "q_s": 0.9, "flow_1000m": 0.9}, "field", "u_nominal"),
        ({**ok, "t": 0.5, "sigma": 0}, "field", "sigma"),
        ({**ok, "t": 0.5, "q_s": "high"}, "field", "q_s"),
        ({**ok, "t": 0.5, "q_s": True}, "field", "q_s"),
        # off the feed's clock: kept aside (no decision, no error yet) until the next record,
        # which is on the clock and so refuses it (counted below)
        ({**ok, "t": -1.0}, None, "t"),
        ({**ok, "t": 0.1}, "early", "t"),
        ("{not json", "json", None),
    ]
    for line, (rec, kind, field) in enumerate(cases, start=2):
        if kind is None:
            assert m.push(rec) is None
            continue
        with pytest.raises(RecordError) as e:
            m.push(rec)
        assert (e.value.kind, e.value.field, e.value.line) == (kind, field, line), rec
    d = m.push({**ok, "t": 2.0})  # three held samples, then the record
    assert d["filled"] == 3 and d["t"] == 2.0
    # a jump of the clock waits for two more records on the new clock before the detector
    # restarts (one record cannot reset the monitor)
    assert m.push({**ok, "t": 100.0}) is None
    assert m.push({**ok, "t": 100.5}) is None
    d = m.push({"t": 101.0, "sigma": 3, "u_nominal": 0.0, "q_s": 0.96})
    assert d["event"] in {"sample", "hypothesis"} and d["t"] == 101.0
    c = m.counts
    assert c["refused"] == len(cases) and c["resets"] == 1 and c["held_samples"] == 3
    assert c["held_sensors"] == {"flow_1000m": 1}
    with pytest.raises(TypeError):
        m.push(3.5)
    with pytest.raises(ValueError, match="max_gap_s"):
        Monitor(fast(), max_gap_s=0.0)
    with pytest.raises(rampguard.ScenarioError):
        Monitor(fast(numerics__dx=-1))
