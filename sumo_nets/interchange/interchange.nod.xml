<?xml version="1.0" encoding="UTF-8"?>
<!-- diamond interchange: 5 km motorway (dual carriageway) under a 2+2-lane arterial; see README.md -->
<nodes>
    <node id="w_in" x="-2500.0" y="-344.0" type="priority"/>
    <node id="w_out" x="-2500.0" y="-332.0" type="priority"/>
    <node id="e_in" x="2500.0" y="6.0" type="priority"/>
    <node id="e_out" x="2500.0" y="-6.0" type="priority"/>
    <node id="eb_d0" x="-1000.0" y="-6.0" type="priority"/>
    <node id="eb_d1" x="-750.0" y="-6.0" type="priority"/>
    <node id="eb_m1" x="750.0" y="-6.0" type="priority"/>
    <node id="eb_m2" x="1050.0" y="-6.0" type="priority"/>
    <node id="wb_d0" x="1000.0" y="6.0" type="priority"/>
    <node id="wb_d1" x="750.0" y="6.0" type="priority"/>
    <node id="wb_m1" x="-750.0" y="6.0" type="priority"/>
    <node id="wb_m2" x="-1050.0" y="6.0" type="priority"/>
    <node id="t_south" x="0.0" y="-150.0" type="traffic_light"/>
    <node id="t_north" x="0.0" y="150.0" type="traffic_light"/>
    <node id="a_south" x="0.0" y="-1200.0" type="priority"/>
    <node id="a_north" x="0.0" y="1200.0" type="priority"/>
</nodes>
