#!/usr/bin/env python3
"""Hostile-input audit of the command line: what a new user, or an attacker on a live feed, can
try. Four parts, each counting panics, hangs, wrong exit codes and silent mixes (all must be 0):

1. fields: every preset x every numeric field of its resolved scenario (`rampguard check`:
   every key with the defaults in place, `[detector.nonlinear]` and `[limits]` included, plus
   the optional keys a preset leaves out) x hostile values (fixed ones and seeded random ones
   spanning 1e-300..1e300), each as `rampguard run PRESET --set numerics.dx=10 --set
   path=value`. Exit 2 must name a path (`path = value rule`); exit 0 must leave finite outputs
   (no NaN, no empty CSV cell); exit 1 (numerical breakdown) is listed; anything else is a
   wrong exit code. Every value a run accepts is also given to `monitor` (the run's own feed),
   `calibrate --runs 1` and `campaign --runs 2`, which must not panic either.
2. monitor feeds: a genuine feed (a run's inputs.jsonl) with hostile records inserted one at a
   time (times off the clock, impossible readings, bad headers, garbage, long lines): each must
   be refused with one error line and the genuine records must decide exactly as in the clean
   feed (a difference is a silent mix).
3. directory races: two runs started together on one new --out, two `campaign --resume` on one
   directory, a run whose writes fail (a file-size limit for a full disk), reruns into the
   default directory; a directory holding two runs' files, a case run twice, or a half-written
   run is a silent mix.
4. campaign records: foreign, repeated and mismatched lines in cases.jsonl must be cut and
   counted by --resume and left out of a merge (a merge that differs from the unsharded
   campaign is a silent mix).

    python3 benches/bad_inputs.py target/release/rampguard [--presets fdi,dos] [--seed 7]
        [--workers 2] [--quick]

The random values come from Python's `random.Random(seed)` (default seed 19), printed in the
output. Prints one JSON line of counts per part and a total, then the first problems.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import tomllib

TIMEOUT = 90

FIXED = ["-1", "0", "1e-300", "1e-4", "0.5", "1e9", "1e308", "nan", "inf", "-inf", "-0.5",
         "3", "1e300"]

# optional keys a preset may leave out (absent keys have no value to find in `check`'s output)
OPTIONAL = ["numerics.dt", "numerics.sample_dt", "detector.dx", "detector.order",
            "attack.onset_s", "attack.end_s", "attack.target_mode", "attack.record_start_s",
            "attack.record_end_s", "control.u_min", "control.u_max", "modes[0].v_star",
            "modes[1].v_star", "sensors[0].noise_level"]


def run(cmd, timeout=TIMEOUT, **kw):
    try:
        return subprocess.run(cmd, capture_output=True, timeout=timeout, **kw)
    except subprocess.TimeoutExpired:
        return None


def text(b):
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else b


def panicked(r):
    return r is not None and (r.returncode in (101, 134, -6, -11) or "panicked" in text(r.stderr))


def numeric_paths(tree, prefix=""):
    out = []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += numeric_paths(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(tree, list):
        if tree and all(isinstance(x, dict) for x in tree):
            for i, v in enumerate(tree):
                out += numeric_paths(v, f"{prefix}[{i}]")
        elif tree and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in tree):
            out += [f"{prefix}[{i}]" for i in range(len(tree))]
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        out.append(prefix)
    return out


def outputs_finite(d):
    s = open(os.path.join(d, "summary.json")).read()
    if "NaN" in s or "Infinity" in s:
        return "summary.json holds NaN or Infinity"
    if json.loads(s)["conservation"]["relative_error"] is None:
        return "null conservation error"
    for f in ("timeseries.csv", "fields.csv"):
        for i, line in enumerate(open(os.path.join(d, f))):
            cells = line.rstrip("\n").split(",")
            if "" in cells:
                return f"{f} line {i + 1} has an empty (non-finite) cell"
    return None


class Tally:
    def __init__(self, name):
        self.name = name
        self.c = {"tried": 0, "refused": 0, "ran": 0, "breakdowns": 0, "panics": 0, "hangs": 0,
                  "wrong_exit": 0, "silent_mixes": 0, "nonfinite": 0}
        self.problems = []

    def add(self, key, what=None):
        self.c[key] += 1
        if what is not None:
            self.problems.append((self.name, key, what))

    def merge(self, other):
        for k, v in other.c.items():
            self.c[k] += v
        self.problems += other.problems


# ---------------------------------------------------------------------------------- part 1


def one_field(b, preset, path, value, work):
    t = Tally("fields")
    t.c["tried"] += 1
    os.makedirs(work, exist_ok=True)
    out = os.path.join(work, "run")
    sets = ["--set", "numerics.dx=10", "--set", f"{path}={value}"]
    r = run([b, "run", preset, "--no-plots", "--force", "--out", out, *sets])
    where = f"{preset} {path}={value}"
    if r is None:
        t.add("hangs", where)
        return t
    err = text(r.stderr)
    if panicked(r):
        t.add("panics", f"{where}: {err[-300:]}")
        return t
    if r.returncode == 2:
        if "=" in err and "error" in err:
            t.c["refused"] += 1
        else:
            t.add("wrong_exit", f"{where}: exit 2 without a named field: {err[-200:]}")
        return t
    if r.returncode == 1:
        bad = "setting" in err or "invalid" in err
        t.add("wrong_exit" if bad else "breakdowns", f"{where}: {err[-200:]}")
        return t
    if r.returncode != 0:
        t.add("wrong_exit", f"{where}: exit {r.returncode}: {err[-200:]}")
        return t
    t.c["ran"] += 1
    why = outputs_finite(out)
    if why:
        t.add("nonfinite", f"{where}: {why}")
    # the same value through the monitor (the run's own feed), calibrate and a campaign
    feed = os.path.join(out, "inputs.jsonl")
    # a campaign of two cases without held-out twins (calibration_runs = 0: four simulations)
    spec = os.path.join(work, "campaign.toml")
    with open(spec, "w") as f:
        f.write(f'base = "{preset}"\ncalibration_runs = 0\nset = {json.dumps(sets[1::2])}\n'
                "[axes]\nseeds = 2\n")
    for cmd in (
        [b, "monitor", preset, *sets, "--input", feed],
        [b, "calibrate", preset, *sets, "--runs", "1", "--out", out + "-cal"],
        [b, "campaign", spec, "--threads", "2", "--force", "--no-plots", "--out", out + "-camp"],
    ):
        r = run(cmd)
        name = cmd[1]
        if r is None:
            t.add("hangs", f"{name} {where}")
        elif panicked(r):
            t.add("panics", f"{name} {where}: {text(r.stderr)[-300:]}")
        elif r.returncode not in (0, 1, 2):
            t.add("wrong_exit", f"{name} {where}: exit {r.returncode}: {text(r.stderr)[-200:]}")
        elif name == "campaign" and r.returncode == 0 and "failed" in text(r.stdout):
            rep = json.load(open(os.path.join(out + "-camp", "campaign.json")))
            for i, e in rep["failures"]:
                if "panic" in e:
                    t.add("panics", f"campaign {where}: case {i}: {e[:200]}")
    return t


def fields(b, presets, rng, workers, quick):
    jobs = []
    for p in presets:
        r = run([b, "check", p])
        tree = tomllib.loads(text(r.stdout))
        paths = numeric_paths(tree)
        paths += [o for o in OPTIONAL if o not in paths and not (
            o.startswith("sensors") and "sensors" not in tree)]
        for path in paths:
            values = list(FIXED)
            for _ in range(2 if quick else 4):
                mag = 10 ** rng.uniform(-300, 300) if rng.random() < 0.3 else 10 ** rng.uniform(-6, 6)
                values.append(repr(rng.choice([-1, 1]) * mag))
            if quick:
                values = values[::2]
            jobs += [(p, path, v) for v in values]
    total = Tally("fields")
    work = tempfile.mkdtemp(prefix="rampguard-bad-")
    with cf.ThreadPoolExecutor(workers) as ex:
        for t in ex.map(lambda j: one_field(b, *j, work + f"/{threading_id()}"), jobs):
            total.merge(t)
    shutil.rmtree(work, ignore_errors=True)
    return total


def threading_id():
    import threading
    return threading.get_ident()


# ---------------------------------------------------------------------------------- part 2


def monitor_feeds(b, work):
    t = Tally("monitor")
    d = os.path.join(work, "feed")
    sets = ["--set", "numerics.dx=10", "--set", "numerics.order=1"]
    for preset in ("fdi", "fdi-sensors"):
        r = run([b, "run", preset, "--no-plots", "--force", "--out", d, *sets])
        assert r is not None and r.returncode == 0, text(r.stderr if r else b"hang")
        lines = open(os.path.join(d, "inputs.jsonl")).read().splitlines()
        header, records = lines[0], lines[1:]
        recs = [json.loads(x) for x in records]
        channels = json.loads(header)["channels"]
        dt = json.loads(header)["dt"]

        def feed(ls):
            p = subprocess.run([b, "monitor", preset, *sets, "--every"], input="\n".join(ls) + "\n",
                               capture_output=True, text=True, timeout=TIMEOUT)
            out = [json.loads(x) for x in p.stdout.splitlines()]
            return p, out

        _, base = feed([header] + records)
        decided = lambda out: [{k: v for k, v in x.items() if k != "line"} for x in out
                               if "alarm" in x and "end" not in x]
        base_d = decided(base)
        k = len(recs) // 2
        mid, nxt = recs[k], recs[k + 1]
        # inserted after the genuine record `mid`: times off the feed's clock, and records in
        # the slot of the next genuine one whose values are impossible
        hostile = []
        for v in (1e9, -1e9, 1e300, -1.0, mid["t"], mid["t"] + 1e-9, mid["t"] + 1e6, 1e15,
                  mid["t"] - dt):
            hostile.append(("t", {**mid, "t": v}))
        for ch in channels + ["q_s", "u_nominal"]:
            for v in (1e300, -1e300, 1e9, -50.0):
                hostile.append((ch, {**nxt, ch: v}))
        hostile += [("sigma", {**nxt, "sigma": 99}), ("sigma", {**nxt, "sigma": 0.5})]
        raw = ["not json", "{", "[1,2]", '{"t": 1}', "\x00\x01", "x" * (1 << 21),
               json.dumps({"rampguard": "inputs", "version": 1, "dt": None, "channels": channels}),
               header]
        cases = [(f, json.dumps(h)) for f, h in hostile] + [("raw", x) for x in raw]
        for field, line in cases:
            t.c["tried"] += 1
            ls = [header] + records[:k + 1] + [line] + records[k + 1:]
            try:
                p, out = feed(ls)
            except subprocess.TimeoutExpired:
                t.add("hangs", f"{preset} {field}: {line[:80]}")
                continue
            if "panicked" in p.stderr or p.returncode not in (0,):
                t.add("panics" if "panicked" in p.stderr else "wrong_exit",
                      f"{preset} {field}: exit {p.returncode}: {line[:80]} {p.stderr[-200:]}")
                continue
            errors = [x for x in out if "error" in x]
            if len(errors) != 1:
                t.add("silent_mixes", f"{preset} {field}: {len(errors)} error lines: {line[:80]}")
                continue
            t.c["refused"] += 1
            if decided(out) != base_d:
                t.add("silent_mixes", f"{preset} {field}: the genuine records decided otherwise "
                                      f"after {line[:80]}")
        # a header that does not fit or cannot be read stops with exit 2
        for h in (json.dumps({**json.loads(header), "dt": dt * 2}),
                  json.dumps({"rampguard": "inputs", "version": 1, "dt": None,
                              "channels": channels})):
            t.c["tried"] += 1
            p, out = feed([h] + records)
            if p.returncode != 2 or not out or "stopped" not in out[-1]:
                t.add("wrong_exit", f"{preset} header {h[:80]}: exit {p.returncode}")
            else:
                t.c["refused"] += 1
    return t


# ---------------------------------------------------------------------------------- part 3


def races(b, work, trials):
    t = Tally("directories")
    fast = ["--set", "numerics.dx=20", "--set", "numerics.order=1", "--set", "numerics.t_end=400"]
    for i in range(trials):
        t.c["tried"] += 1
        d = os.path.join(work, f"race-{i}")
        ps = [subprocess.Popen([b, "run", "fdi", "--no-plots", "--out", d, "--seed", str(s),
                                *fast], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
              for s in (1, 2)]
        codes = [p.wait(TIMEOUT) for p in ps]
        if sorted(codes) not in ([0, 0], [0, 2]):
            t.add("wrong_exit", f"two runs: exits {codes}")
        seeds = set()
        seeds.add(json.load(open(os.path.join(d, "summary.json")))["seed"])
        seeds.add(tomllib.load(open(os.path.join(d, "scenario.toml"), "rb"))["seed"])
        seeds.add(json.loads(open(os.path.join(d, "inputs.jsonl")).readline())["seed"])
        if len(seeds) != 1:
            t.add("silent_mixes", f"two runs on one --out left seeds {seeds}")
        else:
            t.c["refused" if 2 in codes else "ran"] += 1
    # two campaign --resume on one directory: no case twice
    for i in range(max(1, trials // 2)):
        t.c["tried"] += 1
        d = os.path.join(work, f"camp-{i}")
        args = [b, "campaign", "fdi", "--runs", "12", "--threads", "1", "--resume", "--no-plots",
                "--out", d, *fast]
        ps = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
              for _ in range(2)]
        codes = [p.wait(TIMEOUT * 3) for p in ps]
        idx = [json.loads(x)["index"] for x in open(os.path.join(d, "cases.jsonl"))]
        if len(idx) != len(set(idx)):
            t.add("silent_mixes", f"two --resume ran {len(idx) - len(set(idx))} cases twice")
        elif sorted(codes) not in ([0, 0], [0, 2]):
            t.add("wrong_exit", f"two --resume: exits {codes}")
        else:
            t.c["refused"] += 1
    # a run whose writes fail (a file-size limit stands in for a full disk): exit 3, the earlier
    # run intact
    t.c["tried"] += 1
    d = os.path.join(work, "full")
    subprocess.run([b, "run", "fdi", "--no-plots", "--out", d, *fast], capture_output=True)
    before = {f: open(os.path.join(d, f), "rb").read() for f in os.listdir(d)
              if os.path.isfile(os.path.join(d, f))}
    r = subprocess.run(["sh", "-c", f"trap '' XFSZ; ulimit -f 32; exec {b} run fdi --no-plots "
                        f"--seed 9 --out {d} {' '.join(fast)}"], capture_output=True)
    after = {f: open(os.path.join(d, f), "rb").read() for f in os.listdir(d)
             if os.path.isfile(os.path.join(d, f))}
    if r.returncode != 3:
        t.add("wrong_exit", f"a full disk: exit {r.returncode}")
    elif after != before or any(x.startswith(".rampguard-staging") for x in os.listdir(d)):
        t.add("silent_mixes", "a failed run changed the directory")
    else:
        t.c["refused"] += 1
    # reruns into the default directory: replaced and said so; another scenario refused
    t.c["tried"] += 1
    cwd = os.path.join(work, "cwd")
    os.makedirs(cwd, exist_ok=True)
    seq = [(["run", "fdi"], 0), (["run", "fdi", "--seed", "8"], 0), (["run", "fdi-sensors"], 0),
           (["run", "fdi-sensors", "--seed", "8"], 0)]
    for args, want in seq:
        r = subprocess.run([b, *args, "--no-plots", *fast], capture_output=True, cwd=cwd)
        if r.returncode != want:
            t.add("wrong_exit", f"{args}: exit {r.returncode}: {text(r.stderr)[-200:]}")
    s = json.load(open(os.path.join(cwd, "out/fdi/summary.json")))
    if s["seed"] != 8:
        t.add("silent_mixes", "the rerun did not replace out/fdi")
    else:
        t.c["ran"] += 1
    return t


# ---------------------------------------------------------------------------------- part 4


def campaign_records(b, work):
    t = Tally("campaign")
    fast = ["--set", "numerics.dx=20", "--set", "numerics.order=1", "--set", "numerics.t_end=400",
            "--threads", "1", "--no-plots"]
    full, s1, s2, out = (os.path.join(work, x) for x in ("c-full", "c-s1", "c-s2", "c-out"))
    subprocess.run([b, "campaign", "fdi", "--runs", "6", "--out", full, *fast], capture_output=True)
    for i, d in ((1, s1), (2, s2)):
        subprocess.run([b, "campaign", "fdi", "--runs", "6", "--shard", f"{i}/2", "--out", d,
                        *fast], capture_output=True)
    clean = open(os.path.join(s1, "cases.jsonl")).read()
    first = json.loads(clean.splitlines()[0])
    other = open(os.path.join(s2, "cases.jsonl")).readline().strip()
    bad = [json.dumps({**first, "index": 99}), json.dumps({**first, "seed": 1}), other,
           clean.splitlines()[0], json.dumps({**first, "index": -1})[:-3]]
    with open(os.path.join(s1, "cases.jsonl"), "w") as f:
        f.write(bad[1] + "\n" + clean + "\n".join(bad[:1] + bad[2:]) + "\n")
    strip = lambda d: {k: v for k, v in json.load(open(os.path.join(d, "campaign.json"))).items()
                       if k not in ("timings", "bad_lines")}
    t.c["tried"] += 1
    r = subprocess.run([b, "merge", s1, s2, "--out", out], capture_output=True)
    if r.returncode != 0:
        t.add("wrong_exit", f"merge: exit {r.returncode}: {text(r.stderr)[-200:]}")
    elif strip(out) != strip(full):
        t.add("silent_mixes", "a merge with foreign lines differs from the unsharded campaign")
    elif json.load(open(os.path.join(out, "campaign.json")))["bad_lines"] != 5:
        t.add("silent_mixes", "a merge did not count its 5 bad lines")
    else:
        t.c["refused"] += 1
    t.c["tried"] += 1
    r = subprocess.run([b, "campaign", "fdi", "--runs", "6", "--shard", "1/2", "--resume", "--out",
                        s1, *fast], capture_output=True)
    if r.returncode != 0 or "cut 5 bad line" not in text(r.stderr):
        t.add("silent_mixes", f"resume: exit {r.returncode}: {text(r.stderr)[-200:]}")
    elif open(os.path.join(s1, "cases.jsonl")).read() != clean:
        t.add("silent_mixes", "resume did not cut the bad lines")
    else:
        t.c["refused"] += 1
    # a resume of a finished campaign leaves it byte for byte
    t.c["tried"] += 1
    before = {f: open(os.path.join(full, f), "rb").read() for f in os.listdir(full)}
    subprocess.run([b, "campaign", "fdi", "--runs", "6", "--resume", "--out", full, *fast],
                   capture_output=True)
    after = {f: open(os.path.join(full, f), "rb").read() for f in os.listdir(full)}
    if after != before:
        t.add("silent_mixes", "a resume changed a finished campaign")
    else:
        t.c["ran"] += 1
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bin")
    ap.add_argument("--presets", default=None)
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="half the values (a smoke test)")
    ap.add_argument("--races", type=int, default=8, help="trials of each directory race")
    ap.add_argument("--parts", default="fields,monitor,directories,campaign")
    a = ap.parse_args()
    b = os.path.abspath(a.bin)
    presets = a.presets.split(",") if a.presets else [
        l.split()[0] for l in text(subprocess.run([b, "presets"], capture_output=True).stdout)
        .splitlines()]
    rng = random.Random(a.seed)
    print(json.dumps({"bin": b, "presets": presets, "seed": a.seed, "generator":
                      "python random.Random"}))
    work = tempfile.mkdtemp(prefix="rampguard-audit-")
    total = Tally("total")
    parts = a.parts.split(",")
    for name, f in (("fields", lambda: fields(b, presets, rng, a.workers, a.quick)),
                    ("monitor", lambda: monitor_feeds(b, work)),
                    ("directories", lambda: races(b, work, a.races)),
                    ("campaign", lambda: campaign_records(b, work))):
        if name not in parts:
            continue
        t = f()
        print(json.dumps({"part": name, **t.c}), flush=True)
        total.merge(t)
    print(json.dumps({"part": "total", **total.c}))
    for p in total.problems[:40]:
        print(p)
    shutil.rmtree(work, ignore_errors=True)
    bad = sum(total.c[k] for k in ("panics", "hangs", "wrong_exit", "silent_mixes", "nonfinite"))
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
