<?xml version="1.0" encoding="UTF-8"?>
<!-- T-junction: a major road west-east (one 3.5 m lane each way, 50 km/h) and a minor stem from the south
     that must yield (priority junction C). Arms are 250 m so traffic reaches free-flow speed before C. -->
<nodes>
    <node id="C" x="0" y="0" type="priority" radius="9"/>
    <node id="W" x="-250" y="0"/>
    <node id="E" x="250" y="0"/>
    <node id="S" x="0" y="-250"/>
</nodes>
