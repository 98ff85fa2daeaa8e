//! Motion planning and tracking control (paper Section IV). Pure: no SUMO, no HTTP, no
//! files; plain serde-serialisable structs in and out.
//!
//! - [`model`]: the 3-DOF dynamic bicycle of Eq. (11) and its RK4 discretisation.
//! - [`corridor`]: the CDT safe corridor of Section IV-A (Algorithm 1) and its bounds.
//! - [`field`]: the repulsive field of Eq. (10) over a corridor or the road edges.
//! - [`mpc`]: the shared Gauss-Newton SQP core of Eq. (12)-(13), condensed, on Clarabel.
//! - [`controller`]: CDT-APF-MPC and the APF-MPC baseline over that one core.
//! - `test_world` (tests only): forced manoeuvres in a constant-speed scene, and metrics.
//!
//! Frame: a straight road along +x ([`Road`]: the road's own frame, see [`crate::road`]),
//! lanes numbered towards +y, yaw counter-clockwise from +x. Positions are centres of the vehicles' bodies; for the
//! ego, the centre of mass (the model's reference point) stands for the body centre.

pub mod controller;
pub mod corridor;
pub mod field;
pub mod model;
pub mod mpc;
#[cfg(test)]
pub(crate) mod test_world;

pub use controller::{ControlOutput, Controller, ControllerKind, Fallback};
pub use corridor::{Corridor, CorridorError, CorridorSummary};
pub use model::{EgoState, Input};
pub use mpc::QpStatus;

pub use crate::road::Road;

use crate::geometry::Footprint;
use serde::{Deserialize, Serialize};

/// Another vehicle, as a rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Centre of the body, m.
    pub x: f64,
    /// Centre of the body, m.
    pub y: f64,
    /// Heading, rad CCW from +x (0 = along the road).
    pub psi: f64,
    /// Body length, m.
    pub length: f64,
    /// Body width, m.
    pub width: f64,
    /// Speed along its heading, m/s.
    pub speed: f64,
    /// Acceleration along its heading, m/s^2 (0 where unknown): the lane-change floor
    /// predicts a braking vehicle with it.
    pub accel: f64,
}

impl Obstacle {
    /// A vehicle driving along the road (psi = 0).
    pub fn along_road(x: f64, y: f64, length: f64, width: f64, speed: f64) -> Self {
        Self {
            x,
            y,
            psi: 0.0,
            length,
            width,
            speed,
            accel: 0.0,
        }
    }

    /// Axis-aligned bounding box [x_min, x_max, y_min, y_max] of the rotated rectangle.
    pub fn bounding_box(&self) -> [f64; 4] {
        self.footprint().bounding_box()
    }

    /// The obstacle's rectangle.
    pub fn footprint(&self) -> Footprint {
        Footprint::new(self.x, self.y, self.psi, self.length, self.width)
    }

    /// x of the rear bumper (of the bounding box).
    pub fn rear(&self) -> f64 {
        self.bounding_box()[0]
    }
}

/// What the decision core asks the motion core to do.
///
/// `preceding`/`leader` index into the obstacle slice handed to the controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Manoeuvre {
    /// Keep `lane`; the target region is d_o behind `preceding` (or ahead, if none).
    LaneKeep {
        /// Lane to keep (0 = rightmost).
        lane: usize,
        /// Obstacle index of the preceding vehicle, if any.
        preceding: Option<usize>,
    },
    /// Move from `from_lane` to `to_lane` (adjacent); the target region is d_o behind
    /// `leader` in the target lane (or ahead, if none).
    LaneChange {
        /// Lane the ego starts in.
        from_lane: usize,
        /// Adjacent lane the ego moves into.
        to_lane: usize,
        /// Obstacle index of the leader in the target lane, if any.
        leader: Option<usize>,
    },
}

impl Manoeuvre {
    /// The lane the ego should end up in.
    pub fn target_lane(&self) -> usize {
        match *self {
            Manoeuvre::LaneKeep { lane, .. } => lane,
            Manoeuvre::LaneChange { to_lane, .. } => to_lane,
        }
    }

    /// The vehicle the target region is placed behind, if any.
    pub fn target_vehicle(&self) -> Option<usize> {
        match *self {
            Manoeuvre::LaneKeep { preceding, .. } => preceding,
            Manoeuvre::LaneChange { leader, .. } => leader,
        }
    }

    /// The lowest and highest lane the manoeuvre may use.
    pub fn lane_span(&self) -> (usize, usize) {
        match *self {
            Manoeuvre::LaneKeep { lane, .. } => (lane, lane),
            Manoeuvre::LaneChange {
                from_lane, to_lane, ..
            } => (from_lane.min(to_lane), from_lane.max(to_lane)),
        }
    }
}

/// The parameters the motion core reads, copied out of [`crate::params::Params`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionConfig {
    /// Vehicle geometry and tyre parameters of Eq. (11).
    pub vehicle: crate::params::VehicleParams,
    /// Horizons, bounds, weights and solver settings of the MPC, Eq. (12)-(13).
    pub mpc: crate::params::MpcParams,
    /// Settings of the CDT safe corridor (Section IV-A).
    pub corridor: crate::params::CorridorParams,
    /// Repulsive field of Eq. (10) and the baseline's attractive field.
    pub field: crate::params::FieldParams,
    /// Comfort limits on the plan (lcsim's addition).
    pub comfort: crate::params::ComfortParams,
    /// d_o, clearance of the target region (shared with the decision's Eq. (2)).
    pub d_o: f64,
}

impl MotionConfig {
    /// Copy the motion-related sections out of a full parameter set.
    pub fn from_params(p: &crate::params::Params) -> Self {
        Self {
            vehicle: p.vehicle.clone(),
            mpc: p.mpc.clone(),
            corridor: p.corridor.clone(),
            field: p.field.clone(),
            comfort: p.comfort.clone(),
            d_o: p.thresholds.d_o,
        }
    }
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self::from_params(&crate::params::Params::default())
    }
}
#[cfg(test)]
mod closed_loop_tests;
