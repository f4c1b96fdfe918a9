<?xml version="1.0" encoding="UTF-8"?>
<!-- Five-way junction: a major road west-east (two 3.5 m lanes each way, 50 km/h), a minor road from the south (one
     lane each way), a one-way entry from the north-west (130 deg) and a one-way exit to the north-east (50 deg); the
     minor roads yield (priority junction C). Arms are 250 m. -->
<nodes>
    <node id="C" x="0" y="0" type="priority" radius="10"/>
    <node id="E" x="250.00" y="0.00"/>
    <node id="NE" x="160.70" y="191.51"/>
    <node id="NW" x="-160.70" y="191.51"/>
    <node id="W" x="-250.00" y="0.00"/>
    <node id="S" x="-0.00" y="-250.00"/>
</nodes>
