//! Parameters of the simulation loop and the SUMO co-simulation (`src/world/`, `src/sumo/`).

use super::{require, ParamRange, ParamsError};
use crate::param_section;

param_section! {
    /// The simulation loop (src/world/) and the SUMO co-simulation (src/sumo/).
    pub struct CosimParams {
        /// Step length of every world (SUMO's step length), also the period at which the ego's driver is called
        step_length: f64 = 0.05, unit = "s", range = ParamRange::closed(0.001, 1.0),
            source = "paper: Section V-A 4), sampling time 0.05 s";
        /// Largest accepted distance between the ego position SUMO reports and the one the controller commanded; steps above it are counted as sync violations
        sync_tolerance: f64 = 0.01, unit = "m", range = ParamRange::above(0.0, 100.0),
            source = "chosen: 1 cm, well above moveToXY(keepRoute=2)'s measured 1e-4 m error and well below any gap that matters to the decision";
        /// How far ahead and behind the ego neighbours (preceding, leader, follower) are searched
        neighbour_range: f64 = 250.0, unit = "m", range = ParamRange::above(0.0, 2000.0),
            source = "chosen: more than 10 s of headway at motorway speeds, far beyond where the DPF (sigma_x = 25 m) or the gap acceptance model react";
        /// Hold every vehicle but the ego at its departure speed and lane (SUMO's car-following and lane changing off for them)
        hold_traffic_speed: bool = false, unit = "1", range = ParamRange::FLAG,
            source = "chosen: off, so that SUMO's traffic reacts to the ego; on reproduces the paper's constant-speed assumption";
        /// Let SUMO change lanes for the vehicles other than the ego (its LC2013 model); off, they keep their lanes but still follow SUMO's car-following
        traffic_lane_changes: bool = false, unit = "1", range = ParamRange::FLAG,
            source = "chosen: off, so that Table II's leader and follower stay in the target lane (with it on, SUMO's keep-right rule moves them to the right lane within 6-14 s of paper-medium)";
        /// Have SUMO write its FCD output (fcd.xml: every vehicle's position at every step) into the run directory
        fcd_output: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on, the record of a run in SUMO's own format; off saves about 50 us per step (measured: SUMO's bare step is 30 us without it, 80 us with it) for batch runs";
        /// Simulated time between two progress events a worker sends during a run
        progress_interval: f64 = 1.0, unit = "s", range = ParamRange::closed(0.001, 60.0),
            source = "chosen: one message per simulated second costs nothing next to 20 steps and is enough for a live progress bar";
        /// Longest warm-up: simulated time SUMO runs on its own, from the scenario's begin, waiting for the ego to depart before lcsim takes it over (the run's clock and duration start at the takeover)
        max_warmup: f64 = 3600.0, unit = "s", range = ParamRange::closed(0.0, 86400.0),
            source = "chosen: one hour of SUMO's time, room for a peak period's build-up, so that an ego that never departs (a depart time past the scenario, a road too full to insert it) fails in bounded time";
        /// Run the whole simulation on sublanes (at sublane_resolution) under every controller: SUMO's vehicles change lanes with SL2015 and, unlike LC2013, see an lcsim ego in every lane its body covers, so none cuts into a lane the ego is still leaving; false: sublanes for the sumo-sl2015 reference only
        sublane_traffic: bool = false, unit = "1", range = ParamRange::FLAG,
            source = "chosen: off, SUMO's default model (LC2013) for the traffic; LC2013 places a vehicle moved by moveToXY on the lane under its centre only, and in dense traffic its cars moved in 5 m ahead of egos whose bodies still covered that lane (tests/traffic.rs, fifty egos)";
        /// SUMO's lateral resolution (--lateral-resolution) for the runs of the sumo-sl2015 reference, whose whole simulation is on sublanes, and for every run with sublane_traffic; the other runs have none
        sublane_resolution: f64 = 0.8, unit = "m", range = ParamRange::closed(0.1, 3.75),
            source = "chosen: under half a car's width (1.8 m), so that a car covers at least two sublanes and SL2015 can place it between lane centres; finer costs SUMO time without changing a motorway lane change";
    }
}

impl CosimParams {
    pub(crate) fn check(&self) -> Result<(), ParamsError> {
        // Ranges are checked with their declarations: step_length's [1 ms, 1 s] (SUMO's own
        // resolution is 1 ms; with the 600 s run limit that bounds a run at 600 000 steps),
        // progress_interval's 60 s (when a client sees a run move: at most a minute apart).
        require(
            self.progress_interval >= self.step_length,
            "cosim.progress_interval",
            "must lie between cosim.step_length and 60 s",
        )
    }
}
