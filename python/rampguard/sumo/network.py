"""The case study's road as a SUMO network, built with netconvert from plain node and edge XML.

Layout (x along the mainline [m], the segment of the scenario is ``0 <= x <= L``)::

    x = -UPSTREAM          x = 0                          x = L         x = L + TAIL
    up ----- "approach" ---- m0 -- "merge" -- a1 -- "segment" -- m1 --- "exit" --- end
                 loop "qs" at x = -QS_LOOP   loops at each [[sensors]] position and at the outlet
                             ^
    rs --- "ramp" --- rl (traffic_light) --- "ramp_link" ---/   (the on-ramp joins at x = 0)

- the mainline has ``lanes`` lanes (default 3: the paper's equilibria, 0.72-0.96 veh/s, are
  2 600-3 500 veh/h, above what one lane carries; three lanes carry them at 860-1 150 veh/h per
  lane, heavy but free-flowing traffic) with the speed limit ``vmax`` (32 m/s, the paper's
  largest ``v_f``);
- the ramp joins as an acceleration lane: ``merge`` (``0 <= x < ACCEL``) has ``lanes + 1``
  lanes, the added one ending at ``a1`` (SUMO's usual on-ramp; a priority junction onto the
  mainline's right lane made the ramp merge-limited at these flows);
- the ramp is one lane of ``RAMP_LENGTH`` m before the light (its queue storage) and
  ``RAMP_LINK`` m after it; the light's node is ``type="traffic_light"``: one controlled link;
- a loop is one induction loop per lane at the same position; the outlet loop sits
  ``OUTLET_OFFSET`` m before the segment's end (SUMO's loops must lie inside an edge);
- a stop-line loop on ``ramp_link`` 1 m after the light counts the releases.
"""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass, field
from typing import List, Sequence

UPSTREAM = 500.0
QS_LOOP = 100.0
TAIL = 200.0
RAMP_LENGTH = 300.0
RAMP_LINK = 60.0
OUTLET_OFFSET = 10.0
RAMP_VMAX = 20.0
ACCEL = 150.0


@dataclass
class Network:
    """The files of a built network and where its loops are."""

    net_file: str
    additional_file: str
    lanes: int
    length: float
    #: loop name -> (edge, position on the edge [m], road position x [m])
    loops: dict = field(default_factory=dict)
    light: str = "rl"


def _netconvert() -> str:
    import sumo  # the eclipse-sumo wheel: binaries under sumo.SUMO_HOME/bin

    exe = os.path.join(sumo.SUMO_HOME, "bin", "netconvert")
    return exe if os.path.exists(exe) else "netconvert"


def loop_name(x: float) -> str:
    """The loop at road position ``x`` [m] (``loop_100m``)."""
    return f"loop_{x:g}m"


def build(out_dir: str, length: float, sensor_positions: Sequence[float], lanes: int = 3,
          vmax: float = 32.0, period: float = 1.0) -> Network:
    """Writes ``nodes.nod.xml``, ``edges.edg.xml``, ``net.net.xml`` (netconvert) and
    ``loops.add.xml`` into ``out_dir``. ``sensor_positions`` are the scenario's ``[[sensors]]``
    positions in ``[0, length]`` [m] (one at ``length`` is the outlet loop, placed
    ``OUTLET_OFFSET`` before the end). Raises ``ValueError`` on a bad position or lane count,
    ``RuntimeError`` when netconvert fails."""
    if not (1 <= lanes <= 6):
        raise ValueError(f"sumo.lanes = {lanes}: must be 1 to 6")
    if not (length > ACCEL + 2 * OUTLET_OFFSET):
        raise ValueError(f"segment.length = {length}: must exceed {ACCEL + 2 * OUTLET_OFFSET} m "
                         "(the on-ramp's acceleration lane and the outlet loop)")
    os.makedirs(out_dir, exist_ok=True)
    nodes = f"""<nodes>
  <node id="up" x="{-UPSTREAM}" y="0"/>
  <node id="m0" x="0" y="0" type="priority"/>
  <node id="a1" x="{ACCEL}" y="0"/>
  <node id="m1" x="{length}" y="0"/>
  <node id="end" x="{length + TAIL}" y="0"/>
  <node id="rs" x="{-RAMP_LENGTH - RAMP_LINK}" y="-60"/>
  <node id="rl" x="{-RAMP_LINK}" y="-30" type="traffic_light"/>
</nodes>
"""
    edges = f"""<edges>
  <edge id="approach" from="up" to="m0" numLanes="{lanes}" speed="{vmax}" priority="3" length="{UPSTREAM}"/>
  <edge id="merge" from="m0" to="a1" numLanes="{lanes + 1}" speed="{vmax}" priority="3" length="{ACCEL}"/>
  <edge id="segment" from="a1" to="m1" numLanes="{lanes}" speed="{vmax}" priority="3" length="{length - ACCEL}"/>
  <edge id="exit" from="m1" to="end" numLanes="{lanes}" speed="{vmax}" priority="3" length="{TAIL}"/>
  <edge id="ramp" from="rs" to="rl" numLanes="1" speed="{RAMP_VMAX}" priority="1" length="{RAMP_LENGTH}"/>
  <edge id="ramp_link" from="rl" to="m0" numLanes="1" speed="{RAMP_VMAX}" priority="1" length="{RAMP_LINK}"/>
</edges>
"""
    nod = os.path.join(out_dir, "nodes.nod.xml")
    edg = os.path.join(out_dir, "edges.edg.xml")
    net = os.path.join(out_dir, "net.net.xml")
    with open(nod, "w") as f:
        f.write(nodes)
    with open(edg, "w") as f:
        f.write(edges)
    p = subprocess.run([_netconvert(), "-n", nod, "-e", edg, "-o", net, "--no-turnarounds",
                        "--tls.default-type", "static", "--no-warnings"],
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"netconvert failed ({p.returncode}): {p.stderr.strip()}")
    loops = {"qs": ("approach", UPSTREAM - QS_LOOP, -QS_LOOP),
             "release": ("ramp_link", 1.0, -RAMP_LINK)}
    for x in sensor_positions:
        if not (0.0 <= x <= length):
            raise ValueError(f"sensors position_m = {x}: must lie on the segment [0, {length}]")
        pos = min(max(x, 1.0), length - OUTLET_OFFSET)
        loops[loop_name(x)] = ("merge", pos, x) if pos < ACCEL - 1.0 else \
            ("segment", max(pos - ACCEL, 1.0), x)
    if loop_name(length) not in loops:
        loops[loop_name(length)] = ("segment", length - ACCEL - OUTLET_OFFSET, length)
    lines: List[str] = ["<additional>"]
    for name, (edge, pos, _) in loops.items():
        n = 1 if edge.startswith("ramp") else lanes + (edge == "merge")
        for lane in range(n):
            lines.append(f'  <inductionLoop id="{name}_{lane}" lane="{edge}_{lane}" pos="{pos}" '
                         f'period="{period}" file="NUL"/>')
    lines.append("</additional>")
    add = os.path.join(out_dir, "loops.add.xml")
    with open(add, "w") as f:
        f.write("\n".join(lines) + "\n")
    return Network(net, add, lanes, length, loops)
