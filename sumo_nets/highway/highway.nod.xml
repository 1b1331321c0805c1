<?xml version="1.0" encoding="UTF-8"?>
<!-- 6 km straight highway, a node every kilometre (see README.md) -->
<nodes>
    <node id="n0" x="0"    y="0" type="priority"/>
    <node id="n1" x="1000" y="0" type="priority"/>
    <node id="n2" x="2000" y="0" type="priority"/>
    <node id="n3" x="3000" y="0" type="priority"/>
    <node id="n4" x="4000" y="0" type="priority"/>
    <node id="n5" x="5000" y="0" type="priority"/>
    <node id="n6" x="6000" y="0" type="priority"/>
</nodes>
