<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="E2RE" from="E" to="RE" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="RE2E" from="RE" to="E" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="N2RN" from="N" to="RN" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="RN2N" from="RN" to="N" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="W2RW" from="W" to="RW" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="RW2W" from="RW" to="W" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="S2RS" from="S" to="RS" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="RS2S" from="RS" to="S" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="RS2RE" from="RS" to="RE" priority="2" numLanes="1" speed="8.33" width="4.5" shape="3.82,-21.67 7.52,-20.67 11.00,-19.05 14.14,-16.85 16.85,-14.14 19.05,-11.00 20.67,-7.52 21.67,-3.82"/>
    <edge id="RE2RN" from="RE" to="RN" priority="2" numLanes="1" speed="8.33" width="4.5" shape="21.67,3.82 20.67,7.52 19.05,11.00 16.85,14.14 14.14,16.85 11.00,19.05 7.52,20.67 3.82,21.67"/>
    <edge id="RN2RW" from="RN" to="RW" priority="2" numLanes="1" speed="8.33" width="4.5" shape="-3.82,21.67 -7.52,20.67 -11.00,19.05 -14.14,16.85 -16.85,14.14 -19.05,11.00 -20.67,7.52 -21.67,3.82"/>
    <edge id="RW2RS" from="RW" to="RS" priority="2" numLanes="1" speed="8.33" width="4.5" shape="-21.67,-3.82 -20.67,-7.52 -19.05,-11.00 -16.85,-14.14 -14.14,-16.85 -11.00,-19.05 -7.52,-20.67 -3.82,-21.67"/>
    <roundabout nodes="RS RE RN RW" edges="RS2RE RE2RN RN2RW RW2RS"/>
</edges>
