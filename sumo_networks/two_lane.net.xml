<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-16T07:54:24.487873+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="two_lane.nod.xml"/>
        <edge-files value="two_lane.edg.xml"/>
    </input>

    <output>
        <output-file value="two_lane.net.xml"/>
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

    <location netOffset="200.00,0.00" convBoundary="0.00,0.00,2000.00,0.00" origBoundary="-200.00,0.00,1800.00,0.00" projParameter="!"/>

    <edge id=":n1_0" function="internal">
        <lane id=":n1_0_0" index="0" speed="33.33" length="0.10" width="3.50" shape="600.00,-5.25 600.00,-5.25"/>
        <lane id=":n1_0_1" index="1" speed="33.33" length="0.10" width="3.50" shape="600.00,-1.75 600.00,-1.75"/>
    </edge>
    <edge id=":n2_0" function="internal">
        <lane id=":n2_0_0" index="0" speed="33.33" length="0.10" width="3.50" shape="1200.00,-5.25 1200.00,-5.25"/>
        <lane id=":n2_0_1" index="1" speed="33.33" length="0.10" width="3.50" shape="1200.00,-1.75 1200.00,-1.75"/>
    </edge>

    <edge id="e0" from="n0" to="n1" priority="-1">
        <lane id="e0_0" index="0" speed="33.33" length="600.00" width="3.50" shape="0.00,-5.25 600.00,-5.25"/>
        <lane id="e0_1" index="1" speed="33.33" length="600.00" width="3.50" shape="0.00,-1.75 600.00,-1.75"/>
    </edge>
    <edge id="e1" from="n1" to="n2" priority="-1">
        <lane id="e1_0" index="0" speed="33.33" length="600.00" width="3.50" shape="600.00,-5.25 1200.00,-5.25"/>
        <lane id="e1_1" index="1" speed="33.33" length="600.00" width="3.50" shape="600.00,-1.75 1200.00,-1.75"/>
    </edge>
    <edge id="e2" from="n2" to="n3" priority="-1">
        <lane id="e2_0" index="0" speed="33.33" length="800.00" width="3.50" shape="1200.00,-5.25 2000.00,-5.25"/>
        <lane id="e2_1" index="1" speed="33.33" length="800.00" width="3.50" shape="1200.00,-1.75 2000.00,-1.75"/>
    </edge>

    <junction id="n0" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-7.00"/>
    <junction id="n1" type="priority" x="600.00" y="0.00" incLanes="e0_0 e0_1" intLanes=":n1_0_0 :n1_0_1" shape="600.00,0.00 600.00,-7.00 600.00,0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="n2" type="priority" x="1200.00" y="0.00" incLanes="e1_0 e1_1" intLanes=":n2_0_0 :n2_0_1" shape="1200.00,0.00 1200.00,-7.00 1200.00,0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="n3" type="dead_end" x="2000.00" y="0.00" incLanes="e2_0 e2_1" intLanes="" shape="2000.00,-7.00 2000.00,0.00"/>

    <connection from="e0" to="e1" fromLane="0" toLane="0" via=":n1_0_0" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="1" toLane="1" via=":n1_0_1" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="0" toLane="0" via=":n2_0_0" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="1" toLane="1" via=":n2_0_1" dir="s" state="M"/>

    <connection from=":n1_0" to="e1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
