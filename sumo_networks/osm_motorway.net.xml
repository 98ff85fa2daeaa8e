<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-21T14:37:00.533727+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <osm-files value="osm_motorway.osm"/>
    </input>

    <output>
        <output-file value="osm_motorway.net.xml"/>
    </output>

    <projection>
        <proj.utm value="true"/>
    </projection>

    <processing>
        <geometry.remove value="true"/>
    </processing>

    <ramp_guessing>
        <ramps.guess value="true"/>
    </ramp_guessing>

    <junctions>
        <junctions.join value="true"/>
    </junctions>

    <report>
        <verbose value="false"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="-649187.87,-5318195.89" convBoundary="0.00,0.00,3083.38,749.61" origBoundary="11.000000,47.999596,11.041561,48.005656" projParameter="+proj=utm +zone=32 +ellps=WGS84 +datum=WGS84 +units=m +no_defs"/>

    <type id="highway.motorway" priority="14" numLanes="2" speed="39.44" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" oneway="1"/>
    <type id="highway.motorway_link" priority="9" numLanes="1" speed="22.22" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" oneway="1"/>

    <edge id=":101-AddedOffRampNode_0" function="internal">
        <lane id=":101-AddedOffRampNode_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="8.27" shape="2432.72,478.81 2435.19,479.28 2437.03,478.86 2438.87,478.43 2441.34,478.91"/>
        <lane id=":101-AddedOffRampNode_0_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="8.27" shape="2432.72,478.81 2440.11,481.86"/>
        <lane id=":101-AddedOffRampNode_0_2" index="2" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="8.27" shape="2431.50,481.76 2438.89,484.82"/>
    </edge>
    <edge id=":101-AddedOnRampNode_0" function="internal">
        <lane id=":101-AddedOnRampNode_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="8.00" shape="696.84,56.25 704.84,56.46"/>
        <lane id=":101-AddedOnRampNode_0_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="8.00" shape="696.76,59.45 704.75,59.66"/>
    </edge>
    <edge id=":17_0" function="internal">
        <lane id=":17_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="27.77" length="2.91" shape="2528.71,515.03 2531.41,516.11"/>
    </edge>
    <edge id=":17_1" function="internal">
        <lane id=":17_1_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="30.55" length="3.02" shape="2527.49,517.99 2530.25,519.13"/>
        <lane id=":17_1_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="30.55" length="3.02" shape="2526.27,520.94 2529.10,522.11"/>
    </edge>
    <edge id=":3_0" function="internal">
        <lane id=":3_0_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="27.77" length="3.00" shape="599.45,50.48 602.45,50.59"/>
    </edge>
    <edge id=":3_1" function="internal">
        <lane id=":3_1_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="3.00" shape="599.36,53.71 602.36,53.79"/>
        <lane id=":3_1_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="3.00" shape="599.28,56.91 602.28,56.99"/>
    </edge>

    <edge id="100" from="1" to="3" priority="14" type="highway.motorway" spreadType="center" shape="0.00,39.72 300.41,47.53 600.83,55.35">
        <lane id="100_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="599.53" shape="0.04,38.12 300.45,45.93 599.36,53.71"/>
        <lane id="100_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="599.53" shape="-0.04,41.32 300.37,49.13 599.28,56.91"/>
    </edge>
    <edge id="101" from="101-AddedOnRampNode" to="101-AddedOffRampNode" priority="14" type="highway.motorway" spreadType="center" shape="700.80,57.96 901.24,63.18 1001.32,67.46 1101.20,75.07 1200.77,85.98 1299.92,100.21 1398.53,117.71 1496.52,138.50 1593.74,162.52 1690.11,189.76 1785.52,220.21 1879.86,253.79 1973.02,290.49 2250.62,405.25 2435.81,481.81">
        <lane id="101_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="1794.99" shape="704.84,56.46 901.30,61.58 1001.41,65.86 1101.35,73.48 1200.97,84.39 1300.17,98.63 1398.84,116.14 1496.88,136.94 1594.15,160.97 1690.57,188.23 1786.03,218.69 1880.42,252.29 1973.62,289.01 2251.23,403.77 2432.72,478.81"/>
        <lane id="101_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="1794.99" shape="704.75,59.66 901.18,64.78 1001.23,69.06 1101.05,76.66 1200.57,87.57 1299.67,101.79 1398.22,119.28 1496.16,140.06 1593.33,164.07 1689.65,191.29 1785.01,221.73 1879.30,255.29 1972.42,291.97 2250.01,406.73 2431.50,481.76"/>
    </edge>
    <edge id="101-AddedOffRampEdge" from="101-AddedOffRampNode" to="17" priority="14" type="highway.motorway" spreadType="center" shape="2436.42,480.33 2528.83,518.54">
        <lane id="101-AddedOffRampEdge_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.55" shape="2441.34,478.91 2528.71,515.03"/>
        <lane id="101-AddedOffRampEdge_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.55" shape="2440.11,481.86 2527.49,517.99"/>
        <lane id="101-AddedOffRampEdge_2" index="2" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.55" shape="2438.89,484.82 2526.27,520.94"/>
    </edge>
    <edge id="101-AddedOnRampEdge" from="3" to="101-AddedOnRampNode" priority="14" type="highway.motorway" spreadType="center" shape="600.87,53.75 700.84,56.36">
        <lane id="101-AddedOnRampEdge_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.51" acceleration="1" shape="602.45,50.59 696.92,53.05"/>
        <lane id="101-AddedOnRampEdge_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.51" shape="602.36,53.79 696.84,56.25"/>
        <lane id="101-AddedOnRampEdge_2" index="2" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="33.33" length="94.51" shape="602.28,56.99 696.76,59.45"/>
    </edge>
    <edge id="102" from="17" to="19" priority="14" type="highway.motorway" spreadType="center" shape="2528.22,520.02 2805.81,634.80 3083.38,749.61">
        <lane id="102_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="27.78" length="599.19" shape="2530.25,519.13 2806.42,633.32 3083.99,748.13"/>
        <lane id="102_1" index="1" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="27.78" length="599.19" shape="2529.10,522.11 2805.20,636.28 3082.77,751.09"/>
    </edge>
    <edge id="200" from="500" to="3" priority="9" type="highway.motorway_link" spreadType="center" shape="201.44,0.00 401.07,30.16 510.89,46.01 600.96,50.55">
        <lane id="200_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="22.22" length="401.53" shape="201.44,0.00 401.07,30.16 510.89,46.01 599.45,50.48"/>
    </edge>
    <edge id="201" from="17" to="602" priority="9" type="highway.motorway_link" spreadType="center" shape="2530.05,515.58 2614.18,548.00 2720.95,578.10 2917.51,626.95">
        <lane id="201_0" index="0" allow="private emergency authority army vip passenger hov taxi bus coach delivery truck trailer motorcycle evehicle custom1 custom2" speed="22.22" length="402.17" shape="2531.41,516.11 2614.18,548.00 2720.95,578.10 2917.51,626.95"/>
    </edge>

    <junction id="1" type="dead_end" x="0.00" y="39.72" incLanes="" intLanes="" shape="-0.08,42.92 0.08,36.52"/>
    <junction id="101-AddedOffRampNode" type="priority" x="2435.81" y="481.81" incLanes="101_0 101_1" intLanes=":101-AddedOffRampNode_0_0 :101-AddedOffRampNode_0_1 :101-AddedOffRampNode_0_2" shape="2438.28,486.30 2441.95,477.43 2438.83,477.04 2436.45,477.72 2435.08,477.79 2433.33,477.33 2430.89,483.24">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="101-AddedOnRampNode" type="priority" x="700.80" y="57.96" incLanes="101-AddedOnRampEdge_0 101-AddedOnRampEdge_1 101-AddedOnRampEdge_2" intLanes=":101-AddedOnRampNode_0_0 :101-AddedOnRampNode_0_1" shape="704.71,61.26 704.88,54.86 701.87,53.95 699.97,52.36 698.75,51.74 696.96,51.45 696.71,61.05">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="17" type="priority" x="2528.22" y="520.02" incLanes="101-AddedOffRampEdge_0 101-AddedOffRampEdge_1 101-AddedOffRampEdge_2" intLanes=":17_0_0 :17_1_0 :17_1_1" shape="2528.52,523.61 2531.99,514.61 2529.32,513.55 2525.65,522.42">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="19" type="dead_end" x="3083.38" y="749.61" incLanes="102_0 102_1" intLanes="" shape="3084.60,746.65 3082.16,752.57"/>
    <junction id="3" type="priority" x="600.83" y="55.35" incLanes="200_0 100_0 100_1" intLanes=":3_0_0 :3_1_0 :3_1_1" shape="602.24,58.59 602.49,48.99 599.49,48.88 599.24,58.51">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="500" type="dead_end" x="201.44" y="0.00" incLanes="" intLanes="" shape="201.20,1.58 201.68,-1.58"/>
    <junction id="602" type="dead_end" x="2917.51" y="626.95" incLanes="201_0" intLanes="" shape="2917.90,625.40 2917.12,628.50"/>

    <connection from="100" to="101-AddedOnRampEdge" fromLane="0" toLane="1" via=":3_1_0" dir="s" state="M"/>
    <connection from="100" to="101-AddedOnRampEdge" fromLane="1" toLane="2" via=":3_1_1" dir="s" state="M"/>
    <connection from="101" to="101-AddedOffRampEdge" fromLane="0" toLane="0" via=":101-AddedOffRampNode_0_0" dir="s" state="M"/>
    <connection from="101" to="101-AddedOffRampEdge" fromLane="0" toLane="1" via=":101-AddedOffRampNode_0_1" dir="s" state="M"/>
    <connection from="101" to="101-AddedOffRampEdge" fromLane="1" toLane="2" via=":101-AddedOffRampNode_0_2" dir="s" state="M"/>
    <connection from="101-AddedOffRampEdge" to="201" fromLane="0" toLane="0" via=":17_0_0" dir="s" state="M"/>
    <connection from="101-AddedOffRampEdge" to="102" fromLane="1" toLane="0" via=":17_1_0" dir="s" state="M"/>
    <connection from="101-AddedOffRampEdge" to="102" fromLane="2" toLane="1" via=":17_1_1" dir="s" state="M"/>
    <connection from="101-AddedOnRampEdge" to="101" fromLane="1" toLane="0" via=":101-AddedOnRampNode_0_0" dir="s" state="M"/>
    <connection from="101-AddedOnRampEdge" to="101" fromLane="2" toLane="1" via=":101-AddedOnRampNode_0_1" dir="s" state="M"/>
    <connection from="200" to="101-AddedOnRampEdge" fromLane="0" toLane="0" via=":3_0_0" dir="s" state="M"/>

    <connection from=":101-AddedOffRampNode_0" to="101-AddedOffRampEdge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":101-AddedOffRampNode_0" to="101-AddedOffRampEdge" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":101-AddedOffRampNode_0" to="101-AddedOffRampEdge" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":101-AddedOnRampNode_0" to="101" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":101-AddedOnRampNode_0" to="101" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":17_0" to="201" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":17_1" to="102" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":17_1" to="102" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":3_0" to="101-AddedOnRampEdge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":3_1" to="101-AddedOnRampEdge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":3_1" to="101-AddedOnRampEdge" fromLane="1" toLane="2" dir="s" state="M"/>

</net>
