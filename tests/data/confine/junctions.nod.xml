<?xml version="1.0" encoding="UTF-8"?>
<!-- Sources of junctions.net.xml (src/confine tests): a traffic-light crossing, a priority
     junction and a right-before-left one, so the net has tlLogic, requests and internal lanes.
     Regenerate: .venv/bin/netconvert -n junctions.nod.xml -e junctions.edg.xml -o junctions.net.xml -->
<nodes>
    <node id="c" x="0" y="0" type="traffic_light"/>
    <node id="n" x="0" y="200"/>
    <node id="s" x="0" y="-200"/>
    <node id="e" x="200" y="0"/>
    <node id="w" x="-200" y="0"/>
    <node id="r" x="400" y="0" type="priority"/>
    <node id="r2" x="600" y="50" type="right_before_left"/>
</nodes>
