<?xml version="1.0" encoding="UTF-8"?>
<!-- See junctions.nod.xml. -->
<edges>
    <edge id="nc" from="n" to="c" numLanes="2" speed="13.9"/>
    <edge id="cn" from="c" to="n" numLanes="2" speed="13.9"/>
    <edge id="sc" from="s" to="c" numLanes="1" speed="13.9"/>
    <edge id="cs" from="c" to="s" numLanes="1" speed="13.9"/>
    <edge id="wc" from="w" to="c" numLanes="3" speed="13.9" name="Main Street"/>
    <edge id="cw" from="c" to="w" numLanes="3" speed="13.9"/>
    <edge id="ce" from="c" to="e" numLanes="2" speed="13.9"/>
    <edge id="ec" from="e" to="c" numLanes="2" speed="13.9"/>
    <edge id="er" from="e" to="r" numLanes="2" speed="20" shape="200,0 300,20 400,0"/>
    <edge id="rr2" from="r" to="r2" numLanes="1" speed="20" allow="passenger bus"/>
    <edge id="r2r" from="r2" to="r" numLanes="1" speed="20" disallow="pedestrian"/>
</edges>
