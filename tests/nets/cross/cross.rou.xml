<?xml version="1.0" encoding="UTF-8"?>
<!-- Random traffic from every arm to every other arm; departures and speed factors depend on SUMO's seed. -->
<routes>
    <vType id="car" length="4.5" width="1.8" accel="2.6" decel="4.5" sigma="0.5" speedDev="0.1" impatience="0.5"/>
    <route id="W_E" edges="W2C C2E"/>
    <route id="W_N" edges="W2C C2N"/>
    <route id="W_S" edges="W2C C2S"/>
    <route id="E_W" edges="E2C C2W"/>
    <route id="E_N" edges="E2C C2N"/>
    <route id="E_S" edges="E2C C2S"/>
    <route id="S_N" edges="S2C C2N"/>
    <route id="S_E" edges="S2C C2E"/>
    <route id="S_W" edges="S2C C2W"/>
    <route id="N_S" edges="N2C C2S"/>
    <route id="N_E" edges="N2C C2E"/>
    <route id="N_W" edges="N2C C2W"/>
    <flow id="we" type="car" route="W_E" begin="0" end="3600" probability="0.12" departLane="best" departSpeed="max"/>
    <flow id="wn" type="car" route="W_N" begin="0" end="3600" probability="0.03" departLane="best" departSpeed="max"/>
    <flow id="ws" type="car" route="W_S" begin="0" end="3600" probability="0.03" departLane="best" departSpeed="max"/>
    <flow id="ew" type="car" route="E_W" begin="0" end="3600" probability="0.12" departLane="best" departSpeed="max"/>
    <flow id="en" type="car" route="E_N" begin="0" end="3600" probability="0.03" departLane="best" departSpeed="max"/>
    <flow id="es" type="car" route="E_S" begin="0" end="3600" probability="0.03" departLane="best" departSpeed="max"/>
    <flow id="sn" type="car" route="S_N" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
    <flow id="se" type="car" route="S_E" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
    <flow id="sw" type="car" route="S_W" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
    <flow id="ns" type="car" route="N_S" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
    <flow id="ne" type="car" route="N_E" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
    <flow id="nw" type="car" route="N_W" begin="0" end="3600" probability="0.02" departLane="best" departSpeed="max"/>
</routes>
