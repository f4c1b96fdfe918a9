<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 04:48:27 by Eclipse SUMO netconvert Version 1.15.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="intersection.nod.xml"/>
        <edge-files value="intersection.edg.xml"/>
        <connection-files value="intersection.con.xml"/>
    </input>

    <output>
        <output-file value="intersection.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="-250.00,-250.00,250.00,250.00" origBoundary="-250.00,-250.00,250.00,250.00" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="10.56" length="25.40" width="3.50" shape="-5.25,21.00 -6.23,14.11 -9.19,9.19 -14.11,6.23 -21.00,5.25"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="13.89" length="42.00" width="3.50" shape="-5.25,21.00 -5.25,-21.00"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="12.61" length="36.69" width="3.50" shape="-1.75,21.00 -0.33,11.05 3.94,3.94 11.05,-0.33 21.00,-1.75"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="10.56" length="25.40" width="3.50" shape="21.00,5.25 14.11,6.23 9.19,9.19 6.23,14.11 5.25,21.00"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="13.89" length="42.00" width="3.50" shape="21.00,5.25 -21.00,5.25"/>
        <lane id=":C_4_1" index="1" speed="13.89" length="42.00" width="3.50" shape="21.00,1.75 -21.00,1.75"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="12.61" length="6.07" width="3.50" shape="21.00,1.75 14.99,0.89"/>
    </edge>
    <edge id=":C_14" function="internal">
        <lane id=":C_14_0" index="0" speed="12.61" length="30.62" width="3.50" shape="14.99,0.89 11.05,0.33 3.94,-3.94 -0.33,-11.05 -1.75,-21.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="10.56" length="25.40" width="3.50" shape="5.25,-21.00 6.23,-14.11 9.19,-9.19 14.11,-6.23 21.00,-5.25"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="13.89" length="42.00" width="3.50" shape="5.25,-21.00 5.25,21.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="12.61" length="36.69" width="3.50" shape="1.75,-21.00 0.33,-11.05 -3.94,-3.94 -11.05,0.33 -21.00,1.75"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" speed="10.56" length="25.40" width="3.50" shape="-21.00,-5.25 -14.11,-6.23 -9.19,-9.19 -6.23,-14.11 -5.25,-21.00"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="13.89" length="42.00" width="3.50" shape="-21.00,-5.25 21.00,-5.25"/>
        <lane id=":C_11_1" index="1" speed="13.89" length="42.00" width="3.50" shape="-21.00,-1.75 21.00,-1.75"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="12.61" length="6.07" width="3.50" shape="-21.00,-1.75 -14.99,-0.89"/>
    </edge>
    <edge id=":C_15" function="internal">
        <lane id=":C_15_0" index="0" speed="12.61" length="30.62" width="3.50" shape="-14.99,-0.89 -11.05,-0.33 -3.94,3.94 0.33,11.05 1.75,21.00"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="3">
        <lane id="C2E_0" index="0" speed="13.89" length="229.00" width="3.50" shape="21.00,-5.25 250.00,-5.25"/>
        <lane id="C2E_1" index="1" speed="13.89" length="229.00" width="3.50" shape="21.00,-1.75 250.00,-1.75"/>
    </edge>
    <edge id="C2N" from="C" to="N" priority="1">
        <lane id="C2N_0" index="0" speed="13.89" length="229.00" width="3.50" shape="5.25,21.00 5.25,250.00"/>
        <lane id="C2N_1" index="1" speed="13.89" length="229.00" width="3.50" shape="1.75,21.00 1.75,250.00"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="1">
        <lane id="C2S_0" index="0" speed="13.89" length="229.00" width="3.50" shape="-5.25,-21.00 -5.25,-250.00"/>
        <lane id="C2S_1" index="1" speed="13.89" length="229.00" width="3.50" shape="-1.75,-21.00 -1.75,-250.00"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="3">
        <lane id="C2W_0" index="0" speed="13.89" length="229.00" width="3.50" shape="-21.00,5.25 -250.00,5.25"/>
        <lane id="C2W_1" index="1" speed="13.89" length="229.00" width="3.50" shape="-21.00,1.75 -250.00,1.75"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="3">
        <lane id="E2C_0" index="0" speed="13.89" length="229.00" width="3.50" shape="250.00,5.25 21.00,5.25"/>
        <lane id="E2C_1" index="1" speed="13.89" length="229.00" width="3.50" shape="250.00,1.75 21.00,1.75"/>
    </edge>
    <edge id="N2C" from="N" to="C" priority="1">
        <lane id="N2C_0" index="0" speed="13.89" length="229.00" width="3.50" shape="-5.25,250.00 -5.25,21.00"/>
        <lane id="N2C_1" index="1" speed="13.89" length="229.00" width="3.50" shape="-1.75,250.00 -1.75,21.00"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="1">
        <lane id="S2C_0" index="0" speed="13.89" length="229.00" width="3.50" shape="5.25,-250.00 5.25,-21.00"/>
        <lane id="S2C_1" index="1" speed="13.89" length="229.00" width="3.50" shape="1.75,-250.00 1.75,-21.00"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="3">
        <lane id="W2C_0" index="0" speed="13.89" length="229.00" width="3.50" shape="-250.00,-5.25 -21.00,-5.25"/>
        <lane id="W2C_1" index="1" speed="13.89" length="229.00" width="3.50" shape="-250.00,-1.75 -21.00,-1.75"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="N2C_0 N2C_1 E2C_0 E2C_1 S2C_0 S2C_1 W2C_0 W2C_1" intLanes=":C_0_0 :C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_4_1 :C_14_0 :C_7_0 :C_8_0 :C_9_0 :C_10_0 :C_11_0 :C_11_1 :C_15_0" shape="-7.00,21.00 7.00,21.00 7.17,18.06 7.69,15.47 8.56,13.22 9.77,11.32 11.32,9.77 13.22,8.56 15.47,7.69 18.06,7.17 21.00,7.00 21.00,-7.00 18.06,-7.17 15.47,-7.69 13.22,-8.56 11.32,-9.77 9.77,-11.32 8.56,-13.22 7.69,-15.47 7.17,-18.06 7.00,-21.00 -7.00,-21.00 -7.17,-18.06 -7.69,-15.47 -8.56,-13.22 -9.77,-11.32 -11.32,-9.77 -13.22,-8.56 -15.47,-7.69 -18.06,-7.17 -21.00,-7.00 -21.00,7.00 -18.06,7.17 -15.47,7.69 -13.22,8.56 -11.32,9.77 -9.77,11.32 -8.56,13.22 -7.69,15.47 -7.17,18.06" radius="14.00">
        <request index="0"  response="00000000110000" foes="00000000110000" cont="0"/>
        <request index="1"  response="11110000110000" foes="11111000110000" cont="0"/>
        <request index="2"  response="11100101110000" foes="11100101110000" cont="0"/>
        <request index="3"  response="00000000000000" foes="00000100000000" cont="0"/>
        <request index="4"  response="00000000000000" foes="10001100000111" cont="0"/>
        <request index="5"  response="00000000000000" foes="10001100000111" cont="0"/>
        <request index="6"  response="01100000000000" foes="01101100000100" cont="1"/>
        <request index="7"  response="01100000000000" foes="01100000000000" cont="0"/>
        <request index="8"  response="01100001111000" foes="01100001111100" cont="0"/>
        <request index="9"  response="11100001110010" foes="11100001110010" cont="0"/>
        <request index="10" response="00000000000000" foes="00000000000010" cont="0"/>
        <request index="11" response="00000000000000" foes="00001111000110" cont="0"/>
        <request index="12" response="00000000000000" foes="00001111000110" cont="0"/>
        <request index="13" response="00000000110000" foes="00001000110110" cont="1"/>
    </junction>
    <junction id="E" type="dead_end" x="250.00" y="0.00" incLanes="C2E_0 C2E_1" intLanes="" shape="250.00,0.00 250.00,-7.00 250.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="250.00" incLanes="C2N_0 C2N_1" intLanes="" shape="0.00,250.00 7.00,250.00 0.00,250.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-250.00" incLanes="C2S_0 C2S_1" intLanes="" shape="0.00,-250.00 -7.00,-250.00 0.00,-250.00"/>
    <junction id="W" type="dead_end" x="-250.00" y="0.00" incLanes="C2W_0 C2W_1" intLanes="" shape="-250.00,0.00 -250.00,7.00 -250.00,0.00"/>

    <junction id=":C_14_0" type="internal" x="14.99" y="0.89" incLanes=":C_6_0 W2C_0 W2C_1" intLanes=":C_1_0 :C_2_0 :C_8_0 :C_9_0 :C_10_0 :C_11_0 :C_11_1"/>
    <junction id=":C_15_0" type="internal" x="-14.99" y="-0.89" incLanes=":C_13_0 E2C_0 E2C_1" intLanes=":C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_4_1 :C_8_0 :C_9_0"/>

    <connection from="E2C" to="C2N" fromLane="0" toLane="0" via=":C_3_0" dir="r" state="M"/>
    <connection from="E2C" to="C2W" fromLane="0" toLane="0" via=":C_4_0" dir="s" state="M"/>
    <connection from="E2C" to="C2W" fromLane="1" toLane="1" via=":C_4_1" dir="s" state="M"/>
    <connection from="E2C" to="C2S" fromLane="1" toLane="1" via=":C_6_0" dir="l" state="m"/>
    <connection from="N2C" to="C2W" fromLane="0" toLane="0" via=":C_0_0" dir="r" state="m"/>
    <connection from="N2C" to="C2S" fromLane="0" toLane="0" via=":C_1_0" dir="s" state="m"/>
    <connection from="N2C" to="C2E" fromLane="1" toLane="1" via=":C_2_0" dir="l" state="m"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0" via=":C_7_0" dir="r" state="m"/>
    <connection from="S2C" to="C2N" fromLane="0" toLane="0" via=":C_8_0" dir="s" state="m"/>
    <connection from="S2C" to="C2W" fromLane="1" toLane="1" via=":C_9_0" dir="l" state="m"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0" via=":C_10_0" dir="r" state="M"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0" via=":C_11_0" dir="s" state="M"/>
    <connection from="W2C" to="C2E" fromLane="1" toLane="1" via=":C_11_1" dir="s" state="M"/>
    <connection from="W2C" to="C2N" fromLane="1" toLane="1" via=":C_13_0" dir="l" state="m"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_2" to="C2E" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_3" to="C2N" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_4" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_4" to="C2W" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_6" to="C2S" fromLane="0" toLane="1" via=":C_14_0" dir="l" state="m"/>
    <connection from=":C_14" to="C2S" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_7" to="C2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_8" to="C2N" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_9" to="C2W" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_10" to="C2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_11" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_11" to="C2E" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_13" to="C2N" fromLane="0" toLane="1" via=":C_15_0" dir="l" state="m"/>
    <connection from=":C_15" to="C2N" fromLane="0" toLane="1" dir="l" state="M"/>

</net>
