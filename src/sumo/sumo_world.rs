//! SUMO as a [`World`]: the bridge's SUMO-frame state converted into lcsim's frame
//! ([`super::frames`]), and the ego's command converted back into `moveToXY`.

use super::bridge::Bridge;
use super::frames::{centre_to_sumo, sumo_to_centre, CentrePose};
use super::sim::{
    JoinedEgo, SimStart, SimState, SumoCommand, SumoEgoLane, SumoRouteEdge, SumoVehicle,
};
use super::{CosimError, FailureKind};
use crate::geometry::Vehicle;
use crate::motion::ControllerKind;
use crate::record::SumoLane;
use crate::road::{LaneSection, LaneShape, ReferenceLine, RoadError, RoadLayout};
use crate::world::{EgoCommand, FleetMarks, FleetView, Snapshot, World};
use std::collections::HashMap;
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

/// The road frame of a route (see [`crate::road`]): on each edge the reference line runs
/// along the lane border that SUMO's connections from the previous edge carry it to (the
/// left border of the leftmost lane on the first edge), the edges' borders joined straight
/// across the junctions between them; one lane section per edge, with its lanes' bands and
/// which of them lead on along the route.
///
/// Limits, stated rather than guessed around: the lanes of one edge must share a width
/// (SUMO allows per-lane widths; lcsim takes the leftmost lane's and refuses a spread of
/// more than 0.5 m); lane permissions are not read (a bus or emergency lane counts as a
/// lane).
pub fn road_layout(route: &[SumoRouteEdge]) -> Result<RoadLayout, RoadError> {
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut starts = Vec::new();
    let mut lanes = Vec::new();
    let mut first_band: Option<i32> = None;
    let mut previous: Option<(&SumoRouteEdge, ReferenceLine)> = None;
    for (k, edge) in route.iter().enumerate() {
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
        let band = match &previous {
            None => -(edge.lanes.len() as i32),
            Some((prev, prev_border)) => {
                let prev_band = first_band.expect("set with the previous edge");
                next_first_band(prev, prev_band, prev_border, edge)?
            }
        };
        first_band = Some(band);
        let border = band_border(edge, band)?;
        let last = k + 1 == route.len();
        starts.push(LaneSection {
            edge: edge.id.clone(),
            s_start: 0.0,
            lane_count: edge.lanes.len(),
            lane_width: left.width,
            first_band: Some(band),
            leads_on: if last {
                Vec::new()
            } else {
                edge.lanes.iter().map(|l| !l.links.is_empty()).collect()
            },
            off_route: if last {
                Vec::new()
            } else {
                edge.lanes.iter().map(|l| l.off_route).collect()
            },
            lane_ends: Vec::new(),
            speed_limit: edge
                .lanes
                .iter()
                .map(|l| l.speed_limit)
                .filter(|v| *v > 0.0)
                .reduce(f64::max),
        });
        append_joined(&mut points, border.points());
        lanes.extend(edge.lanes.iter().map(|l| LaneShape {
            id: l.id.clone(),
            index: l.index,
            width: l.width,
            shape: l.shape.clone(),
        }));
        previous = Some((edge, border));
    }
    let reference = ReferenceLine::new(&points)?;
    let mut sections = starts;
    let mut borders = Vec::with_capacity(route.len());
    for (edge, sec) in route.iter().zip(&sections) {
        borders.push(band_border(edge, sec.first_band())?.points()[0]);
    }
    for (k, (sec, first)) in sections.iter_mut().zip(borders).enumerate() {
        sec.s_start = if k == 0 {
            0.0
        } else {
            reference.project(first[0], first[1]).s
        };
    }
    for (edge, sec) in route.iter().zip(sections.iter_mut()) {
        sec.lane_ends = edge
            .lanes
            .iter()
            .map(|l| {
                let end = l.shape.last().expect("a lane shape has two points");
                reference.project(end[0], end[1]).s
            })
            .collect();
    }
    Ok(RoadLayout {
        // SUMO's vehicles arrive where their route's last edge ends (arrivalPos's default),
        // and the reference line ends with that edge's border.
        route_end: Some(reference.length()),
        reference,
        sections,
        curvature_half_window: crate::road::CURVATURE_HALF_WINDOW_M,
        lanes,
    })
}

/// The border of `edge` at band offset 0 when its lane 0 is band `first_band`: the border
/// below lane `-first_band` (it may lie beside the edge, a whole number of lanes out).
fn band_border(edge: &SumoRouteEdge, first_band: i32) -> Result<ReferenceLine, RoadError> {
    let n = edge.lanes.len() as i32;
    let border = -first_band;
    let lane = &edge.lanes[border.clamp(0, n - 1) as usize];
    let offset = (border - lane.index as i32) as f64 - 0.5;
    ReferenceLine::new(&lane.shape)?.offset(offset * lane.width)
}

/// The band of `next`'s lane 0, given `prev`'s (lane 0 at `prev_band`, reference border
/// `prev_border`): a lane and the lane SUMO connects it to are the same band. The shift
/// most of `prev`'s connections into `next` make decides (a diverge connects one lane to
/// two; an on-ramp's merge connects the ending lane sideways); a tie, or an edge with no
/// connection into `next`, is decided by geometry: the border of `next` that starts
/// nearest to where `prev`'s reference border ends.
fn next_first_band(
    prev: &SumoRouteEdge,
    prev_band: i32,
    prev_border: &ReferenceLine,
    next: &SumoRouteEdge,
) -> Result<i32, RoadError> {
    let mut votes: Vec<(i32, usize)> = Vec::new();
    for lane in &prev.lanes {
        for &to in &lane.links {
            // band(prev, i) = band(next, j)  =>  next's first band = prev's + i - j
            let candidate = prev_band + lane.index as i32 - to as i32;
            match votes.iter_mut().find(|(b, _)| *b == candidate) {
                Some((_, n)) => *n += 1,
                None => votes.push((candidate, 1)),
            }
        }
    }
    let end = *prev_border.points().last().expect("two points at least");
    let distance = |band: i32| -> Result<f64, RoadError> {
        let start = band_border(next, band)?.points()[0];
        Ok((start[0] - end[0]).hypot(start[1] - end[1]))
    };
    let most = votes.iter().map(|v| v.1).max();
    let candidates: Vec<i32> = match most {
        Some(most) => votes.iter().filter(|v| v.1 == most).map(|v| v.0).collect(),
        None => (0..=next.lanes.len() as i32).map(|b| -b).collect(),
    };
    let mut best: Option<(i32, f64)> = None;
    for band in candidates {
        let d = distance(band)?;
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((band, d));
        }
    }
    Ok(best.expect("one candidate at least").0)
}

/// One SUMO simulation on a loaded bridge.
pub struct SumoWorld<'a> {
    bridge: &'a mut Bridge,
    start: SimStart,
    /// The ego's length, for the command's centre -> front bumper conversion.
    ego_length: f64,
    /// The road along the ego's route, built at the start.
    road: Option<Arc<RoadLayout>>,
    /// The edges of the ego's route.
    route_edges: Vec<String>,
    /// SUMO's time when the ego departed and lcsim took it over (s): the run's clock
    /// starts there, so snapshots count from it.
    takeover: f64,
    /// Each fleet ego's road, built when it departed.
    fleet_roads: HashMap<String, FleetRoad>,
    /// The state after the last step (or the start), which the fleet's snapshots are views
    /// of.
    last: Option<SimState>,
    /// The fleet's commands for the next step, in SUMO's frame.
    pending: Vec<(String, SumoCommand)>,
}

/// A fleet ego's road: its route's frame and edges, its length, and what its files say of
/// its driver.
struct FleetRoad {
    road: Arc<RoadLayout>,
    edges: Vec<String>,
    length: f64,
    marks: FleetMarks,
}

/// The driver params a joined fleet ego's files give it; a value lcsim cannot read fails
/// the run as a configuration error naming the vehicle (the user's files are at fault).
fn fleet_marks(joined: &JoinedEgo) -> Result<FleetMarks, CosimError> {
    let id = &joined.id;
    let refuse = |m: String| CosimError::run(FailureKind::Config, format!("vehicle {id:?}: {m}"));
    let controller = match &joined.controller {
        None => None,
        Some(name) => Some(ControllerKind::from_name(name).ok_or_else(|| {
            refuse(format!(
                "lcsim.controller {name:?} is not one of lcsim's controllers (cdt-apf-mpc, apf-mpc)"
            ))
        })?),
    };
    let rho_e = match &joined.rho_e {
        None => None,
        Some(v) => Some(FleetMarks::parse_rho(v).map_err(refuse)?),
    };
    let lane_rule = match &joined.lane_rule {
        None => None,
        Some(v) => Some(FleetMarks::parse_lane_rule(v).map_err(refuse)?),
    };
    Ok(FleetMarks {
        controller,
        rho_e,
        lane_rule,
    })
}

impl<'a> SumoWorld<'a> {
    /// The simulation `start` describes, on `bridge` (not started yet).
    pub fn new(bridge: &'a mut Bridge, start: SimStart) -> Self {
        SumoWorld {
            bridge,
            start,
            ego_length: 0.0,
            road: None,
            route_edges: Vec::new(),
            takeover: 0.0,
            fleet_roads: HashMap::new(),
            last: None,
            pending: Vec::new(),
        }
    }

    /// The ego's snapshot of `state` (None once it has left), keeping `state` for the
    /// fleet's views; the roads of the fleet egos that joined in it are built here.
    fn snapshot(&mut self, mut state: SimState) -> Result<Option<Snapshot>, CosimError> {
        state.t -= self.takeover;
        for c in &mut state.collisions {
            c.t -= self.takeover;
        }
        for joined in std::mem::take(&mut state.joined) {
            let marks = fleet_marks(&joined)?;
            let JoinedEgo { id, route, .. } = joined;
            let road = road_layout(&route).map_err(|e| {
                CosimError::run(
                    FailureKind::Config,
                    format!("the route of fleet ego {id:?} cannot be driven by lcsim: {e}"),
                )
            })?;
            let length = state
                .vehicles
                .iter()
                .find(|v| v.id == id)
                .map_or(0.0, |v| v.length);
            let edges = route.iter().map(|e| e.id.clone()).collect();
            self.fleet_roads.insert(
                id,
                FleetRoad {
                    road: Arc::new(road),
                    edges,
                    length,
                    marks,
                },
            );
        }
        let view = match (&state.ego, self.road.clone()) {
            (Some(lane), Some(road)) => view_of(&state, &self.start.ego_id, lane, road),
            _ => None,
        };
        if let Some(ego) = &view {
            self.ego_length = ego.ego.length;
        }
        self.last = Some(state);
        Ok(view)
    }
}

/// The world as vehicle `id` (an ego or a fleet ego, on `lane`) sees it: itself, everyone
/// else, and its own road.
fn view_of(
    state: &SimState,
    id: &str,
    lane: &SumoEgoLane,
    road: Arc<RoadLayout>,
) -> Option<Snapshot> {
    let mut ego = None;
    let mut others = Vec::with_capacity(state.vehicles.len());
    for v in &state.vehicles {
        if v.id == id {
            ego = Some(to_vehicle(v));
        } else {
            others.push(to_vehicle(v));
        }
    }
    let ego = ego?;
    Some(Snapshot {
        t: state.t,
        sumo_lane: Some(SumoLane {
            id: lane.lane_id.clone(),
            index: ego.lane,
            lateral_offset: lane.lateral_offset,
            width: lane.lane_width,
        }),
        ego_desired_speed: Some(lane.desired_speed),
        ego,
        others,
        road,
        collisions: state.collisions.clone(),
    })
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

/// Refuse a lane off `route` for a vehicle lcsim placed: lcsim's frame is the route's, so
/// an ego placed on an edge off it (past a diverge it did not take) has left the road it
/// drives, which ends the run.
fn check_on_route(who: &str, lane: &SumoEgoLane, route: &[String]) -> Result<(), CosimError> {
    let edge = crate::record::edge_of_lane(&lane.lane_id);
    match edge.filter(|e| !route.iter().any(|r| r == e)) {
        Some(edge) => Err(CosimError::run(
            FailureKind::Driver,
            format!(
                "{who} left its route: it is on lane {}, and edge {edge} is not on its route \
                 ({})",
                lane.lane_id,
                route.join(" ")
            ),
        )),
        None => Ok(()),
    }
}

impl World for SumoWorld<'_> {
    type Error = CosimError;

    fn start(&mut self) -> Result<Snapshot, CosimError> {
        let (state, route) = self.bridge.start(&self.start)?;
        self.takeover = state.t;
        let road = road_layout(&route).map_err(|e| {
            CosimError::run(
                FailureKind::Config,
                format!("the ego's route cannot be driven by lcsim: {e}"),
            )
        })?;
        self.road = Some(Arc::new(road));
        self.route_edges = route.iter().map(|e| e.id.clone()).collect();
        self.snapshot(state)?.ok_or_else(|| {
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
        let fleet = std::mem::take(&mut self.pending);
        let state = self.bridge.step(command, &fleet)?;
        if let (true, Some(lane)) = (command.is_some(), &state.ego) {
            check_on_route("the ego", lane, &self.route_edges)?;
        }
        for (id, lane) in &state.fleet {
            if let Some(road) = self.fleet_roads.get(id) {
                if fleet.iter().any(|(moved, _)| moved == id) {
                    check_on_route(&format!("fleet ego {id:?}"), lane, &road.edges)?;
                }
            }
        }
        self.snapshot(state)
    }

    fn close(&mut self) {
        self.bridge.close();
    }

    fn takeover_time(&self) -> Option<f64> {
        Some(self.takeover)
    }

    fn time_left(&self) -> Option<f64> {
        self.start.end.map(|end| end - self.takeover)
    }

    fn fleet(&self) -> Vec<FleetView> {
        let Some(state) = &self.last else {
            return Vec::new();
        };
        state
            .fleet
            .iter()
            .filter_map(|(id, lane)| {
                let road = self.fleet_roads.get(id)?;
                Some(FleetView {
                    snapshot: view_of(state, id, lane, road.road.clone())?,
                    marks: road.marks,
                })
            })
            .collect()
    }

    fn command_fleet(&mut self, commands: Vec<(String, EgoCommand)>) {
        self.pending = commands
            .into_iter()
            .filter_map(|(id, command)| match command {
                EgoCommand::WorldDrives => None,
                EgoCommand::Pose { x, y, psi, speed } => {
                    let length = self.fleet_roads.get(&id)?.length;
                    let pose = centre_to_sumo(CentrePose { x, y, psi }, length);
                    Some((id, SumoCommand { pose, speed }))
                }
            })
            .collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::LaneEndKind;
    use crate::sumo::sim::SumoRouteLane;

    /// An edge along +x from `x0` to `x1` with lanes centred on `ys` (rightmost first),
    /// 3.2 m wide, each lane's links to the next edge given.
    fn edge(id: &str, x0: f64, x1: f64, ys: &[f64], links: &[&[usize]]) -> SumoRouteEdge {
        SumoRouteEdge {
            id: id.into(),
            lanes: ys
                .iter()
                .enumerate()
                .map(|(i, &y)| SumoRouteLane {
                    id: format!("{id}_{i}"),
                    index: i,
                    width: 3.2,
                    shape: vec![[x0, y], [x1, y]],
                    links: links.get(i).map_or(Vec::new(), |l| l.to_vec()),
                    off_route: false,
                    speed_limit: 33.33,
                })
                .collect(),
        }
    }

    /// The lane layout of netconvert's `--ramps.guess` on a two-lane motorway, as a route
    /// from the on-ramp to the off-ramp: ramp -> acceleration lane edge -> main line ->
    /// deceleration lane edge -> exit ramp, with SUMO's connections between them.
    fn ramp_to_exit() -> Vec<SumoRouteEdge> {
        let mut off = edge("off", 500.0, 600.0, &[-8.0, -4.8, -1.6], &[&[0]]);
        off.lanes[1].off_route = true;
        off.lanes[2].off_route = true;
        vec![
            edge("ramp", 0.0, 98.0, &[-8.0], &[&[0]]),
            edge("ao", 100.0, 198.0, &[-8.0, -4.8, -1.6], &[&[], &[0], &[1]]),
            edge("main", 200.0, 498.0, &[-4.8, -1.6], &[&[0, 1], &[2]]),
            off,
            edge("exit", 602.0, 800.0, &[-8.0], &[]),
        ]
    }

    #[test]
    fn the_frame_follows_the_connections_from_ramp_to_exit_without_a_jump() {
        let road = road_layout(&ramp_to_exit()).unwrap();
        let bands: Vec<i32> = road.sections.iter().map(|s| s.first_band()).collect();
        assert_eq!(bands, vec![-1, -1, 0, -1, -1]);
        // The reference line stays on y = -6.4 from the ramp to the exit: d does not jump.
        for x in [50.0, 150.0, 300.0, 550.0, 700.0] {
            let p = road.to_road(x, -8.0, 0.0);
            assert!((p.d + 1.6).abs() < 1e-9, "x = {x}: {p:?}");
        }
        // Each SUMO lane is the band the connections make it.
        let lane_at = |x: f64, y: f64| {
            let p = road.to_road(x, y, 0.0);
            road.lane_of(p.s, p.d)
        };
        assert_eq!(lane_at(50.0, -8.0), 0);
        assert_eq!(lane_at(150.0, -8.0), 0);
        assert_eq!(lane_at(150.0, -1.6), 2);
        assert_eq!(lane_at(300.0, -4.8), 0);
        assert_eq!(lane_at(300.0, -1.6), 1);
        assert_eq!(lane_at(550.0, -4.8), 1);
    }

    #[test]
    fn the_route_says_which_lanes_to_leave_and_by_when() {
        let road = road_layout(&ramp_to_exit()).unwrap();
        let s = |x: f64, y: f64| road.to_road(x, y, 0.0).s;
        // On the acceleration lane: left onto the main line now, right to the exit later.
        let r = road.route_lanes(s(120.0, -8.0), 0);
        assert_eq!((r.changes, r.toward), (2, Some(1)));
        assert_eq!(r.kind, Some(LaneEndKind::AccelerationLane));
        let main_s = s(300.0, -1.6);
        // On the main line's left lane: two changes to the right by the exit.
        let r = road.route_lanes(main_s, 1);
        assert_eq!((r.changes, r.toward), (2, Some(0)));
        assert_eq!(r.kind, Some(LaneEndKind::Route));
        // It ends where its lane's centre line ends, before the junction to the exit.
        assert!(
            (r.lane_end.unwrap() - (s(600.0, -1.6) - main_s)).abs() < 0.5,
            "{r:?}"
        );
        // In its right lane: one change, but the deceleration lane has not begun yet.
        let r = road.route_lanes(main_s, 0);
        assert_eq!((r.changes, r.toward), (1, None));
        // On the deceleration lane's edge, lane 1: one change right, lane 0 serves.
        let off_s = s(520.0, -4.8);
        assert_eq!(road.route_lanes(off_s, 1).toward, Some(0));
        assert_eq!(road.route_lanes(off_s, 0).changes, 0);
    }

    #[test]
    fn an_acceleration_lane_is_told_apart_from_a_lane_drop() {
        let route = ramp_to_exit();
        let road = road_layout(&route[..3]).unwrap();
        let r = road.route_lanes(road.to_road(120.0, -8.0, 0.0).s, 0);
        assert_eq!((r.changes, r.toward), (1, Some(1)));
        assert_eq!(r.kind, Some(LaneEndKind::AccelerationLane));
        assert!((r.lane_end.unwrap() - 80.0).abs() < 2.5, "{r:?}");
        // A right-hand lane drop on a three-lane road: lane 0 merges into lane 0.
        let drop = vec![
            edge("a", 0.0, 298.0, &[-8.0, -4.8, -1.6], &[&[0], &[0], &[1]]),
            edge("b", 300.0, 600.0, &[-4.8, -1.6], &[]),
        ];
        let road = road_layout(&drop).unwrap();
        assert_eq!(
            road.sections[1].first_band(),
            -2,
            "the left border carries on"
        );
        let r = road.route_lanes(100.0, 0);
        assert_eq!(
            (r.changes, r.toward, r.kind),
            (1, Some(1), Some(LaneEndKind::LaneEnds))
        );
        // A left-hand lane drop: the reference moves to the lane below the dropped one.
        let drop = vec![
            edge("a", 0.0, 298.0, &[-8.0, -4.8, -1.6], &[&[0], &[1], &[1]]),
            edge("b", 300.0, 600.0, &[-8.0, -4.8], &[]),
        ];
        let road = road_layout(&drop).unwrap();
        let p = road.to_road(450.0, -4.8, 0.0);
        assert!((p.d - road.to_road(150.0, -4.8, 0.0).d).abs() < 1e-9);
        let r = road.route_lanes(100.0, 2);
        assert_eq!(
            (r.changes, r.toward, r.kind),
            (1, Some(1), Some(LaneEndKind::LaneEnds))
        );
    }
}
