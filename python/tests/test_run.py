"""Runs from Python are bit-identical to the command line's (summary.json, timeseries.csv,
fields.csv), detection included; arrays by column; the GIL is released."""

import csv
import threading
import time

import numpy as np
import pytest

import rampguard
from rampguard import Scenario

from conftest import FAST, cli, load_json, scenario as fast, sets, value


@pytest.mark.parametrize(
    "preset, seed, overrides",
    [
        ("fdi", 1, ()),  # the case-study grid, the README's run
        ("fdi", 7, FAST),
        ("dos", 11, FAST),
        ("rain", 2, FAST + ("decision.rule=cusum",)),
        ("nominal", 5, FAST + ("attack.kind=replay", "attack.onset_s=300",
                               "attack.record_start_s=100", "attack.record_end_s=200")),
    ],
)
def test_a_python_run_is_the_command_line_run_bit_for_bit(tmp_path, preset, seed, overrides):
    cli("run", preset, "--seed", str(seed), "--no-plots", "--out", str(tmp_path), *sets(*overrides))
    sc = Scenario.preset(preset)
    for o in overrides:
        path, text = o.split("=", 1)
        sc.set(path, value(text))
    r = rampguard.run(sc, seed=seed)
    on_disk = load_json(tmp_path / "summary.json")
    # summary.json has no wall times; should one appear, it would be dropped here
    assert r.summary == on_disk
    assert r.summary["detection"] is not None
    # timeseries.csv, column by column, exactly (the CSV holds shortest round-trip text)
    with open(tmp_path / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    assert list(r.timeseries) == header
    for j, name in enumerate(header):
        col = r.timeseries[name]
        assert len(col) == len(rows)
        if name == "best_detector":
            assert list(col) == [row[j] for row in rows]
        elif name == "alarm":
            assert list(col.astype(int)) == [int(row[j]) for row in rows]
        else:
            assert np.array_equal(col, np.array([float(row[j]) for row in rows])), name
    # fields.csv as t x x arrays
    fields = np.loadtxt(tmp_path / "fields.csv", delimiter=",", skiprows=1)
    nt, nx = r.fields["rho"].shape
    assert (nt, nx) == (len(r.fields["t"]), len(r.fields["x"]))
    assert np.array_equal(r.fields["rho"].ravel(), fields[:, 2])
    assert np.array_equal(r.fields["v"].ravel(), fields[:, 4])
    assert np.array_equal(np.repeat(r.fields["t"], nx), fields[:, 0])




def test_timeseries_arrays_and_pandas():
    sc = fast()
    r = rampguard.run(sc, seed=1)
    ts = r.timeseries
    assert ts["t"].dtype == np.float64 and ts["sigma"].dtype == np.int64
    assert ts["alarm"].dtype == bool
    assert set(np.unique(ts["best_detector"])) <= {"1", "2", "3"}
    assert ts["flow_1000m"].shape == ts["t"].shape
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_pandas()
    else:
        df = r.to_pandas()
        assert list(df.columns) == list(ts)
        assert df["t"].iloc[-1] == sc.get("numerics.t_end")
    assert r.scenario.seed == 1
    assert rampguard.run(sc, seed=1, detect=False).summary["detection"] is None


def test_long_calls_release_the_gil():
    sc = Scenario.preset("fdi")  # the case-study grid: a fraction of a second
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    rampguard.run(sc, seed=1)
    end = time.perf_counter()
    stop.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    # with the GIL held for the whole run the counter would not tick inside it
    assert len(during) > 1000, len(during)
