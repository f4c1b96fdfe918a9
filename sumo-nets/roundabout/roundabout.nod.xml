<?xml version="1.0" encoding="UTF-8"?>
<!-- Single-lane roundabout: a ring of 22 m centre-line radius (4.5 m lane, 30 km/h, counter-clockwise) around a
     circular island, with four arms (one 3.5 m lane each way, 50 km/h, 250 m). Entering traffic yields to the ring. -->
<nodes>
    <node id="RE" x="22.00" y="0.00" type="priority"/>
    <node id="E" x="272.00" y="0.00"/>
    <node id="RN" x="0.00" y="22.00" type="priority"/>
    <node id="N" x="0.00" y="272.00"/>
    <node id="RW" x="-22.00" y="0.00" type="priority"/>
    <node id="W" x="-272.00" y="0.00"/>
    <node id="RS" x="-0.00" y="-22.00" type="priority"/>
    <node id="S" x="-0.00" y="-272.00"/>
</nodes>
