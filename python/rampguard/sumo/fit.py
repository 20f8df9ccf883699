"""The operator's model for SUMO traffic: ``rampguard fit`` on nominal SUMO runs.

For each mode of the scenario, nominal SUMO runs of that mode alone (the schedule without
changes, no attack; seeds ``fit_seeds``, disjoint from the evaluated ones) write their loops'
interval readings to ``fit_mode{ID}.csv`` (``t,sensor,flow,speed``); ``rampguard fit CSV --mode
ID`` fits ``V(rho) = v_f (1 - (rho/rho_max)^gamma)`` to them. The fitted scenario takes
``rho_max`` and ``gamma`` from the initial mode's fit (the model shares them across modes), its
``v_f`` too, and each other mode's ``v_f`` by least squares on that mode's data with the
initial mode's ``rho_max``, ``gamma`` fixed (free-flow data do not separate ``v_f`` from
``rho_max`` and ``gamma``: fitted alone, mode 2 came out faster than mode 3). When the initial
mode's fit leaves the model's range (``rho_max`` outside (0, 1] veh/m or ``gamma`` outside
(0, 10]: unidentified, as free-flow data allow), the scenario's ``rho_max`` and ``gamma`` are
kept and every mode's ``v_f`` is fitted with them fixed (``segment_source`` in the record); each mode's ``rho_star`` is re-solved on the fitted
diagram's free-flow branch so that its set point ``q* = rho* V(rho*)`` stays the scenario's (the
demand level the operator meters for). SUMO's traffic here is free-flowing (see
``network``), so the fit identifies ``v_f`` well and ``rho_max``, ``gamma`` poorly: the
fragments' comments give the intervals.
"""

from __future__ import annotations

import math
import os
import tomllib
from typing import Any, Dict, List, Sequence

from . import cosim
from . import network as netmod
from . import road as roadmod


def fit_csv(csv: str, mode: int, out: str) -> str:
    """``rampguard fit CSV --mode MODE --out OUT``: the fragment written to ``out`` and
    returned. The fit runs in the extension (``rampguard._core.fit_fragment``, the command's
    own code: the same bytes); no command line is needed."""
    from rampguard import _core

    text = _core.fit_fragment(csv, mode)
    with open(out, "w") as f:
        f.write(text)
    return text


def nominal_rows(sc, mode: int, seed: int, work: str, lanes: int, period: float,
                 warmup: float) -> List[str]:
    """One nominal SUMO run of ``mode`` alone; its loops' CSV rows (without the header)."""
    sc = cosim.prepare(sc, period)
    sc.set("schedule.initial_mode", mode)
    sc.set("schedule.changes", [])
    sc.set("attack.kind", "none")
    sc.seed = seed
    doc = cosim._toml(sc)
    t_end = float(doc["numerics"]["t_end"])
    os.makedirs(work, exist_ok=True)
    positions = [float(s["position_m"]) for s in doc.get("sensors", [])]
    net = netmod.build(work, float(doc["segment"]["length"]), positions, lanes=lanes)
    dem = cosim.demand_of(doc, t_end)
    routes = os.path.join(work, f"routes_m{mode}_s{seed}.rou.xml")
    with open(routes, "w") as f:
        f.write(roadmod.routes_xml(dem, t_end + warmup + 10.0, mode))
    tr, _ = cosim.run_side(sc, net, routes, seed, warmup, None, detect=False)
    rows = []
    for t, name, fl, v in tr.loops_csv:
        if name == "qs" or v is None:
            continue
        rows.append(f"{t:g},{name},{fl:.6f},{v:.6f}")
    return rows


def v_f_given(rows: List[str], rho_max: float, gamma: float) -> float:
    """``v_f`` by least squares on the speeds with ``rho_max``, ``gamma`` fixed (the closed
    form ``rampguard fit`` uses inside its search): ``v_f = sum(v w) / sum(w^2)``,
    ``w = 1 - (rho/rho_max)^gamma``, ``rho = flow/speed``."""
    num = den = 0.0
    for row in rows:
        _, _, fl, v = row.split(",")
        fl, v = float(fl), float(v)
        if fl <= 0 or v <= 0:
            continue
        w = 1.0 - (fl / v / rho_max) ** gamma
        num += v * w
        den += w * w
    if den <= 0:
        raise ValueError("no loop interval with vehicles to fit v_f on")
    return num / den


def free_flow_rho(q: float, v_f: float, rho_max: float, gamma: float) -> float:
    """The density below the critical one with ``rho V(rho) = q`` (bisection; ``ValueError``
    when ``q`` exceeds the fitted capacity)."""
    f = lambda r: r * v_f * (1.0 - (r / rho_max) ** gamma)  # noqa: E731
    crit = rho_max / (1.0 + gamma) ** (1.0 / gamma)
    if f(crit) < q:
        raise ValueError(f"q* = {q:.4f} veh/s exceeds the fitted capacity {f(crit):.4f} veh/s")
    lo, hi = 0.0, crit
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) < q:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def fit_model(sc, work: str, seeds: Sequence[int], lanes: int = cosim.DEFAULT_LANES,
              period: float = cosim.DEFAULT_PERIOD, warmup: float = cosim.DEFAULT_WARMUP):
    """Fits each mode (see the module documentation); returns ``(fitted scenario, record)``
    where the record holds the commands, the fragments and the constants."""
    os.makedirs(work, exist_ok=True)
    doc = cosim._toml(sc)
    qstar = cosim.mode_qstar(doc)
    init = int(doc["schedule"]["initial_mode"])
    fits: Dict[int, Dict[str, Any]] = {}
    commands = []
    for m in sorted(qstar):
        rows: List[str] = []
        for s in seeds:
            rows += nominal_rows(sc, m, int(s), os.path.join(work, "net"), lanes, period, warmup)
        csv = os.path.join(work, f"fit_mode{m}.csv")
        with open(csv, "w") as f:
            f.write("t,sensor,flow,speed\n" + "\n".join(rows) + "\n")
        frag = os.path.join(work, f"fit_mode{m}.toml")
        try:
            text = fit_csv(csv, m, frag)
        except ValueError as e:
            raise RuntimeError(f"rampguard fit {csv} --mode {m}: {e}") from None
        commands.append(" ".join(["rampguard", "fit", csv, "--mode", str(m), "--out", frag]))
        parsed = tomllib.loads(text)
        fits[m] = {"segment": parsed["segment"], "v_f": parsed["modes"][0]["v_f"],
                   "comments": [ln for ln in text.splitlines() if ln.startswith("#")],
                   "points": len(rows), "rows": rows}
    fitted = sc.copy()
    rho_max = float(fits[init]["segment"]["rho_max"])
    gamma = float(fits[init]["segment"]["gamma"])
    if 0.0 < rho_max <= 1.0 and 0.0 < gamma <= 10.0:
        segment_source = "fit"
    else:
        # free-flow data left the segment unidentified, beyond the model's range: the
        # scenario's rho_max and gamma, every v_f by least squares with them fixed
        segment_source = (f"scenario: the fit's rho_max = {rho_max:.4g} veh/m, gamma = "
                          f"{gamma:.4g} lie outside (0, 1] x (0, 10]")
        rho_max = float(doc["segment"]["rho_max"])
        gamma = float(doc["segment"]["gamma"])
    fitted.set("segment.rho_max", rho_max)
    fitted.set("segment.gamma", gamma)
    constants = {}
    for i, mdoc in enumerate(doc["modes"]):
        m = int(mdoc["id"])
        v_f = float(fits[m]["v_f"]) if m == init and segment_source == "fit" else \
            v_f_given(fits[m]["rows"], rho_max, gamma)
        fits[m]["v_f_used"] = v_f
        rs = free_flow_rho(qstar[m], v_f, rho_max, gamma)
        fitted.set(f"modes[{i}].v_f", v_f)
        fitted.set(f"modes[{i}].rho_star", rs)
        if mdoc.get("v_star") is not None:
            fitted.set(f"modes[{i}].v_star", v_f * (1.0 - (rs / rho_max) ** gamma))
        constants[m] = {"v_f": v_f, "rho_star": rs, "q_star": qstar[m],
                        "v_star": v_f * (1.0 - (rs / rho_max) ** gamma)}
    for v in fits.values():
        v.pop("rows")
    rec = {"seeds": list(map(int, seeds)), "commands": commands, "rho_max": rho_max,
           "segment_source": segment_source,
           "gamma": gamma, "modes": {str(k): v for k, v in constants.items()},
           "fits": {str(k): v for k, v in fits.items()}}
    if not math.isfinite(rho_max):
        raise RuntimeError("the fit gave a non-finite rho_max")
    return fitted, rec
