"""A SUMO campaign: the operator's model fitted on nominal SUMO runs, the threshold calibrated
on held-out nominal SUMO twins, then the evaluated cases, each case a separate process (libsumo
holds global state), in parallel.

**The file** is a ``rampguard campaign`` file (``name``, ``base``, ``seed``, ``set``,
``group_by``, ``[axes]`` with ``seeds`` a count or a list and any scenario path as an axis) with
an optional ``[sumo]`` table: ``lanes`` (3), ``period_s`` (30), ``warmup_s`` (300),
``calibration_runs`` (20), ``fit_runs`` (2), ``far`` (0.05, the per-run false-alarm target),
``jobs`` (1), ``model`` (``"fit"``: the operator's model from ``rampguard fit`` on nominal SUMO
runs; ``"scenario"``: the base scenario's constants, e.g. for the backstepping detector, whose
observers refuse the fitted free-flow modes).

**Seeds.** Evaluated seeds are the list, else ``seed + i`` for ``i < seeds``; the calibration
twins use ``1_000_000 + seed + i``, the fit runs ``2_000_000 + seed + i``: the three sets are
disjoint while fewer than a million cases are evaluated.

**Statistics** (per group; ``campaign.json`` keeps the schema of ``rampguard campaign``): the
statistic of a run is the largest ``r`` after ``decision.warmup_s``; the threshold ``h`` is the
``k``-th largest of the calibration maxima with ``k = floor(far n) + 1`` (so at most
``floor(far n)`` of the ``n`` calibration twins exceed it); an evaluated run detects when ``r``
exceeds ``h`` at or after the attack's effective time (and the warm-up), causally when it does
at or after the measured causal bound; the delay is the first such crossing minus the effective
time (``delay_s``) or minus the bound (``delay_after_bound_s``); a crossing before the effective
time is an ``attacked_early_alarm``; the false-alarm rate is that of the
evaluated cases' own nominal twins at ``h``; AUC compares the attacked runs' maxima with the
twins'. Rates carry Wilson 95 % intervals. ``isolation`` is not measured here (``null``).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import itertools
import json
import math
import multiprocessing as mp
import os
import time
import tomllib
from typing import Any, Dict, List, Optional, Tuple

from . import cosim
from . import fit as fitmod


def wilson(count: int, trials: int, z: float = 1.959963984540054) -> Dict[str, Any]:
    """The rate ``count/trials`` with its Wilson score interval."""
    if trials == 0:
        return {"value": None, "lo": None, "hi": None, "count": 0, "trials": 0}
    p = count / trials
    d = 1 + z * z / trials
    c = (p + z * z / (2 * trials)) / d
    h = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / d
    lo = c - h if c - h > 1e-12 else 0.0
    hi = c + h if c + h < 1 - 1e-12 else 1.0
    return {"value": p, "lo": lo, "hi": hi, "count": count,
            "trials": trials}


def quantiles(xs: List[float]) -> Optional[Dict[str, Any]]:
    if not xs:
        return None
    s = sorted(xs)

    def q(p):
        k = p * (len(s) - 1)
        i = int(math.floor(k))
        j = min(i + 1, len(s) - 1)
        return s[i] + (s[j] - s[i]) * (k - i)

    return {"n": len(s), "min": s[0], "p10": q(0.1), "p50": q(0.5), "p90": q(0.9), "max": s[-1],
            "mean": sum(s) / len(s)}


def auc(pos: List[float], neg: List[float]) -> Optional[float]:
    """Mann-Whitney: P(attacked max > nominal max) + P(tie)/2."""
    if not pos or not neg:
        return None
    wins = sum((p > n) + 0.5 * (p == n) for p in pos for n in neg)
    return wins / (len(pos) * len(neg))


def threshold_for(maxima: List[float], far: float) -> float:
    s = sorted(maxima, reverse=True)
    k = int(math.floor(far * len(s))) + 1
    return s[min(k, len(s)) - 1]


def label(value: Any) -> str:
    """A group's label for an axis value: a sensor list by its positions (``100m+1000m``),
    else its JSON."""
    if isinstance(value, list) and value and all(isinstance(v, dict) and "position_m" in v
                                                 for v in value):
        return "+".join(f"{float(v['position_m']):g}m" for v in value)
    return value if isinstance(value, str) else json.dumps(value)


def _trace(run_dir: str) -> Tuple[List[float], List[Optional[float]], List[Optional[float]]]:
    t, r, rt = [], [], []
    with open(os.path.join(run_dir, "steps.csv")) as f:
        for row in csv.DictReader(f):
            t.append(float(row["t"]))
            r.append(float(row["r"]) if row["r"] else None)
            rt.append(float(row["r_twin"]) if row["r_twin"] else None)
    return t, r, rt


def first_crossing(t, r, h, warmup) -> Optional[float]:
    for ti, ri in zip(t, r):
        if ti >= warmup and ri is not None and ri > h:
            return ti
    return None


def _case(args) -> Dict[str, Any]:
    """One case in its own process: the run (attacked and twin) into ``out``."""
    toml_text, demand_text, out, seed, lanes, period, warmup = args
    import rampguard

    t0 = time.perf_counter()
    try:
        sc = rampguard.Scenario.from_toml(toml_text)
        s = cosim.run_case(sc, out, seed=seed, lanes=lanes, period=period, warmup=warmup,
                           demand_doc=tomllib.loads(demand_text), keep_twin=False)
    except Exception as e:  # noqa: BLE001 - reported as the case's failure (picklable text)
        raise RuntimeError(f"{type(e).__name__}: {e}") from None
    wall = time.perf_counter() - t0
    with open(os.path.join(out, "wall_s"), "w") as f:
        f.write(f"{wall}\n")
    return {"out": out, "seed": seed, "wall_s": wall, "sumo": s["sumo"]}


def _from_disk(out: str) -> Optional[Dict[str, Any]]:
    """A finished case's result from its run directory (``None``: not there)."""
    p = os.path.join(out, "sumo.json")
    if not os.path.exists(p):
        return None
    w = os.path.join(out, "wall_s")
    wall = float(open(w).read()) if os.path.exists(w) else None
    with open(p) as f:
        return {"out": out, "wall_s": wall, "sumo": json.load(f)}


def _pool(jobs: int):
    return cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"))


def load(path: str):
    """The campaign file: (spec dict, base Scenario with ``set`` applied)."""
    import rampguard

    with open(path, "rb") as f:
        spec = tomllib.load(f)
    base = spec.get("base")
    if not isinstance(base, str):
        raise ValueError(f"{path}: base: must be a preset name or a scenario file")
    cand = os.path.join(os.path.dirname(os.path.abspath(path)), base)
    sc = rampguard.Scenario.load(cand) if os.path.isfile(cand) else rampguard.Scenario.preset(base)
    for a in spec.get("set", []):
        p, _, v = a.partition("=")
        sc.set(p.strip(), tomllib.loads(f"v = {v}")["v"] if v else v)
    return spec, sc


def run(path: str, out: str, jobs: Optional[int] = None, runs: Optional[int] = None,
        stats_only: bool = False) -> Dict[str, Any]:
    """Runs the campaign file ``path`` into ``out``; returns campaign.json as a dict.
    ``stats_only``: no simulation, the statistics from the run directories already in ``out``
    (the fit's record from ``out/fit/fit.json``)."""
    t_start = time.perf_counter()
    spec, base = load(path)
    opt = spec.get("sumo", {})
    lanes = int(opt.get("lanes", cosim.DEFAULT_LANES))
    period = float(opt.get("period_s", cosim.DEFAULT_PERIOD))
    warmup = float(opt.get("warmup_s", cosim.DEFAULT_WARMUP))
    n_cal = int(opt.get("calibration_runs", 20))
    n_fit = int(opt.get("fit_runs", 2))
    far = float(opt.get("far", 0.05))
    jobs = int(jobs or opt.get("jobs", 1))
    seed0 = int(spec.get("seed", base.seed))
    axes = dict(spec.get("axes", {}))
    seeds_ax = axes.pop("seeds", 10)
    if runs is not None:
        seeds_ax = runs
    seeds = list(seeds_ax) if isinstance(seeds_ax, list) else [seed0 + i for i in range(int(seeds_ax))]
    os.makedirs(out, exist_ok=True)
    demand_text = base.to_toml()

    # 1. the model: rampguard fit on nominal SUMO runs (fit seeds)
    fit_seeds = [2_000_000 + seed0 + i for i in range(n_fit)]
    model = opt.get("model", "fit")
    if model not in ("fit", "scenario"):
        raise ValueError(f"{path}: sumo.model = {model!r}: must be \"fit\" or \"scenario\"")
    if model == "scenario":
        fitted, fit_rec = base, None
    elif stats_only:
        with open(os.path.join(out, "fit", "fit.json")) as f:
            fit_rec = json.load(f)
        fitted = base.copy()
        fitted.set("segment.rho_max", fit_rec["rho_max"])
        fitted.set("segment.gamma", fit_rec["gamma"])
        for i, m in enumerate(tomllib.loads(base.to_toml())["modes"]):
            c = fit_rec["modes"][str(int(m["id"]))]
            fitted.set(f"modes[{i}].v_f", c["v_f"])
            fitted.set(f"modes[{i}].rho_star", c["rho_star"])
    else:
        fitted, fit_rec = fitmod.fit_model(base, os.path.join(out, "fit"), fit_seeds, lanes,
                                           period, warmup)
        with open(os.path.join(out, "fit", "fit.json"), "w") as f:
            json.dump(fit_rec, f, indent=2)

    names = list(axes)
    group_by = spec.get("group_by", names)
    combos = list(itertools.product(*[axes[n] for n in names])) or [()]
    cal_seeds = [1_000_000 + seed0 + i for i in range(n_cal)]

    def scen(combo):
        sc = fitted.copy()
        for n, v in zip(names, combo):
            sc.set(n, v)
        return sc

    # 2. calibration: nominal twins of every distinct operator (attack stripped)
    jobs_list = []
    cal_key: Dict[str, str] = {}
    for ci, combo in enumerate(combos):
        sc = scen(combo)
        sc.set("attack.kind", "none")
        key = sc.to_toml()
        if key in cal_key.values():
            cal_key[str(ci)] = key
            continue
        cal_key[str(ci)] = key
        for s in cal_seeds:
            jobs_list.append(("cal", key, os.path.join(out, "calibration", f"op{ci}", f"seed{s}"), s))
    for ci, combo in enumerate(combos):
        toml_text = scen(combo).to_toml()
        for s in seeds:
            jobs_list.append(("case", toml_text, os.path.join(out, "cases", f"c{ci}", f"seed{s}"), s,
                              ci))
    results: Dict[str, Dict[str, Any]] = {}
    failures = []
    if stats_only:
        for j in jobs_list:
            r = _from_disk(j[2])
            if r is None:
                failures.append({"case": j[2], "error": "no run directory"})
            else:
                results[j[2]] = r
        jobs_list = []
    with _pool(jobs) as pool:
        futs = {pool.submit(_case, (j[1], demand_text, j[2], j[3], lanes, period, warmup)): j
                for j in jobs_list}
        for fu in cf.as_completed(futs):
            j = futs[fu]
            try:
                results[j[2]] = fu.result()
            except Exception as e:  # noqa: BLE001 - a failed case is reported, not fatal
                failures.append({"case": j[2], "error": str(e)})

    # 3. statistics per group
    groups: Dict[tuple, List[int]] = {}
    for ci, combo in enumerate(combos):
        gkey = tuple(label(v) for n, v in zip(names, combo) if n in group_by)
        groups.setdefault(gkey, []).append(ci)
    out_groups = []
    cal_out = []
    all_pos, all_neg = [], []
    walls = [r["wall_s"] for r in results.values() if r.get("wall_s") is not None]
    for gkey, cis in groups.items():
        first_ci = cis[0]
        key = cal_key[str(first_ci)]
        op = next(int(k) for k, v in cal_key.items() if v == key)
        cal_dirs = [os.path.join(out, "calibration", f"op{op}", f"seed{s}") for s in cal_seeds]
        cal_max = [results[d]["sumo"]["r_max_after_warmup"] for d in cal_dirs if d in results]
        cal_max = [x for x in cal_max if x is not None]
        doc = tomllib.loads(scen(combos[first_ci]).to_toml())
        w = float(doc.get("decision", {}).get("warmup_s", 0.0))
        h = threshold_for(cal_max, far) if cal_max else math.inf
        cal_out.append({"shape": "/".join(map(str, gkey)), "runs": len(cal_max), "seeds": cal_seeds,
                        "far_target": far, "threshold": h,
                        "false_alarm_per_run": wilson(sum(x > h for x in cal_max), len(cal_max))})
        pos, neg = [], []
        det = cdet = early = fa = 0
        delays, delays_b, bounds = [], [], []
        n_eff = 0
        n = 0
        for ci in cis:
            for s in seeds:
                d = os.path.join(out, "cases", f"c{ci}", f"seed{s}")
                if d not in results:
                    continue
                n += 1
                rec = results[d]["sumo"]
                t, r, rt = _trace(d)
                if rec["r_max_after_warmup"] is not None:
                    pos.append(rec["r_max_after_warmup"])
                if rec["r_max_twin_after_warmup"] is not None:
                    neg.append(rec["r_max_twin_after_warmup"])
                if first_crossing(t, rt, h, w) is not None:
                    fa += 1
                te = rec["effective_s"]
                if te is None:
                    continue
                n_eff += 1
                b = rec["causal_bound_s"]
                if b is not None:
                    bounds.append(b)
                first = first_crossing(t, r, h, w)
                if first is not None and first < te:
                    early += 1  # an alarm before the attack could act
                tc = first_crossing(t, r, h, max(w, te))
                if tc is None:
                    continue
                det += 1
                delays.append(tc - te)
                tb = first_crossing(t, r, h, max(w, b)) if b is not None else None
                if tb is not None:
                    cdet += 1
                    delays_b.append(tb - b)
        all_pos += pos
        all_neg += neg
        opp = {"far_target": far, "threshold": h, "false_alarm_per_run": wilson(fa, n),
               "detection": wilson(det, n_eff), "isolation": None,
               "delay_s": quantiles(delays), "delay_after_bound_s": quantiles(delays_b)}
        out_groups.append({
            "name": "/".join(map(str, gkey)) or spec.get("name", base.name),
            "group": list(gkey), "cases": n, "failed": sum(1 for f in failures),
            "not_effective": n - n_eff, "causal_detection": wilson(cdet, n_eff),
            "causal_delay_s": quantiles(delays_b), "causal_bound_s": quantiles(bounds),
            "isolation": None, "transport_time_s": [], "false_alarm_per_run": wilson(fa, n),
            "false_alarm_per_sample": None, "operating_point": opp,
            "detection": wilson(det, n_eff), "misses": n_eff - det, "delay_s": quantiles(delays),
            "attacked_early_alarm": wilson(early, n_eff), "auc": auc(pos, neg),
            "extra_vehicle_hours": None, "max_queue_veh": None,
        })
    camp = {
        "name": spec.get("name", base.name), "base": spec.get("base"), "seed": seed0,
        "cases_total": len(combos) * len(seeds), "cases": len([k for k in results if "/cases/" in k]),
        "failed": len(failures), "failures": failures, "group_by": group_by, "groups": out_groups,
        "roc_rule": "threshold on max r after decision.warmup_s", "auc_window": None,
        "auc": auc(all_pos, all_neg), "roc": [], "calibration": cal_out,
        "detector": base.get("detector.kind") if _has(base, "detector.kind") else None,
        "timings": {"cases": len(combos) * len(seeds), "simulations": sum(1 if "/calibration/" in k else 2 for k in results),
                    "wall_s": time.perf_counter() - t_start,
                    "case_wall_s": quantiles(walls), "cases_per_second":
                        (len(results) / (time.perf_counter() - t_start)), "threads": jobs},
        "partial": bool(failures), "bad_lines": 0,
        "sumo": {"lanes": lanes, "period_s": period, "warmup_s": warmup, "fit": fit_rec,
                 "calibration_seeds": cal_seeds, "evaluated_seeds": seeds, "fit_seeds": fit_seeds},
    }
    with open(os.path.join(out, "campaign.json"), "w") as f:
        json.dump(camp, f, indent=2)
    return camp


def _has(sc, path: str) -> bool:
    try:
        sc.get(path)
        return True
    except Exception:  # noqa: BLE001
        return False
