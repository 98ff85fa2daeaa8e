//! The paper's test scenarios (Section V-A, Table II): one definition of their geometry,
//! used by the decision core's calibration, the SUMO route files and the constant-speed
//! scene alike.

use super::ParamRange;
use crate::param_section;
use serde::{Deserialize, Serialize};

param_section! {
    /// The paper's test scenarios in SUMO (Section V-A, Table II). Gaps are bumper to bumper.
    pub struct ScenarioParams {
        /// Initial ego speed of the paper-medium case
        ego_speed_medium: f64 = 13.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II (rho_e = 0.5139)";
        /// Initial ego speed of the paper-high case
        ego_speed_high: f64 = 15.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II (rho_e = 0.7163)";
        /// Initial ego speed of the paper-low case
        ego_speed_low: f64 = 9.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II (rho_e = 0.2969)";
        /// Initial speed of the preceding vehicle (ego's lane, ahead)
        preceding_speed: f64 = 10.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II";
        /// Initial gap from the ego's front bumper to the preceding vehicle's rear bumper
        preceding_gap: f64 = 35.0, unit = "m", range = ParamRange::closed(0.0, 150.0), source = "paper: Table II";
        /// Initial speed of the leader (target lane, ahead)
        leader_speed: f64 = 14.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II";
        /// Initial gap from the ego's front bumper to the leader's rear bumper
        leader_gap: f64 = 5.0, unit = "m", range = ParamRange::closed(0.0, 150.0), source = "paper: Table II";
        /// Initial speed of the follower (target lane, behind)
        follower_speed: f64 = 12.0, unit = "m/s", range = ParamRange::closed(0.0, 50.0), source = "paper: Table II";
        /// Initial gap from the follower's front bumper to the ego's rear bumper
        follower_gap: f64 = 20.0, unit = "m", range = ParamRange::closed(0.0, 150.0), source = "paper: Table II";
        /// Krauss driver imperfection (SUMO's vType sigma) of every vehicle SUMO drives in the scenarios
        driver_sigma: f64 = 0.0, unit = "1", range = ParamRange::closed(0.0, 1.0),
            source = "chosen: 0, so SUMO's vehicles hold their Table II speeds unless they must react (the paper assumes constant speeds); SUMO's default 0.5 makes them dawdle at random";
        /// Length of every vehicle in the scenarios
        vehicle_length: f64 = 4.5, unit = "m", range = ParamRange::closed(1.0, 20.0),
            source = "chosen: a typical passenger car, close to SUMO's default 5 m; the paper gives none. At least 1 m: the route files state it to the millimetre, and SUMO refuses a vehicle of length 0";
        /// Width of every vehicle in the scenarios
        vehicle_width: f64 = 1.8, unit = "m", range = ParamRange::closed(0.5, 3.5),
            source = "chosen: SUMO's default passenger car width; the paper gives none. At least 0.5 m, as vehicle_length";
    }
}

/// The three cases of Table II, which differ only in the ego's initial speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PaperCase {
    /// 13 m/s; the paper reports rho_e = 0.5139 (medium).
    #[serde(rename = "paper-medium")]
    Medium,
    /// 15 m/s; the paper reports rho_e = 0.7163 (high).
    #[serde(rename = "paper-high")]
    High,
    /// 9 m/s; the paper reports rho_e = 0.2969 (low).
    #[serde(rename = "paper-low")]
    Low,
}

impl PaperCase {
    /// Every case, in the paper's order of discussion.
    pub const ALL: [PaperCase; 3] = [PaperCase::Medium, PaperCase::High, PaperCase::Low];

    /// The scenario name (`paper-medium`, ...).
    pub fn name(self) -> &'static str {
        match self {
            PaperCase::Medium => "paper-medium",
            PaperCase::High => "paper-high",
            PaperCase::Low => "paper-low",
        }
    }

    /// The case named `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The ego's initial speed (m/s).
    pub fn ego_speed(self, p: &ScenarioParams) -> f64 {
        match self {
            PaperCase::Medium => p.ego_speed_medium,
            PaperCase::High => p.ego_speed_high,
            PaperCase::Low => p.ego_speed_low,
        }
    }

    /// The rho_e the paper reports for this case (Section V-B), the calibration target.
    pub fn reported_rho_e(self) -> f64 {
        match self {
            PaperCase::Medium => 0.5139,
            PaperCase::High => 0.7163,
            PaperCase::Low => 0.2969,
        }
    }
}

/// The built-in straight motorways (3.5 m lanes, Section V-A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Network {
    /// Two lanes: the paper's road.
    TwoLane,
    /// Three lanes: Table II on the two right lanes, a free lane to their left.
    ThreeLane,
}

impl Network {
    /// Both networks.
    pub const ALL: [Network; 2] = [Network::TwoLane, Network::ThreeLane];

    /// The network's name (`two-lane`, `three-lane`).
    pub fn name(self) -> &'static str {
        match self {
            Network::TwoLane => "two-lane",
            Network::ThreeLane => "three-lane",
        }
    }

    /// Lanes of the road.
    pub fn lane_count(self) -> usize {
        match self {
            Network::TwoLane => 2,
            Network::ThreeLane => 3,
        }
    }

    /// Width of every lane (m): Section V-A.
    pub fn lane_width(self) -> f64 {
        3.5
    }
}

/// One of Table II's other vehicles, placed relative to the ego.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedVehicle {
    /// `preceding`, `leader` or `follower`: also its id in every world.
    pub id: &'static str,
    /// 0 = the ego's lane (the rightmost), 1 = the lane to its left.
    pub lane: usize,
    /// Bumper-to-bumper gap to the ego (m): positive ahead of it, negative behind it.
    pub gap: f64,
    /// Initial speed (m/s).
    pub speed: f64,
}

impl ScenarioParams {
    /// Table II's preceding car, leader and follower.
    pub fn table_ii(&self) -> [PlacedVehicle; 3] {
        [
            PlacedVehicle {
                id: "preceding",
                lane: 0,
                gap: self.preceding_gap,
                speed: self.preceding_speed,
            },
            PlacedVehicle {
                id: "leader",
                lane: 1,
                gap: self.leader_gap,
                speed: self.leader_speed,
            },
            PlacedVehicle {
                id: "follower",
                lane: 1,
                gap: -self.follower_gap,
                speed: self.follower_speed,
            },
        ]
    }

    /// Centre-to-centre distance along the road of a vehicle placed `gap` from an ego of
    /// length `ego_length` (both measured as bumper-to-bumper gaps in Table II).
    pub fn centre_offset(&self, gap: f64, ego_length: f64) -> f64 {
        gap.signum() * (gap.abs() + 0.5 * (self.vehicle_length + ego_length))
    }
}
