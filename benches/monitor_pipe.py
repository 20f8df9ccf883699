"""Throughput and latency of the online monitor, in one script:

- throughput: records per second through `rampguard replay DIR | rampguard monitor ...` (and
  the monitor alone on the file, and with --every), wall time of the whole pipe;
- latency: one record written to a running `rampguard monitor --every`, its decision line read
  back, one at a time (median, p99, max over the records), and the same for
  `rampguard.Monitor.push` in-process (when the Python package is installed).

    python3 benches/monitor_pipe.py [--bin target/release/rampguard] [--t-end 86400]

The feed is `rampguard run fdi --set numerics.dx=10 --set numerics.order=1 --set
numerics.t_end=T`'s inputs.jsonl (one record per loop step of 0.26 s: 331 201 records for a day).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description="monitor throughput and latency")
    ap.add_argument("--bin", type=pathlib.Path, default=REPO / "target" / "release" / "rampguard")
    ap.add_argument("--t-end", type=float, default=86400.0, help="seconds of feed")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--latency-records", type=int, default=5000)
    a = ap.parse_args()
    b = str(a.bin)
    sets = ["--set", "numerics.dx=10", "--set", "numerics.order=1",
            "--set", f"numerics.t_end={a.t_end}"]
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="rampguard-monitor-bench-"))
    run_dir = tmp / "run"
    subprocess.run([b, "run", "fdi", "--no-plots", "--out", str(run_dir), *sets], check=True,
                   capture_output=True)
    feed = run_dir / "inputs.jsonl"
    records = sum(1 for _ in open(feed)) - 1
    size_mb = feed.stat().st_size / 1e6
    alarms = json.load(open(run_dir / "summary.json"))["detection"]["alarms"]
    mon = " ".join([shlex.quote(b), "monitor", "fdi", *map(shlex.quote, sets)])
    pipes = {
        "replay | monitor": f"{shlex.quote(b)} replay {shlex.quote(str(run_dir))} | {mon}",
        "monitor --input FILE": f"{mon} --input {shlex.quote(str(feed))}",
        "replay | monitor --every": f"{shlex.quote(b)} replay {shlex.quote(str(run_dir))} | {mon} --every",
    }
    print(f"feed: {records} records ({size_mb:.1f} MB, {len(alarms)} alarms in the run), "
          f"{a.rounds} rounds, medians")
    # wall time, and CPU time of the whole pipe (both processes): on a shared machine the
    # pipe may not get its cores, the CPU time says what it costs
    print(f"{'pipeline':<28} {'wall [s]':>9} {'records/s':>11} {'cpu [s]':>8} {'records/cpu-s':>14}")
    for name, cmd in pipes.items():
        walls, cpus = [], []
        for _ in range(a.rounds):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            p = subprocess.run(cmd, shell=True, stdout=subprocess.PIPE, check=True)
            walls.append(time.perf_counter() - start)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
            end = json.loads(p.stdout.splitlines()[-1])
            assert end["records"] == records and end["alarms"] == len(alarms), end
        w, c = statistics.median(walls), statistics.median(cpus)
        print(f"{name:<28} {w:>9.3f} {records / w:>11.0f} {c:>8.3f} {records / c:>14.0f}")

    # latency: one record at a time through a running monitor
    lines = open(feed).read().splitlines()[1: 1 + a.latency_records]
    p = subprocess.Popen([b, "monitor", "fdi", "--every", *sets], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, bufsize=0)
    lat = []
    for line in lines:
        data = (line + "\n").encode()
        start = time.perf_counter_ns()
        p.stdin.write(data)
        out = p.stdout.readline()
        lat.append(time.perf_counter_ns() - start)
        assert out.startswith(b'{"t":'), out
    p.stdin.close()
    p.wait()
    report("record -> decision line (pipe, --every)", lat)
    try:
        import rampguard
    except ImportError:
        print("rampguard (Python) not installed: no in-process latency")
        return
    sc = rampguard.Scenario.preset("fdi")
    for s in ("numerics.dx=10", "numerics.order=1", f"numerics.t_end={a.t_end}"):
        k, v = s.split("=")
        sc.set(k, float(v) if "." in v else int(v))
    m = rampguard.Monitor(sc)
    recs = [json.loads(x) for x in lines]
    lat = []
    for r in recs:
        start = time.perf_counter_ns()
        m.push(r)
        lat.append(time.perf_counter_ns() - start)
    report("Monitor.push(dict), in-process", lat)


def report(name, ns):
    ns = sorted(ns)
    us = [x / 1e3 for x in ns]
    p99 = us[int(0.99 * (len(us) - 1))]
    print(f"{name:<40} median {statistics.median(us):7.1f} us  p99 {p99:7.1f} us  "
          f"max {us[-1]:8.1f} us  ({len(us)} records)")


if __name__ == "__main__":
    main()
