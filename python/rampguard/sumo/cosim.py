"""One co-simulation case: the scenario's operator (``rampguard.ExternalPlantLoop``) around a
SUMO road, its nominal twin, the twin check and the measured causal bound.

**Aggregation.** Every loop (the upstream ``q_s`` loop, each ``[[sensors]]`` position, the
outlet) counts each vehicle once when it first touches the loop and takes its speed then; a
reading is the interval's flow ``count / P`` [veh/s] over all lanes and the mean of the counted
speeds [m/s], delivered every ``P`` s (``period``, default 30 s: a loop detector's usual
interval; the scenario's ``[[sensors]] period_s`` is set to ``P`` where it has none) at the
loop step that ends the interval, ``None`` in between. The outlet flow is also the meter's ``y``
(held between deliveries, as rampguard's own aggregated outlet sensor) and ``q_s`` is the
upstream loop's flow plus the meter's nominal release ``r0`` (the paper's meter adds ``U`` to
the inflow ``q_s``; here ``U`` moves the ramp's release about ``r0``, see ``release_rate``). The loop period is ``numerics.sample_dt`` (set to 1 s where the scenario has
none); SUMO steps 0.5 s.

**Warm-up.** SUMO's road starts empty: it is driven ``warmup`` s (default 300 s) with the meter
at its nominal release before the loop's ``t = 0``; the same in the twin.

**Twin and causal bound.** The twin is the same SUMO run (same seed, same network and routes)
with ``attack.kind = "none"``. Every step's delivered values (``y``, ``q_s``, the readings) and
the ramp's releases are recorded in both; the twin check asserts they are identical before the
attack's effective time, and the causal bound is the first step at which a delivered reading
differs from the twin's (``inf`` if none does): with interval readings it is the end of the
first interval that saw the change.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tomllib
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from . import network as netmod
from . import road as roadmod

DEFAULT_PERIOD = 30.0
DEFAULT_WARMUP = 300.0
DEFAULT_LANES = 3


def _toml(sc) -> Dict[str, Any]:
    return tomllib.loads(sc.to_toml())


def mode_qstar(doc: Dict[str, Any]) -> Dict[int, float]:
    """Each mode's set point ``q* = rho* V(rho*)``, ``V(rho) = v_f (1 - (rho/rho_max)^gamma)``
    (or ``rho* v_star``) [veh/s], from a scenario's TOML."""
    seg = doc["segment"]
    out = {}
    for m in doc["modes"]:
        rs = m["rho_star"]
        v = m.get("v_star")
        if v is None:
            v = m["v_f"] * (1.0 - (rs / seg["rho_max"]) ** seg["gamma"])
        out[int(m["id"])] = rs * v
    return out


def demand_of(doc: Dict[str, Any], t_end: float) -> roadmod.Demand:
    """The road's demand [veh/h]: the scenario's ``[demand]`` (mainline; ramp, else
    ``ramp_share`` of the mainline's), else the schedule's mode set point ``q*`` split into
    ``(1 - ramp_share) q*`` on the mainline and ``ramp_share q*`` on the ramp, stepping at the
    schedule's changes. ``t`` of the profile is the loop's time; the warm-up holds its first
    value."""
    share = doc.get("control", {}).get("ramp_share", 0.2)
    d = doc.get("demand")
    if d and d.get("mainline"):
        main = [(float(t), float(v)) for t, v in d["mainline"]]
        ramp = [(float(t), float(v)) for t, v in d["ramp"]] if d.get("ramp") else \
            [(t, share * v) for t, v in main]
        return roadmod.Demand(main, ramp)
    q = mode_qstar(doc)
    sch = doc["schedule"]
    pts = [(0.0, q[int(sch["initial_mode"])])]
    for c in sch.get("changes", []):
        pts += [(float(c["t"]) - 1e-6, pts[-1][1]), (float(c["t"]), q[int(c["mode"])])]
    main = [(t, (1 - share) * v * 3600.0) for t, v in pts]
    ramp = [(t, share * v * 3600.0) for t, v in pts]
    return roadmod.Demand(main, ramp)


def prepare(sc, period: float = DEFAULT_PERIOD):
    """A copy of the scenario for SUMO: the loop period 1 s where ``numerics.sample_dt`` is
    unset, every sensor's ``period_s`` = ``period`` where unset."""
    sc = sc.copy()
    doc = _toml(sc)
    if doc["numerics"].get("sample_dt") is None:
        sc.set("numerics.sample_dt", 1.0)
    for i, s in enumerate(doc.get("sensors", [])):
        if s.get("period_s") is None:
            sc.set(f"sensors[{i}].period_s", float(period))
    return sc


@dataclass
class Trace:
    """What one side (attacked or twin) recorded, step by step."""

    t: List[float] = field(default_factory=list)
    delivered: List[tuple] = field(default_factory=list)
    r: List[Optional[float]] = field(default_factory=list)
    alarm: List[bool] = field(default_factory=list)
    rate: List[float] = field(default_factory=list)
    sigma_applied: List[int] = field(default_factory=list)
    releases: List[float] = field(default_factory=list)
    loops_csv: List[Tuple[float, str, float, Optional[float]]] = field(default_factory=list)
    effective: Optional[float] = None
    alarms: List[float] = field(default_factory=list)
    summary: Dict[str, Any] = field(default_factory=dict)


def nominal_release(doc: Dict[str, Any], qstar: Dict[int, float]) -> float:
    """The meter's nominal release ``r0 = ramp_share q*`` of the initial mode [veh/s]."""
    share = doc.get("control", {}).get("ramp_share", 0.2)
    return share * qstar[int(doc["schedule"]["initial_mode"])]


def release_rate(doc: Dict[str, Any], r0: float, u: float) -> float:
    """``r = clip(r0 + U, ramp_min, ramp_max)`` [veh/s]: the ramp command ``U`` moves the
    release about the nominal ``r0``, so the inflow at ``x = 0`` is ``q_main + r0 + U``, the
    paper's ``q_s + U`` with the operator's ``q_s = q_main + r0`` (see ``run_side``)."""
    c = doc.get("control", {})
    lo = c.get("ramp_min", 0.0)
    hi = c.get("ramp_max", 0.25)
    return min(max(r0 + u, lo), hi)


def run_side(sc, net: netmod.Network, routes: str, seed: int, warmup: float,
             out_dir: Optional[str], causal_bound=None, detect: bool = True) -> Tuple[Trace, Any]:
    """Drives one SUMO run under the scenario's operator; returns its trace and the loop
    (unfinished)."""
    from rampguard import ExternalPlantLoop

    doc = _toml(sc)
    qstar = mode_qstar(doc)
    loop = ExternalPlantLoop(sc, detect=detect)
    sch = doc["schedule"]
    schedule = [(warmup + float(c["t"]), int(c["mode"])) for c in sch.get("changes", [])]
    road = roadmod.SumoRoad(net, routes, seed, schedule, int(sch["initial_mode"]))
    road.start()
    tr = Trace()
    try:
        dt = loop.dt
        if abs(dt / roadmod.STEP_LENGTH - round(dt / roadmod.STEP_LENGTH)) > 1e-9:
            raise ValueError(f"numerics.sample_dt = {dt}: must be a multiple of SUMO's step "
                             f"{roadmod.STEP_LENGTH} s")
        channels = loop.channels
        periods = [float(s.get("period_s") or dt) for s in doc.get("sensors", [])]
        period = min(periods) if periods else DEFAULT_PERIOD
        if warmup < period:
            raise ValueError(f"sumo warmup = {warmup} s: must be at least the period {period} s "
                             "(the reading at t = 0 is the warm-up's last interval)")
        r0 = nominal_release(doc, qstar)
        road.advance(warmup - period, release_rate(doc, r0, 0.0))
        for lp in road.loops.values():
            lp.read(road.t)  # restart: the first delivery is the warm-up's last interval
        road.advance(period, release_rate(doc, r0, 0.0))
        next_delivery = 0.0
        y = qs = None
        while not loop.done:
            t = loop.time
            deliver = t + dt / 2 >= next_delivery
            readings: List[Optional[float]] = [None] * len(channels)
            if deliver:
                now = road.t
                values = {}
                for name, lp in road.loops.items():
                    values[name] = lp.read(now)
                    if name not in ("release",):
                        f, v = values[name]
                        tr.loops_csv.append((t, name, f, v))
                for i, ch in enumerate(channels):
                    kind, _, pos = ch.partition("_")
                    f, v = values[netmod.loop_name(float(pos[:-1]))]
                    readings[i] = f if kind == "flow" else v
                y = values[netmod.loop_name(net.length)][0]
                qs = values["qs"][0] + r0
                next_delivery += period
                out = loop.step(y, qs, readings, road.true_mode(road.t))
            else:
                out = loop.step(None, None, readings, road.true_mode(road.t))
            tr.t.append(t)
            tr.delivered.append((y if deliver else None, qs if deliver else None, *readings))
            tr.r.append(out["r"])
            tr.alarm.append(out["alarm"])
            tr.sigma_applied.append(out["sigma_applied"])
            rate = release_rate(doc, r0, out["u_applied"])
            tr.rate.append(rate)
            if not loop.done:
                road.advance(dt, rate)
        tr.releases = [x - warmup for x in road.light.releases if x > warmup]
        tr.effective = loop.effective_time
        tr.alarms = list(loop.alarms)
    finally:
        road.close()
    return tr, loop


def first_departure(a: Trace, b: Trace) -> float:
    """The first loop time at which a delivered reading of ``a`` differs from ``b``'s (inf)."""
    for t, x, y in zip(a.t, a.delivered, b.delivered):
        if x != y:
            return t
    return math.inf


def twin_check(a: Trace, b: Trace, te: Optional[float]) -> Dict[str, Any]:
    """Identical before the effective time: every delivered reading, release and command."""
    te = math.inf if te is None else te
    pre = [i for i, t in enumerate(a.t) if t < te]
    same_readings = all(a.delivered[i] == b.delivered[i] for i in pre)
    same_rate = all(a.rate[i] == b.rate[i] for i in pre)
    ra = [x for x in a.releases if x < te]
    rb = [x for x in b.releases if x < te]
    return {"before_effective_s": None if te == math.inf else te,
            "identical": bool(same_readings and same_rate and ra == rb),
            "readings_identical": bool(same_readings), "commands_identical": bool(same_rate),
            "releases_identical": ra == rb, "releases_before": len(ra)}


def write_loops_csv(path: str, tr: Trace) -> None:
    """``t,sensor,flow,speed`` (``rampguard fit``'s input; speed 0 for an empty interval)."""
    with open(path, "w") as f:
        f.write("t,sensor,flow,speed\n")
        for t, name, fl, v in tr.loops_csv:
            if name in ("qs",):
                continue
            f.write(f"{t:g},{name},{fl:.6f},{0.0 if v is None else v:.6f}\n")


def run_case(sc, out_dir: str, seed: Optional[int] = None, lanes: int = DEFAULT_LANES,
             period: float = DEFAULT_PERIOD, warmup: float = DEFAULT_WARMUP,
             demand_doc: Optional[Dict[str, Any]] = None, force: bool = True,
             keep_twin: bool = True) -> Dict[str, Any]:
    """Runs the attacked case and its twin into ``out_dir`` (the run directory; the twin's in
    ``out_dir/twin``); returns summary.json as a dict (also with the ``sumo`` record, written to
    ``out_dir/sumo.json``). ``demand_doc``: the scenario TOML the road's demand comes from
    (default ``sc``'s: pass the unfitted one when the operator's model was fitted)."""
    sc = prepare(sc, period)
    if seed is not None:
        sc.seed = int(seed)
    seed = sc.seed
    doc = _toml(sc)
    t_end = float(doc["numerics"]["t_end"])
    if os.path.exists(out_dir) and force:
        shutil.rmtree(out_dir)
    sdir = os.path.join(out_dir, "sumo")
    os.makedirs(sdir, exist_ok=True)
    positions = [float(s["position_m"]) for s in doc.get("sensors", [])]
    length = float(doc["segment"]["length"])
    net = netmod.build(sdir, length, positions, lanes=lanes)
    dem = demand_of(demand_doc or doc, t_end)
    # the profile in loop time; SUMO's clock runs `warmup` ahead
    shifted = roadmod.Demand([(0.0, dem.mainline[0][1])] + [(t + warmup, v) for t, v in dem.mainline],
                             [(0.0, dem.ramp[0][1])] + [(t + warmup, v) for t, v in dem.ramp])
    routes = os.path.join(sdir, "routes.rou.xml")
    with open(routes, "w") as f:
        f.write(roadmod.routes_xml(shifted, t_end + warmup + 10.0, int(doc["schedule"]["initial_mode"])))
    attacked = doc.get("attack", {}).get("kind", "none") != "none"
    twin_sc = sc.copy()
    twin_sc.set("attack.kind", "none")
    twin, twin_loop = run_side(twin_sc, net, routes, seed, warmup, None)
    if attacked:
        tr, loop = run_side(sc, net, routes, seed, warmup, None)
    else:
        tr, loop = twin, None
    bound = first_departure(tr, twin) if attacked else math.inf
    check = twin_check(tr, twin, tr.effective)
    if loop is None:
        summary = twin_loop.finish(out_dir, causal_bound=math.inf, force=True)
    else:
        summary = loop.finish(out_dir, causal_bound=bound, force=True)
        if keep_twin:
            twin_loop.finish(os.path.join(out_dir, "twin"), causal_bound=math.inf, force=True)
    write_loops_csv(os.path.join(out_dir, "loops.csv"), twin)
    with open(os.path.join(out_dir, "steps.csv"), "w") as f:
        f.write("t,r,alarm,sigma_applied,ramp_rate,r_twin\n")
        for i, t in enumerate(tr.t):
            r = tr.r[i]
            rt = twin.r[i]
            f.write(f"{t:g},{'' if r is None else repr(r)},{int(tr.alarm[i])},{tr.sigma_applied[i]},"
                    f"{tr.rate[i]:.6f},{'' if rt is None else repr(rt)}\n")
    rec = {
        "sumo_version": _sumo_version(),
        "seed": seed, "step_length_s": roadmod.STEP_LENGTH, "lanes": lanes,
        "warmup_s": warmup, "period_s": period, "loop_dt_s": float(sc.get("numerics.sample_dt")),
        "demand_veh_h": {"mainline": dem.mainline, "ramp": dem.ramp},
        "patterns": {str(k): {"speed_factor": v[0], "tau_s": v[1]} for k, v in roadmod.PATTERNS.items()},
        "meter": "r = clip(r0 + U, ramp_min, ramp_max), r0 = ramp_share q* of the initial mode; "
                 "one car per green, cycle 1/r; q_s = upstream loop flow + r0",
        "nominal_release_veh_s": nominal_release(doc, mode_qstar(doc)),
        "releases": len(tr.releases), "releases_twin": len(twin.releases),
        "rates": _rates(doc, tr),
        "causal_bound_s": None if bound == math.inf else bound,
        "effective_s": tr.effective, "twin_check": check,
        "r_max_after_warmup": _rmax(tr, doc), "r_max_twin_after_warmup": _rmax(twin, doc),
    }
    with open(os.path.join(out_dir, "sumo.json"), "w") as f:
        json.dump(rec, f, indent=2)
    summary["sumo"] = rec
    # the seed and the SUMO side recorded in summary.json too (readers ignore unknown keys)
    with open(os.path.join(out_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def _rates(doc: Dict[str, Any], tr: Trace) -> Dict[str, float]:
    """How long the release sat at ``ramp_min`` / ``ramp_max`` [s] and the releases per s."""
    c = doc.get("control", {})
    lo, hi = c.get("ramp_min", 0.0), c.get("ramp_max", 0.25)
    dt = tr.t[1] - tr.t[0] if len(tr.t) > 1 else 0.0
    span = tr.t[-1] if tr.t else 0.0
    return {"at_ramp_min_s": dt * sum(r <= lo for r in tr.rate),
            "at_ramp_max_s": dt * sum(r >= hi for r in tr.rate),
            "releases_per_s": len(tr.releases) / span if span else 0.0}


def _rmax(tr: Trace, doc: Dict[str, Any]) -> Optional[float]:
    w = float(doc.get("decision", {}).get("warmup_s", 0.0))
    vals = [r for t, r in zip(tr.t, tr.r) if r is not None and t >= w]
    return max(vals) if vals else None


def _sumo_version() -> Optional[str]:
    try:
        from importlib.metadata import version

        return version("eclipse-sumo")
    except Exception:  # noqa: BLE001 - a version is informative only
        return None
