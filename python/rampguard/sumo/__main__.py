"""``python -m rampguard.sumo run|fit|campaign ...`` (``--help`` on each)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib

from . import campaign as campmod
from . import cosim
from . import fit as fitmod


def _scenario(name: str, sets):
    import rampguard

    sc = rampguard.Scenario.load(name) if os.path.isfile(name) else rampguard.Scenario.preset(name)
    for a in sets:
        p, _, v = a.partition("=")
        try:
            val = tomllib.loads(f"v = {v}")["v"]
        except tomllib.TOMLDecodeError:
            val = v
        sc.set(p.strip(), val)
    return sc


def _common(p):
    p.add_argument("--lanes", type=int, default=cosim.DEFAULT_LANES, help="mainline lanes (3)")
    p.add_argument("--period", type=float, default=cosim.DEFAULT_PERIOD,
                   help="loop aggregation period [s] where a sensor has none (30)")
    p.add_argument("--warmup", type=float, default=cosim.DEFAULT_WARMUP,
                   help="SUMO warm-up before the loop's t = 0 [s] (300)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rampguard.sumo", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="one case and its nominal twin on SUMO traffic")
    r.add_argument("scenario", help="preset name or scenario file")
    r.add_argument("--out", required=True)
    r.add_argument("--seed", type=int)
    r.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    r.add_argument("--model", choices=["fit", "scenario"], default="fit",
                   help="the operator's model: fitted on nominal SUMO runs (default) or the "
                        "scenario's constants")
    r.add_argument("--fit-runs", type=int, default=2, help="nominal SUMO runs per mode for the fit")
    _common(r)
    f = sub.add_parser("fit", help="the operator's model from nominal SUMO runs (rampguard fit)")
    f.add_argument("scenario")
    f.add_argument("--out", required=True)
    f.add_argument("--set", action="append", default=[], metavar="PATH=VALUE")
    f.add_argument("--fit-runs", type=int, default=2)
    _common(f)
    c = sub.add_parser("campaign", help="a campaign file on SUMO traffic")
    c.add_argument("file")
    c.add_argument("--out", required=True)
    c.add_argument("--jobs", type=int, help="cases in parallel (processes; default [sumo] jobs, 1)")
    c.add_argument("--runs", type=int, help="replaces the seed count")
    c.add_argument("--stats-only", action="store_true",
                   help="no simulation: campaign.json from the run directories already in --out")
    a = ap.parse_args(argv)
    try:
        if a.cmd == "campaign":
            camp = campmod.run(a.file, a.out, jobs=a.jobs, runs=a.runs, stats_only=a.stats_only)
            for g in camp["groups"]:
                op = g["operating_point"]
                print(f"{g['name']}: AUC {g['auc']}, detection at {op['far_target']:.0%} per-run "
                      f"FAR {op['detection']['value']} [{op['detection']['lo']}, "
                      f"{op['detection']['hi']}], FAR {op['false_alarm_per_run']['value']}, "
                      f"median delay after the bound {(op['delay_after_bound_s'] or {}).get('p50')} s")
            print(f"wrote {os.path.join(a.out, 'campaign.json')}")
            return 0
        sc = _scenario(a.scenario, a.set)
        seed = getattr(a, "seed", None)
        base_seed = seed if seed is not None else sc.seed
        if a.cmd == "fit" or a.model == "fit":
            seeds = [2_000_000 + base_seed + i for i in range(a.fit_runs)]
            work = os.path.join(a.out, "fit") if a.cmd == "run" else a.out
            fitted, rec = fitmod.fit_model(sc, work, seeds, a.lanes, a.period, a.warmup)
            if a.cmd == "fit":
                os.makedirs(a.out, exist_ok=True)
                with open(os.path.join(a.out, "fit.json"), "w") as fh:
                    json.dump(rec, fh, indent=2)
                with open(os.path.join(a.out, "fitted.toml"), "w") as fh:
                    fh.write(fitted.to_toml())
                print("\n".join(rec["commands"]))
                print(f"wrote {os.path.join(a.out, 'fitted.toml')}")
                return 0
        else:
            fitted, rec = sc, None
        fit_dir = os.path.join(a.out, "fit")
        keep = {}
        if rec is not None:
            # run_case replaces the run directory: keep the fit's files
            for name in os.listdir(fit_dir):
                p = os.path.join(fit_dir, name)
                if os.path.isfile(p):
                    keep[name] = open(p).read()
        s = cosim.run_case(fitted, a.out, seed=seed, lanes=a.lanes, period=a.period,
                           warmup=a.warmup, demand_doc=tomllib.loads(sc.to_toml()))
        if rec is not None:
            os.makedirs(fit_dir, exist_ok=True)
            for name, text in keep.items():
                with open(os.path.join(fit_dir, name), "w") as fh:
                    fh.write(text)
            with open(os.path.join(fit_dir, "fit.json"), "w") as fh:
                json.dump(rec, fh, indent=2)
        d = s.get("detection") or {}
        rec2 = s["sumo"]
        print(f"seed {rec2['seed']}: effective {rec2['effective_s']} s, causal bound "
              f"{rec2['causal_bound_s']} s, twin identical before it: "
              f"{rec2['twin_check']['identical']}; alarms {d.get('alarms')}")
        print(f"wrote {a.out}")
        return 0
    except (ValueError, RuntimeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
