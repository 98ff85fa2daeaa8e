//! SUMO as a [`World`]: the bridge's SUMO-frame state converted into lcsim's frame
//! ([`super::frames`]), and the ego's command converted back into `moveToXY`.

use super::bridge::Bridge;
use super::frames::{centre_to_sumo, sumo_to_centre, CentrePose};
use super::sim::{SimStart, SimState, SumoCommand, SumoVehicle};
use super::{CosimError, FailureKind};
use crate::geometry::Vehicle;
use crate::record::SumoLane;
use crate::world::{EgoCommand, Snapshot, World};

/// One SUMO simulation on a loaded bridge.
pub struct SumoWorld<'a> {
    bridge: &'a mut Bridge,
    start: SimStart,
    /// The ego's length, for the command's centre -> front bumper conversion.
    ego_length: f64,
}

impl<'a> SumoWorld<'a> {
    /// The simulation `start` describes, on `bridge` (not started yet).
    pub fn new(bridge: &'a mut Bridge, start: SimStart) -> Self {
        SumoWorld {
            bridge,
            start,
            ego_length: 0.0,
        }
    }

    fn snapshot(&mut self, state: SimState) -> Option<Snapshot> {
        let lane = state.ego?;
        let mut ego = None;
        let mut others = Vec::with_capacity(state.vehicles.len());
        for v in &state.vehicles {
            if v.id == self.start.ego_id {
                ego = Some(to_vehicle(v));
            } else {
                others.push(to_vehicle(v));
            }
        }
        let ego = ego?;
        self.ego_length = ego.length;
        Some(Snapshot {
            t: state.t,
            sumo_lane: Some(SumoLane {
                id: lane.lane_id,
                index: ego.lane,
                lateral_offset: lane.lateral_offset,
                width: lane.lane_width,
            }),
            ego,
            others,
            lane_count: lane.lane_count,
            lane_width: lane.lane_width,
            road_heading: lane.road_heading,
            collisions: state.collisions,
        })
    }
}

fn to_vehicle(v: &SumoVehicle) -> Vehicle {
    let c = sumo_to_centre(v.pose, v.length);
    Vehicle {
        id: v.id.clone(),
        x: c.x,
        y: c.y,
        psi: c.psi,
        speed: v.speed,
        lane: v.lane_index,
        length: v.length,
        width: v.width,
    }
}

impl World for SumoWorld<'_> {
    type Error = CosimError;

    fn start(&mut self) -> Result<Snapshot, CosimError> {
        let state = self.bridge.start(&self.start)?;
        self.snapshot(state).ok_or_else(|| {
            CosimError::run(
                FailureKind::Sumo,
                format!(
                    "the ego {:?} is not in the network after the insertion step",
                    self.start.ego_id
                ),
            )
        })
    }

    fn step(&mut self, command: &EgoCommand) -> Result<Option<Snapshot>, CosimError> {
        let command = match *command {
            EgoCommand::WorldDrives => None,
            EgoCommand::Pose { x, y, psi, speed } => Some(SumoCommand {
                pose: centre_to_sumo(CentrePose { x, y, psi }, self.ego_length),
                speed,
            }),
        };
        let state = self.bridge.step(command)?;
        Ok(self.snapshot(state))
    }

    fn close(&mut self) {
        self.bridge.close();
    }
}
