//! SUMO as a [`World`]: the bridge's SUMO-frame state converted into lcsim's frame
//! ([`super::frames`]), and the ego's command converted back into `moveToXY`.

use super::bridge::Bridge;
use super::frames::{centre_to_sumo, sumo_to_centre, CentrePose};
use super::sim::{SimStart, SimState, SumoCommand, SumoRouteEdge, SumoVehicle};
use super::{CosimError, FailureKind};
use crate::geometry::Vehicle;
use crate::record::SumoLane;
use crate::road::{LaneSection, LaneShape, ReferenceLine, RoadError, RoadLayout};
use crate::world::{EgoCommand, Snapshot, World};
use std::sync::Arc;

/// Append `next` to the polyline `line`, dropping the points of `next` that do not lie at
/// least [`JOIN_MIN_STEP_M`] ahead of `line`'s end along its last direction: netconvert
/// shortens edges at junctions, so one edge's border may start a few millimetres behind the
/// previous one's end, and that backward stub would twist the frame.
fn append_joined(line: &mut Vec<[f64; 2]>, next: &[[f64; 2]]) {
    let mut rest = next;
    if let [.., a, b] = line.as_slice() {
        let (a, b) = (*a, *b);
        let dir = [b[0] - a[0], b[1] - a[1]];
        let len = dir[0].hypot(dir[1]);
        while let Some(p) = rest.first() {
            let ahead = ((p[0] - b[0]) * dir[0] + (p[1] - b[1]) * dir[1]) / len;
            if ahead >= JOIN_MIN_STEP_M {
                break;
            }
            rest = &rest[1..];
        }
    }
    line.extend_from_slice(rest);
}

/// The shortest step from one edge's border into the next one's (m).
const JOIN_MIN_STEP_M: f64 = 0.5;

/// The road frame of a route (see [`crate::road`]): the reference line is the left border
/// of each edge's leftmost lane, the edges' borders joined straight across the junctions
/// between them; one lane section per edge.
///
/// Limits, stated rather than guessed around: the lanes of one edge must share a width
/// (SUMO allows per-lane widths; lcsim takes the leftmost lane's and refuses a spread of
/// more than 0.5 m); lane permissions are not read (a bus or emergency lane counts as a
/// lane).
pub fn road_layout(route: &[SumoRouteEdge]) -> Result<RoadLayout, RoadError> {
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut starts = Vec::new();
    let mut lanes = Vec::new();
    for edge in route {
        let Some(left) = edge.lanes.last() else {
            return Err(RoadError(format!("edge {} has no lanes", edge.id)));
        };
        let (lo, hi) = edge
            .lanes
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), l| {
                (lo.min(l.width), hi.max(l.width))
            });
        if hi - lo > 0.5 {
            return Err(RoadError(format!(
                "the lanes of edge {} have widths from {lo} m to {hi} m; lcsim needs one width per edge",
                edge.id
            )));
        }
        let border = ReferenceLine::new(&left.shape)?.offset(0.5 * left.width)?;
        starts.push((
            edge.id.clone(),
            border.points()[0],
            edge.lanes.len(),
            left.width,
        ));
        append_joined(&mut points, border.points());
        lanes.extend(edge.lanes.iter().map(|l| LaneShape {
            id: l.id.clone(),
            index: l.index,
            width: l.width,
            shape: l.shape.clone(),
        }));
    }
    let reference = ReferenceLine::new(&points)?;
    let sections = starts
        .into_iter()
        .enumerate()
        .map(|(k, (edge, first, lane_count, lane_width))| LaneSection {
            edge,
            s_start: if k == 0 {
                0.0
            } else {
                reference.project(first[0], first[1]).s
            },
            lane_count,
            lane_width,
        })
        .collect();
    Ok(RoadLayout {
        reference,
        sections,
        curvature_half_window: crate::road::CURVATURE_HALF_WINDOW_M,
        lanes,
    })
}

/// One SUMO simulation on a loaded bridge.
pub struct SumoWorld<'a> {
    bridge: &'a mut Bridge,
    start: SimStart,
    /// The ego's length, for the command's centre -> front bumper conversion.
    ego_length: f64,
    /// The road along the ego's route, built at the start.
    road: Option<Arc<RoadLayout>>,
}

impl<'a> SumoWorld<'a> {
    /// The simulation `start` describes, on `bridge` (not started yet).
    pub fn new(bridge: &'a mut Bridge, start: SimStart) -> Self {
        SumoWorld {
            bridge,
            start,
            ego_length: 0.0,
            road: None,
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
        let road = self.road.clone()?;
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
            road,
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
        let (state, route) = self.bridge.start(&self.start)?;
        let road = road_layout(&route).map_err(|e| {
            CosimError::run(
                FailureKind::Config,
                format!("the ego's route cannot be driven by lcsim: {e}"),
            )
        })?;
        self.road = Some(Arc::new(road));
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
