<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 04:46:59 by Eclipse SUMO netconvert Version 1.15.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="five-way.nod.xml"/>
        <edge-files value="five-way.edg.xml"/>
        <connection-files value="five-way.con.xml"/>
    </input>

    <output>
        <output-file value="five-way.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="-250.00,-250.00,250.00,191.51" origBoundary="-250.00,-250.00,250.00,191.51" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="13.89" length="40.89" width="3.50" shape="20.44,5.25 -20.44,5.25"/>
        <lane id=":C_0_1" index="1" speed="13.89" length="40.89" width="3.50" shape="20.44,1.75 -20.44,1.75"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="11.99" length="16.71" width="3.50" shape="20.44,1.75 10.73,0.58 4.56,-2.55"/>
    </edge>
    <edge id=":C_12" function="internal">
        <lane id=":C_12_0" index="0" speed="11.99" length="16.35" width="3.50" shape="4.56,-2.55 3.80,-2.94 -0.36,-8.80 -1.75,-17.00"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="10.44" length="24.80" width="3.50" shape="1.75,-17.00 2.92,-11.86 6.42,-8.19 12.26,-5.98 20.44,-5.25"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="13.89" length="35.71" width="3.50" shape="1.75,-17.00 3.45,-10.31 7.43,-0.17 12.02,9.75 15.53,15.79"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" speed="11.99" length="33.06" width="3.50" shape="1.75,-17.00 0.36,-8.80 -3.80,-2.94 -10.73,0.58 -20.44,1.75"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="10.44" length="24.80" width="3.50" shape="-20.44,-5.25 -12.26,-5.98 -6.42,-8.19 -2.92,-11.86 -1.75,-17.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="13.89" length="40.89" width="3.50" shape="-20.44,-5.25 20.44,-5.25"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="13.89" length="8.02" width="3.50" shape="-20.44,-1.75 -12.47,-0.89"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="13.89" length="33.32" width="3.50" shape="-12.47,-0.89 -10.22,-0.65 -0.82,2.63 7.76,8.11 15.53,15.79"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="13.89" length="35.71" width="3.50" shape="-15.53,15.79 -12.02,9.75 -7.43,-0.17 -3.45,-10.31 -1.75,-17.00"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" speed="13.89" length="41.34" width="3.50" shape="-15.53,15.79 -7.76,8.11 0.82,2.63 10.22,-0.65 20.44,-1.75"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="12.03" length="37.71" width="3.50" shape="-15.53,15.79 -7.56,8.35 -0.00,5.87 7.56,8.35 15.53,15.79"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="3">
        <lane id="C2E_0" index="0" speed="13.89" length="229.56" width="3.50" shape="20.44,-5.25 250.00,-5.25"/>
        <lane id="C2E_1" index="1" speed="13.89" length="229.56" width="3.50" shape="20.44,-1.75 250.00,-1.75"/>
    </edge>
    <edge id="C2NE" from="C" to="NE" priority="1">
        <lane id="C2NE_0" index="0" speed="13.89" length="227.93" width="3.50" shape="15.53,15.79 162.04,190.39"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="1">
        <lane id="C2S_0" index="0" speed="13.89" length="233.00" width="3.50" shape="-1.75,-17.00 -1.75,-250.00"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="3">
        <lane id="C2W_0" index="0" speed="13.89" length="229.56" width="3.50" shape="-20.44,5.25 -250.00,5.25"/>
        <lane id="C2W_1" index="1" speed="13.89" length="229.56" width="3.50" shape="-20.44,1.75 -250.00,1.75"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="3">
        <lane id="E2C_0" index="0" speed="13.89" length="229.56" width="3.50" shape="250.00,5.25 20.44,5.25"/>
        <lane id="E2C_1" index="1" speed="13.89" length="229.56" width="3.50" shape="250.00,1.75 20.44,1.75"/>
    </edge>
    <edge id="NW2C" from="NW" to="C" priority="1">
        <lane id="NW2C_0" index="0" speed="13.89" length="227.93" width="3.50" shape="-162.04,190.39 -15.53,15.79"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="1">
        <lane id="S2C_0" index="0" speed="13.89" length="233.00" width="3.50" shape="1.75,-250.00 1.75,-17.00"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="3">
        <lane id="W2C_0" index="0" speed="13.89" length="229.56" width="3.50" shape="-250.00,-5.25 -20.44,-5.25"/>
        <lane id="W2C_1" index="1" speed="13.89" length="229.56" width="3.50" shape="-250.00,-1.75 -20.44,-1.75"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="E2C_0 E2C_1 S2C_0 W2C_0 W2C_1 NW2C_0" intLanes=":C_0_0 :C_0_1 :C_12_0 :C_3_0 :C_4_0 :C_5_0 :C_6_0 :C_7_0 :C_13_0 :C_9_0 :C_10_0 :C_11_0" shape="14.19,16.91 16.87,14.66 15.65,13.05 14.83,11.63 14.41,10.40 14.40,9.36 14.80,8.51 15.60,7.85 16.81,7.38 18.42,7.09 20.44,7.00 20.44,-7.00 16.89,-7.12 13.75,-7.49 11.03,-8.11 8.73,-8.98 6.85,-10.09 5.38,-11.44 4.34,-13.05 3.71,-14.90 3.50,-17.00 -3.50,-17.00 -3.71,-14.90 -4.34,-13.05 -5.38,-11.44 -6.85,-10.09 -8.73,-8.98 -11.03,-8.11 -13.75,-7.49 -16.89,-7.12 -20.44,-7.00 -20.44,7.00 -18.42,7.09 -16.81,7.38 -15.60,7.85 -14.80,8.51 -14.40,9.36 -14.41,10.40 -14.83,11.63 -15.65,13.05 -16.87,14.66 -14.19,16.91 -10.88,13.33 -7.69,10.65 -4.58,8.86 -1.52,7.96 1.52,7.96 4.58,8.86 7.69,10.65 10.88,13.33" radius="10.00">
        <request index="0"  response="000000000000" foes="011100110000" cont="0"/>
        <request index="1"  response="000000000000" foes="011100110000" cont="0"/>
        <request index="2"  response="000011000000" foes="011011110000" cont="1"/>
        <request index="3"  response="000010000000" foes="000010000000" cont="0"/>
        <request index="4"  response="000110000111" foes="110110000111" cont="0"/>
        <request index="5"  response="001110000111" foes="001110000111" cont="0"/>
        <request index="6"  response="000000000000" foes="001000000100" cont="0"/>
        <request index="7"  response="000000000000" foes="001000111100" cont="0"/>
        <request index="8"  response="000000000011" foes="111000110011" cont="1"/>
        <request index="9"  response="000111000111" foes="000111100111" cont="0"/>
        <request index="10" response="000100010111" foes="000100010111" cont="0"/>
        <request index="11" response="000100010000" foes="000100010000" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="250.00" y="0.00" incLanes="C2E_0 C2E_1" intLanes="" shape="250.00,0.00 250.00,-7.00 250.00,0.00"/>
    <junction id="NE" type="dead_end" x="160.70" y="191.51" incLanes="C2NE_0" intLanes="" shape="163.38,189.26 160.70,191.51"/>
    <junction id="NW" type="dead_end" x="-160.70" y="191.51" incLanes="" intLanes="" shape="-160.70,191.51 -163.38,189.26"/>
    <junction id="S" type="dead_end" x="0.00" y="-250.00" incLanes="C2S_0" intLanes="" shape="0.00,-250.00 -3.50,-250.00 0.00,-250.00"/>
    <junction id="W" type="dead_end" x="-250.00" y="0.00" incLanes="C2W_0 C2W_1" intLanes="" shape="-250.00,0.00 -250.00,7.00 -250.00,0.00"/>

    <junction id=":C_12_0" type="internal" x="4.56" y="-2.55" incLanes=":C_2_0 W2C_0" intLanes=":C_4_0 :C_5_0 :C_6_0 :C_7_0 :C_9_0 :C_10_0"/>
    <junction id=":C_13_0" type="internal" x="-12.47" y="-0.89" incLanes=":C_8_0 E2C_0 E2C_1" intLanes=":C_0_0 :C_0_1 :C_4_0 :C_5_0 :C_9_0 :C_10_0 :C_11_0"/>

    <connection from="E2C" to="C2W" fromLane="0" toLane="0" via=":C_0_0" dir="s" state="M"/>
    <connection from="E2C" to="C2W" fromLane="1" toLane="1" via=":C_0_1" dir="s" state="M"/>
    <connection from="E2C" to="C2S" fromLane="1" toLane="0" via=":C_2_0" dir="l" state="m"/>
    <connection from="NW2C" to="C2S" fromLane="0" toLane="0" via=":C_9_0" dir="s" state="m"/>
    <connection from="NW2C" to="C2E" fromLane="0" toLane="1" via=":C_10_0" dir="L" state="m"/>
    <connection from="NW2C" to="C2NE" fromLane="0" toLane="0" via=":C_11_0" dir="l" state="m"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0" via=":C_3_0" dir="r" state="m"/>
    <connection from="S2C" to="C2NE" fromLane="0" toLane="0" via=":C_4_0" dir="s" state="m"/>
    <connection from="S2C" to="C2W" fromLane="0" toLane="1" via=":C_5_0" dir="l" state="m"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0" via=":C_6_0" dir="r" state="M"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0" via=":C_7_0" dir="s" state="M"/>
    <connection from="W2C" to="C2NE" fromLane="1" toLane="0" via=":C_8_0" dir="l" state="m"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_0" to="C2W" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_2" to="C2S" fromLane="0" toLane="0" via=":C_12_0" dir="l" state="m"/>
    <connection from=":C_12" to="C2S" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_3" to="C2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_4" to="C2NE" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_5" to="C2W" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_6" to="C2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_7" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_8" to="C2NE" fromLane="0" toLane="0" via=":C_13_0" dir="l" state="m"/>
    <connection from=":C_13" to="C2NE" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_9" to="C2S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_10" to="C2E" fromLane="0" toLane="1" dir="L" state="M"/>
    <connection from=":C_11" to="C2NE" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
