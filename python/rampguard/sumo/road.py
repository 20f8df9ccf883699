"""One SUMO run of the case study's road through libsumo: demand, the ramp meter as a traffic
light, the modes as driving patterns, and the loops' interval readings.

**The meter** (``RampLight``). The operator's loop returns the ramp command ``U`` [veh/s]. As
rampguard's physical meter (``control.meter = "physical"``), the ramp's release rate is
``r = clip(r0 + U, ramp_min, ramp_max)`` with ``r0 = ramp_share q*`` of the initial mode
(``cosim.release_rate``).
A real meter releases one car per green: the light turns green when a cycle ``C = 1/r`` [s] has
passed since the last green began and a vehicle waits (is within ``PRESENCE`` m of the stop
line: the meter's presence detector), and turns red as soon as one vehicle has
crossed the stop-line loop (or after ``GREEN_MAX`` s). ``r <= 0`` holds red. ``ramp_max``
= 0.25 veh/s is a 4 s cycle (900 veh/h, a single-lane meter's usual maximum).

**Modes** (``PATTERNS``) are driving patterns: at each change of the scenario's schedule every
vehicle's speed factor is scaled to the new mode's ``speed_factor`` and the vehicle type's
``tau`` (the desired time headway [s]) set; vehicles departing later draw from the new pattern.
The speed factor is ``v_f / 32 m/s`` of the paper's mode (24/28/32 m/s: 0.75/0.875/1.0), the
headway 1.6/1.3/1.0 s: rain is slower, with longer headways.

**Randomness**: SUMO's own (departure times of the Poisson flows, driver imperfection ``sigma``,
speed factors) from ``--seed``; nothing else is random here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from .network import Network

STEP_LENGTH = 0.5
GREEN_MAX = 3.0
#: a vehicle this close to the stop line [m] is waiting (the meter's presence detector)
PRESENCE = 15.0
#: mode id -> (speed factor, tau [s]) of the paper's rainy / light / heavy modes
PATTERNS = {1: (0.75, 1.6), 2: (0.875, 1.3), 3: (1.0, 1.0)}
DEMAND_BIN = 60.0


def _libsumo():
    import libsumo

    return libsumo


@dataclass
class Demand:
    """Piecewise-linear demand profiles ``[[t_s, veh_h], ...]`` (held beyond the ends)."""

    mainline: List[Tuple[float, float]]
    ramp: List[Tuple[float, float]]

    @staticmethod
    def at(profile: Sequence[Tuple[float, float]], t: float) -> float:
        if t <= profile[0][0]:
            return profile[0][1]
        for (t0, d0), (t1, d1) in zip(profile, profile[1:]):
            if t <= t1:
                return d0 + (d1 - d0) * (t - t0) / (t1 - t0)
        return profile[-1][1]


def routes_xml(demand: Demand, t_end: float, mode: int) -> str:
    """The route file: one vehicle type (Krauss, ``sigma`` 0.5, speed factor spread 0.05) and
    Poisson flows (``period="exp(rate)"``) per ``DEMAND_BIN`` s bin at the profile's value at the
    bin's middle, mainline from the approach, ramp from the ramp's start."""
    sf, tau = PATTERNS[mode]
    out = ['<routes>',
           f'  <vType id="car" length="5" minGap="2.5" accel="2.6" decel="4.5" sigma="0.5" '
           f'tau="{tau}" speedFactor="normc({sf},0.05,0.5,1.5)" />',
           '  <route id="main" edges="approach merge segment exit"/>',
           '  <route id="onramp" edges="ramp ramp_link merge segment exit"/>']
    flows = []
    t = 0.0
    k = 0
    while t < t_end:
        t1 = min(t + DEMAND_BIN, t_end)
        mid = 0.5 * (t + t1)
        for name, profile, route, lane in (("m", demand.mainline, "main", "best"),
                                           ("r", demand.ramp, "onramp", "0")):
            rate = Demand.at(profile, mid) / 3600.0
            if rate > 0:
                flows.append((t, f'  <flow id="{name}{k}" type="car" route="{route}" begin="{t}" '
                                 f'end="{t1}" period="exp({rate:.6f})" departLane="{lane}" '
                                 f'departSpeed="max"/>'))
        t = t1
        k += 1
    out += [f for _, f in sorted(flows, key=lambda p: p[0])]
    out.append('</routes>')
    return "\n".join(out) + "\n"


class RampLight:
    """One car per green at the cycle ``1/r`` (see the module documentation)."""

    def __init__(self, ts, light_id: str, release_loop: str):
        self.ts = ts
        self.id = light_id
        self.loop = release_loop
        self.rate = 0.0
        self.green_since: Optional[float] = None
        self.last_green = -math.inf
        self.releases: List[float] = []
        ts.trafficlight.setRedYellowGreenState(light_id, "r")

    def control(self, t: float, waiting: bool, released: int) -> None:
        """Called every SUMO step at time ``t`` with whether a vehicle waits at the light and
        how many crossed the stop-line loop in the step."""
        if self.green_since is not None:
            if released > 0 or t - self.green_since >= GREEN_MAX:
                self.ts.trafficlight.setRedYellowGreenState(self.id, "r")
                self.green_since = None
            return
        if self.rate > 0 and waiting and t - self.last_green >= 1.0 / self.rate - 1e-9:
            self.ts.trafficlight.setRedYellowGreenState(self.id, "G")
            self.green_since = t
            self.last_green = t


class Loop:
    """A cross-section of one induction loop per lane: the vehicles counted once each (a new
    id on a lane's loop), their speeds at the crossing; ``read()`` gives the interval's flow
    [veh/s] over all lanes and its mean speed [m/s] (``None`` without vehicles), and restarts."""

    def __init__(self, ts, ids: List[str]):
        self.ts = ts
        self.ids = ids
        self.prev: List[set] = [set() for _ in ids]
        self.count = 0
        self.speed_sum = 0.0
        self.since = 0.0

    def sample(self) -> int:
        new = 0
        for i, d in enumerate(self.ids):
            now = set(self.ts.inductionloop.getLastStepVehicleIDs(d))
            fresh = now - self.prev[i]
            for v in fresh:
                self.speed_sum += self.ts.vehicle.getSpeed(v)
            new += len(fresh)
            self.prev[i] = now
        self.count += new
        return new

    def read(self, t: float) -> Tuple[float, Optional[float]]:
        span = t - self.since
        flow = self.count / span if span > 0 else 0.0
        speed = self.speed_sum / self.count if self.count else None
        self.count = 0
        self.speed_sum = 0.0
        self.since = t
        return flow, speed


class SumoRoad:
    """The road of one run: ``start()``, then ``advance(dt, ramp_rate)`` steps SUMO by ``dt``
    (a multiple of ``STEP_LENGTH``) with the meter at ``ramp_rate`` [veh/s]; the loops
    accumulate until ``read(name, t)``."""

    def __init__(self, net: Network, routes_file: str, seed: int, schedule: List[Tuple[float, int]],
                 initial_mode: int):
        self.net = net
        self.routes = routes_file
        self.seed = seed
        self.schedule = sorted(schedule)
        self.mode = initial_mode
        self.t = 0.0
        self.ts = None

    def start(self) -> None:
        ts = _libsumo()
        ts.start(["sumo", "-n", self.net.net_file, "-r", self.routes, "-a", self.net.additional_file,
                  "--step-length", str(STEP_LENGTH), "--seed", str(self.seed),
                  "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
                  "--time-to-teleport", "-1", "--default.speeddev", "0.05"])
        self.ts = ts
        lanes = self.net.lanes
        self.loops: Dict[str, Loop] = {}
        for name, (edge, _, _) in self.net.loops.items():
            n = 1 if edge.startswith("ramp") else lanes + (edge == "merge")
            self.loops[name] = Loop(ts, [f"{name}_{i}" for i in range(n)])
        self.light = RampLight(ts, self.net.light, "release_0")
        self.ramp_length = ts.lane.getLength("ramp_0")

    def _apply_pattern(self, mode: int) -> None:
        ts = self.ts
        old_sf, _ = PATTERNS[self.mode]
        sf, tau = PATTERNS[mode]
        ts.vehicletype.setTau("car", tau)
        ts.vehicletype.setSpeedFactor("car", sf)
        for v in ts.vehicle.getIDList():
            ts.vehicle.setSpeedFactor(v, ts.vehicle.getSpeedFactor(v) * sf / old_sf)
        self.mode = mode

    def true_mode(self, t: float) -> int:
        m = self.mode
        for tc, mode in self.schedule:
            if tc <= t + 1e-9:
                m = mode
        return m

    def advance(self, dt: float, ramp_rate: float) -> None:
        n = round(dt / STEP_LENGTH)
        self.light.rate = ramp_rate
        ts = self.ts
        for _ in range(n):
            ts.simulationStep()
            self.t = ts.simulation.getTime()
            m = self.true_mode(self.t)
            if m != self.mode:
                self._apply_pattern(m)
            released = 0
            for name, loop in self.loops.items():
                k = loop.sample()
                if name == "release":
                    released = k
            if released:
                self.light.releases.extend([self.t] * released)
            waiting = any(ts.vehicle.getLanePosition(v) >= self.ramp_length - PRESENCE
                          for v in ts.lane.getLastStepVehicleIDs("ramp_0"))
            self.light.control(self.t, waiting, released)

    def ramp_queue(self) -> int:
        return self.ts.edge.getLastStepVehicleNumber("ramp")

    def close(self) -> None:
        if self.ts is not None:
            self.ts.close()
            self.ts = None
