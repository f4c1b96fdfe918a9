<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <edge id="W2C" from="W" to="C" priority="3" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="C2E" from="C" to="E" priority="3" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="E2C" from="E" to="C" priority="3" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="C2W" from="C" to="W" priority="3" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="S2C" from="S" to="C" priority="1" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="C2S" from="C" to="S" priority="1" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="N2C" from="N" to="C" priority="1" numLanes="2" speed="13.89" width="3.5"/>
    <edge id="C2N" from="C" to="N" priority="1" numLanes="2" speed="13.89" width="3.5"/>
</edges>
