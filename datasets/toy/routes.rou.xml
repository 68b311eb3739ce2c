<routes>
    <vType id="cf0" vClass="passenger" carFollowModel="Krauss" length="5" width="2" minGap="2.5" maxSpeed="11.11" accel="2" decel="4.5" emergencyDecel="4.5" tau="2" />
    <route id="r0" edges="in mid out" />
    <route id="r1" edges="in mid" />
    <vehicle id="toy_0" type="cf0" route="r0" depart="0" departLane="best" departSpeed="max" />
    <vehicle id="toy_1" type="cf0" route="r0" depart="4" departLane="best" departSpeed="max" />
    <vehicle id="toy_2" type="cf0" route="r1" depart="8" departLane="best" departSpeed="max" />
    <vehicle id="toy_3" type="cf0" route="r0" depart="12" departLane="best" departSpeed="max" />
    <vehicle id="toy_4" type="cf0" route="r0" depart="16" departLane="best" departSpeed="max" />
    <vehicle id="toy_5" type="cf0" route="r1" depart="20" departLane="best" departSpeed="max" />
    <vehicle id="toy_6" type="cf0" route="r0" depart="24" departLane="best" departSpeed="max" />
    <vehicle id="toy_7" type="cf0" route="r0" depart="28" departLane="best" departSpeed="max" />
    <vehicle id="toy_8" type="cf0" route="r1" depart="32" departLane="best" departSpeed="max" />
    <vehicle id="toy_9" type="cf0" route="r0" depart="36" departLane="best" departSpeed="max" />
    <vehicle id="toy_10" type="cf0" route="r0" depart="40" departLane="best" departSpeed="max" />
    <vehicle id="toy_11" type="cf0" route="r1" depart="44" departLane="best" departSpeed="max" />
    <vehicle id="toy_12" type="cf0" route="r0" depart="48" departLane="best" departSpeed="max" />
    <vehicle id="toy_13" type="cf0" route="r0" depart="52" departLane="best" departSpeed="max" />
    <vehicle id="toy_14" type="cf0" route="r1" depart="56" departLane="best" departSpeed="max" />
    <vehicle id="toy_15" type="cf0" route="r0" depart="60" departLane="best" departSpeed="max" />
    <vehicle id="toy_16" type="cf0" route="r0" depart="64" departLane="best" departSpeed="max" />
    <vehicle id="toy_17" type="cf0" route="r1" depart="68" departLane="best" departSpeed="max" />
    <vehicle id="toy_18" type="cf0" route="r0" depart="72" departLane="best" departSpeed="max" />
    <vehicle id="toy_19" type="cf0" route="r0" depart="76" departLane="best" departSpeed="max" />
    <vehicle id="toy_20" type="cf0" route="r1" depart="80" departLane="best" departSpeed="max" />
    <vehicle id="toy_21" type="cf0" route="r0" depart="84" departLane="best" departSpeed="max" />
    <vehicle id="toy_22" type="cf0" route="r0" depart="88" departLane="best" departSpeed="max" />
    <vehicle id="toy_23" type="cf0" route="r1" depart="92" departLane="best" departSpeed="max" />
    <vehicle id="toy_24" type="cf0" route="r0" depart="96" departLane="best" departSpeed="max" />
    <vehicle id="toy_25" type="cf0" route="r0" depart="100" departLane="best" departSpeed="max" />
    <vehicle id="toy_26" type="cf0" route="r1" depart="104" departLane="best" departSpeed="max" />
    <vehicle id="toy_27" type="cf0" route="r0" depart="108" departLane="best" departSpeed="max" />
    <vehicle id="toy_28" type="cf0" route="r0" depart="112" departLane="best" departSpeed="max" />
    <vehicle id="toy_29" type="cf0" route="r1" depart="116" departLane="best" departSpeed="max" />
</routes>
