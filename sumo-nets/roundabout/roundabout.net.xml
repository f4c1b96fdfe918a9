<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13 04:13:13 by Eclipse SUMO netconvert Version 1.15.0
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="roundabout.nod.xml"/>
        <edge-files value="roundabout.edg.xml"/>
    </input>

    <output>
        <output-file value="roundabout.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="-272.00,-272.00,272.00,272.00" origBoundary="-272.00,-272.00,272.00,272.00" projParameter="!"/>

    <edge id=":RE_0" function="internal">
        <lane id=":RE_0_0" index="0" speed="6.82" length="7.92" width="4.50" shape="29.48,1.75 27.26,2.01 25.51,2.78 24.24,4.07 23.45,5.87"/>
    </edge>
    <edge id=":RE_1" function="internal">
        <lane id=":RE_1_0" index="0" speed="6.92" length="7.92" width="3.50" shape="23.45,-5.87 24.24,-4.07 25.51,-2.78 27.26,-2.01 29.48,-1.75"/>
    </edge>
    <edge id=":RE_2" function="internal">
        <lane id=":RE_2_0" index="0" speed="8.33" length="11.93" width="4.50" shape="23.45,-5.87 24.18,-2.68 24.43,0.00 24.18,2.68 23.45,5.87"/>
    </edge>
    <edge id=":RN_0" function="internal">
        <lane id=":RN_0_0" index="0" speed="6.82" length="7.92" width="4.50" shape="-1.75,29.48 -2.01,27.26 -2.78,25.51 -4.07,24.24 -5.87,23.45"/>
    </edge>
    <edge id=":RN_1" function="internal">
        <lane id=":RN_1_0" index="0" speed="6.92" length="7.92" width="3.50" shape="5.87,23.45 4.07,24.24 2.78,25.51 2.01,27.26 1.75,29.48"/>
    </edge>
    <edge id=":RN_2" function="internal">
        <lane id=":RN_2_0" index="0" speed="8.33" length="11.93" width="4.50" shape="5.87,23.45 2.68,24.18 -0.00,24.43 -2.68,24.18 -5.87,23.45"/>
    </edge>
    <edge id=":RS_0" function="internal">
        <lane id=":RS_0_0" index="0" speed="6.82" length="7.92" width="4.50" shape="1.75,-29.48 2.01,-27.26 2.78,-25.51 4.07,-24.24 5.87,-23.45"/>
    </edge>
    <edge id=":RS_1" function="internal">
        <lane id=":RS_1_0" index="0" speed="6.92" length="7.92" width="3.50" shape="-5.87,-23.45 -4.07,-24.24 -2.78,-25.51 -2.01,-27.26 -1.75,-29.48"/>
    </edge>
    <edge id=":RS_2" function="internal">
        <lane id=":RS_2_0" index="0" speed="8.33" length="11.93" width="4.50" shape="-5.87,-23.45 -2.68,-24.18 0.00,-24.43 2.68,-24.18 5.87,-23.45"/>
    </edge>
    <edge id=":RW_0" function="internal">
        <lane id=":RW_0_0" index="0" speed="6.92" length="7.92" width="3.50" shape="-23.45,5.87 -24.24,4.07 -25.51,2.78 -27.26,2.01 -29.48,1.75"/>
    </edge>
    <edge id=":RW_1" function="internal">
        <lane id=":RW_1_0" index="0" speed="8.33" length="11.93" width="4.50" shape="-23.45,5.87 -24.18,2.68 -24.43,-0.00 -24.18,-2.68 -23.45,-5.87"/>
    </edge>
    <edge id=":RW_2" function="internal">
        <lane id=":RW_2_0" index="0" speed="6.82" length="7.92" width="4.50" shape="-29.48,-1.75 -27.26,-2.01 -25.51,-2.78 -24.24,-4.07 -23.45,-5.87"/>
    </edge>

    <edge id="E2RE" from="E" to="RE" priority="1">
        <lane id="E2RE_0" index="0" speed="13.89" length="242.52" width="3.50" shape="272.00,1.75 29.48,1.75"/>
    </edge>
    <edge id="N2RN" from="N" to="RN" priority="1">
        <lane id="N2RN_0" index="0" speed="13.89" length="242.52" width="3.50" shape="-1.75,272.00 -1.75,29.48"/>
    </edge>
    <edge id="RE2E" from="RE" to="E" priority="1">
        <lane id="RE2E_0" index="0" speed="13.89" length="242.52" width="3.50" shape="29.48,-1.75 272.00,-1.75"/>
    </edge>
    <edge id="RE2RN" from="RE" to="RN" priority="2" shape="21.67,3.82 20.67,7.52 19.05,11.00 16.85,14.14 14.14,16.85 11.00,19.05 7.52,20.67 3.82,21.67">
        <lane id="RE2RN_0" index="0" speed="8.33" length="26.17" width="4.50" shape="23.45,5.87 22.79,8.29 21.01,12.13 18.58,15.59 15.59,18.58 12.13,21.01 8.29,22.79 5.87,23.45"/>
    </edge>
    <edge id="RN2N" from="RN" to="N" priority="1">
        <lane id="RN2N_0" index="0" speed="13.89" length="242.52" width="3.50" shape="1.75,29.48 1.75,272.00"/>
    </edge>
    <edge id="RN2RW" from="RN" to="RW" priority="2" shape="-3.82,21.67 -7.52,20.67 -11.00,19.05 -14.14,16.85 -16.85,14.14 -19.05,11.00 -20.67,7.52 -21.67,3.82">
        <lane id="RN2RW_0" index="0" speed="8.33" length="26.17" width="4.50" shape="-5.87,23.45 -8.29,22.79 -12.13,21.01 -15.59,18.58 -18.58,15.59 -21.01,12.13 -22.79,8.29 -23.45,5.87"/>
    </edge>
    <edge id="RS2RE" from="RS" to="RE" priority="2" shape="3.82,-21.67 7.52,-20.67 11.00,-19.05 14.14,-16.85 16.85,-14.14 19.05,-11.00 20.67,-7.52 21.67,-3.82">
        <lane id="RS2RE_0" index="0" speed="8.33" length="26.17" width="4.50" shape="5.87,-23.45 8.29,-22.79 12.13,-21.01 15.59,-18.58 18.58,-15.59 21.01,-12.13 22.79,-8.29 23.45,-5.87"/>
    </edge>
    <edge id="RS2S" from="RS" to="S" priority="1">
        <lane id="RS2S_0" index="0" speed="13.89" length="242.52" width="3.50" shape="-1.75,-29.48 -1.75,-272.00"/>
    </edge>
    <edge id="RW2RS" from="RW" to="RS" priority="2" shape="-21.67,-3.82 -20.67,-7.52 -19.05,-11.00 -16.85,-14.14 -14.14,-16.85 -11.00,-19.05 -7.52,-20.67 -3.82,-21.67">
        <lane id="RW2RS_0" index="0" speed="8.33" length="26.17" width="4.50" shape="-23.45,-5.87 -22.79,-8.29 -21.01,-12.13 -18.58,-15.59 -15.59,-18.58 -12.13,-21.01 -8.29,-22.79 -5.87,-23.45"/>
    </edge>
    <edge id="RW2W" from="RW" to="W" priority="1">
        <lane id="RW2W_0" index="0" speed="13.89" length="242.52" width="3.50" shape="-29.48,1.75 -272.00,1.75"/>
    </edge>
    <edge id="S2RS" from="S" to="RS" priority="1">
        <lane id="S2RS_0" index="0" speed="13.89" length="242.52" width="3.50" shape="1.75,-272.00 1.75,-29.48"/>
    </edge>
    <edge id="W2RW" from="W" to="RW" priority="1">
        <lane id="W2RW_0" index="0" speed="13.89" length="242.52" width="3.50" shape="-272.00,-1.75 -29.48,-1.75"/>
    </edge>

    <junction id="E" type="dead_end" x="272.00" y="0.00" incLanes="RE2E_0" intLanes="" shape="272.00,0.00 272.00,-3.50 272.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="272.00" incLanes="RN2N_0" intLanes="" shape="0.00,272.00 3.50,272.00 0.00,272.00"/>
    <junction id="RE" type="priority" x="22.00" y="0.00" incLanes="E2RE_0 RS2RE_0" intLanes=":RE_0_0 :RE_1_0 :RE_2_0" shape="29.48,3.50 29.48,-3.50 28.23,-3.65 27.69,-3.83 27.21,-4.08 26.78,-4.41 26.40,-4.81 26.09,-5.29 25.82,-5.84 25.62,-6.46 21.27,-5.28 21.99,-2.48 22.19,-1.41 22.30,-0.46 22.30,0.46 22.19,1.41 21.99,2.48 21.68,3.74 21.27,5.28 25.62,6.46 26.09,5.29 26.40,4.81 26.78,4.41 27.21,4.08 27.69,3.83 28.23,3.65 28.83,3.54">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RN" type="priority" x="0.00" y="22.00" incLanes="N2RN_0 RE2RN_0" intLanes=":RN_0_0 :RN_1_0 :RN_2_0" shape="-3.50,29.48 3.50,29.48 3.65,28.23 3.83,27.69 4.08,27.21 4.41,26.78 4.81,26.40 5.29,26.09 5.84,25.82 6.46,25.62 5.28,21.27 2.48,21.99 1.41,22.19 0.46,22.30 -0.46,22.30 -1.41,22.19 -2.48,21.99 -3.74,21.68 -5.28,21.27 -6.46,25.62 -5.29,26.09 -4.81,26.40 -4.41,26.78 -4.08,27.21 -3.83,27.69 -3.65,28.23 -3.54,28.83">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RS" type="priority" x="0.00" y="-22.00" incLanes="S2RS_0 RW2RS_0" intLanes=":RS_0_0 :RS_1_0 :RS_2_0" shape="5.28,-21.27 6.46,-25.62 5.29,-26.09 4.81,-26.40 4.41,-26.78 4.08,-27.21 3.83,-27.69 3.65,-28.23 3.54,-28.83 3.50,-29.48 -3.50,-29.48 -3.65,-28.23 -3.83,-27.69 -4.08,-27.21 -4.41,-26.78 -4.81,-26.40 -5.29,-26.09 -5.84,-25.82 -6.46,-25.62 -5.28,-21.27 -2.48,-21.99 -1.41,-22.19 -0.46,-22.30 0.46,-22.30 1.41,-22.19 2.48,-21.99 3.74,-21.68">
        <request index="0" response="100" foes="100" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="001" cont="0"/>
    </junction>
    <junction id="RW" type="priority" x="-22.00" y="0.00" incLanes="RN2RW_0 W2RW_0" intLanes=":RW_0_0 :RW_1_0 :RW_2_0" shape="-25.62,6.46 -21.27,5.28 -21.99,2.48 -22.19,1.41 -22.30,0.46 -22.30,-0.46 -22.19,-1.41 -21.99,-2.48 -21.68,-3.74 -21.27,-5.28 -25.62,-6.46 -26.09,-5.29 -26.40,-4.81 -26.78,-4.41 -27.21,-4.08 -27.69,-3.83 -28.23,-3.65 -28.83,-3.54 -29.48,-3.50 -29.48,3.50 -28.23,3.65 -27.69,3.83 -27.21,4.08 -26.78,4.41 -26.40,4.81 -26.09,5.29 -25.82,5.84">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="100" cont="0"/>
        <request index="2" response="010" foes="010" cont="0"/>
    </junction>
    <junction id="S" type="dead_end" x="0.00" y="-272.00" incLanes="RS2S_0" intLanes="" shape="0.00,-272.00 -3.50,-272.00 0.00,-272.00"/>
    <junction id="W" type="dead_end" x="-272.00" y="0.00" incLanes="RW2W_0" intLanes="" shape="-272.00,0.00 -272.00,3.50 -272.00,0.00"/>

    <connection from="E2RE" to="RE2RN" fromLane="0" toLane="0" via=":RE_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="N2RN" to="RN2RW" fromLane="0" toLane="0" via=":RN_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="RE2RN" to="RN2N" fromLane="0" toLane="0" via=":RN_1_0" dir="r" state="M"/>
    <connection from="RE2RN" to="RN2RW" fromLane="0" toLane="0" via=":RN_2_0" dir="s" state="M"/>
    <connection from="RN2RW" to="RW2W" fromLane="0" toLane="0" via=":RW_0_0" dir="r" state="M"/>
    <connection from="RN2RW" to="RW2RS" fromLane="0" toLane="0" via=":RW_1_0" dir="s" state="M"/>
    <connection from="RS2RE" to="RE2E" fromLane="0" toLane="0" via=":RE_1_0" dir="r" state="M"/>
    <connection from="RS2RE" to="RE2RN" fromLane="0" toLane="0" via=":RE_2_0" dir="s" state="M"/>
    <connection from="RW2RS" to="RS2S" fromLane="0" toLane="0" via=":RS_1_0" dir="r" state="M"/>
    <connection from="RW2RS" to="RS2RE" fromLane="0" toLane="0" via=":RS_2_0" dir="s" state="M"/>
    <connection from="S2RS" to="RS2RE" fromLane="0" toLane="0" via=":RS_0_0" dir="r" state="m" visibility="9.00"/>
    <connection from="W2RW" to="RW2RS" fromLane="0" toLane="0" via=":RW_2_0" dir="r" state="m" visibility="9.00"/>

    <connection from=":RE_0" to="RE2RN" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RE_1" to="RE2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RE_2" to="RE2RN" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":RN_0" to="RN2RW" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RN_1" to="RN2N" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RN_2" to="RN2RW" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":RS_0" to="RS2RE" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RS_1" to="RS2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RS_2" to="RS2RE" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":RW_0" to="RW2W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":RW_1" to="RW2RS" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":RW_2" to="RW2RS" fromLane="0" toLane="0" dir="r" state="M"/>

    <roundabout nodes="RE RN RS RW" edges="RE2RN RN2RW RS2RE RW2RS"/>

</net>
