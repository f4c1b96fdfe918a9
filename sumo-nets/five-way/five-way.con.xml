<?xml version="1.0" encoding="UTF-8"?>
<!-- Turns sharper than 120 degrees are banned (as at most real five-way junctions). The major road's lanes are marked
     so that no lane feeds two movements that part at a shallow angle: from the west the inner lane turns left to the
     north-east only. -->
<connections>
    <delete from="E2C" to="C2NE"/>
    <delete from="NW2C" to="C2W"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0"/>
    <connection from="W2C" to="C2NE" fromLane="1" toLane="0"/>
</connections>
