"""The reference run for tests/python_crosscheck.rs, through SUMO's official Python client.

usage: crosscheck.py SUMO_ARGS_JSON STEPS  -> one JSON line per step: [[id, x, y, speed], ...]
The Rust test issues exactly the same commands; SUMO is deterministic for a seed, so both must agree.
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import traci  # noqa: E402
from sumolib import checkBinary  # noqa: E402  ($SUMO_HOME/bin first, as dqgat looks)

args, steps = json.loads(sys.argv[1]), int(sys.argv[2])
traci.start([checkBinary("sumo")] + args, stdout=sys.stderr)
for step in range(steps):
    if step == 50:
        traci.route.add("probe_route", ["S2C", "C2E"])
        traci.vehicle.add("probe", "probe_route", departPos="20", departSpeed="5")
    if step == 100:
        traci.vehicle.setSpeed("probe", 3.0)
    if step == 200:
        traci.vehicle.setSpeed("probe", -1)
    traci.simulationStep()
    rows = []
    for vid in sorted(traci.vehicle.getIDList()):
        x, y = traci.vehicle.getPosition(vid)
        rows.append([vid, x, y, traci.vehicle.getSpeed(vid)])
    print(json.dumps(rows), flush=False)
traci.close()
