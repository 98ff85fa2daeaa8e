<?xml version="1.0" encoding="UTF-8"?>
<!-- A straight 6 km three-lane motorway along +x, drawn as a user would (nodes on y = 0,
     netconvert's defaults): long enough that an ego departing a minute in still drives
     after two minutes at motorway speed. The dense penetration scenario's road. -->
<nodes>
    <node id="n0" x="0.0" y="0.0" type="priority"/>
    <node id="n1" x="1000.0" y="0.0" type="priority"/>
    <node id="n2" x="3000.0" y="0.0" type="priority"/>
    <node id="n3" x="6000.0" y="0.0" type="priority"/>
</nodes>
