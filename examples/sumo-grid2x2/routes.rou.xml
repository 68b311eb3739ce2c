<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-25 08:10:29.619351 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="grid.net.xml"/>
    <additional-files value="car.vtype.xml"/>
    <output-trip-file value="trips.xml"/>
    <route-file value="routes.rou.xml"/>
    <trip-attributes value="type=&quot;car&quot;"/>
    <fringe-factor value="1000"/>
    <min-distance value="200.0"/>
    <end value="300.0"/>
    <period value="3.0"/>
</configuration>
-->

<!-- generated on 2026-12-25T08:10:29.610911+00:00 by Eclipse SUMO duarouter 1.28.0
<duarouterConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/duarouterConfiguration.xsd">

    <input>
        <net-file value="grid.net.xml"/>
        <additional-files value="car.vtype.xml"/>
        <route-files value="trips.xml"/>
    </input>

    <output>
        <output-file value="routes.rou.xml"/>
        <alternatives-output value="NUL"/>
    </output>

    <report>
        <no-warnings value="true"/>
        <ignore-errors value="true"/>
        <no-step-log value="true"/>
    </report>

</duarouterConfiguration>
-->

<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <vType id="car" length="5.00" minGap="2.50" maxSpeed="13.89" width="1.80" accel="2.0" decel="4.0" sigma="0.5"/>
    <vehicle id="0" type="car" depart="0.00">
        <route edges="right1B1 B1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="1" type="car" depart="3.00">
        <route edges="top1B1 B1B0 B0A0 A0bottom0"/>
    </vehicle>
    <vehicle id="2" type="car" depart="6.00">
        <route edges="left1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="3" type="car" depart="9.00">
        <route edges="right1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="4" type="car" depart="12.00">
        <route edges="top0A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="5" type="car" depart="15.00">
        <route edges="top0A1 A1A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="6" type="car" depart="18.00">
        <route edges="top1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="7" type="car" depart="21.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="8" type="car" depart="24.00">
        <route edges="top0A1 A1A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="9" type="car" depart="27.00">
        <route edges="right0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="10" type="car" depart="30.00">
        <route edges="left1A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="11" type="car" depart="33.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="12" type="car" depart="36.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="13" type="car" depart="39.00">
        <route edges="right1B1 B1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="14" type="car" depart="42.00">
        <route edges="bottom1B0 B0B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="15" type="car" depart="45.00">
        <route edges="bottom0A0 A0A1 A1left1"/>
    </vehicle>
    <vehicle id="16" type="car" depart="48.00">
        <route edges="right1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="17" type="car" depart="51.00">
        <route edges="left0A0 A0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="18" type="car" depart="54.00">
        <route edges="right1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="19" type="car" depart="57.00">
        <route edges="bottom1B0 B0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="20" type="car" depart="60.00">
        <route edges="top1B1 B1B0 B0right0"/>
    </vehicle>
    <vehicle id="21" type="car" depart="63.00">
        <route edges="top0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="22" type="car" depart="66.00">
        <route edges="bottom1B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="23" type="car" depart="69.00">
        <route edges="top1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="24" type="car" depart="72.00">
        <route edges="right1B1 B1A1 A1top0"/>
    </vehicle>
    <vehicle id="25" type="car" depart="75.00">
        <route edges="right0B0 B0A0 A0A1 A1left1"/>
    </vehicle>
    <vehicle id="26" type="car" depart="78.00">
        <route edges="right0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="27" type="car" depart="81.00">
        <route edges="top1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="28" type="car" depart="84.00">
        <route edges="bottom0A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="29" type="car" depart="87.00">
        <route edges="bottom0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="30" type="car" depart="90.00">
        <route edges="top1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="31" type="car" depart="93.00">
        <route edges="bottom0A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="32" type="car" depart="96.00">
        <route edges="right1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="33" type="car" depart="99.00">
        <route edges="left0A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="34" type="car" depart="102.00">
        <route edges="bottom0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="35" type="car" depart="105.00">
        <route edges="left1A1 A1B1 B1top1"/>
    </vehicle>
    <vehicle id="36" type="car" depart="108.00">
        <route edges="top1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="37" type="car" depart="111.00">
        <route edges="right0B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="38" type="car" depart="114.00">
        <route edges="left0A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="39" type="car" depart="117.00">
        <route edges="right0B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="40" type="car" depart="120.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="41" type="car" depart="123.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="42" type="car" depart="126.00">
        <route edges="B0A0 A0A1 A1left1"/>
    </vehicle>
    <vehicle id="43" type="car" depart="129.00">
        <route edges="bottom0A0 A0A1 A1B1 B1top1"/>
    </vehicle>
    <vehicle id="44" type="car" depart="132.00">
        <route edges="bottom0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="45" type="car" depart="135.00">
        <route edges="bottom0A0 A0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="46" type="car" depart="138.00">
        <route edges="top0A1 A1A0 A0left0"/>
    </vehicle>
    <vehicle id="47" type="car" depart="141.00">
        <route edges="left1A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="48" type="car" depart="144.00">
        <route edges="left0A0 A0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="49" type="car" depart="147.00">
        <route edges="bottom1B0 B0B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="50" type="car" depart="150.00">
        <route edges="top1B1 B1B0 B0right0"/>
    </vehicle>
    <vehicle id="51" type="car" depart="153.00">
        <route edges="left1A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="52" type="car" depart="156.00">
        <route edges="left0A0 A0B0 B0bottom1"/>
    </vehicle>
    <vehicle id="53" type="car" depart="159.00">
        <route edges="bottom1B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="54" type="car" depart="162.00">
        <route edges="bottom0A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="55" type="car" depart="165.00">
        <route edges="bottom1B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="56" type="car" depart="168.00">
        <route edges="top0A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="57" type="car" depart="171.00">
        <route edges="bottom1B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="58" type="car" depart="174.00">
        <route edges="top1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="59" type="car" depart="177.00">
        <route edges="left1A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="60" type="car" depart="180.00">
        <route edges="top0A1 A1A0 A0left0"/>
    </vehicle>
    <vehicle id="61" type="car" depart="183.00">
        <route edges="bottom0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="62" type="car" depart="186.00">
        <route edges="top1B1 B1B0 B0A0 A0bottom0"/>
    </vehicle>
    <vehicle id="63" type="car" depart="189.00">
        <route edges="top0A1 A1A0 A0left0"/>
    </vehicle>
    <vehicle id="64" type="car" depart="192.00">
        <route edges="bottom1B0 B0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="65" type="car" depart="195.00">
        <route edges="bottom1B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="66" type="car" depart="198.00">
        <route edges="left1A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="67" type="car" depart="201.00">
        <route edges="right0B0 B0A0 A0bottom0"/>
    </vehicle>
    <vehicle id="68" type="car" depart="204.00">
        <route edges="top0A1 A1A0 A0left0"/>
    </vehicle>
    <vehicle id="69" type="car" depart="207.00">
        <route edges="left1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="70" type="car" depart="210.00">
        <route edges="left1A1 A1B1 B1top1"/>
    </vehicle>
    <vehicle id="71" type="car" depart="213.00">
        <route edges="left0A0 A0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="72" type="car" depart="216.00">
        <route edges="bottom1B0 B0B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="73" type="car" depart="219.00">
        <route edges="top1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="74" type="car" depart="222.00">
        <route edges="bottom1B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="75" type="car" depart="225.00">
        <route edges="top1B1 B1B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="76" type="car" depart="228.00">
        <route edges="left1A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="77" type="car" depart="231.00">
        <route edges="right0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="78" type="car" depart="234.00">
        <route edges="bottom1B0 B0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="79" type="car" depart="237.00">
        <route edges="right1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="80" type="car" depart="240.00">
        <route edges="left0A0 A0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="81" type="car" depart="243.00">
        <route edges="bottom0A0 A0A1 A1top0"/>
    </vehicle>
    <vehicle id="82" type="car" depart="246.00">
        <route edges="left0A0 A0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="83" type="car" depart="249.00">
        <route edges="top0A1 A1A0 A0B0 B0right0"/>
    </vehicle>
    <vehicle id="84" type="car" depart="252.00">
        <route edges="right0B0 B0B1 B1top1"/>
    </vehicle>
    <vehicle id="85" type="car" depart="255.00">
        <route edges="right1B1 B1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="86" type="car" depart="258.00">
        <route edges="left0A0 A0B0 B0bottom1"/>
    </vehicle>
    <vehicle id="87" type="car" depart="261.00">
        <route edges="right1B1 B1B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="88" type="car" depart="264.00">
        <route edges="right1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="89" type="car" depart="267.00">
        <route edges="left1A1 A1B1 B1top1"/>
    </vehicle>
    <vehicle id="90" type="car" depart="270.00">
        <route edges="top0A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="91" type="car" depart="273.00">
        <route edges="bottom0A0 A0A1 A1B1 B1right1"/>
    </vehicle>
    <vehicle id="92" type="car" depart="276.00">
        <route edges="right1B1 B1A1 A1left1"/>
    </vehicle>
    <vehicle id="93" type="car" depart="279.00">
        <route edges="right1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="94" type="car" depart="282.00">
        <route edges="left1A1 A1A0 A0bottom0"/>
    </vehicle>
    <vehicle id="95" type="car" depart="285.00">
        <route edges="bottom0A0 A0A1 A1B1 B1top1"/>
    </vehicle>
    <vehicle id="96" type="car" depart="288.00">
        <route edges="top1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="97" type="car" depart="291.00">
        <route edges="top0A1 A1B1 B1B0 B0bottom1"/>
    </vehicle>
    <vehicle id="98" type="car" depart="294.00">
        <route edges="bottom1B0 B0A0 A0left0"/>
    </vehicle>
    <vehicle id="99" type="car" depart="297.00">
        <route edges="left0A0 A0B0 B0B1 B1top1"/>
    </vehicle>
</routes>
