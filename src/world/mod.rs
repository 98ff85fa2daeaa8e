//! Worlds and the one simulation loop that drives them.
//!
//! A [`World`] is anything that can hold the ego and the traffic around it and advance by
//! one step: the in-process [`constant_speed`] world (the paper's assumptions) and SUMO
//! (`crate::sumo`, in a worker process). [`simulate`] is the only loop: it hands each
//! [`Snapshot`] to an [`drivers::EgoDriver`] (the paper's pilot, lane keeping, a scripted
//! lane change, or SUMO's own model), applies the driver's [`EgoCommand`], checks that the
//! world put the ego where it was told, and records one [`TraceStep`] per step.
//!
//! Everything here is in network coordinates, lcsim's vehicle frame (see [`crate::geometry`]);
//! the drivers convert into the road's own frame ([`crate::road`]) themselves.

pub mod config_scenario;
pub mod constant_speed;
pub mod drivers;
mod simulate;

mod invalid;
pub mod journeys;
pub mod population;
pub mod seeded;
mod spec;

pub use config_scenario::{CheckedScenario, FileRole, ScenarioFiles};
pub use drivers::{DriverError, DriverSpec, EgoDriver};
pub use population::{FleetAggressiveness, FleetMarks};
pub use simulate::{
    simulate, simulate_fleet, FleetDriverFactory, FleetOutcome, LoopError, Outcome,
};
pub use spec::{
    check_id, FcdExport, InvalidRun, RunSpec, Scenario, BUILT_IN_EGO_ID, MAX_DURATION_S,
    MAX_ID_LEN, MAX_SEED, SEED_PREFIX,
};

use crate::geometry::Vehicle;
use crate::record::SumoLane;
use crate::road::RoadLayout;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What a world reports of itself after each step (and after its start).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Simulation time of this state (s).
    pub t: f64,
    /// The ego, as the world has it.
    pub ego: Vehicle,
    /// Every other vehicle.
    pub others: Vec<Vehicle>,
    /// The road along the ego's route: its frame and lane layout (the same for every step
    /// of a run, shared).
    pub road: Arc<RoadLayout>,
    /// SUMO's own view of the ego's lane (SUMO world only).
    pub sumo_lane: Option<SumoLane>,
    /// Collisions the world detected during the step that led to this state.
    pub collisions: Vec<Collision>,
    /// The speed the ego's driver wants here (m/s), when the world knows it (SUMO: the
    /// vehicle's type, speed factor and the lane's limit); None: the ego keeps the speed it
    /// started with.
    pub ego_desired_speed: Option<f64>,
}

/// A collision a world detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// Simulation time of the state in which it was detected (s).
    pub t: f64,
    /// The vehicle that ran into the other (SUMO's collider; the ego in the constant-speed world).
    pub collider: String,
    /// The other vehicle.
    pub victim: String,
    /// SUMO's collision type (`collision`, `frontal`, ...), or `overlap` in the constant-speed world.
    pub kind: String,
    /// Speed of the collider (m/s).
    pub collider_speed: f64,
    /// Speed of the victim (m/s).
    pub victim_speed: f64,
}

impl Collision {
    /// The other vehicle of this collision if `id` is one of the two, else None.
    pub fn partner_of(&self, id: &str) -> Option<&str> {
        if self.collider == id {
            Some(&self.victim)
        } else if self.victim == id {
            Some(&self.collider)
        } else {
            None
        }
    }
}

/// What the driver wants the ego to do during the next step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EgoCommand {
    /// Place the ego's centre exactly here at the end of the next step, at this speed.
    Pose {
        /// Centre (m).
        x: f64,
        /// Centre (m).
        y: f64,
        /// Heading (rad).
        psi: f64,
        /// Speed (m/s).
        speed: f64,
    },
    /// Let the world drive the ego (SUMO's own car-following and LC2013 lane changing).
    WorldDrives,
}

/// What a fleet ego sees, and who is to drive it.
#[derive(Debug, Clone)]
pub struct FleetView {
    /// The world as this ego sees it (itself as `ego`).
    pub snapshot: Snapshot,
    /// What its scenario says of its driver (SUMO: the `lcsim.*` params of its vehicle or
    /// vType); what it does not say is the run's own.
    pub marks: FleetMarks,
}

/// One simulation the loop can step. The SUMO world lives in a worker process; the
/// constant-speed world in this one.
pub trait World {
    /// Why the world failed.
    type Error: std::error::Error;

    /// Start the simulation; the returned state is the first the driver sees.
    fn start(&mut self) -> Result<Snapshot, Self::Error>;

    /// Apply `command` and advance one step. `None`: the ego has left the world.
    fn step(&mut self, command: &EgoCommand) -> Result<Option<Snapshot>, Self::Error>;

    /// End the simulation (SUMO writes its outputs). Idempotent.
    fn close(&mut self);

    /// The world's own time at which the run's clock started (s): where a world ran on
    /// its own before the ego appeared (SUMO's warm-up), the trace's `t` counts from here.
    /// None: the run's clock is the world's.
    fn takeover_time(&self) -> Option<f64> {
        None
    }

    /// How long the world can run after its start (s), where it ends on its own (a SUMO
    /// scenario's `end`): the run ends there at the latest. None: as long as asked.
    fn time_left(&self) -> Option<f64> {
        None
    }

    /// The other egos lcsim drives in this world (the fleet), as each sees the state the
    /// last `start` or `step` returned: one view per fleet ego present. None by default.
    fn fleet(&self) -> Vec<FleetView> {
        Vec::new()
    }

    /// The fleet's commands for the next `step`, by ego id (a fleet ego without one is
    /// left where SUMO's own model puts it for that step).
    fn command_fleet(&mut self, commands: Vec<(String, EgoCommand)>) {
        let _ = commands;
    }
}
