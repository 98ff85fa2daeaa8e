//! What one SUMO step returns, in SUMO's own frame (front bumper, navigational angle), as
//! the bridge reads it; [`super::sumo_world`] turns it into lcsim's frame.

use super::frames::SumoPose;
use crate::world::Collision;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// How to start one simulation (validated and written by [`super::scenario`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimStart {
    /// The `.sumocfg` lcsim wrote into the run directory; it names every input and output.
    pub sumocfg: PathBuf,
    /// Id of the ego vehicle in the route file.
    pub ego_id: String,
    /// true: lcsim moves the ego (SUMO's speed and lane-change control of it are off);
    /// false: SUMO drives it.
    pub ego_external: bool,
    /// Hold every other vehicle at its departure speed and lane.
    pub hold_traffic_speed: bool,
    /// Let SUMO change lanes for the other vehicles (ignored when their speed is held).
    pub traffic_lane_changes: bool,
    /// Longest warm-up: simulated time SUMO runs on its own waiting for the ego to depart
    /// (s).
    pub max_warmup: f64,
    /// SUMO's `end` (s), where the scenario has one: the run ends there at the latest.
    pub end: Option<f64>,
    /// The other vehicles lcsim drives (the fleet), each taken over as it departs: these,
    /// those whose vehicle or vType has the param `lcsim.controller`, and a share of the
    /// others.
    #[serde(default)]
    pub fleet: Vec<String>,
    /// The share of the other vehicles lcsim drives, in [0, 1].
    #[serde(default)]
    pub penetration: f64,
    /// Draws which vehicles the share takes (with each vehicle's id): the run's seed.
    #[serde(default)]
    pub penetration_seed: u64,
}

/// A fleet ego SUMO inserted in a step.
#[derive(Debug, Clone, PartialEq)]
pub struct JoinedEgo {
    /// Its vehicle id.
    pub id: String,
    /// The controller its `lcsim.controller` param names; None: the run's own.
    pub controller: Option<String>,
    /// Its `lcsim.rho_e` param (`auto` or a number), if given.
    pub rho_e: Option<String>,
    /// Its `lcsim.lane_rule` param, if given.
    pub lane_rule: Option<String>,
    /// The lanes of its route.
    pub route: Vec<SumoRouteEdge>,
}

/// The ego command in SUMO's frame (front bumper, navigational angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SumoCommand {
    /// Where the ego is to be placed.
    pub pose: SumoPose,
    /// m/s
    pub speed: f64,
}

/// One vehicle as SUMO reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct SumoVehicle {
    /// SUMO's vehicle id.
    pub id: String,
    /// Where the vehicle is.
    pub pose: SumoPose,
    /// m/s
    pub speed: f64,
    /// Index of the lane under the vehicle's front bumper (SUMO's reference point), 0 = rightmost.
    pub lane_index: usize,
    /// m
    pub length: f64,
    /// m
    pub width: f64,
}

/// Where SUMO has the ego.
#[derive(Debug, Clone, PartialEq)]
pub struct SumoEgoLane {
    /// SUMO's id of the ego's lane (e.g. `e1_0`).
    pub lane_id: String,
    /// Width of the ego's lane (m).
    pub lane_width: f64,
    /// Offset of the ego's front bumper from its lane's centre line (m, positive = left),
    /// SUMO's lateral lane position.
    pub lateral_offset: f64,
    /// The speed the ego's driver wants on this lane (m/s), as SUMO computes it for the
    /// vehicle: its type's maximum speed, and the lane's limit and the type's
    /// `desiredMaxSpeed` times the vehicle's `speedFactor`.
    pub desired_speed: f64,
}

/// One lane of the ego's route as SUMO has it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SumoRouteLane {
    /// SUMO's lane id.
    pub id: String,
    /// Index on its edge (0 = rightmost).
    pub index: usize,
    /// m
    pub width: f64,
    /// The lane's centre line, network coordinates (m).
    pub shape: Vec<[f64; 2]>,
    /// Indices of the lanes of the route's next edge this lane is connected to (SUMO's
    /// links); empty on the route's last edge and for a lane that does not lead on along
    /// the route (an acceleration lane, a lane that turns off).
    #[serde(default)]
    pub links: Vec<usize>,
    /// SUMO connects the lane onward, but only to edges off the route (the other branch
    /// of a diverge).
    #[serde(default)]
    pub off_route: bool,
    /// The lane's speed limit (m/s; SUMO's `speed`).
    #[serde(default)]
    pub speed_limit: f64,
}

/// One edge of the ego's route and its lanes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SumoRouteEdge {
    /// SUMO's edge id.
    pub id: String,
    /// Its lanes, rightmost first.
    pub lanes: Vec<SumoRouteLane>,
}

/// The state after one step.
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    /// s, time of this state, labelled as in SUMO's FCD output (the insertion state is t = depart)
    pub t: f64,
    /// Every vehicle in the network, the ego included.
    pub vehicles: Vec<SumoVehicle>,
    /// None once the ego has left the network.
    pub ego: Option<SumoEgoLane>,
    /// Where SUMO has each fleet ego in the network (by id).
    pub fleet: Vec<(String, SumoEgoLane)>,
    /// The fleet egos that departed in this step, with the lanes of their routes.
    pub joined: Vec<JoinedEgo>,
    /// Collisions SUMO detected in this step.
    pub collisions: Vec<Collision>,
}
