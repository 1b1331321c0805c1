<?xml version="1.0" encoding="UTF-8"?>
<!-- lane mapping where the motorway gains or loses its auxiliary lane (index 0 = rightmost) -->
<connections>
    <connection from="EB0" to="EB1" fromLane="0" toLane="0"/>
    <connection from="EB0" to="EB1" fromLane="0" toLane="1"/>
    <connection from="EB0" to="EB1" fromLane="1" toLane="2"/>
    <connection from="EB0" to="EB1" fromLane="2" toLane="3"/>
    <connection from="EB1" to="EB_off" fromLane="0" toLane="0"/>
    <connection from="EB1" to="EB2" fromLane="1" toLane="0"/>
    <connection from="EB1" to="EB2" fromLane="2" toLane="1"/>
    <connection from="EB1" to="EB2" fromLane="3" toLane="2"/>
    <connection from="EB2" to="EB3" fromLane="0" toLane="1"/>
    <connection from="EB2" to="EB3" fromLane="1" toLane="2"/>
    <connection from="EB2" to="EB3" fromLane="2" toLane="3"/>
    <connection from="EB_on" to="EB3" fromLane="0" toLane="0"/>
    <connection from="EB3" to="EB4" fromLane="0" toLane="0"/>
    <connection from="EB3" to="EB4" fromLane="1" toLane="0"/>
    <connection from="EB3" to="EB4" fromLane="2" toLane="1"/>
    <connection from="EB3" to="EB4" fromLane="3" toLane="2"/>
    <connection from="WB0" to="WB1" fromLane="0" toLane="0"/>
    <connection from="WB0" to="WB1" fromLane="0" toLane="1"/>
    <connection from="WB0" to="WB1" fromLane="1" toLane="2"/>
    <connection from="WB0" to="WB1" fromLane="2" toLane="3"/>
    <connection from="WB1" to="WB_off" fromLane="0" toLane="0"/>
    <connection from="WB1" to="WB2" fromLane="1" toLane="0"/>
    <connection from="WB1" to="WB2" fromLane="2" toLane="1"/>
    <connection from="WB1" to="WB2" fromLane="3" toLane="2"/>
    <connection from="WB2" to="WB3" fromLane="0" toLane="1"/>
    <connection from="WB2" to="WB3" fromLane="1" toLane="2"/>
    <connection from="WB2" to="WB3" fromLane="2" toLane="3"/>
    <connection from="WB_on" to="WB3" fromLane="0" toLane="0"/>
    <connection from="WB3" to="WB4" fromLane="0" toLane="0"/>
    <connection from="WB3" to="WB4" fromLane="1" toLane="0"/>
    <connection from="WB3" to="WB4" fromLane="2" toLane="1"/>
    <connection from="WB3" to="WB4" fromLane="3" toLane="2"/>
</connections>
