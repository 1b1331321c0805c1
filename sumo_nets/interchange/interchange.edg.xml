<?xml version="1.0" encoding="UTF-8"?>
<!-- motorway EB*/WB*: 3 lanes, 120 km/h, dry (mu = 0.9), a 4th lane for deceleration/acceleration at the ramps;
     ramps *_on/*_off: 1 lane, 60 km/h; arterial NB*/SB*: 2 lanes, 50 km/h, the bridge NB1/SB1 icy (mu = 0.15);
     ramps and the rest of the arterial carry no friction attribute (SUMO default 1.0) -->
<edges>
    <edge id="EB0" from="w_in" to="eb_d0" numLanes="3" speed="33.33" friction="0.9" shape="-2500.0,-344.0 -2384.6,-286.7 -2269.2,-234.7 -2153.8,-188.0 -2038.5,-146.6 -1923.1,-110.6 -1807.7,-79.9 -1692.3,-54.5 -1576.9,-34.4 -1461.5,-19.7 -1346.2,-10.3 -1230.8,-6.2 -1115.4,-6.0 -1000.0,-6.0"/>
    <edge id="EB1" from="eb_d0" to="eb_d1" numLanes="4" speed="33.33" friction="0.9"/>
    <edge id="EB2" from="eb_d1" to="eb_m1" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="EB3" from="eb_m1" to="eb_m2" numLanes="4" speed="33.33" friction="0.9"/>
    <edge id="EB4" from="eb_m2" to="e_out" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="WB0" from="e_in" to="wb_d0" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="WB1" from="wb_d0" to="wb_d1" numLanes="4" speed="33.33" friction="0.9"/>
    <edge id="WB2" from="wb_d1" to="wb_m1" numLanes="3" speed="33.33" friction="0.9"/>
    <edge id="WB3" from="wb_m1" to="wb_m2" numLanes="4" speed="33.33" friction="0.9"/>
    <edge id="WB4" from="wb_m2" to="w_out" numLanes="3" speed="33.33" friction="0.9" shape="-1050.0,6.0 -1161.5,6.0 -1273.1,4.9 -1384.6,-0.8 -1496.2,-11.5 -1607.7,-27.2 -1719.2,-47.9 -1830.8,-73.6 -1942.3,-104.2 -2053.8,-139.8 -2165.4,-180.4 -2276.9,-226.0 -2388.5,-276.5 -2500.0,-332.0"/>
    <edge id="EB_off" from="eb_d1" to="t_south" numLanes="1" speed="16.67" shape="-750.0,-6.0 -682.9,-11.2 -617.7,-21.5 -553.6,-35.8 -489.9,-52.8 -426.0,-71.5 -361.2,-90.5 -294.8,-108.7 -226.2,-125.0 -154.6,-138.1 -79.5,-146.8 0.0,-150.0"/>
    <edge id="EB_on" from="t_south" to="eb_m1" numLanes="1" speed="16.67" shape="0.0,-150.0 79.5,-146.8 154.6,-138.1 226.2,-125.0 294.8,-108.7 361.2,-90.5 426.0,-71.5 489.9,-52.8 553.6,-35.8 617.7,-21.5 682.9,-11.2 750.0,-6.0"/>
    <edge id="WB_off" from="wb_d1" to="t_north" numLanes="1" speed="16.67" shape="750.0,6.0 682.9,11.2 617.7,21.5 553.6,35.8 489.9,52.8 426.0,71.5 361.2,90.5 294.8,108.7 226.2,125.0 154.6,138.1 79.5,146.8 0.0,150.0"/>
    <edge id="WB_on" from="t_north" to="wb_m1" numLanes="1" speed="16.67" shape="0.0,150.0 -79.5,146.8 -154.6,138.1 -226.2,125.0 -294.8,108.7 -361.2,90.5 -426.0,71.5 -489.9,52.8 -553.6,35.8 -617.7,21.5 -682.9,11.2 -750.0,6.0"/>
    <edge id="NB0" from="a_south" to="t_south" numLanes="2" speed="13.89"/>
    <edge id="NB1" from="t_south" to="t_north" numLanes="2" speed="13.89" friction="0.15"/>
    <edge id="NB2" from="t_north" to="a_north" numLanes="2" speed="13.89"/>
    <edge id="SB0" from="a_north" to="t_north" numLanes="2" speed="13.89"/>
    <edge id="SB1" from="t_north" to="t_south" numLanes="2" speed="13.89" friction="0.15"/>
    <edge id="SB2" from="t_south" to="a_south" numLanes="2" speed="13.89"/>
</edges>
