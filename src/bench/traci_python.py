"""The Python-client half of `dqgat bench traci` (run by the binary under /usr/bin/python3).

usage: traci_python.py SUMO_ARGS_JSON WARMUP_S STEPS RADIUS -> prints one JSON object
The loop is the same as the Rust one: setSpeed + simulationStep + reading the ego's context results.
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import traci  # noqa: E402
from traci import constants as tc  # noqa: E402

args, warmup, steps, radius = json.loads(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
traci.start(["sumo"] + args, stdout=sys.stderr)
traci.route.add("ego_route", ["S2C", "C2N"])
traci.vehicle.add("ego", "ego_route", departPos=str(traci.lane.getLength("S2C_0") - 10))
traci.simulationStep()
traci.vehicle.setSpeed("ego", 0)
traci.simulationStep(warmup)
variables = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LENGTH, tc.VAR_WIDTH]
traci.vehicle.subscribeContext("ego", tc.CMD_GET_VEHICLE_VARIABLE, radius, variables)
in_view = 0
cpu_start = time.process_time()
start = time.perf_counter()
for _ in range(steps):
    traci.vehicle.setSpeed("ego", 0.0)
    traci.simulationStep()
    in_view += len(traci.vehicle.getContextSubscriptionResults("ego"))
elapsed = time.perf_counter() - start
cpu = time.process_time() - cpu_start
traci.close()
print(json.dumps({"seconds": elapsed, "cpu_seconds": cpu, "in_view": in_view / steps}))
