<!-- ring road of 3000 m, by coopest.sim.nets.write_ring_sources -->
<nodes>
    <node id="n0" x="477.465" y="0.000" type="priority"/>
    <node id="n1" x="0.000" y="477.465" type="priority"/>
    <node id="n2" x="-477.465" y="0.000" type="priority"/>
    <node id="n3" x="-0.000" y="-477.465" type="priority"/>
</nodes>
