<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 03:39:08 by Eclipse SUMO netconvert Version 1.15.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="cross.nod.xml"/>
        <edge-files value="cross.edg.xml"/>
    </input>

    <output>
        <output-file value="cross.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</configuration>
-->

<net version="1.9" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-200.00,-200.00,200.00,200.00" origBoundary="-200.00,-200.00,200.00,200.00" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="6.62" length="9.27" width="3.50" shape="-1.75,11.00 -2.11,8.48 -3.19,6.69 -4.98,5.61 -7.50,5.25"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="13.89" length="22.00" width="3.50" shape="-1.75,11.00 -1.75,-11.00"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="8.93" length="17.83" width="3.50" shape="-1.75,11.00 -1.17,5.42 0.56,1.44 3.45,-0.95 7.50,-1.75"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="6.62" length="9.27" width="3.50" shape="7.50,5.25 4.98,5.61 3.19,6.69 2.11,8.48 1.75,11.00"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="13.89" length="15.00" width="3.50" shape="7.50,5.25 -7.50,5.25"/>
        <lane id=":C_4_1" index="1" speed="13.89" length="15.00" width="3.50" shape="7.50,1.75 -7.50,1.75"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="8.93" length="4.12" width="3.50" shape="7.50,1.75 3.45,0.95"/>
    </edge>
    <edge id=":C_14" function="internal">
        <lane id=":C_14_0" index="0" speed="8.93" length="13.70" width="3.50" shape="3.45,0.95 0.56,-1.44 -1.17,-5.42 -1.75,-11.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="6.62" length="9.27" width="3.50" shape="1.75,-11.00 2.11,-8.48 3.19,-6.69 4.98,-5.61 7.50,-5.25"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="13.89" length="22.00" width="3.50" shape="1.75,-11.00 1.75,11.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="8.93" length="17.83" width="3.50" shape="1.75,-11.00 1.17,-5.42 -0.56,-1.44 -3.45,0.95 -7.50,1.75"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" speed="6.62" length="9.27" width="3.50" shape="-7.50,-5.25 -4.98,-5.61 -3.19,-6.69 -2.11,-8.48 -1.75,-11.00"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="13.89" length="15.00" width="3.50" shape="-7.50,-5.25 7.50,-5.25"/>
        <lane id=":C_11_1" index="1" speed="13.89" length="15.00" width="3.50" shape="-7.50,-1.75 7.50,-1.75"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="8.93" length="4.12" width="3.50" shape="-7.50,-1.75 -3.45,-0.95"/>
    </edge>
    <edge id=":C_15" function="internal">
        <lane id=":C_15_0" index="0" speed="8.93" length="13.70" width="3.50" shape="-3.45,-0.95 -0.56,1.44 1.17,5.42 1.75,11.00"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="3">
        <lane id="C2E_0" index="0" speed="13.89" length="192.50" width="3.50" shape="7.50,-5.25 200.00,-5.25"/>
        <lane id="C2E_1" index="1" speed="13.89" length="192.50" width="3.50" shape="7.50,-1.75 200.00,-1.75"/>
    </edge>
    <edge id="C2N" from="C" to="N" priority="1">
        <lane id="C2N_0" index="0" speed="13.89" length="189.00" width="3.50" shape="1.75,11.00 1.75,200.00"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="1">
        <lane id="C2S_0" index="0" speed="13.89" length="189.00" width="3.50" shape="-1.75,-11.00 -1.75,-200.00"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="3">
        <lane id="C2W_0" index="0" speed="13.89" length="192.50" width="3.50" shape="-7.50,5.25 -200.00,5.25"/>
        <lane id="C2W_1" index="1" speed="13.89" length="192.50" width="3.50" shape="-7.50,1.75 -200.00,1.75"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="3">
        <lane id="E2C_0" index="0" speed="13.89" length="192.50" width="3.50" shape="200.00,5.25 7.50,5.25"/>
        <lane id="E2C_1" index="1" speed="13.89" length="192.50" width="3.50" shape="200.00,1.75 7.50,1.75"/>
    </edge>
    <edge id="N2C" from="N" to="C" priority="1">
        <lane id="N2C_0" index="0" speed="13.89" length="189.00" width="3.50" shape="-1.75,200.00 -1.75,11.00"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="1">
        <lane id="S2C_0" index="0" speed="13.89" length="189.00" width="3.50" shape="1.75,-200.00 1.75,-11.00"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="3">
        <lane id="W2C_0" index="0" speed="13.89" length="192.50" width="3.50" shape="-200.00,-5.25 -7.50,-5.25"/>
        <lane id="W2C_1" index="1" speed="13.89" length="192.50" width="3.50" shape="-200.00,-1.75 -7.50,-1.75"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="N2C_0 E2C_0 E2C_1 S2C_0 W2C_0 W2C_1" intLanes=":C_0_0 :C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_4_1 :C_14_0 :C_7_0 :C_8_0 :C_9_0 :C_10_0 :C_11_0 :C_11_1 :C_15_0" shape="-3.50,11.00 3.50,11.00 3.94,8.78 4.50,8.00 5.28,7.44 6.28,7.11 7.50,7.00 7.50,-7.00 5.28,-7.44 4.50,-8.00 3.94,-8.78 3.61,-9.78 3.50,-11.00 -3.50,-11.00 -3.94,-8.78 -4.50,-8.00 -5.28,-7.44 -6.28,-7.11 -7.50,-7.00 -7.50,7.00 -5.28,7.44 -4.50,8.00 -3.94,8.78 -3.61,9.78">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110001110000" foes="11111001110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="0"/>
        <request index="3"  response="00000000000000" foes="10000100000000" cont="0"/>
        <request index="4"  response="00000000000000" foes="10001100000111" cont="0"/>
        <request index="5"  response="00000000000000" foes="10001100000111" cont="0"/>
        <request index="6"  response="01110000000000" foes="01111100000110" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="11100001111000" foes="11100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="0"/>
        <request index="10" response="00000000000000" foes="00000001000010" cont="0"/>
        <request index="11" response="00000000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00000000000000" foes="00001111000110" cont="0"/>
        <request index="13" response="00000000111000" foes="00001100111110" cont="1"/>
    </junction>
    <junction id="E" type="dead_end" x="200.00" y="0.00" incLanes="C2E_0 C2E_1" intLanes="" shape="200.00,0.00 200.00,-7.00 200.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="200.00" incLanes="C2N_0" intLanes="" shape="0.00,200.00 3.50,200.00 0.00,200.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-200.00" incLanes="C2S_0" intLanes="" shape="0.00,-200.00 -3.50,-200.00 0.00,-200.00"/>
    <junction id="W" type="dead_end" x="-200.00" y="0.00" incLanes="C2W_0 C2W_1" intLanes="" shape="-200.00,0.00 -200.00,7.00 -200.00,0.00"/>

    <junction id=":C_14_0" type="internal" x="3.45" y="0.95" incLanes=":C_6_0 W2C_0 W2C_1" intLanes=":C_1_0 :C_2_0 :C_8_0 :C_9_0 :C_10_0 :C_11_0 :C_11_1"/>
    <junction id=":C_15_0" type="internal" x="-3.45" y="-0.95" incLanes=":C_13_0 E2C_0 E2C_1" intLanes=":C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_4_1 :C_8_0 :C_9_0"/>

    <connection from="E2C" to="C2N" fromLane="0" toLane="0" via=":C_3_0" dir="r" state="M"/>
    <connection from="E2C" to="C2W" fromLane="0" toLane="0" via=":C_4_0" dir="s" state="M"/>
    <connection from="E2C" to="C2W" fromLane="1" toLane="1" via=":C_4_1" dir="s" state="M"/>
    <connection from="E2C" to="C2S" fromLane="1" toLane="0" via=":C_6_0" dir="l" state="m"/>
    <connection from="N2C" to="C2W" fromLane="0" toLane="0" via=":C_0_0" dir="r" state="m"/>
    <connection from="N2C" to="C2S" fromLane="0" toLane="0" via=":C_1_0" dir="s" state="m"/>
    <connection from="N2C" to="C2E" fromLane="0" toLane="1" via=":C_2_0" dir="l" state="m"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0" via=":C_7_0" dir="r" state="m"/>
    <connection from="S2C" to="C2N" fromLane="0" toLane="0" via=":C_8_0" dir="s" state="m"/>
    <connection from="S2C" to="C2W" fromLane="0" toLane="1" via=":C_9_0" dir="l" state="m"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0" via=":C_10_0" dir="r" state="M"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0" via=":C_11_0" dir="s" state="M"/>
    <connection from="W2C" to="C2E" fromLane="1" toLane="1" via=":C_11_1" dir="s" state="M"/>
    <connection from="W2C" to="C2N" fromLane="1" toLane="0" via=":C_13_0" dir="l" state="m"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_2" to="C2E" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_3" to="C2N" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_4" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_4" to="C2W" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_6" to="C2S" fromLane="0" toLane="0" via=":C_14_0" dir="l" state="m"/>
    <connection from=":C_14" to="C2S" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_7" to="C2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_8" to="C2N" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_9" to="C2W" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_10" to="C2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_11" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_11" to="C2E" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_13" to="C2N" fromLane="0" toLane="0" via=":C_15_0" dir="l" state="m"/>
    <connection from=":C_15" to="C2N" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
