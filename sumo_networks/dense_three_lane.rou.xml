<?xml version="1.0" encoding="UTF-8"?>
<!-- Dense mixed traffic on motorway_6km.net.xml (three lanes, 6 km), the scenario of
     lcsim's penetration studies: 4200 veh/h (1400 per lane) of cars and trucks from t = 0, and the ego, a car departing at 200 s in
     the middle lane, when the first vehicles have reached the road's end. SUMO's defaults
     otherwise (Krauss, LC2013, speedDev 0.1 for cars). Used by dense_three_lane.sumocfg. -->
<routes>
    <vType id="car" vClass="passenger" length="4.5" width="1.8" maxSpeed="40" speedDev="0.1"/>
    <vType id="truck" vClass="truck" length="12.0" width="2.5" maxSpeed="25" speedDev="0.05"/>
    <route id="main" edges="e0 e1 e2"/>
    <flow id="cars" type="car" route="main" begin="0" end="3600" vehsPerHour="3570" departLane="random" departSpeed="desired"/>
    <flow id="trucks" type="truck" route="main" begin="0" end="3600" vehsPerHour="630" departLane="0" departSpeed="desired"/>
    <vehicle id="ego" type="car" route="main" depart="200" departLane="1" departSpeed="desired"/>
</routes>
