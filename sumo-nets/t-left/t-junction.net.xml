<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 04:21:38 by Eclipse SUMO netconvert Version 1.15.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="t-junction.nod.xml"/>
        <edge-files value="t-junction.edg.xml"/>
    </input>

    <output>
        <output-file value=".t-junction.net.xml.10597.tmp"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <building_defaults>
        <default.lanewidth value="3.5"/>
    </building_defaults>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="8"/>
        <junctions.limit-turn-speed value="5.5"/>
    </junctions>

</configuration>
-->

<net version="1.9" junctionCornerDetail="8" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-250.00,-250.00,250.00,0.00" origBoundary="-250.00,-250.00,250.00,0.00" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="13.89" length="25.00" width="3.50" shape="12.50,1.75 -12.50,1.75"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="10.07" length="6.07" width="3.50" shape="12.50,1.75 6.49,0.89"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="10.07" length="16.91" width="3.50" shape="6.49,0.89 6.27,0.86 1.81,-1.81 -0.86,-6.27 -1.75,-12.50"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="8.81" length="17.34" width="3.50" shape="1.75,-12.50 2.42,-7.80 4.44,-4.44 7.80,-2.42 12.50,-1.75"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="10.07" length="22.98" width="3.50" shape="1.75,-12.50 0.86,-6.27 -1.81,-1.81 -6.27,0.86 -12.50,1.75"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="8.81" length="17.34" width="3.50" shape="-12.50,-1.75 -7.80,-2.42 -4.44,-4.44 -2.42,-7.80 -1.75,-12.50"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" speed="13.89" length="25.00" width="3.50" shape="-12.50,-1.75 12.50,-1.75"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="3">
        <lane id="C2E_0" index="0" speed="13.89" length="237.50" width="3.50" shape="12.50,-1.75 250.00,-1.75"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="1">
        <lane id="C2S_0" index="0" speed="13.89" length="237.50" width="3.50" shape="-1.75,-12.50 -1.75,-250.00"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="3">
        <lane id="C2W_0" index="0" speed="13.89" length="237.50" width="3.50" shape="-12.50,1.75 -250.00,1.75"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="3">
        <lane id="E2C_0" index="0" speed="13.89" length="237.50" width="3.50" shape="250.00,1.75 12.50,1.75"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="1">
        <lane id="S2C_0" index="0" speed="13.89" length="237.50" width="3.50" shape="1.75,-250.00 1.75,-12.50"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="3">
        <lane id="W2C_0" index="0" speed="13.89" length="237.50" width="3.50" shape="-250.00,-1.75 -12.50,-1.75"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="E2C_0 S2C_0 W2C_0" intLanes=":C_0_0 :C_6_0 :C_2_0 :C_3_0 :C_4_0 :C_5_0" shape="12.50,3.50 12.50,-3.50 8.94,-3.94 7.50,-4.50 6.28,-5.28 5.28,-6.28 4.50,-7.50 3.94,-8.94 3.61,-10.61 3.50,-12.50 -3.50,-12.50 -3.94,-8.94 -4.50,-7.50 -5.28,-6.28 -6.28,-5.28 -7.50,-4.50 -8.94,-3.94 -10.61,-3.61 -12.50,-3.50 -12.50,3.50" radius="9.00">
        <request index="0" response="000000" foes="001000" cont="0"/>
        <request index="1" response="110000" foes="111000" cont="1"/>
        <request index="2" response="100000" foes="100000" cont="0"/>
        <request index="3" response="100011" foes="100011" cont="0"/>
        <request index="4" response="000000" foes="000010" cont="0"/>
        <request index="5" response="000000" foes="001110" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="250.00" y="0.00" incLanes="C2E_0" intLanes="" shape="250.00,0.00 250.00,-3.50 250.00,0.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-250.00" incLanes="C2S_0" intLanes="" shape="0.00,-250.00 -3.50,-250.00 0.00,-250.00"/>
    <junction id="W" type="dead_end" x="-250.00" y="0.00" incLanes="C2W_0" intLanes="" shape="-250.00,0.00 -250.00,3.50 -250.00,0.00"/>

    <junction id=":C_6_0" type="internal" x="6.49" y="0.89" incLanes=":C_1_0 W2C_0" intLanes=":C_3_0 :C_4_0 :C_5_0"/>

    <connection from="E2C" to="C2W" fromLane="0" toLane="0" via=":C_0_0" dir="s" state="M"/>
    <connection from="E2C" to="C2S" fromLane="0" toLane="0" via=":C_1_0" dir="l" state="m"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0" via=":C_2_0" dir="r" state="m"/>
    <connection from="S2C" to="C2W" fromLane="0" toLane="0" via=":C_3_0" dir="l" state="m"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0" via=":C_4_0" dir="r" state="M"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0" via=":C_5_0" dir="s" state="M"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="0" toLane="0" via=":C_6_0" dir="l" state="m"/>
    <connection from=":C_6" to="C2S" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_2" to="C2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_3" to="C2W" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_4" to="C2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_5" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>

</net>
