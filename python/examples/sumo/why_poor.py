"""Why detection on SUMO is poor, measured on a SUMO campaign's run directories: how much the
attack moved the ramp's releases and the outlet reading (attacked against twin, after the
effective time), the sd of the 30 s outlet readings before the onset, and how often the
nominal meter sat at its bounds.

    python python/examples/sumo/why_poor.py out/sumo-fdi-camp [OUTLET_POSITION_M]
"""
import json, glob, os, statistics as st, csv, sys
root = sys.argv[1]; outlet = sys.argv[2] if len(sys.argv) > 2 else "1000"
rows = []
for d in sorted(glob.glob(f"{root}/cases/c*/seed*")):
    rec = json.load(open(f"{d}/sumo.json"))
    te = rec["effective_s"]; b = rec["causal_bound_s"]
    # attacked outlet readings (timeseries: the held reading; take delivery times)
    att = {}
    with open(f"{d}/timeseries.csv") as f:
        for r in csv.DictReader(f):
            t = float(r["t"])
            if t % 30 == 0: att[t] = float(r[f"flow_{outlet}m"])
    tw = {}
    with open(f"{d}/loops.csv") as f:
        for r in csv.DictReader(f):
            if r["sensor"] == f"loop_{outlet}m": tw[float(r["t"])] = float(r["flow"])
    post = [t for t in att if te is not None and t > te + 30]
    da = st.fmean(att[t] for t in post); dt_ = st.fmean(tw[t] for t in post)
    pre = [tw[t] for t in tw if 30 <= t <= 300]
    rows.append((d.split('/')[-2], da - dt_, st.pstdev(pre), (rec["releases"] - rec["releases_twin"]) / (600 - te)))
for c in sorted(set(r[0] for r in rows)):
    g = [r for r in rows if r[0] == c]
    dflow = [r[1] for r in g]; sd = [r[2] for r in g]; drel = [r[3] for r in g]
    n_int = 300 / 30
    print(c, f"outlet change after the attack {st.fmean(dflow):+.4f} veh/s (sd over cases {st.pstdev(dflow):.4f}); "
          f"release change {st.fmean(drel):+.4f} veh/s; 30 s reading sd before onset {st.fmean(sd):.4f} veh/s "
          f"(z of the mean change over {int(n_int)} intervals: {abs(st.fmean(dflow))/(st.fmean(sd)/n_int**0.5):.2f})")
cal = glob.glob(f"{root}/calibration/op0/seed*/sumo.json")
lo = hi = n = 0
for p in cal:
    with open(os.path.join(os.path.dirname(p), "steps.csv")) as f:
        for r in csv.DictReader(f):
            x = float(r["ramp_rate"]); n += 1; lo += x <= 0.0; hi += x >= 0.25
print(f"nominal meter (calibration twins): release at ramp_min {lo/n:.1%}, at ramp_max {hi/n:.1%} of the loop steps")
