<?xml version="1.0" encoding="UTF-8"?>
<!-- 6 km in three edges of 1, 2 and 3 km, three 3.5 m lanes at 120 km/h. -->
<edges>
    <edge id="e0" from="n0" to="n1" numLanes="3" speed="33.33" width="3.5"/>
    <edge id="e1" from="n1" to="n2" numLanes="3" speed="33.33" width="3.5"/>
    <edge id="e2" from="n2" to="n3" numLanes="3" speed="33.33" width="3.5"/>
</edges>
