"""The online monitor on a live feed, from Python: a Simulation stands in for the road (its
samples are the records an operations centre would receive), rampguard.Monitor decides on
each record as it arrives, and its alarms are those of the batch run.

    python examples/live_monitor.py
"""

import rampguard

scenario = rampguard.Scenario.preset("fdi-sensors")  # a loop detector at 100 m, nonlinear bank
scenario.set("numerics.dx", 10)
scenario.set("numerics.order", 1)

road = rampguard.Simulation(scenario, seed=3)
monitor = rampguard.Monitor(scenario)
while (s := road.step()) is not None:
    record = {"t": s["t"], "sigma": s["sigma"], "u_nominal": s["u_nominal"], "q_s": s["q_s"],
              **s["readings"]}
    d = monitor.push(record)
    if d["event"] in ("raised", "cleared"):
        print(f"t = {d['t']:7.2f} s  alarm {d['event']:<8} hypothesis mode {d['hypothesis']}")

batch = rampguard.run(scenario, seed=3).summary["detection"]["alarms"]
assert monitor.alarms == batch, "the monitor decides as the batch run"
print(f"{len(batch)} alarms, the batch run's; counts: {monitor.counts['records']} records, "
      f"{monitor.counts['refused']} refused")
