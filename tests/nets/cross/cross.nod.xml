<?xml version="1.0" encoding="UTF-8"?>
<!-- A four-arm priority junction: a major road west-east (two lanes each way, 50 km/h) crossed by a
     minor road south-north (one lane each way) that must yield. Arms are 200 m long. -->
<nodes>
    <node id="C" x="0" y="0" type="priority"/>
    <node id="W" x="-200" y="0" type="dead_end"/>
    <node id="E" x="200" y="0" type="dead_end"/>
    <node id="S" x="0" y="-200" type="dead_end"/>
    <node id="N" x="0" y="200" type="dead_end"/>
</nodes>
