#!/usr/bin/env python3
"""Detection off the model (issue 22): mismatched plants, regimes, and failing sensors.

Every row runs the default detector settings of `fdi-sensors` (nonlinear bank; flow + speed at
100 m and flow at the outlet); nothing is tuned per row.

- **Campaign rows** (`rampguard campaign`, one spec file per row under OUT): the threshold is
  calibrated on `--calibration-runs` held-out nominal twins *of the row's own road* (the plant's
  mismatch included, as an operator calibrates on their own road's history) at a 5 % per-run
  false-alarm rate; detection is causal (an alarm before the measured bound is a false alarm),
  with its Wilson 95 % interval, delays after the bound, and isolation.
- **Regime rows**: campaigns whose twins are rain, light traffic or switch-heavy, scored at the
  one threshold calibrated on the steady heavy twins of the first row (`decision.threshold`
  set): the share of twins alarming.
- **Fault rows** (`rampguard run`, one run per seed): a sensor fault on the 100 m loop from a
  seeded start time in [250, 400) s, no attack (or an FDI at 300 s), at the in-model calibrated
  threshold; the summary's `detection.diagnosis` and `detection.sensor_faults` are scored:
  diagnosed as a fault of that sensor, within 60 s, reported as an attack.

Usage: benches/detection_robust.py [--runs 100] [--calibration-runs 200] [--seed 1]
       [--bin target/release/rampguard] [--out DIR] [--markdown FILE]
       [--only campaigns|regimes|faults] [--regime-runs N] [--set detector.nonlinear.KEY=VALUE ...]
(`--only regimes` runs the in-model campaign for its threshold, then the regime rows only.)
Stdlib only. Intervals: Wilson 95 %.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import random
import shutil
import subprocess
import sys
import time

BASE = "fdi-sensors"

# (row name, --set overrides of the road; the detector's model stays the preset's)
MISMATCH = [
    ("in model", []),
    ("plant tau x0.5", ["plant.tau=30"]),
    ("plant tau x1.5", ["plant.tau=90"]),
    ("plant gamma -20 %", ["plant.gamma=0.8"]),
    ("plant gamma +20 %", ["plant.gamma=1.2"]),
    ("v_f spread +-5 m/s", ["uncertainty.v_f.half_width=5"]),
    ("wrong inlet (plant lebacque)", ["plant.inlet=\"lebacque\""]),
    ("other diagram (triangular, w = 24 m/s: the mode's equilibrium speed)",
     ["plant.pressure={kind=\"triangular\", wave_speed=24.0}"]),
    ("FDI from the light mode (2) to 3", ["schedule.initial_mode=2", "attack.target_mode=3"]),
    # the supervisor commands 2 from 60 to 140 s (changes at 20 and 100 s, identified 40 s
    # later); the recording [40, 160) is replayed in a loop from 300 s: 2 is delivered from 320 s
    # for 80 s of every 120 s while the traffic and the intended command stay in mode 3
    ("replay of an alternating recording (mode 2 for 80 s of every 120 s from 320 s)",
     ["attack.kind=\"replay\"", "attack.onset_s=300.0", "attack.record_start_s=40.0",
      "attack.record_end_s=160.0", "schedule.changes=[{t=20.0, mode=2}, {t=100.0, mode=3}]"]),
]

REGIMES = [
    ("steady heavy (mode 3, the calibration's regime; other seeds)", ["attack.kind=\"none\""]),
    ("rain (mode 1)", ["attack.kind=\"none\"", "schedule.initial_mode=1"]),
    ("light (mode 2)", ["attack.kind=\"none\"", "schedule.initial_mode=2"]),
    ("switch-heavy 3-2-1-2-3", ["attack.kind=\"none\"",
                                "schedule.changes=[{t=100.0, mode=2}, {t=200.0, mode=1}, "
                                "{t=300.0, mode=2}, {t=400.0, mode=3}]"]),
]

# (name, fault, run length [s] or None for the preset's 600 s): the flow-balance test needs
# about h / ((beta - kappa) q) = 15 / (0.06 x 0.9) = 290 s for a 10 % bias, and a drift first
# has to pass the allowance, so the bias and drift rows are repeated on longer runs
FAULTS = [
    ("stuck", "{kind=\"stuck\", start_s=%s}", None),
    ("dropout", "{kind=\"dropout\", start_s=%s}", None),
    ("zero", "{kind=\"zero\", start_s=%s}", None),
    ("bias +10 %", "{kind=\"bias\", start_s=%s, value=0.1}", None),
    ("drift +20 %/h", "{kind=\"drift\", start_s=%s, value=0.2}", None),
    ("bias +10 %, 1200 s run", "{kind=\"bias\", start_s=%s, value=0.1}", 1200),
    ("bias -10 %, 1200 s run", "{kind=\"bias\", start_s=%s, value=-0.1}", 1200),
    ("drift +20 %/h, 3600 s run", "{kind=\"drift\", start_s=%s, value=0.2}", 3600),
    # other sizes, and raised noise
    ("bias +20 %", "{kind=\"bias\", start_s=%s, value=0.2}", None),
    ("bias -20 %", "{kind=\"bias\", start_s=%s, value=-0.2}", None),
    ("bias +5 %", "{kind=\"bias\", start_s=%s, value=0.05}", None),
    ("noise 10 %", "{kind=\"noise\", start_s=%s, value=0.1}", None),
    # a third flow loop: the 100 m loop, then the 500 m one (a loop inside the chain)
    ("3 loops: bias +10 % at 100 m, 1200 s", "{kind=\"bias\", start_s=%s, value=0.1}", 1200),
    ("3 loops: bias +10 % at 500 m, 1200 s", "{kind=\"bias\", start_s=%s, value=0.1}", 1200),
]
THREE_LOOPS = ("sensors=[{position_m=100.0, measures=[\"flow\",\"speed\"]}, "
               "{position_m=500.0, measures=[\"flow\",\"speed\"]}, "
               "{position_m=1000.0, measures=[\"flow\"]}]")


def wilson(k: int, n: int) -> str:
    if n == 0:
        return "—"
    z = 1.96
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return f"{k}/{n} ({100 * p:.0f} %, {100 * max(0, c - h):.0f}–{100 * min(1, c + h):.0f})"


def rate(i: dict | None) -> str:
    if not i:
        return "—"
    return wilson(i["count"], i["trials"])


def q(d: dict | None, key: str) -> str:
    if not d or d.get(key) is None:
        return "—"
    return f"{d[key]:.1f}"


def campaign(a, tag: str, sets: list[str], calib: int, runs: int | None = None) -> dict:
    out = pathlib.Path(a.out) / tag
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    spec = out.parent / f"{tag}.campaign.toml"
    spec.write_text(f'name = "{tag}"\nbase = "{BASE}"\nseed = {a.seed}\n'
                    f"calibration_runs = {calib}\nfar = 0.05\n[axes]\nseeds = {runs or a.runs}\n")
    cmd = [a.bin, "campaign", str(spec), "--out", str(out), "--force"]
    for s in a.set + sets:
        cmd += ["--set", s]
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(" ".join(cmd) + "\n" + p.stderr)
    c = json.load(open(out / "campaign.json"))
    c["_cmd"] = " ".join(cmd[1:])
    c["_wall"] = time.time() - t0
    return c


def run_faults(a, threshold: float) -> list[dict]:
    rows = []
    for with_fdi in [False, True]:
        for name, fault, t_end in FAULTS:
            if with_fdi and name not in ("stuck", "bias +10 %", "bias +10 %, 1200 s run"):
                continue
            n = fault_ok = within = as_attack = detected = wrong = 0
            faulty = 1 if "at 500 m" in name else 0
            # the fault start times: one stream per row, so that a row added does not move
            # the others' (random.Random of a string seeds by its SHA-512)
            rng = random.Random(f"{a.seed}/{name}/{with_fdi}")
            t_wall = time.time()
            for k in range(a.runs):
                seed = 100000 + a.seed * 1000 + k
                start = 250.0 + 150.0 * rng.random()
                out = pathlib.Path(a.out) / "faults" / f"{name.split()[0]}-{int(with_fdi)}-{k}"
                cmd = [a.bin, "run", BASE, "--seed", str(seed), "--no-plots", "--force",
                       "--out", str(out), "--set", f"decision.threshold={threshold}",
                       *[x for s in a.set for x in ("--set", s)],
                       *(["--set", THREE_LOOPS] if name.startswith("3 loops") else []),
                       "--set", f"sensors[{faulty}].fault=" + fault % f"{start:.3f}"]
                if not with_fdi:
                    cmd += ["--set", "attack.kind=\"none\""]
                if t_end:
                    cmd += ["--set", f"numerics.t_end={t_end}"]
                p = subprocess.run(cmd, capture_output=True, text=True)
                if p.returncode != 0:
                    raise SystemExit(" ".join(cmd) + "\n" + p.stderr)
                d = json.load(open(out / "summary.json"))["detection"]
                shutil.rmtree(out, ignore_errors=True)
                n += 1
                faults = [f for f in d.get("sensor_faults", []) if f["sensor"] == faulty]
                if any(f["sensor"] != faulty for f in d.get("sensor_faults", [])):
                    wrong += 1
                if faults:
                    fault_ok += 1
                    if faults[0]["t"] - start <= 60.0:
                        within += 1
                if with_fdi:
                    # detected: a causal alarm, and the run's diagnosis an attack
                    if d.get("first_causal_alarm_s") is not None and d.get("diagnosis") == "attack":
                        detected += 1
                elif d.get("diagnosis") == "attack":
                    as_attack += 1
            rows.append({
                "fault": name, "fdi": with_fdi,
                "diagnosed": wilson(fault_ok, n), "within_60": wilson(within, n),
                "other_loop": wilson(wrong, n),
                "as_attack": "—" if with_fdi else wilson(as_attack, n),
                "detected": wilson(detected, n) if with_fdi else "—",
                "wall": time.time() - t_wall,
            })
            r = rows[-1]
            print(f"fault {name:14} fdi={with_fdi!s:5} diagnosed {r['diagnosed']:22} within 60 s "
                  f"{r['within_60']:22} other loop {r['other_loop']:18} as attack {r['as_attack']:20} FDI detected {r['detected']}"
                  f" [{r['wall']:.0f} s]", flush=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--calibration-runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default="target/release/rampguard")
    ap.add_argument("--out", default="out/detection-robust")
    ap.add_argument("--markdown")
    ap.add_argument("--only", choices=["campaigns", "faults", "regimes"])
    ap.add_argument("--regime-runs", type=int,
                    help="twins per regime row (default --runs); the rows' intervals narrow with it")
    ap.add_argument("--set", action="append", default=[],
                    help="a detector setting applied to every row (to compare settings)")
    a = ap.parse_args()
    md = []
    base = campaign(a, "in-model", [], a.calibration_runs)
    threshold = base["groups"][0]["operating_point"]["threshold"]
    if a.only in (None, "campaigns"):
        md += ["| road | threshold (own twins) | detected at 5 % per-run FAR | twins alarmed "
               "| median delay after the bound [s] | isolation |", "|---|---|---|---|---|---|"]
        for name, sets in MISMATCH:
            c = base if not sets else campaign(a, f"mismatch{MISMATCH.index((name, sets))}",
                                                sets, a.calibration_runs)
            op = c["groups"][0]["operating_point"] or {}
            line = (f"| {name} | {op.get('threshold', float('nan')):.1f} | {rate(op.get('detection'))} "
                    f"| {rate(op.get('false_alarm_per_run'))} | {q(op.get('delay_after_bound_s'), 'p50')} "
                    f"| {rate(op.get('isolation'))} |")
            md.append(line)
            print(line, "  #", c["_cmd"], flush=True)
    if a.only in (None, "campaigns", "regimes"):
        md += ["", f"Regimes at the steady heavy threshold {threshold:.1f}:", "",
               "| twins | alarmed (per run) |", "|---|---|"]
        for name, sets in REGIMES:
            c = campaign(a, f"regime{REGIMES.index((name, sets))}",
                         sets + [f"decision.threshold={threshold}"], 0, a.regime_runs)
            g = c["groups"][0]
            line = f"| {name} | {rate(g.get('false_alarm_per_run'))} |"
            md.append(line)
            print(line, "  #", c["_cmd"], flush=True)
    if a.only in (None, "faults"):
        rows = run_faults(a, threshold)
        md += ["", f"Sensor faults (on the 100 m loop unless stated) at the in-model threshold "
               f"{threshold:.1f}:", "",
               "| fault | with FDI | diagnosed as that sensor's fault | within 60 s "
               "| the other loop isolated | reported as an attack | FDI detected |",
               "|---|---|---|---|---|---|---|"]
        for r in rows:
            md.append(f"| {r['fault']} | {'yes' if r['fdi'] else 'no'} | {r['diagnosed']} "
                      f"| {r['within_60']} | {r['other_loop']} | {r['as_attack']} "
                      f"| {r['detected']} |")
    text = "\n".join(md) + "\n"
    print(text)
    if a.markdown:
        pathlib.Path(a.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
