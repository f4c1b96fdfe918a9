<?xml version="1.0" encoding="UTF-8"?>
<!-- Background vehicle types for every scenario. Each background vehicle draws its type from the distribution
     "background" (SUMO RNG, seeded by the seed option), and its speed factor from the type's normal distribution clipped to
     [min, max] (speedFactor="norm(mean,dev,min,max)" style: normc(mean,dev,min,max)). sigma is Krauss driver
     imperfection; tau the desired time headway; jm* the junction behaviour of hurried drivers. -->
<additional>
    <vTypeDistribution id="background">
        <!-- passenger cars of three sizes, ordinary drivers -->
        <vType id="car-small" vClass="passenger" probability="0.18" length="3.7" width="1.65" minGap="2.0"
               accel="2.8" decel="4.5" emergencyDecel="9" sigma="0.5" tau="1.0" speedFactor="normc(1,0.1,0.8,1.2)" color="0.75,0.75,0.8"/>
        <vType id="car-medium" vClass="passenger" probability="0.27" length="4.5" width="1.8" minGap="2.5"
               accel="2.6" decel="4.5" emergencyDecel="9" sigma="0.5" tau="1.0" speedFactor="normc(1,0.1,0.8,1.2)" color="0.6,0.6,0.7"/>
        <vType id="car-large" vClass="passenger" probability="0.12" length="5.0" width="1.95" minGap="2.5"
               accel="2.4" decel="4.5" emergencyDecel="9" sigma="0.5" tau="1.1" speedFactor="normc(1,0.1,0.8,1.2)" color="0.45,0.45,0.55"/>
        <!-- hurried drivers: short headway and small standstill gap, fast, assertive lane changes, and they accept half
             the usual time gap when passing ahead of a prioritised vehicle at the junction (jmTimegapMinor). SUMO's
             `impatience` and `jmIgnoreFoeProb` were tried and dropped: both make SUMO's junction model collide
             (docs/SCENARIOS.md). -->
        <vType id="car-aggressive" vClass="passenger" probability="0.12" length="4.5" width="1.8" minGap="1.5"
               accel="3.2" decel="5.0" emergencyDecel="9" sigma="0.6" tau="0.6" speedFactor="normc(1.15,0.1,0.95,1.35)" jmTimegapMinor="0.5"
               lcAssertive="1.5" color="0.9,0.5,0.1"/>
        <!-- cautious drivers: long headway, slow -->
        <vType id="car-cautious" vClass="passenger" probability="0.08" length="4.3" width="1.75" minGap="3.0"
               accel="2.0" decel="4.0" emergencyDecel="9" sigma="0.3" tau="1.6" speedFactor="normc(0.88,0.06,0.75,1.0)"
               color="0.5,0.7,0.5"/>
        <vType id="van" vClass="delivery" probability="0.10" length="5.6" width="2.0" minGap="2.5"
               accel="2.2" decel="4.5" emergencyDecel="8" sigma="0.5" tau="1.1" speedFactor="normc(0.98,0.08,0.8,1.15)" color="0.9,0.9,0.9"/>
        <vType id="truck" vClass="truck" probability="0.06" length="12.5" width="2.5" height="3.6" minGap="3.0"
               accel="1.1" decel="4.0" emergencyDecel="7" sigma="0.4" tau="1.3" maxSpeed="25"
               speedFactor="normc(0.92,0.05,0.8,1.05)" color="0.3,0.4,0.7"/>
        <vType id="bus" vClass="bus" probability="0.04" length="12.0" width="2.55" height="3.2" minGap="3.0"
               accel="1.2" decel="4.0" emergencyDecel="7" sigma="0.3" tau="1.2" maxSpeed="22"
               speedFactor="normc(0.92,0.05,0.8,1.0)" color="0.9,0.8,0.2"/>
        <!-- emergency vehicles (ambulance, fire engine) driving fast, no blue-light privileges in the junction -->
        <vType id="ambulance" vClass="emergency" probability="0.02" length="6.5" width="2.2" minGap="2.5"
               accel="2.6" decel="5.0" emergencyDecel="9" sigma="0.3" tau="0.9" speedFactor="normc(1.2,0.08,1.0,1.35)" color="1,1,1"/>
        <vType id="fire-engine" vClass="emergency" probability="0.01" length="9.5" width="2.5" minGap="3.0"
               accel="1.6" decel="4.5" emergencyDecel="8" sigma="0.3" tau="1.0" speedFactor="normc(1.1,0.05,1.0,1.25)" color="0.8,0.1,0.1"/>
    </vTypeDistribution>
</additional>
