<?xml version="1.0" encoding="UTF-8"?>
<!-- The one vehicle type of the sumo-grid2x2 example (written by hand for LearnSim Bench). -->
<additional>
    <vType id="car" length="5.0" width="1.8" minGap="2.5" maxSpeed="13.89" accel="2.0" decel="4.0" sigma="0.5"/>
</additional>
