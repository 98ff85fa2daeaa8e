<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-22T15:05:08.246445+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="motorway_6km.nod.xml"/>
        <edge-files value="motorway_6km.edg.xml"/>
    </input>

    <output>
        <output-file value="motorway_6km.net.xml"/>
    </output>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <verbose value="false"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,6000.00,0.00" origBoundary="0.00,0.00,6000.00,0.00" projParameter="!"/>

    <edge id=":n1_0" function="internal">
        <lane id=":n1_0_0" index="0" speed="33.33" length="0.10" width="3.50" shape="1000.00,-8.75 1000.00,-8.75"/>
        <lane id=":n1_0_1" index="1" speed="33.33" length="0.10" width="3.50" shape="1000.00,-5.25 1000.00,-5.25"/>
        <lane id=":n1_0_2" index="2" speed="33.33" length="0.10" width="3.50" shape="1000.00,-1.75 1000.00,-1.75"/>
    </edge>
    <edge id=":n2_0" function="internal">
        <lane id=":n2_0_0" index="0" speed="33.33" length="0.10" width="3.50" shape="3000.00,-8.75 3000.00,-8.75"/>
        <lane id=":n2_0_1" index="1" speed="33.33" length="0.10" width="3.50" shape="3000.00,-5.25 3000.00,-5.25"/>
        <lane id=":n2_0_2" index="2" speed="33.33" length="0.10" width="3.50" shape="3000.00,-1.75 3000.00,-1.75"/>
    </edge>

    <edge id="e0" from="n0" to="n1" priority="-1">
        <lane id="e0_0" index="0" speed="33.33" length="1000.00" width="3.50" shape="0.00,-8.75 1000.00,-8.75"/>
        <lane id="e0_1" index="1" speed="33.33" length="1000.00" width="3.50" shape="0.00,-5.25 1000.00,-5.25"/>
        <lane id="e0_2" index="2" speed="33.33" length="1000.00" width="3.50" shape="0.00,-1.75 1000.00,-1.75"/>
    </edge>
    <edge id="e1" from="n1" to="n2" priority="-1">
        <lane id="e1_0" index="0" speed="33.33" length="2000.00" width="3.50" shape="1000.00,-8.75 3000.00,-8.75"/>
        <lane id="e1_1" index="1" speed="33.33" length="2000.00" width="3.50" shape="1000.00,-5.25 3000.00,-5.25"/>
        <lane id="e1_2" index="2" speed="33.33" length="2000.00" width="3.50" shape="1000.00,-1.75 3000.00,-1.75"/>
    </edge>
    <edge id="e2" from="n2" to="n3" priority="-1">
        <lane id="e2_0" index="0" speed="33.33" length="3000.00" width="3.50" shape="3000.00,-8.75 6000.00,-8.75"/>
        <lane id="e2_1" index="1" speed="33.33" length="3000.00" width="3.50" shape="3000.00,-5.25 6000.00,-5.25"/>
        <lane id="e2_2" index="2" speed="33.33" length="3000.00" width="3.50" shape="3000.00,-1.75 6000.00,-1.75"/>
    </edge>

    <junction id="n0" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-10.50"/>
    <junction id="n1" type="priority" x="1000.00" y="0.00" incLanes="e0_0 e0_1 e0_2" intLanes=":n1_0_0 :n1_0_1 :n1_0_2" shape="1000.00,0.00 1000.00,-10.50 1000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n2" type="priority" x="3000.00" y="0.00" incLanes="e1_0 e1_1 e1_2" intLanes=":n2_0_0 :n2_0_1 :n2_0_2" shape="3000.00,0.00 3000.00,-10.50 3000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n3" type="dead_end" x="6000.00" y="0.00" incLanes="e2_0 e2_1 e2_2" intLanes="" shape="6000.00,-10.50 6000.00,0.00"/>

    <connection from="e0" to="e1" fromLane="0" toLane="0" via=":n1_0_0" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="1" toLane="1" via=":n1_0_1" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="2" toLane="2" via=":n1_0_2" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="0" toLane="0" via=":n2_0_0" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="1" toLane="1" via=":n2_0_1" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="2" toLane="2" via=":n2_0_2" dir="s" state="M"/>

    <connection from=":n1_0" to="e1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
