<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-12T22:06:38.665100+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="interchange.nod.xml"/>
        <edge-files value="interchange.edg.xml"/>
        <connection-files value="interchange.con.xml"/>
    </input>

    <output>
        <output-file value="interchange.net.xml"/>
    </output>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="2500.00,1200.00" convBoundary="0.00,0.00,5000.00,2400.00" origBoundary="-2500.00,-1200.00,2500.00,1200.00" projParameter="!"/>

    <edge id=":eb_d0_0" function="internal">
        <lane id=":eb_d0_0_0" index="0" speed="33.33" friction="0.90" length="8.20" shape="1496.00,1186.00 1498.46,1185.50 1500.00,1184.40 1501.54,1183.30 1504.00,1182.80"/>
        <lane id=":eb_d0_0_1" index="1" speed="33.33" friction="0.90" length="8.20" shape="1496.00,1186.00 1504.00,1186.00"/>
        <lane id=":eb_d0_0_2" index="2" speed="33.33" friction="0.90" length="8.20" shape="1496.00,1189.20 1504.00,1189.20"/>
        <lane id=":eb_d0_0_3" index="3" speed="33.33" friction="0.90" length="8.20" shape="1496.00,1192.40 1504.00,1192.40"/>
    </edge>
    <edge id=":eb_d1_0" function="internal">
        <lane id=":eb_d1_0_0" index="0" speed="25.00" friction="0.95" length="3.12" shape="1843.20,1182.80 1844.13,1182.80 1844.76,1182.77 1845.39,1182.70 1846.31,1182.57"/>
    </edge>
    <edge id=":eb_d1_1" function="internal">
        <lane id=":eb_d1_1_0" index="0" speed="33.33" friction="0.90" length="3.25" shape="1843.20,1186.00 1846.45,1186.00"/>
        <lane id=":eb_d1_1_1" index="1" speed="33.33" friction="0.90" length="3.25" shape="1843.20,1189.20 1846.45,1189.20"/>
        <lane id=":eb_d1_1_2" index="2" speed="33.33" friction="0.90" length="3.25" shape="1843.20,1192.40 1846.45,1192.40"/>
    </edge>
    <edge id=":eb_m1_0" function="internal">
        <lane id=":eb_m1_0_0" index="0" speed="25.00" friction="0.95" length="3.12" shape="3153.69,1182.57 3154.61,1182.70 3155.24,1182.77 3155.87,1182.80 3156.80,1182.80"/>
    </edge>
    <edge id=":eb_m1_1" function="internal">
        <lane id=":eb_m1_1_0" index="0" speed="33.33" friction="0.90" length="3.25" shape="3153.55,1186.00 3156.80,1186.00"/>
        <lane id=":eb_m1_1_1" index="1" speed="33.33" friction="0.90" length="3.25" shape="3153.55,1189.20 3156.80,1189.20"/>
        <lane id=":eb_m1_1_2" index="2" speed="33.33" friction="0.90" length="3.25" shape="3153.55,1192.40 3156.80,1192.40"/>
    </edge>
    <edge id=":eb_m2_0" function="internal">
        <lane id=":eb_m2_0_0" index="0" speed="33.33" friction="0.90" length="8.20" shape="3546.00,1182.80 3548.46,1183.30 3550.00,1184.40 3551.54,1185.50 3554.00,1186.00"/>
        <lane id=":eb_m2_0_1" index="1" speed="33.33" friction="0.90" length="8.20" shape="3546.00,1186.00 3554.00,1186.00"/>
        <lane id=":eb_m2_0_2" index="2" speed="33.33" friction="0.90" length="8.20" shape="3546.00,1189.20 3554.00,1189.20"/>
        <lane id=":eb_m2_0_3" index="3" speed="33.33" friction="0.90" length="8.20" shape="3546.00,1192.40 3554.00,1192.40"/>
    </edge>
    <edge id=":t_north_0" function="internal">
        <lane id=":t_north_0_0" index="0" speed="6.55" length="8.88" shape="2495.20,1356.79 2494.86,1354.42 2493.82,1352.70 2492.10,1351.62 2489.70,1351.19"/>
    </edge>
    <edge id=":t_north_1" function="internal">
        <lane id=":t_north_1_0" index="0" speed="13.89" friction="0.57" length="10.89" shape="2495.20,1356.79 2495.20,1345.90"/>
        <lane id=":t_north_1_1" index="1" speed="13.89" friction="0.57" length="10.89" shape="2498.40,1356.79 2498.40,1345.90"/>
    </edge>
    <edge id=":t_north_3" function="internal">
        <lane id=":t_north_3_0" index="0" speed="6.55" length="8.88" shape="2510.30,1351.19 2507.90,1351.62 2506.18,1352.70 2505.14,1354.42 2504.80,1356.79"/>
    </edge>
    <edge id=":t_north_4" function="internal">
        <lane id=":t_north_4_0" index="0" speed="16.67" length="20.61" shape="2510.30,1351.19 2489.70,1351.19"/>
    </edge>
    <edge id=":t_north_5" function="internal">
        <lane id=":t_north_5_0" index="0" speed="7.96" friction="0.57" length="14.46" shape="2510.30,1351.19 2505.10,1351.04 2501.38,1350.10 2499.14,1348.39 2498.40,1345.90"/>
    </edge>
    <edge id=":t_north_6" function="internal">
        <lane id=":t_north_6_0" index="0" speed="13.89" friction="0.57" length="10.89" shape="2504.80,1345.90 2504.80,1356.79"/>
        <lane id=":t_north_6_1" index="1" speed="13.89" friction="0.57" length="10.89" shape="2501.60,1345.90 2501.60,1356.79"/>
    </edge>
    <edge id=":t_north_8" function="internal">
        <lane id=":t_north_8_0" index="0" speed="7.96" friction="0.57" length="2.41" shape="2501.60,1345.90 2500.91,1348.21"/>
    </edge>
    <edge id=":t_north_9" function="internal">
        <lane id=":t_north_9_0" index="0" speed="7.96" friction="0.57" length="12.05" shape="2500.91,1348.21 2500.86,1348.39 2498.62,1350.10 2494.90,1351.04 2489.70,1351.19"/>
    </edge>
    <edge id=":t_south_0" function="internal">
        <lane id=":t_south_0_0" index="0" speed="13.89" friction="0.57" length="10.89" shape="2495.20,1054.10 2495.20,1043.21"/>
        <lane id=":t_south_0_1" index="1" speed="13.89" friction="0.57" length="10.89" shape="2498.40,1054.10 2498.40,1043.21"/>
    </edge>
    <edge id=":t_south_2" function="internal">
        <lane id=":t_south_2_0" index="0" speed="7.96" friction="0.57" length="2.41" shape="2498.40,1054.10 2499.09,1051.79"/>
    </edge>
    <edge id=":t_south_9" function="internal">
        <lane id=":t_south_9_0" index="0" speed="7.96" friction="0.57" length="12.05" shape="2499.09,1051.79 2499.14,1051.61 2501.38,1049.90 2505.10,1048.96 2510.30,1048.81"/>
    </edge>
    <edge id=":t_south_3" function="internal">
        <lane id=":t_south_3_0" index="0" speed="6.55" length="8.88" shape="2504.80,1043.21 2505.14,1045.58 2506.18,1047.30 2507.90,1048.38 2510.30,1048.81"/>
    </edge>
    <edge id=":t_south_4" function="internal">
        <lane id=":t_south_4_0" index="0" speed="13.89" friction="0.57" length="10.89" shape="2504.80,1043.21 2504.80,1054.10"/>
        <lane id=":t_south_4_1" index="1" speed="13.89" friction="0.57" length="10.89" shape="2501.60,1043.21 2501.60,1054.10"/>
    </edge>
    <edge id=":t_south_6" function="internal">
        <lane id=":t_south_6_0" index="0" speed="6.55" length="8.88" shape="2489.70,1048.81 2492.10,1048.38 2493.82,1047.30 2494.86,1045.58 2495.20,1043.21"/>
    </edge>
    <edge id=":t_south_7" function="internal">
        <lane id=":t_south_7_0" index="0" speed="16.67" length="20.61" shape="2489.70,1048.81 2510.30,1048.81"/>
    </edge>
    <edge id=":t_south_8" function="internal">
        <lane id=":t_south_8_0" index="0" speed="7.96" friction="0.57" length="14.46" shape="2489.70,1048.81 2494.90,1048.96 2498.62,1049.90 2500.86,1051.61 2501.60,1054.10"/>
    </edge>
    <edge id=":wb_d0_0" function="internal">
        <lane id=":wb_d0_0_0" index="0" speed="33.33" friction="0.90" length="8.20" shape="3504.00,1214.00 3501.54,1214.50 3500.00,1215.60 3498.46,1216.70 3496.00,1217.20"/>
        <lane id=":wb_d0_0_1" index="1" speed="33.33" friction="0.90" length="8.20" shape="3504.00,1214.00 3496.00,1214.00"/>
        <lane id=":wb_d0_0_2" index="2" speed="33.33" friction="0.90" length="8.20" shape="3504.00,1210.80 3496.00,1210.80"/>
        <lane id=":wb_d0_0_3" index="3" speed="33.33" friction="0.90" length="8.20" shape="3504.00,1207.60 3496.00,1207.60"/>
    </edge>
    <edge id=":wb_d1_0" function="internal">
        <lane id=":wb_d1_0_0" index="0" speed="25.00" friction="0.95" length="3.12" shape="3156.80,1217.20 3155.87,1217.20 3155.24,1217.23 3154.61,1217.30 3153.69,1217.43"/>
    </edge>
    <edge id=":wb_d1_1" function="internal">
        <lane id=":wb_d1_1_0" index="0" speed="33.33" friction="0.90" length="3.25" shape="3156.80,1214.00 3153.55,1214.00"/>
        <lane id=":wb_d1_1_1" index="1" speed="33.33" friction="0.90" length="3.25" shape="3156.80,1210.80 3153.55,1210.80"/>
        <lane id=":wb_d1_1_2" index="2" speed="33.33" friction="0.90" length="3.25" shape="3156.80,1207.60 3153.55,1207.60"/>
    </edge>
    <edge id=":wb_m1_0" function="internal">
        <lane id=":wb_m1_0_0" index="0" speed="25.00" friction="0.95" length="3.12" shape="1846.31,1217.43 1845.39,1217.30 1844.76,1217.23 1844.13,1217.20 1843.20,1217.20"/>
    </edge>
    <edge id=":wb_m1_1" function="internal">
        <lane id=":wb_m1_1_0" index="0" speed="33.33" friction="0.90" length="3.25" shape="1846.45,1214.00 1843.20,1214.00"/>
        <lane id=":wb_m1_1_1" index="1" speed="33.33" friction="0.90" length="3.25" shape="1846.45,1210.80 1843.20,1210.80"/>
        <lane id=":wb_m1_1_2" index="2" speed="33.33" friction="0.90" length="3.25" shape="1846.45,1207.60 1843.20,1207.60"/>
    </edge>
    <edge id=":wb_m2_0" function="internal">
        <lane id=":wb_m2_0_0" index="0" speed="33.33" friction="0.90" length="8.20" shape="1454.00,1217.20 1451.54,1216.70 1450.00,1215.60 1448.46,1214.50 1446.00,1214.00"/>
        <lane id=":wb_m2_0_1" index="1" speed="33.33" friction="0.90" length="8.20" shape="1454.00,1214.00 1446.00,1214.00"/>
        <lane id=":wb_m2_0_2" index="2" speed="33.33" friction="0.90" length="8.20" shape="1454.00,1210.80 1446.00,1210.80"/>
        <lane id=":wb_m2_0_3" index="3" speed="33.33" friction="0.90" length="8.20" shape="1454.00,1207.60 1446.00,1207.60"/>
    </edge>

    <edge id="EB0" from="w_in" to="eb_d0" priority="-1" shape="0.00,856.00 115.40,913.30 230.80,965.30 346.20,1012.00 461.50,1053.40 576.90,1089.40 692.30,1120.10 807.70,1145.50 923.10,1165.60 1038.50,1180.30 1153.80,1189.70 1269.20,1193.80 1384.60,1194.00 1500.00,1194.00">
        <lane id="EB0_0" index="0" speed="33.33" friction="0.90" length="1550.09" shape="3.56,848.83 118.82,906.07 233.94,957.94 349.05,1004.52 464.04,1045.81 579.12,1081.71 694.19,1112.32 809.25,1137.65 924.29,1157.69 1039.33,1172.34 1154.27,1181.71 1269.35,1185.80 1384.61,1186.00 1496.00,1186.00"/>
        <lane id="EB0_1" index="1" speed="33.33" friction="0.90" length="1550.09" shape="2.13,851.70 117.45,908.96 232.69,960.89 347.91,1007.51 463.03,1048.85 578.23,1084.79 693.43,1115.43 808.63,1140.79 923.82,1160.85 1039.00,1175.52 1154.08,1184.91 1269.29,1189.00 1384.60,1189.20 1496.00,1189.20"/>
        <lane id="EB0_2" index="2" speed="33.33" friction="0.90" length="1550.09" shape="0.71,854.57 116.08,911.85 231.43,963.83 346.77,1010.50 462.01,1051.88 577.34,1087.86 692.68,1118.54 808.01,1143.93 923.34,1164.02 1038.67,1178.71 1153.89,1188.10 1269.23,1192.20 1384.60,1192.40 1496.00,1192.40"/>
    </edge>
    <edge id="EB1" from="eb_d0" to="eb_d1" priority="-1">
        <lane id="EB1_0" index="0" speed="33.33" friction="0.90" length="339.20" shape="1504.00,1182.80 1843.20,1182.80"/>
        <lane id="EB1_1" index="1" speed="33.33" friction="0.90" length="339.20" shape="1504.00,1186.00 1843.20,1186.00"/>
        <lane id="EB1_2" index="2" speed="33.33" friction="0.90" length="339.20" shape="1504.00,1189.20 1843.20,1189.20"/>
        <lane id="EB1_3" index="3" speed="33.33" friction="0.90" length="339.20" shape="1504.00,1192.40 1843.20,1192.40"/>
    </edge>
    <edge id="EB2" from="eb_d1" to="eb_m1" priority="-1">
        <lane id="EB2_0" index="0" speed="33.33" friction="0.90" length="1307.10" shape="1846.45,1186.00 3153.55,1186.00"/>
        <lane id="EB2_1" index="1" speed="33.33" friction="0.90" length="1307.10" shape="1846.45,1189.20 3153.55,1189.20"/>
        <lane id="EB2_2" index="2" speed="33.33" friction="0.90" length="1307.10" shape="1846.45,1192.40 3153.55,1192.40"/>
    </edge>
    <edge id="EB3" from="eb_m1" to="eb_m2" priority="-1">
        <lane id="EB3_0" index="0" speed="33.33" friction="0.90" length="389.20" acceleration="1" shape="3156.80,1182.80 3546.00,1182.80"/>
        <lane id="EB3_1" index="1" speed="33.33" friction="0.90" length="389.20" shape="3156.80,1186.00 3546.00,1186.00"/>
        <lane id="EB3_2" index="2" speed="33.33" friction="0.90" length="389.20" shape="3156.80,1189.20 3546.00,1189.20"/>
        <lane id="EB3_3" index="3" speed="33.33" friction="0.90" length="389.20" shape="3156.80,1192.40 3546.00,1192.40"/>
    </edge>
    <edge id="EB4" from="eb_m2" to="e_out" priority="-1">
        <lane id="EB4_0" index="0" speed="33.33" friction="0.90" length="1446.00" shape="3554.00,1186.00 5000.00,1186.00"/>
        <lane id="EB4_1" index="1" speed="33.33" friction="0.90" length="1446.00" shape="3554.00,1189.20 5000.00,1189.20"/>
        <lane id="EB4_2" index="2" speed="33.33" friction="0.90" length="1446.00" shape="3554.00,1192.40 5000.00,1192.40"/>
    </edge>
    <edge id="EB_off" from="eb_d1" to="t_south" priority="-1" shape="1750.00,1194.00 1817.10,1188.80 1882.30,1178.50 1946.40,1164.20 2010.10,1147.20 2074.00,1128.50 2138.80,1109.50 2205.20,1091.30 2273.80,1075.00 2345.40,1061.90 2420.50,1053.20 2500.00,1050.00">
        <lane id="EB_off_0" index="0" speed="16.67" length="659.15" shape="1846.31,1182.57 1882.00,1176.93 1946.02,1162.65 2009.67,1145.66 2073.55,1126.96 2138.36,1107.96 2204.80,1089.75 2273.47,1073.43 2345.16,1060.32 2420.38,1051.60 2489.70,1048.81"/>
    </edge>
    <edge id="EB_on" from="t_south" to="eb_m1" priority="-1" shape="2500.00,1050.00 2579.50,1053.20 2654.60,1061.90 2726.20,1075.00 2794.80,1091.30 2861.20,1109.50 2926.00,1128.50 2989.90,1147.20 3053.60,1164.20 3117.70,1178.50 3182.90,1188.80 3250.00,1194.00">
        <lane id="EB_on_0" index="0" speed="16.67" length="659.15" shape="2510.30,1048.81 2579.62,1051.60 2654.84,1060.32 2726.53,1073.43 2795.20,1089.75 2861.64,1107.96 2926.45,1126.96 2990.33,1145.66 3053.98,1162.65 3118.00,1176.93 3153.69,1182.57"/>
    </edge>
    <edge id="NB0" from="a_south" to="t_south" priority="-1">
        <lane id="NB0_0" index="0" speed="13.89" length="1043.21" shape="2504.80,0.00 2504.80,1043.21"/>
        <lane id="NB0_1" index="1" speed="13.89" length="1043.21" shape="2501.60,0.00 2501.60,1043.21"/>
    </edge>
    <edge id="NB1" from="t_south" to="t_north" priority="-1">
        <lane id="NB1_0" index="0" speed="13.89" friction="0.15" length="291.80" shape="2504.80,1054.10 2504.80,1345.90"/>
        <lane id="NB1_1" index="1" speed="13.89" friction="0.15" length="291.80" shape="2501.60,1054.10 2501.60,1345.90"/>
    </edge>
    <edge id="NB2" from="t_north" to="a_north" priority="-1">
        <lane id="NB2_0" index="0" speed="13.89" length="1043.21" shape="2504.80,1356.79 2504.80,2400.00"/>
        <lane id="NB2_1" index="1" speed="13.89" length="1043.21" shape="2501.60,1356.79 2501.60,2400.00"/>
    </edge>
    <edge id="SB0" from="a_north" to="t_north" priority="-1">
        <lane id="SB0_0" index="0" speed="13.89" length="1043.21" shape="2495.20,2400.00 2495.20,1356.79"/>
        <lane id="SB0_1" index="1" speed="13.89" length="1043.21" shape="2498.40,2400.00 2498.40,1356.79"/>
    </edge>
    <edge id="SB1" from="t_north" to="t_south" priority="-1">
        <lane id="SB1_0" index="0" speed="13.89" friction="0.15" length="291.80" shape="2495.20,1345.90 2495.20,1054.10"/>
        <lane id="SB1_1" index="1" speed="13.89" friction="0.15" length="291.80" shape="2498.40,1345.90 2498.40,1054.10"/>
    </edge>
    <edge id="SB2" from="t_south" to="a_south" priority="-1">
        <lane id="SB2_0" index="0" speed="13.89" length="1043.21" shape="2495.20,1043.21 2495.20,0.00"/>
        <lane id="SB2_1" index="1" speed="13.89" length="1043.21" shape="2498.40,1043.21 2498.40,0.00"/>
    </edge>
    <edge id="WB0" from="e_in" to="wb_d0" priority="-1">
        <lane id="WB0_0" index="0" speed="33.33" friction="0.90" length="1496.00" shape="5000.00,1214.00 3504.00,1214.00"/>
        <lane id="WB0_1" index="1" speed="33.33" friction="0.90" length="1496.00" shape="5000.00,1210.80 3504.00,1210.80"/>
        <lane id="WB0_2" index="2" speed="33.33" friction="0.90" length="1496.00" shape="5000.00,1207.60 3504.00,1207.60"/>
    </edge>
    <edge id="WB1" from="wb_d0" to="wb_d1" priority="-1">
        <lane id="WB1_0" index="0" speed="33.33" friction="0.90" length="339.20" shape="3496.00,1217.20 3156.80,1217.20"/>
        <lane id="WB1_1" index="1" speed="33.33" friction="0.90" length="339.20" shape="3496.00,1214.00 3156.80,1214.00"/>
        <lane id="WB1_2" index="2" speed="33.33" friction="0.90" length="339.20" shape="3496.00,1210.80 3156.80,1210.80"/>
        <lane id="WB1_3" index="3" speed="33.33" friction="0.90" length="339.20" shape="3496.00,1207.60 3156.80,1207.60"/>
    </edge>
    <edge id="WB2" from="wb_d1" to="wb_m1" priority="-1">
        <lane id="WB2_0" index="0" speed="33.33" friction="0.90" length="1307.10" shape="3153.55,1214.00 1846.45,1214.00"/>
        <lane id="WB2_1" index="1" speed="33.33" friction="0.90" length="1307.10" shape="3153.55,1210.80 1846.45,1210.80"/>
        <lane id="WB2_2" index="2" speed="33.33" friction="0.90" length="1307.10" shape="3153.55,1207.60 1846.45,1207.60"/>
    </edge>
    <edge id="WB3" from="wb_m1" to="wb_m2" priority="-1">
        <lane id="WB3_0" index="0" speed="33.33" friction="0.90" length="389.20" acceleration="1" shape="1843.20,1217.20 1454.00,1217.20"/>
        <lane id="WB3_1" index="1" speed="33.33" friction="0.90" length="389.20" shape="1843.20,1214.00 1454.00,1214.00"/>
        <lane id="WB3_2" index="2" speed="33.33" friction="0.90" length="389.20" shape="1843.20,1210.80 1454.00,1210.80"/>
        <lane id="WB3_3" index="3" speed="33.33" friction="0.90" length="389.20" shape="1843.20,1207.60 1454.00,1207.60"/>
    </edge>
    <edge id="WB4" from="wb_m2" to="w_out" priority="-1" shape="1450.00,1206.00 1338.50,1206.00 1226.90,1204.90 1115.40,1199.20 1003.80,1188.50 892.30,1172.80 780.80,1152.10 669.20,1126.40 557.70,1095.80 446.20,1060.20 334.60,1019.60 223.10,974.00 111.50,923.50 0.00,868.00">
        <lane id="WB4_0" index="0" speed="33.33" friction="0.90" length="1504.54" shape="1446.00,1214.00 1338.46,1214.00 1226.66,1212.90 1114.81,1207.18 1002.86,1196.45 891.01,1180.70 779.17,1159.93 667.24,1134.16 555.42,1103.47 443.61,1067.77 331.72,1027.06 219.94,981.35 108.07,930.73 -3.56,875.16"/>
        <lane id="WB4_1" index="1" speed="33.33" friction="0.90" length="1504.54" shape="1446.00,1210.80 1338.48,1210.80 1226.75,1209.70 1115.05,1203.99 1003.24,1193.27 891.53,1177.54 779.82,1156.80 668.03,1131.06 556.33,1100.40 444.65,1064.74 332.87,1024.08 221.20,978.41 109.44,927.84 -2.14,872.30"/>
        <lane id="WB4_2" index="2" speed="33.33" friction="0.90" length="1504.54" shape="1446.00,1207.60 1338.49,1207.60 1226.85,1206.50 1115.28,1200.80 1003.61,1190.09 892.04,1174.38 780.47,1153.67 668.81,1127.95 557.24,1097.33 445.68,1061.71 334.02,1021.09 222.47,975.47 110.81,924.95 -0.71,869.43"/>
    </edge>
    <edge id="WB_off" from="wb_d1" to="t_north" priority="-1" shape="3250.00,1206.00 3182.90,1211.20 3117.70,1221.50 3053.60,1235.80 2989.90,1252.80 2926.00,1271.50 2861.20,1290.50 2794.80,1308.70 2726.20,1325.00 2654.60,1338.10 2579.50,1346.80 2500.00,1350.00">
        <lane id="WB_off_0" index="0" speed="16.67" length="659.15" shape="3153.69,1217.43 3118.00,1223.07 3053.98,1237.35 2990.33,1254.34 2926.45,1273.04 2861.64,1292.04 2795.20,1310.25 2726.53,1326.57 2654.84,1339.68 2579.62,1348.40 2510.30,1351.19"/>
    </edge>
    <edge id="WB_on" from="t_north" to="wb_m1" priority="-1" shape="2500.00,1350.00 2420.50,1346.80 2345.40,1338.10 2273.80,1325.00 2205.20,1308.70 2138.80,1290.50 2074.00,1271.50 2010.10,1252.80 1946.40,1235.80 1882.30,1221.50 1817.10,1211.20 1750.00,1206.00">
        <lane id="WB_on_0" index="0" speed="16.67" length="659.15" shape="2489.70,1351.19 2420.38,1348.40 2345.16,1339.68 2273.47,1326.57 2204.80,1310.25 2138.36,1292.04 2073.55,1273.04 2009.67,1254.34 1946.02,1237.35 1882.00,1223.07 1846.31,1217.43"/>
    </edge>

    <tlLogic id="t_north" type="static" programID="0" offset="0">
        <phase duration="41" state="GGGrrrGGg"/>
        <phase duration="4"  state="yyyrrryyy"/>
        <phase duration="41" state="rrrGGGrrr"/>
        <phase duration="4"  state="rrryyyrrr"/>
    </tlLogic>
    <tlLogic id="t_south" type="static" programID="0" offset="0">
        <phase duration="41" state="GGgGGGrrr"/>
        <phase duration="4"  state="yyyyyyrrr"/>
        <phase duration="41" state="rrrrrrGGG"/>
        <phase duration="4"  state="rrrrrryyy"/>
    </tlLogic>

    <junction id="a_north" type="dead_end" x="2500.00" y="2400.00" incLanes="NB2_0 NB2_1" intLanes="" shape="2500.00,2400.00 2506.40,2400.00 2500.00,2400.00"/>
    <junction id="a_south" type="dead_end" x="2500.00" y="0.00" incLanes="SB2_0 SB2_1" intLanes="" shape="2500.00,0.00 2493.60,0.00 2500.00,0.00"/>
    <junction id="e_in" type="dead_end" x="5000.00" y="1206.00" incLanes="" intLanes="" shape="5000.00,1206.00 5000.00,1215.60"/>
    <junction id="e_out" type="dead_end" x="5000.00" y="1194.00" incLanes="EB4_0 EB4_1 EB4_2" intLanes="" shape="5000.00,1184.40 5000.00,1194.00"/>
    <junction id="eb_d0" type="priority" x="1500.00" y="1194.00" incLanes="EB0_0 EB0_1 EB0_2" intLanes=":eb_d0_0_0 :eb_d0_0_1 :eb_d0_0_2 :eb_d0_0_3" shape="1504.00,1194.00 1504.00,1181.20 1500.97,1182.03 1499.03,1183.57 1497.79,1184.16 1496.00,1184.40 1496.00,1194.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="eb_d1" type="priority" x="1750.00" y="1194.00" incLanes="EB1_0 EB1_1 EB1_2 EB1_3" intLanes=":eb_d1_0_0 :eb_d1_1_0 :eb_d1_1_1 :eb_d1_1_2" shape="1846.45,1194.00 1846.45,1184.40 1846.19,1180.97 1845.09,1181.13 1844.70,1181.17 1844.31,1181.19 1843.84,1181.20 1843.20,1181.20 1843.20,1194.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="eb_m1" type="priority" x="3250.00" y="1194.00" incLanes="EB_on_0 EB2_0 EB2_1 EB2_2" intLanes=":eb_m1_0_0 :eb_m1_1_0 :eb_m1_1_1 :eb_m1_1_2" shape="3156.80,1194.00 3156.80,1181.20 3155.69,1181.19 3155.30,1181.17 3154.91,1181.13 3154.44,1181.06 3153.81,1180.97 3153.55,1184.40 3153.55,1194.00">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="eb_m2" type="priority" x="3550.00" y="1194.00" incLanes="EB3_0 EB3_1 EB3_2 EB3_3" intLanes=":eb_m2_0_0 :eb_m2_0_1 :eb_m2_0_2 :eb_m2_0_3" shape="3554.00,1194.00 3554.00,1184.40 3550.97,1183.57 3549.03,1182.03 3547.79,1181.44 3546.00,1181.20 3546.00,1194.00">
        <request index="0" response="0010" foes="0010" cont="0"/>
        <request index="1" response="0000" foes="0001" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="t_north" type="traffic_light" x="2500.00" y="1350.00" incLanes="SB0_0 SB0_1 WB_off_0 NB1_0 NB1_1" intLanes=":t_north_0_0 :t_north_1_0 :t_north_1_1 :t_north_3_0 :t_north_4_0 :t_north_5_0 :t_north_6_0 :t_north_6_1 :t_north_9_0" shape="2493.60,1356.79 2506.40,1356.79 2506.84,1354.63 2507.39,1353.87 2508.16,1353.30 2509.16,1352.94 2510.37,1352.79 2510.24,1349.59 2508.11,1349.25 2507.36,1348.74 2506.83,1348.02 2506.51,1347.07 2506.40,1345.90 2493.60,1345.90 2493.17,1348.02 2492.64,1348.74 2491.89,1349.25 2490.93,1349.53 2489.76,1349.59 2489.63,1352.79 2491.84,1353.30 2492.61,1353.87 2493.16,1354.63 2493.49,1355.61">
        <request index="0" response="000010000" foes="100010000" cont="0"/>
        <request index="1" response="000110000" foes="100110000" cont="0"/>
        <request index="2" response="000110000" foes="100110000" cont="0"/>
        <request index="3" response="000000000" foes="011000000" cont="0"/>
        <request index="4" response="100000000" foes="111000111" cont="0"/>
        <request index="5" response="100000000" foes="111000110" cont="0"/>
        <request index="6" response="000111000" foes="000111000" cont="0"/>
        <request index="7" response="000111000" foes="000111000" cont="0"/>
        <request index="8" response="000110111" foes="000110111" cont="1"/>
    </junction>
    <junction id="t_south" type="traffic_light" x="2500.00" y="1050.00" incLanes="SB1_0 SB1_1 NB0_0 NB0_1 EB_off_0" intLanes=":t_south_0_0 :t_south_0_1 :t_south_9_0 :t_south_3_0 :t_south_4_0 :t_south_4_1 :t_south_6_0 :t_south_7_0 :t_south_8_0" shape="2493.60,1054.10 2506.40,1054.10 2506.83,1051.98 2507.36,1051.26 2508.11,1050.75 2509.07,1050.47 2510.24,1050.41 2510.37,1047.21 2508.16,1046.70 2507.39,1046.13 2506.84,1045.37 2506.51,1044.39 2506.40,1043.21 2493.60,1043.21 2493.16,1045.37 2492.61,1046.13 2491.84,1046.70 2490.84,1047.06 2489.63,1047.21 2489.76,1050.41 2491.89,1050.75 2492.64,1051.26 2493.17,1051.98 2493.49,1052.93">
        <request index="0" response="111000000" foes="111000000" cont="0"/>
        <request index="1" response="111000000" foes="111000000" cont="0"/>
        <request index="2" response="110111000" foes="110111000" cont="1"/>
        <request index="3" response="010000000" foes="010000100" cont="0"/>
        <request index="4" response="110000000" foes="110000100" cont="0"/>
        <request index="5" response="110000000" foes="110000100" cont="0"/>
        <request index="6" response="000000000" foes="000000011" cont="0"/>
        <request index="7" response="000000100" foes="000111111" cont="0"/>
        <request index="8" response="000000100" foes="000110111" cont="0"/>
    </junction>
    <junction id="w_in" type="dead_end" x="0.00" y="856.00" incLanes="" intLanes="" shape="0.00,856.00 4.27,847.40"/>
    <junction id="w_out" type="dead_end" x="0.00" y="868.00" incLanes="WB4_0 WB4_1 WB4_2" intLanes="" shape="-4.28,876.59 0.00,868.00"/>
    <junction id="wb_d0" type="priority" x="3500.00" y="1206.00" incLanes="WB0_0 WB0_1 WB0_2" intLanes=":wb_d0_0_0 :wb_d0_0_1 :wb_d0_0_2 :wb_d0_0_3" shape="3504.00,1215.60 3504.00,1206.00 3496.00,1206.00 3496.00,1218.80 3499.03,1217.97 3500.97,1216.43 3502.21,1215.84">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="wb_d1" type="priority" x="3250.00" y="1206.00" incLanes="WB1_0 WB1_1 WB1_2 WB1_3" intLanes=":wb_d1_0_0 :wb_d1_1_0 :wb_d1_1_1 :wb_d1_1_2" shape="3156.80,1218.80 3156.80,1206.00 3153.55,1206.00 3153.55,1215.60 3153.81,1219.03 3154.91,1218.87 3155.30,1218.83 3155.69,1218.81 3156.16,1218.80">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="wb_m1" type="priority" x="1750.00" y="1206.00" incLanes="WB_on_0 WB2_0 WB2_1 WB2_2" intLanes=":wb_m1_0_0 :wb_m1_1_0 :wb_m1_1_1 :wb_m1_1_2" shape="1846.19,1219.03 1846.45,1215.60 1846.45,1206.00 1843.20,1206.00 1843.20,1218.80 1844.31,1218.81 1844.70,1218.83 1845.09,1218.87 1845.56,1218.94">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="wb_m2" type="priority" x="1450.00" y="1206.00" incLanes="WB3_0 WB3_1 WB3_2 WB3_3" intLanes=":wb_m2_0_0 :wb_m2_0_1 :wb_m2_0_2 :wb_m2_0_3" shape="1454.00,1218.80 1454.00,1206.00 1446.00,1206.00 1446.00,1215.60 1449.03,1216.43 1450.97,1217.97 1452.21,1218.56">
        <request index="0" response="0010" foes="0010" cont="0"/>
        <request index="1" response="0000" foes="0001" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>

    <junction id=":t_north_9_0" type="internal" x="2500.91" y="1348.21" incLanes=":t_north_8_0 SB0_0 SB0_1" intLanes=":t_north_0_0 :t_north_1_0 :t_north_1_1 :t_north_4_0 :t_north_5_0"/>
    <junction id=":t_south_9_0" type="internal" x="2499.09" y="1051.79" incLanes=":t_south_2_0 NB0_0 NB0_1" intLanes=":t_south_3_0 :t_south_4_0 :t_south_4_1 :t_south_7_0 :t_south_8_0"/>

    <connection from="EB0" to="EB1" fromLane="0" toLane="0" via=":eb_d0_0_0" dir="s" state="M"/>
    <connection from="EB0" to="EB1" fromLane="0" toLane="1" via=":eb_d0_0_1" dir="s" state="M"/>
    <connection from="EB0" to="EB1" fromLane="1" toLane="2" via=":eb_d0_0_2" dir="s" state="M"/>
    <connection from="EB0" to="EB1" fromLane="2" toLane="3" via=":eb_d0_0_3" dir="s" state="M"/>
    <connection from="EB1" to="EB_off" fromLane="0" toLane="0" via=":eb_d1_0_0" dir="s" state="M"/>
    <connection from="EB1" to="EB2" fromLane="1" toLane="0" via=":eb_d1_1_0" dir="s" state="M"/>
    <connection from="EB1" to="EB2" fromLane="2" toLane="1" via=":eb_d1_1_1" dir="s" state="M"/>
    <connection from="EB1" to="EB2" fromLane="3" toLane="2" via=":eb_d1_1_2" dir="s" state="M"/>
    <connection from="EB2" to="EB3" fromLane="0" toLane="1" via=":eb_m1_1_0" dir="s" state="M"/>
    <connection from="EB2" to="EB3" fromLane="1" toLane="2" via=":eb_m1_1_1" dir="s" state="M"/>
    <connection from="EB2" to="EB3" fromLane="2" toLane="3" via=":eb_m1_1_2" dir="s" state="M"/>
    <connection from="EB3" to="EB4" fromLane="0" toLane="0" via=":eb_m2_0_0" dir="s" state="m"/>
    <connection from="EB3" to="EB4" fromLane="1" toLane="0" keepClear="0" via=":eb_m2_0_1" dir="s" state="M"/>
    <connection from="EB3" to="EB4" fromLane="2" toLane="1" keepClear="0" via=":eb_m2_0_2" dir="s" state="M"/>
    <connection from="EB3" to="EB4" fromLane="3" toLane="2" keepClear="0" via=":eb_m2_0_3" dir="s" state="M"/>
    <connection from="EB_off" to="SB2" fromLane="0" toLane="0" via=":t_south_6_0" tl="t_south" linkIndex="6" dir="r" state="O"/>
    <connection from="EB_off" to="EB_on" fromLane="0" toLane="0" via=":t_south_7_0" tl="t_south" linkIndex="7" dir="s" state="O"/>
    <connection from="EB_off" to="NB1" fromLane="0" toLane="1" via=":t_south_8_0" tl="t_south" linkIndex="8" dir="l" state="O"/>
    <connection from="EB_on" to="EB3" fromLane="0" toLane="0" via=":eb_m1_0_0" dir="s" state="M"/>
    <connection from="NB0" to="EB_on" fromLane="0" toLane="0" via=":t_south_3_0" tl="t_south" linkIndex="3" dir="r" state="o"/>
    <connection from="NB0" to="NB1" fromLane="0" toLane="0" via=":t_south_4_0" tl="t_south" linkIndex="4" dir="s" state="o"/>
    <connection from="NB0" to="NB1" fromLane="1" toLane="1" via=":t_south_4_1" tl="t_south" linkIndex="5" dir="s" state="o"/>
    <connection from="NB1" to="NB2" fromLane="0" toLane="0" via=":t_north_6_0" tl="t_north" linkIndex="6" dir="s" state="o"/>
    <connection from="NB1" to="NB2" fromLane="1" toLane="1" via=":t_north_6_1" tl="t_north" linkIndex="7" dir="s" state="o"/>
    <connection from="NB1" to="WB_on" fromLane="1" toLane="0" via=":t_north_8_0" tl="t_north" linkIndex="8" dir="l" state="o"/>
    <connection from="SB0" to="WB_on" fromLane="0" toLane="0" via=":t_north_0_0" tl="t_north" linkIndex="0" dir="r" state="o"/>
    <connection from="SB0" to="SB1" fromLane="0" toLane="0" via=":t_north_1_0" tl="t_north" linkIndex="1" dir="s" state="o"/>
    <connection from="SB0" to="SB1" fromLane="1" toLane="1" via=":t_north_1_1" tl="t_north" linkIndex="2" dir="s" state="o"/>
    <connection from="SB1" to="SB2" fromLane="0" toLane="0" via=":t_south_0_0" tl="t_south" linkIndex="0" dir="s" state="o"/>
    <connection from="SB1" to="SB2" fromLane="1" toLane="1" via=":t_south_0_1" tl="t_south" linkIndex="1" dir="s" state="o"/>
    <connection from="SB1" to="EB_on" fromLane="1" toLane="0" via=":t_south_2_0" tl="t_south" linkIndex="2" dir="l" state="o"/>
    <connection from="WB0" to="WB1" fromLane="0" toLane="0" via=":wb_d0_0_0" dir="s" state="M"/>
    <connection from="WB0" to="WB1" fromLane="0" toLane="1" via=":wb_d0_0_1" dir="s" state="M"/>
    <connection from="WB0" to="WB1" fromLane="1" toLane="2" via=":wb_d0_0_2" dir="s" state="M"/>
    <connection from="WB0" to="WB1" fromLane="2" toLane="3" via=":wb_d0_0_3" dir="s" state="M"/>
    <connection from="WB1" to="WB_off" fromLane="0" toLane="0" via=":wb_d1_0_0" dir="s" state="M"/>
    <connection from="WB1" to="WB2" fromLane="1" toLane="0" via=":wb_d1_1_0" dir="s" state="M"/>
    <connection from="WB1" to="WB2" fromLane="2" toLane="1" via=":wb_d1_1_1" dir="s" state="M"/>
    <connection from="WB1" to="WB2" fromLane="3" toLane="2" via=":wb_d1_1_2" dir="s" state="M"/>
    <connection from="WB2" to="WB3" fromLane="0" toLane="1" via=":wb_m1_1_0" dir="s" state="M"/>
    <connection from="WB2" to="WB3" fromLane="1" toLane="2" via=":wb_m1_1_1" dir="s" state="M"/>
    <connection from="WB2" to="WB3" fromLane="2" toLane="3" via=":wb_m1_1_2" dir="s" state="M"/>
    <connection from="WB3" to="WB4" fromLane="0" toLane="0" via=":wb_m2_0_0" dir="s" state="m"/>
    <connection from="WB3" to="WB4" fromLane="1" toLane="0" keepClear="0" via=":wb_m2_0_1" dir="s" state="M"/>
    <connection from="WB3" to="WB4" fromLane="2" toLane="1" keepClear="0" via=":wb_m2_0_2" dir="s" state="M"/>
    <connection from="WB3" to="WB4" fromLane="3" toLane="2" keepClear="0" via=":wb_m2_0_3" dir="s" state="M"/>
    <connection from="WB_off" to="NB2" fromLane="0" toLane="0" via=":t_north_3_0" tl="t_north" linkIndex="3" dir="r" state="O"/>
    <connection from="WB_off" to="WB_on" fromLane="0" toLane="0" via=":t_north_4_0" tl="t_north" linkIndex="4" dir="s" state="O"/>
    <connection from="WB_off" to="SB1" fromLane="0" toLane="1" via=":t_north_5_0" tl="t_north" linkIndex="5" dir="l" state="O"/>
    <connection from="WB_on" to="WB3" fromLane="0" toLane="0" via=":wb_m1_0_0" dir="s" state="M"/>

    <connection from=":eb_d0_0" to="EB1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":eb_d0_0" to="EB1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":eb_d0_0" to="EB1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":eb_d0_0" to="EB1" fromLane="3" toLane="3" dir="s" state="M"/>
    <connection from=":eb_d1_0" to="EB_off" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":eb_d1_1" to="EB2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":eb_d1_1" to="EB2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":eb_d1_1" to="EB2" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":eb_m1_0" to="EB3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":eb_m1_1" to="EB3" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":eb_m1_1" to="EB3" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":eb_m1_1" to="EB3" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":eb_m2_0" to="EB4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":eb_m2_0" to="EB4" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from=":eb_m2_0" to="EB4" fromLane="2" toLane="1" dir="s" state="M"/>
    <connection from=":eb_m2_0" to="EB4" fromLane="3" toLane="2" dir="s" state="M"/>
    <connection from=":t_north_0" to="WB_on" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":t_north_1" to="SB1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_north_1" to="SB1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":t_north_3" to="NB2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":t_north_4" to="WB_on" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_north_5" to="SB1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":t_north_6" to="NB2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_north_6" to="NB2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":t_north_8" to="WB_on" fromLane="0" toLane="0" via=":t_north_9_0" dir="l" state="m"/>
    <connection from=":t_north_9" to="WB_on" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":t_south_0" to="SB2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_south_0" to="SB2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":t_south_2" to="EB_on" fromLane="0" toLane="0" via=":t_south_9_0" dir="l" state="m"/>
    <connection from=":t_south_9" to="EB_on" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":t_south_3" to="EB_on" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":t_south_4" to="NB1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_south_4" to="NB1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":t_south_6" to="SB2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":t_south_7" to="EB_on" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":t_south_8" to="NB1" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":wb_d0_0" to="WB1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":wb_d0_0" to="WB1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":wb_d0_0" to="WB1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":wb_d0_0" to="WB1" fromLane="3" toLane="3" dir="s" state="M"/>
    <connection from=":wb_d1_0" to="WB_off" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":wb_d1_1" to="WB2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":wb_d1_1" to="WB2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":wb_d1_1" to="WB2" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":wb_m1_0" to="WB3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":wb_m1_1" to="WB3" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":wb_m1_1" to="WB3" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":wb_m1_1" to="WB3" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":wb_m2_0" to="WB4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":wb_m2_0" to="WB4" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from=":wb_m2_0" to="WB4" fromLane="2" toLane="1" dir="s" state="M"/>
    <connection from=":wb_m2_0" to="WB4" fromLane="3" toLane="2" dir="s" state="M"/>

</net>
