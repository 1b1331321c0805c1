<?xml version="1.0" encoding="UTF-8"?>
<!-- 3 lanes eastbound, 120 km/h; dry asphalt (mu = 0.9) except the icy kilometre e3 (mu = 0.1) -->
<edges>
    <edge id="e0" from="n0" to="n1" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="e1" from="n1" to="n2" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="e2" from="n2" to="n3" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="e3" from="n3" to="n4" numLanes="3" speed="33.33" friction="0.1"/>
    <edge id="e4" from="n4" to="n5" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="e5" from="n5" to="n6" numLanes="3" speed="33.33" friction="0.9"/>
</edges>
