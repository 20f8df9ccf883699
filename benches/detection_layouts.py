#!/usr/bin/env python3
"""Detection figures per attack, sensor layout and detector kind, from real campaigns.

Each row is one `rampguard campaign BASE --runs N` with the layout's `[[sensors]]` and the
detector kind set by `--set`. The campaign calibrates its own operating point on held-out
nominal twins (`calibration_runs`, default 40; seeds disjoint from the evaluated ones) at a 5 %
per-run false-alarm rate (the script asks for 200 twins, so that the threshold's quantile is
tight), measures every attacked run's causal bound against its nominal twin,
and scores:

- AUC (causal: an alarm before the bound counts as a false alarm) over r's maximum;
- detection at the calibrated operating point, with its Wilson 95 % interval;
- the held-out twins' false-alarm rate at that threshold, with its interval;
- delay quantiles after the attack became effective, and after the measured causal bound;
- isolation accuracy at that operating point (of the detected runs, those whose hypothesis at
  the first causal alarm names the law the meter applied).

Usage: benches/detection_layouts.py [--runs 100] [--calibration-runs 200] [--seed 1]
       [--bin target/release/rampguard] [--only fdi|dos] [--out DIR] [--markdown FILE]
Stdlib only. The backstepping detector reads the outlet flow y only, so it is run on the
outlet layout alone (its figures do not depend on the other sensors).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import subprocess
import sys
import time

LAYOUTS = {
    "outlet": [],
    "50 m + outlet": [50.0],
    "100 m + outlet": [100.0],
    "100 m + 500 m + outlet": [100.0, 500.0],
}


def sensors_set(positions: list[float]) -> list[str]:
    if not positions:
        return []
    items = [f'{{position_m={p}, measures=["flow","speed"]}}' for p in positions]
    items.append('{position_m=1000.0, measures=["flow"]}')
    return ["--set", "sensors=[" + ",".join(items) + "]"]


def pct(i: dict | None) -> str:
    if not i:
        return "—"
    return f"{i['count']}/{i['trials']} ({100 * i['value']:.0f} %, {100 * i['lo']:.0f}–{100 * i['hi']:.0f})"


def q(d: dict | None, key: str) -> str:
    if not d or d.get(key) is None:
        return "—"
    return f"{d[key]:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--bin", default="target/release/rampguard")
    ap.add_argument("--only", choices=["fdi", "dos"])
    ap.add_argument("--out", default="out/detection-layouts")
    ap.add_argument("--markdown")
    ap.add_argument("--calibration-runs", type=int, default=200,
                    help="held-out nominal twins behind the operating point (default 200)")
    ap.add_argument("--seed", type=int, default=1, help="the campaign's master seed")
    a = ap.parse_args()
    rows = []
    for base in ["fdi", "dos"]:
        if a.only and base != a.only:
            continue
        for layout, positions in LAYOUTS.items():
            for kind in ["backstepping", "nonlinear"]:
                if kind == "backstepping" and positions:
                    continue
                tag = f"{base}-{kind}-{layout.replace(' ', '').replace('+', '_')}"
                out = pathlib.Path(a.out) / tag
                cmd = [a.bin, "campaign", base, "--runs", str(a.runs), "--out", str(out),
                       "--set", f"detector.kind={kind}", *sensors_set(positions)]
                shutil.rmtree(out, ignore_errors=True)
                out.mkdir(parents=True)
                spec = out.parent / f"{tag}.campaign.toml"
                spec.write_text(
                    f'name = "{tag}"\nbase = "{base}"\nseed = {a.seed}\n'
                    f"calibration_runs = {a.calibration_runs}\nfar = 0.05\n"
                    f"[axes]\nseeds = {a.runs}\n")
                cmd[2] = str(spec)
                del cmd[3:5]  # --runs: the file's seeds axis
                t0 = time.time()
                p = subprocess.run(cmd, capture_output=True, text=True)
                wall = time.time() - t0
                if p.returncode != 0:
                    print(" ".join(cmd), p.stderr, file=sys.stderr)
                    return 1
                c = json.load(open(out / "campaign.json"))
                g = c["groups"][0]
                op = g["operating_point"] or {}
                iso = op.get("isolation")
                t = c["timings"]
                rows.append({
                    "attack": base, "layout": layout, "kind": kind,
                    "auc": c["auc"],
                    "detected": pct(op.get("detection")),
                    "twin_far": pct(op.get("false_alarm_per_run")),
                    "delay_p50": q(op.get("delay_s"), "p50"),
                    "after_bound_p50": q(op.get("delay_after_bound_s"), "p50"),
                    "isolation": pct(iso) if iso else "—",
                    "cases_per_s": t.get("cases_per_second"),
                    "wall_s": wall,
                    "cmd": " ".join(cmd[1:]),
                })
                r = rows[-1]
                print(f"{base:4} {layout:24} {kind:13} AUC {r['auc']:.3f} "
                      f"detected {r['detected']:28} twins {r['twin_far']:24} p50 {r['delay_p50']:>6} s "
                      f"(after bound {r['after_bound_p50']:>6}) isolation {r['isolation']} "
                      f"[{r['cases_per_s']:.1f} cases/s, {wall:.0f} s]", flush=True)
    md = ["| attack | sensors | detector | AUC | detected at 5 % per-run FAR (95 % CI) "
          "| held-out twins alarmed | median delay after t_eff [s] | after the causal bound [s] "
          "| isolation | cases/s |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['attack']} | {r['layout']} | {r['kind']} | {r['auc']:.3f} "
                  f"| {r['detected']} | {r['twin_far']} | {r['delay_p50']} | {r['after_bound_p50']} "
                  f"| {r['isolation']} | {r['cases_per_s']:.1f} |")
    text = "\n".join(md) + "\n"
    print(text)
    if a.markdown:
        pathlib.Path(a.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
