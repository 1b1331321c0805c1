<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-12T22:06:38.439946+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="highway.nod.xml"/>
        <edge-files value="highway.edg.xml"/>
    </input>

    <output>
        <output-file value="highway.net.xml"/>
    </output>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,6000.00,0.00" origBoundary="0.00,0.00,6000.00,0.00" projParameter="!"/>

    <edge id=":n1_0" function="internal">
        <lane id=":n1_0_0" index="0" speed="33.33" friction="0.90" length="0.10" shape="1000.00,-8.00 1000.00,-8.00"/>
        <lane id=":n1_0_1" index="1" speed="33.33" friction="0.90" length="0.10" shape="1000.00,-4.80 1000.00,-4.80"/>
        <lane id=":n1_0_2" index="2" speed="33.33" friction="0.90" length="0.10" shape="1000.00,-1.60 1000.00,-1.60"/>
    </edge>
    <edge id=":n2_0" function="internal">
        <lane id=":n2_0_0" index="0" speed="33.33" friction="0.90" length="0.10" shape="2000.00,-8.00 2000.00,-8.00"/>
        <lane id=":n2_0_1" index="1" speed="33.33" friction="0.90" length="0.10" shape="2000.00,-4.80 2000.00,-4.80"/>
        <lane id=":n2_0_2" index="2" speed="33.33" friction="0.90" length="0.10" shape="2000.00,-1.60 2000.00,-1.60"/>
    </edge>
    <edge id=":n3_0" function="internal">
        <lane id=":n3_0_0" index="0" speed="33.33" friction="0.50" length="0.10" shape="3000.00,-8.00 3000.00,-8.00"/>
        <lane id=":n3_0_1" index="1" speed="33.33" friction="0.50" length="0.10" shape="3000.00,-4.80 3000.00,-4.80"/>
        <lane id=":n3_0_2" index="2" speed="33.33" friction="0.50" length="0.10" shape="3000.00,-1.60 3000.00,-1.60"/>
    </edge>
    <edge id=":n4_0" function="internal">
        <lane id=":n4_0_0" index="0" speed="33.33" friction="0.50" length="0.10" shape="4000.00,-8.00 4000.00,-8.00"/>
        <lane id=":n4_0_1" index="1" speed="33.33" friction="0.50" length="0.10" shape="4000.00,-4.80 4000.00,-4.80"/>
        <lane id=":n4_0_2" index="2" speed="33.33" friction="0.50" length="0.10" shape="4000.00,-1.60 4000.00,-1.60"/>
    </edge>
    <edge id=":n5_0" function="internal">
        <lane id=":n5_0_0" index="0" speed="33.33" friction="0.90" length="0.10" shape="5000.00,-8.00 5000.00,-8.00"/>
        <lane id=":n5_0_1" index="1" speed="33.33" friction="0.90" length="0.10" shape="5000.00,-4.80 5000.00,-4.80"/>
        <lane id=":n5_0_2" index="2" speed="33.33" friction="0.90" length="0.10" shape="5000.00,-1.60 5000.00,-1.60"/>
    </edge>

    <edge id="e0" from="n0" to="n1" priority="-1">
        <lane id="e0_0" index="0" speed="33.33" friction="0.90" length="1000.00" shape="0.00,-8.00 1000.00,-8.00"/>
        <lane id="e0_1" index="1" speed="33.33" friction="0.90" length="1000.00" shape="0.00,-4.80 1000.00,-4.80"/>
        <lane id="e0_2" index="2" speed="33.33" friction="0.90" length="1000.00" shape="0.00,-1.60 1000.00,-1.60"/>
    </edge>
    <edge id="e1" from="n1" to="n2" priority="-1">
        <lane id="e1_0" index="0" speed="33.33" friction="0.90" length="1000.00" shape="1000.00,-8.00 2000.00,-8.00"/>
        <lane id="e1_1" index="1" speed="33.33" friction="0.90" length="1000.00" shape="1000.00,-4.80 2000.00,-4.80"/>
        <lane id="e1_2" index="2" speed="33.33" friction="0.90" length="1000.00" shape="1000.00,-1.60 2000.00,-1.60"/>
    </edge>
    <edge id="e2" from="n2" to="n3" priority="-1">
        <lane id="e2_0" index="0" speed="33.33" friction="0.90" length="1000.00" shape="2000.00,-8.00 3000.00,-8.00"/>
        <lane id="e2_1" index="1" speed="33.33" friction="0.90" length="1000.00" shape="2000.00,-4.80 3000.00,-4.80"/>
        <lane id="e2_2" index="2" speed="33.33" friction="0.90" length="1000.00" shape="2000.00,-1.60 3000.00,-1.60"/>
    </edge>
    <edge id="e3" from="n3" to="n4" priority="-1">
        <lane id="e3_0" index="0" speed="33.33" friction="0.10" length="1000.00" shape="3000.00,-8.00 4000.00,-8.00"/>
        <lane id="e3_1" index="1" speed="33.33" friction="0.10" length="1000.00" shape="3000.00,-4.80 4000.00,-4.80"/>
        <lane id="e3_2" index="2" speed="33.33" friction="0.10" length="1000.00" shape="3000.00,-1.60 4000.00,-1.60"/>
    </edge>
    <edge id="e4" from="n4" to="n5" priority="-1">
        <lane id="e4_0" index="0" speed="33.33" friction="0.90" length="1000.00" shape="4000.00,-8.00 5000.00,-8.00"/>
        <lane id="e4_1" index="1" speed="33.33" friction="0.90" length="1000.00" shape="4000.00,-4.80 5000.00,-4.80"/>
        <lane id="e4_2" index="2" speed="33.33" friction="0.90" length="1000.00" shape="4000.00,-1.60 5000.00,-1.60"/>
    </edge>
    <edge id="e5" from="n5" to="n6" priority="-1">
        <lane id="e5_0" index="0" speed="33.33" friction="0.90" length="1000.00" shape="5000.00,-8.00 6000.00,-8.00"/>
        <lane id="e5_1" index="1" speed="33.33" friction="0.90" length="1000.00" shape="5000.00,-4.80 6000.00,-4.80"/>
        <lane id="e5_2" index="2" speed="33.33" friction="0.90" length="1000.00" shape="5000.00,-1.60 6000.00,-1.60"/>
    </edge>

    <junction id="n0" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-9.60"/>
    <junction id="n1" type="priority" x="1000.00" y="0.00" incLanes="e0_0 e0_1 e0_2" intLanes=":n1_0_0 :n1_0_1 :n1_0_2" shape="1000.00,0.00 1000.00,-9.60 1000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n2" type="priority" x="2000.00" y="0.00" incLanes="e1_0 e1_1 e1_2" intLanes=":n2_0_0 :n2_0_1 :n2_0_2" shape="2000.00,0.00 2000.00,-9.60 2000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n3" type="priority" x="3000.00" y="0.00" incLanes="e2_0 e2_1 e2_2" intLanes=":n3_0_0 :n3_0_1 :n3_0_2" shape="3000.00,0.00 3000.00,-9.60 3000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n4" type="priority" x="4000.00" y="0.00" incLanes="e3_0 e3_1 e3_2" intLanes=":n4_0_0 :n4_0_1 :n4_0_2" shape="4000.00,0.00 4000.00,-9.60 4000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n5" type="priority" x="5000.00" y="0.00" incLanes="e4_0 e4_1 e4_2" intLanes=":n5_0_0 :n5_0_1 :n5_0_2" shape="5000.00,0.00 5000.00,-9.60 5000.00,0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="n6" type="dead_end" x="6000.00" y="0.00" incLanes="e5_0 e5_1 e5_2" intLanes="" shape="6000.00,-9.60 6000.00,0.00"/>

    <connection from="e0" to="e1" fromLane="0" toLane="0" via=":n1_0_0" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="1" toLane="1" via=":n1_0_1" dir="s" state="M"/>
    <connection from="e0" to="e1" fromLane="2" toLane="2" via=":n1_0_2" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="0" toLane="0" via=":n2_0_0" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="1" toLane="1" via=":n2_0_1" dir="s" state="M"/>
    <connection from="e1" to="e2" fromLane="2" toLane="2" via=":n2_0_2" dir="s" state="M"/>
    <connection from="e2" to="e3" fromLane="0" toLane="0" via=":n3_0_0" dir="s" state="M"/>
    <connection from="e2" to="e3" fromLane="1" toLane="1" via=":n3_0_1" dir="s" state="M"/>
    <connection from="e2" to="e3" fromLane="2" toLane="2" via=":n3_0_2" dir="s" state="M"/>
    <connection from="e3" to="e4" fromLane="0" toLane="0" via=":n4_0_0" dir="s" state="M"/>
    <connection from="e3" to="e4" fromLane="1" toLane="1" via=":n4_0_1" dir="s" state="M"/>
    <connection from="e3" to="e4" fromLane="2" toLane="2" via=":n4_0_2" dir="s" state="M"/>
    <connection from="e4" to="e5" fromLane="0" toLane="0" via=":n5_0_0" dir="s" state="M"/>
    <connection from="e4" to="e5" fromLane="1" toLane="1" via=":n5_0_1" dir="s" state="M"/>
    <connection from="e4" to="e5" fromLane="2" toLane="2" via=":n5_0_2" dir="s" state="M"/>

    <connection from=":n1_0" to="e1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n1_0" to="e1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n2_0" to="e2" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":n3_0" to="e3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n3_0" to="e3" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n3_0" to="e3" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":n4_0" to="e4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n4_0" to="e4" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n4_0" to="e4" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":n5_0" to="e5" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":n5_0" to="e5" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":n5_0" to="e5" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
