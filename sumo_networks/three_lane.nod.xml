<?xml version="1.0" encoding="UTF-8"?>
<!-- Straight 3-lane motorway along +x (Section V-A: 3.5 m lanes), drawn as a user
     would: the nodes on y = 0 and netconvert's defaults, so the lanes lie to the right of
     the edge line and netconvert normalises the coordinates. 200 m of run-in behind the
     ego's start, 1.8 km ahead. -->
<nodes>
    <node id="n0" x="-200.0" y="0.0" type="priority"/>
    <node id="n1" x="400.0" y="0.0" type="priority"/>
    <node id="n2" x="1000.0" y="0.0" type="priority"/>
    <node id="n3" x="1800.0" y="0.0" type="priority"/>
</nodes>
