<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T02:05:21.650001+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/work/wt/drivers/aimpc_drake/sumo/ramp_merge.nod.xml"/>
        <edge-files value="/work/wt/drivers/aimpc_drake/sumo/ramp_merge.edg.xml"/>
        <connection-files value="/work/wt/drivers/aimpc_drake/sumo/ramp_merge.con.xml"/>
    </input>

    <output>
        <output-file value="/work/wt/drivers/aimpc_drake/sumo/ramp_merge.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <building_defaults>
        <default.junctions.radius value="0"/>
    </building_defaults>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.limit-turn-speed value="-1"/>
        <rectangular-lane-cut value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" rectangularLaneCut="true" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-500.00,-40.00,5000.00,0.00" origBoundary="-500.00,-40.00,5000.00,0.00" projParameter="!"/>

    <edge id=":merge_start_0" function="internal">
        <lane id=":merge_start_0_0" index="0" speed="36.00" length="27.78" width="3.70" shape="-127.74,-9.31 -123.32,-8.76 -117.26,-8.80 -109.51,-9.08 -100.00,-9.25"/>
    </edge>
    <edge id=":merge_start_1" function="internal">
        <lane id=":merge_start_1_0" index="0" speed="36.00" length="27.75" width="3.70" shape="-127.75,-5.55 -100.00,-5.55"/>
        <lane id=":merge_start_1_1" index="1" speed="36.00" length="27.75" width="3.70" shape="-127.75,-1.85 -100.00,-1.85"/>
    </edge>
    <edge id=":ramp_end_0" function="internal">
        <lane id=":ramp_end_0_0" index="0" speed="36.00" length="0.10" width="3.70" shape="95.00,-5.55 95.00,-5.55"/>
        <lane id=":ramp_end_0_1" index="1" speed="36.00" length="0.10" width="3.70" shape="95.00,-1.85 95.00,-1.85"/>
    </edge>

    <edge id="main_down" from="ramp_end" to="main_end" priority="-1">
        <lane id="main_down_0" index="0" speed="36.00" length="4905.00" width="3.70" shape="95.00,-5.55 5000.00,-5.55"/>
        <lane id="main_down_1" index="1" speed="36.00" length="4905.00" width="3.70" shape="95.00,-1.85 5000.00,-1.85"/>
    </edge>
    <edge id="main_up" from="main_start" to="merge_start" priority="-1">
        <lane id="main_up_0" index="0" speed="36.00" length="372.25" width="3.70" shape="-500.00,-5.55 -127.75,-5.55"/>
        <lane id="main_up_1" index="1" speed="36.00" length="372.25" width="3.70" shape="-500.00,-1.85 -127.75,-1.85"/>
    </edge>
    <edge id="merge" from="merge_start" to="ramp_end" priority="-1">
        <lane id="merge_0" index="0" speed="36.00" length="195.00" width="3.70" acceleration="1" shape="-100.00,-9.25 95.00,-9.25"/>
        <lane id="merge_1" index="1" speed="36.00" length="195.00" width="3.70" shape="-100.00,-5.55 95.00,-5.55"/>
        <lane id="merge_2" index="2" speed="36.00" length="195.00" width="3.70" shape="-100.00,-1.85 95.00,-1.85"/>
    </edge>
    <edge id="ramp" from="ramp_start" to="merge_start" priority="-1">
        <lane id="ramp_0" index="0" speed="36.00" length="126.04" width="3.70" shape="-249.52,-41.79 -127.74,-9.31"/>
    </edge>

    <junction id="main_end" type="dead_end" x="5000.00" y="0.00" incLanes="main_down_0 main_down_1" intLanes="" shape="5000.00,-7.40 5000.00,0.00"/>
    <junction id="main_start" type="dead_end" x="-500.00" y="0.00" incLanes="" intLanes="" shape="-500.00,0.00 -500.00,-7.40"/>
    <junction id="merge_start" type="priority" x="-100.00" y="0.00" incLanes="ramp_0 main_up_0 main_up_1" intLanes=":merge_start_0_0 :merge_start_1_0 :merge_start_1_1" shape="-100.00,0.00 -100.00,-11.10 -105.84,-10.86 -110.20,-10.32 -113.81,-9.78 -117.37,-9.54 -121.62,-9.88 -127.27,-11.10 -128.22,-7.52 -127.94,-7.46 -127.81,-7.44 -127.71,-7.42 -127.68,-7.40 -127.75,0.00" radius="0.00">
        <request index="0" response="000" foes="000" cont="0"/>
        <request index="1" response="000" foes="000" cont="0"/>
        <request index="2" response="000" foes="000" cont="0"/>
    </junction>
    <junction id="ramp_end" type="priority" x="95.00" y="0.00" incLanes="merge_0 merge_1 merge_2" intLanes=":ramp_end_0_0 :ramp_end_0_1" shape="95.00,0.00 95.00,-11.10 95.00,0.00" radius="0.00">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="ramp_start" type="dead_end" x="-250.00" y="-40.00" incLanes="" intLanes="" shape="-250.00,-40.00 -249.05,-43.58"/>

    <connection from="main_up" to="merge" fromLane="0" toLane="1" via=":merge_start_1_0" dir="s" state="M"/>
    <connection from="main_up" to="merge" fromLane="1" toLane="2" via=":merge_start_1_1" dir="s" state="M"/>
    <connection from="merge" to="main_down" fromLane="1" toLane="0" via=":ramp_end_0_0" dir="s" state="M"/>
    <connection from="merge" to="main_down" fromLane="2" toLane="1" via=":ramp_end_0_1" dir="s" state="M"/>
    <connection from="ramp" to="merge" fromLane="0" toLane="0" via=":merge_start_0_0" dir="s" state="M"/>

    <connection from=":merge_start_0" to="merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":merge_start_1" to="merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":merge_start_1" to="merge" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":ramp_end_0" to="main_down" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":ramp_end_0" to="main_down" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
