//! Tests only: the decision core alone in a constant-speed Table II world (no motion
//! controller, no SUMO). Runs with the controller use `crate::world`.
//!
//! The other vehicles keep their lane and speed (Table II from `params.scenario`). The ego
//! keeps its speed, slides sideways at [`LATERAL_RATE`] once a lane change is decided, and
//! matches the preceding car's speed once lane keeping is locked at point C.

use crate::decision::{Decision, DecisionInput, DecisionOutput, Neighbour, Phase};
use crate::params::ScenarioParams;

/// Vehicle length (m), every vehicle (the ego's too).
pub const LENGTH: f64 = 4.5;
/// Lane width (m), Section V-A.
pub const LANE_WIDTH: f64 = 3.5;
/// Control period (s).
pub const DT: f64 = 0.05;
/// Sideways speed of the ego during a lane change (m/s).
pub const LATERAL_RATE: f64 = 1.0;

/// Another vehicle of the world: it keeps its lane and speed.
#[derive(Debug, Clone, PartialEq)]
pub struct OtherVehicle {
    pub id: String,
    /// Lane index (0 = rightmost).
    pub lane: usize,
    /// Longitudinal position of the centre (m).
    pub x: f64,
    /// Speed (m/s).
    pub speed: f64,
}

impl OtherVehicle {
    pub fn new(id: &str, lane: usize, x: f64, speed: f64) -> Self {
        OtherVehicle {
            id: id.to_string(),
            lane,
            x,
            speed,
        }
    }
}

/// The world's state. Positions are centres; y = 0 is the centre of lane 0.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionWorld {
    pub time: f64,
    pub ego_x: f64,
    pub ego_y: f64,
    pub ego_speed: f64,
    pub others: Vec<OtherVehicle>,
}

impl DecisionWorld {
    /// Table II with the given ego speed (13, 15, 9 m/s for the medium, high, low cases).
    pub fn table_ii(ego_speed: f64) -> Self {
        let s = ScenarioParams::default();
        DecisionWorld {
            time: 0.0,
            ego_x: 0.0,
            ego_y: 0.0,
            ego_speed,
            others: s
                .table_ii()
                .iter()
                .map(|v| OtherVehicle::new(v.id, v.lane, s.centre_offset(v.gap, LENGTH), v.speed))
                .collect(),
        }
    }

    /// The lane under the ego's centre.
    pub fn ego_lane(&self) -> usize {
        (self.ego_y / LANE_WIDTH).round().max(0.0) as usize
    }

    /// The nearest vehicle in `lane`, ahead of or behind the ego.
    pub fn nearest(&self, lane: usize, ahead: bool) -> Option<Neighbour> {
        self.others
            .iter()
            .filter(|o| o.lane == lane && (o.x > self.ego_x) == ahead)
            .map(|o| Neighbour {
                id: o.id.clone(),
                gap: (o.x - self.ego_x).abs() - LENGTH,
                speed: o.speed,
                accel: 0.0,
            })
            .min_by(|a, b| a.gap.total_cmp(&b.gap))
    }

    /// The decision core's input; `target` is the lane of a lane change under way
    /// (otherwise the other of the two lanes).
    pub fn input(&self, target: Option<usize>) -> DecisionInput {
        let lane = self.ego_lane();
        let target = target.or(Some(1 - lane));
        DecisionInput {
            t: self.time,
            ego_speed: self.ego_speed,
            ego_lane: lane,
            ego_lateral_offset: self.ego_y - lane as f64 * LANE_WIDTH,
            target_lane: target,
            target_reason: Default::default(),
            desired_speed: self.ego_speed,
            preceding: self.nearest(lane, true),
            leader: target.and_then(|t| self.nearest(t, true)),
            follower: target.and_then(|t| self.nearest(t, false)),
            urgency: 0.0,
        }
    }

    /// The ego's sideways speed this step would apply for `out` (m/s).
    fn lateral_speed(&self, out: &DecisionOutput) -> f64 {
        if out.decision == Decision::LaneChange {
            let goal = out.drive_lane as f64 * LANE_WIDTH;
            (goal - self.ego_y).clamp(-LATERAL_RATE * DT, LATERAL_RATE * DT) / DT
        } else {
            0.0
        }
    }

    /// Move everything on by one control period under the decision `out`.
    pub fn advance(&mut self, out: &DecisionOutput) {
        self.ego_y += self.lateral_speed(out) * DT;
        if out.phase == Phase::KeepingLane {
            if let Some(p) = self.nearest(self.ego_lane(), true) {
                self.ego_speed = p.speed;
            }
        }
        self.ego_x += self.ego_speed * DT;
        for o in &mut self.others {
            o.x += o.speed * DT;
        }
        self.time += DT;
    }
}
