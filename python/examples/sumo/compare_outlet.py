"""SUMO's road and rampguard's own ARZ plant side by side: the outlet flow (30 s interval
readings) of the nominal case study (fdi-sensors without the attack) for the same demand
(q* = 0.96 veh/s) and the same meter law (the scenario's constants on both sides), over
``--runs`` seeds; prints mean, standard deviation and the relative spread of the 30 s outlet
readings, the mean speed at 100 m and the time the command sat at a bound.

    python python/examples/sumo/compare_outlet.py --runs 10
"""

import argparse
import os
import statistics
import sys
import tempfile

import rampguard
from rampguard.sumo import cosim


def scenario():
    sc = rampguard.Scenario.preset("fdi-sensors")
    sc.set("attack.kind", "none")
    return cosim.prepare(sc)  # 1 s loop, 30 s sensor periods


def rampguard_side(sc, seed):
    r = rampguard.run(sc, seed=seed)
    ts = r.timeseries
    flows = [f for t, f in zip(ts["t"], ts["flow_1000m"]) if t >= 30 and abs(t / 30 - round(t / 30)) < 1e-9]
    speeds = [v for t, v in zip(ts["t"], ts["speed_100m"]) if t >= 30 and abs(t / 30 - round(t / 30)) < 1e-9]
    return flows, speeds


def sumo_side(sc, seed, work):
    s = cosim.run_case(sc, os.path.join(work, f"s{seed}"), seed=seed)
    flows, speeds = [], []
    with open(os.path.join(work, f"s{seed}", "loops.csv")) as f:
        next(f)
        for line in f:
            t, name, fl, v = line.strip().split(",")
            if float(t) < 30:
                continue
            if name == "loop_1000m":
                flows.append(float(fl))
            elif name == "loop_100m" and float(v) > 0:
                speeds.append(float(v))
    rates = s["sumo"]["rates"]
    return flows, speeds, rates


def describe(name, flows, speeds):
    m = statistics.fmean(flows)
    sd = statistics.pstdev(flows)
    print(f"{name:10s} outlet flow mean {m:.3f} veh/s, sd {sd:.3f} veh/s ({sd / m:.1%}), "
          f"n {len(flows)}; speed at 100 m mean {statistics.fmean(speeds):.2f} m/s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    a = ap.parse_args()
    sc = scenario()
    rf, rs, sf, ss = [], [], [], []
    meters = []
    with tempfile.TemporaryDirectory() as work:
        for seed in range(1, a.runs + 1):
            f, v = rampguard_side(sc, seed)
            rf += f
            rs += v
            f, v, meter = sumo_side(sc, seed, work)
            sf += f
            ss += v
            meters.append(meter)
    describe("rampguard", rf, rs)
    describe("SUMO", sf, ss)
    lo = statistics.fmean(m["at_ramp_min_s"] for m in meters)
    hi = statistics.fmean(m["at_ramp_max_s"] for m in meters)
    print(f"SUMO meter: release at ramp_min {lo:.0f} s, at ramp_max {hi:.0f} s of 600 s (mean); "
          f"releases {statistics.fmean(m['releases_per_s'] for m in meters):.3f} veh/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
