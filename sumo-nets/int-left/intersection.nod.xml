<?xml version="1.0" encoding="UTF-8"?>
<!-- Four-lane intersection: a major road west-east and a minor road south-north, both with two 3.5 m lanes
     each way at 50 km/h; the minor road yields (priority junction C, 14 m corner radius). Arms are 250 m. -->
<nodes>
    <node id="C" x="0" y="0" type="priority" radius="14"/>
    <node id="W" x="-250" y="0"/>
    <node id="E" x="250" y="0"/>
    <node id="S" x="0" y="-250"/>
    <node id="N" x="0" y="250"/>
</nodes>
