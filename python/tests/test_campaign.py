"""calibrate and campaign: the command line's engines, the same numbers."""

import pytest

import rampguard
from rampguard import Scenario

from conftest import FAST, scenario as fast, cli, load_json, sets


def test_calibrate_equals_the_command_line(tmp_path):
    cli("calibrate", "fdi", "--far", "0.2", "--runs", "6", "--basis", "run",
        "--rule", "moving-average", "--out", str(tmp_path), *sets(*FAST))
    on_disk = load_json(tmp_path / "calibration.json")
    mine = rampguard.calibrate(fast(), far=0.2, runs=6, basis="run", rule="moving-average")
    assert mine == on_disk
    assert mine["rule"] == "moving-average" and len(mine["seeds"]) == 6
    # and applying it gives the command line's calibrated run
    cal = tmp_path / "calibration.json"
    out = tmp_path / "run"
    cli("run", "fdi", "--no-plots", "--calibration", str(cal), "--out", str(out), *sets(*FAST))
    r = rampguard.run(fast(), calibration=str(cal))
    assert r.summary == load_json(out / "summary.json")
    # the calibrated threshold (calibration.json is read by serde_json's default float parser,
    # on the command line as here, which can land 1 ulp off the written value)
    assert r.summary["detection"]["threshold"] == pytest.approx(mine["threshold"], rel=1e-15)
    assert rampguard.run(fast(), calibration=mine).summary == r.summary


def test_calibrate_refuses_bad_arguments():
    with pytest.raises(ValueError, match="far"):
        rampguard.calibrate(fast(), far=1.5, runs=2)
    with pytest.raises(ValueError, match="runs"):
        rampguard.calibrate(fast(), runs=0)
    with pytest.raises(ValueError, match="basis"):
        rampguard.calibrate(fast(), runs=2, basis="day")
    with pytest.raises(ValueError, match="rule"):
        rampguard.calibrate(fast(), runs=2, rule="vote")


def _without_timings(report):
    report = dict(report)
    report.pop("timings")
    return report


def test_campaign_equals_the_command_line(tmp_path):
    a, b = tmp_path / "cli", tmp_path / "py"
    cli("campaign", "fdi", "--runs", "12", "--no-plots", "--out", str(a), *sets(*FAST))
    mine = rampguard.campaign("fdi", b, runs=12, sets=list(FAST))
    assert _without_timings(mine) == _without_timings(load_json(a / "campaign.json"))
    assert _cases_equal(a, b)
    assert mine["timings"]["cases"] == 12
    # a Scenario object is written to OUT/base.toml and run from there
    c = tmp_path / "obj"
    from_obj = rampguard.campaign(fast(), c, runs=12)
    assert (c / "base.toml").is_file()
    assert _without_timings(from_obj)["groups"] == _without_timings(mine)["groups"]


def _cases_equal(a, b):
    """cases.csv without the wall_s column."""
    def rows(d):
        lines = (d / "cases.csv").read_text().splitlines()
        head = lines[0].split(",")
        k = head.index("wall_s")
        return [tuple(x for i, x in enumerate(l.split(",")) if i != k) for l in lines]
    return rows(a) == rows(b)


def test_campaign_errors(tmp_path):
    out = tmp_path / "err"
    with pytest.raises(ValueError, match="no-such-preset"):
        rampguard.campaign("no-such-preset", out, runs=2)
    # as on the command line, a case whose scenario is refused is recorded as failed
    rep = rampguard.campaign("fdi", out, runs=2, sets=["numerics.dx=-1"])
    assert rep["failed"] == 2 and "numerics.dx" in rep["failures"][0][1]
    with pytest.raises(ValueError, match="runs"):
        rampguard.campaign("fdi", out, runs=0)
    # a directory holding a campaign is not replaced silently
    with pytest.raises(ValueError, match="resume=True"):
        rampguard.campaign("fdi", out, runs=2, sets=["numerics.dx=-1"])
    rep = rampguard.campaign("fdi", out, runs=2, sets=["numerics.dx=-1"], force=True)
    assert rep["failed"] == 2
