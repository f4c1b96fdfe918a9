<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane use on the minor road: the inner lane turns left only, the outer lane goes straight or turns right, so that
     left-turners waiting for a gap do not hold up the other movements (and vice versa). -->
<connections>
    <connection from="S2C" to="C2W" fromLane="1" toLane="1"/>
    <connection from="S2C" to="C2N" fromLane="0" toLane="0"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0"/>
    <connection from="N2C" to="C2E" fromLane="1" toLane="1"/>
    <connection from="N2C" to="C2S" fromLane="0" toLane="0"/>
    <connection from="N2C" to="C2W" fromLane="0" toLane="0"/>
</connections>
