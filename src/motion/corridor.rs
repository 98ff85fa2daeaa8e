//! The safe corridor of Section IV-A: a constrained Delaunay triangulation (CDT) of the
//! driving region with the other vehicles as rectangular holes, a breadth-first tree
//! search over adjacent triangles (Algorithm 1) from the ego's triangle T_s to the
//! target triangle T_f, and the corridor's lower and upper bounds as functions of x.
//!
//! Two bounds (`corridor.channel`):
//!
//! **The channel** (default): the bound is the outline of the branch T_s .. T_f, as the
//! paper draws the safe area (Fig. 8b-d): at each x the lower and upper edge of the union
//! of the branch's triangles there ([`outline`]). Between two vertex abscissae no edge ends,
//! so the outline is exactly piecewise linear with samples at the vertices' x. The
//! triangulation's vertices decide its shape, so they are chosen, not left to chance:
//! - the driving region is the *lane-change funnel* ([`funnel`]), a polygon from
//!   `corridor.region_behind` behind the ego (the follower is in it) to
//!   `corridor.region_ahead` past F_p (the leader or preceding car is in it). Behind and
//!   at the ego it spans from the ego's footprint grown by `margin_lat` on the side away
//!   from the target (never past the target region's own side) to its mirror image about
//!   the target lane's centre, clipped to the manoeuvre's lanes; from the ego it narrows
//!   linearly to the target region at the target region's rear and keeps that width. So
//!   the ego's lane below it is not part of the region, and the bound rises from the ego
//!   to the target lane. For a lane keep the same construction gives the ego's grown band
//!   narrowing to its own lane's target region;
//! - its eight corners, and the four corners of every other vehicle's grown box (all of
//!   them: the follower, the leader, the preceding car), clipped to the region's
//!   rectangle, are the vertices; the region's sides and the boxes are constraint edges;
//! - the target region is the ego's grown footprint at F_p; past its rear the bound is the
//!   target region (`ahead`).
//!
//! Boxes are inserted in a fixed order (rear edge, then lower edge) and Algorithm 1 visits
//! neighbours in spade's fixed edge order, so the same scene gives the same branch whatever
//! order the world lists its vehicles in. Every channel is checked ([`check_channel`]): it
//! contains the ego, is at least the ego's width plus `margin_lat` wide, overlaps no box,
//! and reaches the target region with F_p in it; a refused channel falls back to the
//! free-space bound and `channel_refused` says why.
//!
//! **The free space** (`corridor.channel = false`, and the fallback): the region is the
//! manoeuvre's lanes from a car length behind the ego to one past F_p; vertical rays at
//! fixed x (every `sample_spacing`) against the constraint edges give, at each x, the free
//! interval the triangle sequence passes through (nearest the segment S_p F_p if several).
//! The triangles choose *which* gap, the constraint edges alone fix its bounds, so a
//! refined mesh gives the same bound; between samples the tighter neighbour holds.
//!
//! Decisions where the paper is silent:
//! - Obstacles: the axis-aligned bounding box of each other vehicle, grown by
//!   `corridor.margin_long` / `margin_lat`. Overlapping boxes are inserted with
//!   `add_constraint_and_split`, so they merge instead of panicking.
//! - Target point F_p: on the target lane's centre, with the ego's front bumper d_o
//!   behind the rear of the leader (lane change) or preceding (lane keep) vehicle, at
//!   most `corridor.max_length` ahead; `free_lookahead` ahead without such a vehicle.
//! - Eq. (10)'s r_i ([`Corridor::distances`]): on the channel the signed Euclidean
//!   distance to the bound's polyline (with its gradient in x and y); on the free-space
//!   bound the lateral distance.
//! - Time: the corridor is a snapshot, rebuilt every step (as in the paper). With
//!   `corridor.moving_target` the MPC reads it along the horizon in time
//!   ([`Corridor::bounds_at_time`]): the snapshot in the target vehicle's frame (the
//!   target region moves on with the leader), narrowed by the other vehicles' boxes moved
//!   at their own speeds. Without it, the snapshot is read as fixed in the road.

use super::{EgoState, Manoeuvre, Obstacle, Road};
use crate::params::{CorridorParams, VehicleParams};
use serde::{Deserialize, Serialize};
use spade::handles::{FixedFaceHandle, InnerTag};
use spade::{
    ConstrainedDelaunayTriangulation, Point2, PositionInTriangulation, RefinementParameters,
    Triangulation,
};
use std::collections::VecDeque;

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// Why no corridor exists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
pub enum CorridorError {
    /// The ego's position lies outside the driving region.
    #[error("the ego is off the road")]
    StartOffRoad,
    /// The ego's position is inside a grown obstacle box.
    #[error("the ego overlaps another vehicle's box")]
    StartBlocked,
    /// The target point F_p is inside a grown obstacle box.
    #[error("the target region is occupied by another vehicle")]
    TargetBlocked,
    /// Algorithm 1 found no triangle path from T_s to T_f.
    #[error("no sequence of triangles connects the ego to the target region")]
    NoPath,
    /// Somewhere the free interval is narrower than the ego's width.
    #[error("the corridor is {width:.2} m wide at x = {x:.2} m, narrower than the ego")]
    TooNarrow {
        /// Longitudinal position of the narrowest sample (m).
        x: f64,
        /// Width of the corridor there (m).
        width: f64,
    },
    /// The manoeuvre names a lane or obstacle index that does not exist.
    #[error("the manoeuvre refers to a lane or vehicle that does not exist")]
    BadManoeuvre,
    /// The CDT library refused the geometry (its message).
    #[error("triangulation failed: {0}")]
    Triangulation(String),
}

/// One vertical-ray sample of the corridor: at `x`, the ego may be between `y_low` and
/// `y_up`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoundSample {
    /// Longitudinal position of the ray (m).
    pub x: f64,
    /// Lower (right) bound of the free interval (m).
    pub y_low: f64,
    /// Upper (left) bound of the free interval (m).
    pub y_up: f64,
}

/// The safe corridor: the triangle sequence T_s .. T_f and its sampled bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corridor {
    /// S_p, the ego's position.
    pub start: [f64; 2],
    /// F_p, the target point.
    pub goal: [f64; 2],
    /// The branch of Algorithm 1's tree from T_s to T_f, as vertex triples.
    pub triangles: Vec<[[f64; 2]; 3]>,
    /// Bounds sampled by vertical rays, increasing in x, from min(S_p, F_p) to max.
    pub samples: Vec<BoundSample>,
    /// Bounds past the last sample: the target region's [y_low, y_up].
    pub ahead: [f64; 2],
    /// Number of triangles in the whole triangulation.
    pub face_count: usize,
    /// The driving region's lateral extent [y_low, y_up].
    pub band: [f64; 2],
    /// The grown boxes of the other vehicles (not clipped in x), with their speeds, for
    /// reading the corridor along the horizon ([`Corridor::bounds_at_time`]).
    pub moving: Vec<MovingBox>,
    /// Which bound `samples` hold: the branch's outline, or the free space.
    pub bound: BoundKind,
    /// Every triangle of the triangulation that lies in free space (Fig. 8's dashed mesh).
    pub mesh: Vec<[[f64; 2]; 3]>,
    /// Why the channel was not used, when `corridor.channel` asked for it and the check of
    /// [`check_channel`] refused it (the free-space bound is used instead).
    pub channel_refused: Option<String>,
}

/// Which bound a corridor carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundKind {
    /// The outline of the branch T_s .. T_f: piecewise linear, read off the triangles.
    Channel,
    /// The free interval between the constraint edges at each x (vertical rays): piecewise
    /// constant, independent of the mesh.
    FreeSpace,
}

/// A signed distance to one bound (positive inside the corridor) and its gradient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundDistance {
    /// Signed distance r (m): positive on the corridor's side of the bound.
    pub r: f64,
    /// dr/dx.
    pub dx: f64,
    /// dr/dy.
    pub dy: f64,
}

/// A grown obstacle box moving along x at `vx`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MovingBox {
    /// Rear edge of the box at t = 0 (m).
    pub x0: f64,
    /// Front edge of the box at t = 0 (m).
    pub x1: f64,
    /// Lower (right) edge of the box, clipped to the driving region (m).
    pub y0: f64,
    /// Upper (left) edge of the box, clipped to the driving region (m).
    pub y1: f64,
    /// Longitudinal speed of the box (m/s).
    pub vx: f64,
}

/// A corridor in a run trace: the same data.
pub type CorridorSummary = Corridor;

/// Inputs of a corridor build besides the scene.
#[derive(Debug, Clone, Copy)]
pub struct CorridorSettings<'a> {
    /// Corridor parameters (margins, sampling, lengths).
    pub corridor: &'a CorridorParams,
    /// Ego dimensions, for the width check and the target point.
    pub vehicle: &'a VehicleParams,
    /// d_o, clearance of the target region behind the leader/preceding vehicle.
    pub d_o: f64,
    /// Refine the mesh to triangles of at most this area (only to test mesh independence).
    pub refine_max_area: Option<f64>,
}

fn inside(b: &[f64; 4], x: f64, y: f64) -> bool {
    x > b[0] && x < b[1] && y > b[2] && y < b[3]
}

impl Corridor {
    /// Build the corridor for `manoeuvre`, or say why there is none.
    pub fn build(
        ego: &EgoState,
        obstacles: &[Obstacle],
        road: &Road,
        manoeuvre: &Manoeuvre,
        settings: &CorridorSettings<'_>,
    ) -> Result<Corridor, CorridorError> {
        let scene = CorridorScene::new(ego, obstacles, road, manoeuvre, settings)?;
        let mut refused = None;
        if settings.corridor.channel {
            match scene.channel(settings) {
                Ok(candidate) => return Ok(candidate),
                Err(why) => refused = Some(why),
            }
        }
        scene.free_space(settings, refused)
    }

    /// The bounds at `x`, `t` seconds into the horizon: the snapshot read in a frame moving
    /// at `frame_speed` (so the target region moves on with its vehicle), narrowed to the
    /// free interval left at (x, t) by the other vehicles moved at their own speeds.
    ///
    /// The snapshot chooses the gap (mesh-independently, as [`Corridor::bounds_at`]); the
    /// moved boxes keep a vehicle that is slower than the frame (a slow car ahead) from
    /// dropping out of the horizon's view. Where the chosen gap is wholly taken at (x, t),
    /// the nearest free interval is returned, so the field pushes towards free space.
    pub fn bounds_at_time(&self, x: f64, t: f64, frame_speed: f64) -> (f64, f64) {
        let (rl, ru) = self.bounds_at(x - frame_speed * t);
        // Lateral ranges occupied at (x, t), merged.
        let mut taken: Vec<(f64, f64)> = self
            .moving
            .iter()
            .filter(|b| x > b.x0 + b.vx * t && x < b.x1 + b.vx * t)
            .map(|b| (b.y0, b.y1))
            .collect();
        if taken.is_empty() {
            return (rl, ru);
        }
        taken.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut free = Vec::with_capacity(taken.len() + 1);
        let mut lo = self.band[0];
        for (a, b) in taken {
            if a > lo {
                free.push((lo, a));
            }
            lo = lo.max(b);
        }
        if self.band[1] > lo {
            free.push((lo, self.band[1]));
        }
        // The free interval overlapping the snapshot's most, else the nearest one.
        let mut best: Option<(f64, (f64, f64))> = None;
        for &(a, b) in &free {
            let overlap = ru.min(b) - rl.max(a);
            if best.is_none_or(|(o, _)| overlap > o) {
                best = Some((overlap, (a, b)));
            }
        }
        match best {
            Some((o, (a, b))) if o > 0.0 => (rl.max(a), ru.min(b)),
            Some((_, iv)) => iv,
            None => (rl, ru),
        }
    }

    /// The bounds (y_low, y_up) at `x`; past the last sample the target region's.
    ///
    /// Channel: linear between the outline's samples (at a vertical step, two samples at
    /// the same x, the tighter pair). Free space: piecewise constant, the tighter of the
    /// two neighbouring samples.
    pub fn bounds_at(&self, x: f64) -> (f64, f64) {
        let s = &self.samples;
        let last = s[s.len() - 1];
        if x > last.x {
            return (self.ahead[0], self.ahead[1]);
        }
        if x <= s[0].x || s.len() == 1 {
            return (s[0].y_low, s[0].y_up);
        }
        if self.bound == BoundKind::Channel {
            // First sample at or past x (x is inside (s[0].x, last.x]).
            let j = s.partition_point(|p| p.x < x).max(1);
            let (a, b) = (s[j - 1], s[j]);
            if b.x - a.x < 1e-12 {
                return (a.y_low.max(b.y_low), a.y_up.min(b.y_up));
            }
            let u = (x - a.x) / (b.x - a.x);
            let mut lo = a.y_low + u * (b.y_low - a.y_low);
            let mut up = a.y_up + u * (b.y_up - a.y_up);
            // A vertical step exactly at x: the tighter side.
            if let Some(c) = s
                .get(j + 1)
                .filter(|c| (c.x - b.x).abs() < 1e-12 && u >= 1.0)
            {
                lo = lo.max(c.y_low);
                up = up.min(c.y_up);
            }
            return (lo, up);
        }
        // Samples are evenly spaced: index directly.
        let step = (last.x - s[0].x) / (s.len() - 1) as f64;
        let j = (((x - s[0].x) / step).floor() as usize).min(s.len() - 2);
        let (a, b) = (s[j], s[j + 1]);
        (a.y_low.max(b.y_low), a.y_up.min(b.y_up))
    }

    /// The bound as a polyline: (x, y) vertices of the lower (`upper = false`) or upper
    /// bound, continued flat 1 km before the first sample and past the last (there at the
    /// target region's value).
    fn polyline(&self, upper: bool) -> impl Iterator<Item = [f64; 2]> + '_ {
        let s = &self.samples;
        let pick = move |p: &BoundSample| if upper { p.y_up } else { p.y_low };
        let first = s[0];
        let last = s[s.len() - 1];
        let ahead = if upper { self.ahead[1] } else { self.ahead[0] };
        std::iter::once([first.x - 1e3, pick(&first)])
            .chain(s.iter().map(move |p| [p.x, pick(p)]))
            .chain([[last.x, ahead], [last.x + 1e3, ahead]])
    }

    /// Eq. (10)'s r_low and r_up at (x, y) with their gradients: the signed distances to
    /// the lower and upper bound, positive inside.
    ///
    /// Channel: the minimum (Euclidean) distance to the bound's polyline, so a bound that
    /// rises ahead of the ego pushes it before the ego reaches it, and r depends on x.
    /// Free space: the lateral distance to the bound at x (the bound is piecewise
    /// constant, so dr/dx = 0 between samples).
    pub fn distances(&self, x: f64, y: f64) -> (BoundDistance, BoundDistance) {
        let (lo, up) = self.bounds_at(x);
        if self.bound == BoundKind::FreeSpace {
            return (
                BoundDistance {
                    r: y - lo,
                    dx: 0.0,
                    dy: 1.0,
                },
                BoundDistance {
                    r: up - y,
                    dx: 0.0,
                    dy: -1.0,
                },
            );
        }
        (
            polyline_distance(self.polyline(false), x, y, y >= lo, 1.0),
            polyline_distance(self.polyline(true), x, y, y <= up, -1.0),
        )
    }

    /// [`Corridor::distances`] `t` seconds into the horizon, read as
    /// [`Corridor::bounds_at_time`] reads the bounds: the snapshot in the frame moving at
    /// `frame_speed`; where a moved vehicle's box narrows the bound, the lateral distance
    /// to that box's edge.
    pub fn distances_at_time(
        &self,
        x: f64,
        y: f64,
        t: f64,
        frame_speed: f64,
    ) -> (BoundDistance, BoundDistance) {
        let xs = x - frame_speed * t;
        let (mut low, mut up) = self.distances(xs, y);
        if self.moving.is_empty() {
            return (low, up);
        }
        let (slo, sup) = self.bounds_at(xs);
        let (tlo, tup) = self.bounds_at_time(x, t, frame_speed);
        if tlo > slo + 1e-9 && y - tlo < low.r {
            low = BoundDistance {
                r: y - tlo,
                dx: 0.0,
                dy: 1.0,
            };
        }
        if tup < sup - 1e-9 && tup - y < up.r {
            up = BoundDistance {
                r: tup - y,
                dx: 0.0,
                dy: -1.0,
            };
        }
        (low, up)
    }
}

/// What a corridor is built from: the manoeuvre's start and target points, its driving
/// region and the other vehicles' grown boxes.
struct CorridorScene {
    /// S_p.
    start: [f64; 2],
    /// F_p.
    goal: [f64; 2],
    /// The manoeuvre's lanes' lateral extent, widened to hold the ego's centre.
    y_lo: f64,
    /// See `y_lo`.
    y_hi: f64,
    /// The target lane's lateral extent.
    target_band: [f64; 2],
    /// From S_p to F_p along x.
    x_lo: f64,
    /// See `x_lo`.
    x_hi: f64,
    /// The channel's region [x0, x1, y0, y1].
    dom: [f64; 4],
    /// The grown boxes clipped to `dom`, in the triangulation's fixed order.
    boxes: Vec<[f64; 4]>,
    /// The grown boxes with their speeds.
    moving: Vec<MovingBox>,
}

impl CorridorScene {
    /// The scene of `manoeuvre`, or why it has none: a lane or vehicle that does not
    /// exist, the ego off the road, the ego or the target point in a vehicle's box.
    fn new(
        ego: &EgoState,
        obstacles: &[Obstacle],
        road: &Road,
        manoeuvre: &Manoeuvre,
        settings: &CorridorSettings<'_>,
    ) -> Result<Self, CorridorError> {
        let cp = settings.corridor;
        let vp = settings.vehicle;
        let (lo_lane, hi_lane) = manoeuvre.lane_span();
        let target_lane = manoeuvre.target_lane();
        if hi_lane >= road.lane_count {
            return Err(CorridorError::BadManoeuvre);
        }
        if !ego.is_finite() || ego.y <= road.y_min || ego.y >= road.y_max {
            return Err(CorridorError::StartOffRoad);
        }
        // Driving region: the manoeuvre's lanes, widened to hold the ego's centre.
        let y_lo = road.lane_band(lo_lane)[0].min(ego.y - 0.5).max(road.y_min);
        let y_hi = road.lane_band(hi_lane)[1].max(ego.y + 0.5).min(road.y_max);

        let goal_y = road.lane_centre(target_lane);
        let goal_x = target_x(ego, obstacles, manoeuvre, settings)?;
        let x_lo = ego.x.min(goal_x);
        let x_hi = ego.x.max(goal_x);
        // From `region_behind` behind the ego (the follower) to `region_ahead` past the
        // target point (the leader or preceding car), so all of them are obstacles in it.
        let dom = [
            x_lo - cp.region_behind.max(vp.length),
            x_hi + cp.region_ahead.max(vp.length),
            y_lo,
            y_hi,
        ];
        let start = [ego.x, ego.y];
        let goal = [goal_x, goal_y];
        let (boxes, moving) = grown_boxes(obstacles, cp, &dom, start, goal)?;
        Ok(CorridorScene {
            start,
            goal,
            y_lo,
            y_hi,
            target_band: road.lane_band(target_lane),
            x_lo,
            x_hi,
            dom,
            boxes,
            moving,
        })
    }

    /// The channel: the outline of Algorithm 1's branch through the lane-change funnel,
    /// or why it is refused.
    fn channel(&self, settings: &CorridorSettings<'_>) -> Result<Corridor, String> {
        let cp = settings.corridor;
        let vp = settings.vehicle;
        let free = |x: f64, y: f64| !self.boxes.iter().any(|b| inside(b, x, y));
        let hw = 0.5 * vp.width + cp.margin_lat;
        let (polygon, x_end, target) =
            funnel(&self.dom, self.start, self.goal, hw, 0.5 * vp.length);
        let (face_count, triangles, mesh) =
            triangulate(&polygon, &self.boxes, settings.refine_max_area)
                .and_then(|cdt| branch_of(&cdt, self.start, self.goal, &free))
                .map_err(|e| e.to_string())?;
        let candidate = Corridor {
            start: self.start,
            goal: self.goal,
            samples: outline(&triangles, self.start, self.goal, x_end),
            triangles,
            ahead: target,
            face_count,
            band: [self.y_lo, self.y_hi],
            moving: self.moving.clone(),
            bound: BoundKind::Channel,
            mesh,
            channel_refused: None,
        };
        check_channel(&candidate, &self.boxes, vp.width + cp.margin_lat)?;
        Ok(candidate)
    }

    /// The free-space bound, with why the channel was `refused` if it was.
    fn free_space(
        self,
        settings: &CorridorSettings<'_>,
        refused: Option<String>,
    ) -> Result<Corridor, CorridorError> {
        let vp = settings.vehicle;
        // The free-space bound keeps its own region: from a car length behind the ego to
        // one past the target point (its behaviour before the channel, for comparison).
        let dom = [
            self.x_lo - vp.length,
            self.x_hi + vp.length,
            self.y_lo,
            self.y_hi,
        ];
        let boxes: Vec<[f64; 4]> = self
            .boxes
            .iter()
            .map(|b| [b[0].max(dom[0]), b[1].min(dom[1]), b[2], b[3]])
            .filter(|b| b[1] - b[0] > 1e-6)
            .collect();
        let free = |x: f64, y: f64| !boxes.iter().any(|b| inside(b, x, y));
        let rect = [
            [dom[0], dom[2]],
            [dom[1], dom[2]],
            [dom[1], dom[3]],
            [dom[0], dom[3]],
        ];
        let cdt = triangulate(&rect, &boxes, settings.refine_max_area)?;
        let (face_count, triangles, mesh) = branch_of(&cdt, self.start, self.goal, &free)?;
        let samples = self.ray_samples(&cdt, &triangles, settings)?;
        // Past the target point: the free interval at F_p within the target lane.
        let at_goal = if self.goal[0] >= self.start[0] {
            samples[samples.len() - 1]
        } else {
            samples[0]
        };
        let band = self.target_band;
        Ok(Corridor {
            start: self.start,
            goal: self.goal,
            triangles,
            samples,
            ahead: [at_goal.y_low.max(band[0]), at_goal.y_up.min(band[1])],
            face_count,
            band: [self.y_lo, self.y_hi],
            moving: self.moving,
            bound: BoundKind::FreeSpace,
            mesh,
            channel_refused: refused,
        })
    }

    /// The free-space bound's samples: vertical rays against the constraint edges, every
    /// `sample_spacing` from S_p to F_p, each the free interval `triangles` pass through.
    fn ray_samples(
        &self,
        cdt: &Cdt,
        triangles: &[[[f64; 2]; 3]],
        settings: &CorridorSettings<'_>,
    ) -> Result<Vec<BoundSample>, CorridorError> {
        let segments: Vec<[f64; 4]> = cdt
            .undirected_edges()
            .filter(|e| e.is_constraint_edge())
            .map(|e| {
                let [a, b] = e.positions();
                [a.x, a.y, b.x, b.y]
            })
            .collect();
        let (x_lo, x_hi) = (self.x_lo, self.x_hi);
        let count = ((x_hi - x_lo) / settings.corridor.sample_spacing)
            .ceil()
            .max(1.0) as usize;
        let mut samples = Vec::with_capacity(count + 1);
        for j in 0..=count {
            let x = x_lo + (x_hi - x_lo) * j as f64 / count as f64;
            let y_ref = reference_y(self.start, self.goal, x);
            let (y_low, y_up) = ray_interval(&segments, triangles, x, y_ref, self.y_lo, self.y_hi);
            if y_up - y_low < settings.vehicle.width {
                return Err(CorridorError::TooNarrow {
                    x,
                    width: y_up - y_low,
                });
            }
            samples.push(BoundSample { x, y_low, y_up });
        }
        Ok(samples)
    }
}

/// F_p's x: the ego's front bumper d_o behind the rear of the target vehicle (at most
/// `max_length` ahead), or the free look-ahead without one.
fn target_x(
    ego: &EgoState,
    obstacles: &[Obstacle],
    manoeuvre: &Manoeuvre,
    settings: &CorridorSettings<'_>,
) -> Result<f64, CorridorError> {
    let cp = settings.corridor;
    let vp = settings.vehicle;
    let goal_x = match manoeuvre.target_vehicle() {
        Some(i) => {
            let v = obstacles.get(i).ok_or(CorridorError::BadManoeuvre)?;
            (v.rear() - settings.d_o - 0.5 * vp.length).min(ego.x + cp.max_length)
        }
        None => {
            ego.x
                + cp.free_lookahead
                    .max(cp.free_lookahead_time * ego.vx)
                    .min(cp.max_length)
        }
    };
    if !goal_x.is_finite() {
        return Err(CorridorError::BadManoeuvre);
    }
    Ok(goal_x)
}

/// The other vehicles' boxes grown by the margins: clipped to `dom` (for the
/// triangulation), and with their speeds (clipped only laterally, for reading the
/// corridor in time). An ego or a target point inside one leaves no corridor.
fn grown_boxes(
    obstacles: &[Obstacle],
    cp: &CorridorParams,
    dom: &[f64; 4],
    start: [f64; 2],
    goal: [f64; 2],
) -> Result<(Vec<[f64; 4]>, Vec<MovingBox>), CorridorError> {
    let mut boxes = Vec::new();
    let mut moving = Vec::new();
    for o in obstacles {
        let b = o.bounding_box();
        let g = [
            b[0] - cp.margin_long,
            b[1] + cp.margin_long,
            b[2] - cp.margin_lat,
            b[3] + cp.margin_lat,
        ];
        if g.iter().any(|v| !v.is_finite()) {
            continue;
        }
        if inside(&g, start[0], start[1]) {
            return Err(CorridorError::StartBlocked);
        }
        if inside(&g, goal[0], goal[1]) {
            return Err(CorridorError::TargetBlocked);
        }
        let c = [
            g[0].max(dom[0]),
            g[1].min(dom[1]),
            g[2].max(dom[2]),
            g[3].min(dom[3]),
        ];
        if c[1] - c[0] > 1e-6 && c[3] - c[2] > 1e-6 {
            boxes.push(c);
        }
        let vx = o.speed * o.psi.cos();
        if c[3] - c[2] > 1e-6 && vx.is_finite() {
            moving.push(MovingBox {
                x0: g[0],
                x1: g[1],
                y0: c[2],
                y1: c[3],
                vx,
            });
        }
    }
    // Boxes in a fixed order (by rear edge, then lower edge), so the triangulation does
    // not depend on the order the world lists the vehicles in.
    boxes.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[2].total_cmp(&b[2])));
    Ok((boxes, moving))
}

/// Signed distance from (x, y) to a polyline (vertices in increasing x) and its gradient:
/// positive when `inside`; `side` (+1 lower bound, -1 upper bound) orients the gradient
/// where the point lies on the polyline.
fn polyline_distance(
    vertices: impl Iterator<Item = [f64; 2]>,
    x: f64,
    y: f64,
    inside: bool,
    side: f64,
) -> BoundDistance {
    let mut best = (f64::INFINITY, [0.0, 0.0], [0.0, side]);
    let mut prev: Option<[f64; 2]> = None;
    for b in vertices {
        if let Some(a) = prev {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let u = if len2 > 0.0 {
                (((x - a[0]) * dx + (y - a[1]) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [a[0] + u * dx, a[1] + u * dy];
            let d2 = (x - q[0]).powi(2) + (y - q[1]).powi(2);
            if d2 < best.0 {
                // The segment's normal towards the corridor (for a point on it).
                let len = len2.sqrt().max(1e-12);
                let n = [-dy / len * side, dx / len * side];
                best = (d2, q, n);
            }
        }
        prev = Some(b);
    }
    let (d2, q, n) = best;
    let d = d2.sqrt();
    let sign = if inside { 1.0 } else { -1.0 };
    let (gx, gy) = if d > 1e-9 {
        (sign * (x - q[0]) / d, sign * (y - q[1]) / d)
    } else {
        (n[0], n[1])
    };
    BoundDistance {
        r: sign * d,
        dx: gx,
        dy: gy,
    }
}

/// The point of the segment S_p F_p at x (clamped to its ends).
fn reference_y(start: [f64; 2], goal: [f64; 2], x: f64) -> f64 {
    if (goal[0] - start[0]).abs() < 1e-12 {
        return start[1];
    }
    let u = ((x - start[0]) / (goal[0] - start[0])).clamp(0.0, 1.0);
    start[1] + u * (goal[1] - start[1])
}

/// The outline of the branch: at each x, the lower and upper edge of the union of the
/// branch's triangles there (the connected part the segment S_p F_p passes through, else
/// the nearest), from S_p to `x_end` (the target region's rear).
///
/// Between two consecutive vertex abscissae no triangle edge ends, so each triangle's
/// slice, and the union's edges, are linear: the outline is exact with samples at the
/// vertices' x (two samples at one x where the union steps vertically).
fn outline(
    branch: &[[[f64; 2]; 3]],
    start: [f64; 2],
    goal: [f64; 2],
    x_end: f64,
) -> Vec<BoundSample> {
    let (x_from, x_to) = (start[0].min(x_end), start[0].max(x_end));
    let mut xs: Vec<f64> = branch
        .iter()
        .flat_map(|t| t.iter().map(|p| p[0]))
        .filter(|x| *x > x_from && *x < x_to)
        .chain([x_from, x_to])
        .collect();
    xs.sort_by(|a, b| a.total_cmp(b));
    xs.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut out: Vec<BoundSample> = Vec::with_capacity(2 * xs.len());
    for w in xs.windows(2) {
        let (a, b) = (w[0], w[1]);
        let m = 0.5 * (a + b);
        let mut slices: Vec<(f64, f64, usize)> = branch
            .iter()
            .enumerate()
            .filter_map(|(i, t)| triangle_slice(t, m).map(|(lo, hi)| (lo, hi, i)))
            .filter(|s| s.1 - s.0 > 1e-9)
            .collect();
        if slices.is_empty() {
            continue;
        }
        slices.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.2.cmp(&q.2)));
        // Connected parts: (lowest slice, highest slice) of each run of touching slices.
        let mut parts: Vec<(usize, usize, f64, f64)> = Vec::new();
        for (k, s) in slices.iter().enumerate() {
            match parts.last_mut() {
                Some(p) if s.0 <= p.3 + 1e-7 => {
                    if s.1 > p.3 {
                        p.1 = k;
                        p.3 = s.1;
                    }
                }
                _ => parts.push((k, k, s.0, s.1)),
            }
        }
        let y_ref = reference_y(start, goal, m);
        let gap = |p: &(usize, usize, f64, f64)| (p.2 - y_ref).max(y_ref - p.3).max(0.0);
        let part = parts
            .iter()
            .min_by(|p, q| gap(p).total_cmp(&gap(q)))
            .expect("at least one slice");
        let (t_lo, t_hi) = (&branch[slices[part.0].2], &branch[slices[part.1].2]);
        for x in [a, b] {
            let lo = triangle_slice(t_lo, x).map_or(part.2, |s| s.0);
            let up = triangle_slice(t_hi, x).map_or(part.3, |s| s.1);
            let sample = BoundSample {
                x,
                y_low: lo,
                y_up: up,
            };
            let same = out.last().is_some_and(|p| {
                (p.x - x).abs() < 1e-9 && (p.y_low - lo).abs() < 1e-9 && (p.y_up - up).abs() < 1e-9
            });
            if !same {
                out.push(sample);
            }
        }
    }
    if out.is_empty() {
        // S_p and F_p at one x: the slice of the first triangle there.
        let (lo, up) = branch
            .first()
            .and_then(|t| triangle_slice(t, x_from))
            .unwrap_or((start[1], start[1]));
        out.push(BoundSample {
            x: x_from,
            y_low: lo,
            y_up: up,
        });
    }
    out
}

/// Check a channel: it contains S_p, is at least `need` wide from S_p to F_p, overlaps no
/// (grown, clipped) vehicle box, and reaches the target region (`c.ahead`, which it holds
/// past its last sample) with F_p in it; or why the channel is refused.
pub fn check_channel(c: &Corridor, boxes: &[[f64; 4]], need: f64) -> Result<(), String> {
    let (lo, up) = c.bounds_at(c.start[0]);
    if !(lo < c.start[1] && c.start[1] < up) {
        return Err(format!(
            "the channel [{lo:.2}, {up:.2}] at the ego does not contain it (y = {:.2})",
            c.start[1]
        ));
    }
    // Every sample and every midpoint between samples (the outline is linear between).
    let s = &c.samples;
    let probes = s
        .iter()
        .map(|p| p.x)
        .chain(s.windows(2).map(|w| 0.5 * (w[0].x + w[1].x)));
    for x in probes {
        let (lo, up) = c.bounds_at(x);
        if up - lo < need - 1e-9 {
            return Err(format!(
                "the channel is {:.2} m wide at x = {x:.2}, less than {need:.2} m",
                up - lo
            ));
        }
        for b in boxes {
            if x > b[0] + 1e-9 && x < b[1] - 1e-9 && lo < b[3] - 1e-9 && up > b[2] + 1e-9 {
                return Err(format!(
                    "the channel [{lo:.2}, {up:.2}] at x = {x:.2} overlaps a vehicle's box"
                ));
            }
        }
    }
    let end = s[s.len() - 1];
    let overlap = end.y_up.min(c.ahead[1]) - end.y_low.max(c.ahead[0]);
    if overlap < need - 1e-9 || !(c.ahead[0] < c.goal[1] && c.goal[1] < c.ahead[1]) {
        return Err(format!(
            "the channel [{:.2}, {:.2}] at x = {:.2} does not reach the target region [{:.2}, {:.2}]",
            end.y_low, end.y_up, end.x, c.ahead[0], c.ahead[1]
        ));
    }
    Ok(())
}

/// The channel's driving region for a manoeuvre from `start` to `goal` (the lane-change
/// funnel), as a counter-clockwise polygon inside the rectangle `dom`.
///
/// Behind and at the ego its lateral extent is [f0, c0]; from the ego it narrows linearly
/// to the target region [goal_y - hw, goal_y + hw] at the target region's rear (half a car,
/// `half_length`, before F_p) and keeps that width to the region's end. f0 is the ego's
/// grown side away from the target, y_e -+ hw, but no farther across than the target
/// region's side, so the funnel never follows the ego past the target lane's centre; c0
/// mirrors f0 about goal_y. Both are clipped to `dom`. For a lane keep (goal_y = y_e)
/// the funnel is the ego's grown footprint's band narrowing to the target region: the
/// same construction.
fn funnel(
    dom: &[f64; 4],
    start: [f64; 2],
    goal: [f64; 2],
    hw: f64,
    half_length: f64,
) -> (Vec<[f64; 2]>, f64, [f64; 2]) {
    let (x_e, y_e) = (start[0], start[1]);
    let (_, y_t) = (goal[0], goal[1]);
    // The near side of the funnel (below the ego for a change to the left).
    let (f0, c0) = if y_t >= y_e {
        let f0 = (y_e - hw).min(y_t - hw);
        (f0, 2.0 * y_t - f0)
    } else {
        let c0 = (y_e + hw).max(y_t + hw);
        (2.0 * y_t - c0, c0)
    };
    let clip = |y: f64| y.clamp(dom[2], dom[3]);
    let (f0, c0) = (clip(f0), clip(c0));
    let (ft, ct) = (clip(y_t - hw), clip(y_t + hw));
    let x_r = (goal[0] - half_length).max(x_e + 1.0).min(dom[1] - 1e-3);
    let x_s = x_e.min(x_r - 1e-3).max(dom[0] + 1e-3);
    let polygon = vec![
        [dom[0], f0],
        [x_s, f0],
        [x_r, ft],
        [dom[1], ft],
        [dom[1], ct],
        [x_r, ct],
        [x_s, c0],
        [dom[0], c0],
    ];
    (polygon, x_r, [ft, ct])
}

/// A CDT of `region` (a closed polygon of constraint edges) with the vehicles' boxes as
/// constraint rectangles, optionally refined.
fn triangulate(
    region: &[[f64; 2]],
    boxes: &[[f64; 4]],
    refine_max_area: Option<f64>,
) -> Result<Cdt, CorridorError> {
    let mut cdt = Cdt::new();
    insert_polygon(&mut cdt, region)?;
    for b in boxes {
        insert_rectangle(&mut cdt, b)?;
    }
    if let Some(area) = refine_max_area {
        cdt.refine(
            RefinementParameters::<f64>::new()
                .with_max_allowed_area(area)
                .keep_constraint_edges()
                .with_max_additional_vertices(20_000),
        );
    }
    Ok(cdt)
}

/// Algorithm 1's branch from T_s to T_f, the free mesh (every face
/// reachable from T_s without crossing a constraint edge) and the number of faces.
#[allow(clippy::type_complexity)]
fn branch_of(
    cdt: &Cdt,
    start: [f64; 2],
    goal: [f64; 2],
    free: &dyn Fn(f64, f64) -> bool,
) -> Result<(usize, Vec<[[f64; 2]; 3]>, Vec<[[f64; 2]; 3]>), CorridorError> {
    let t_s = locate_free_face(cdt, start[0], start[1], free).ok_or(CorridorError::NoPath)?;
    let t_f = locate_free_face(cdt, goal[0], goal[1], free).ok_or(CorridorError::NoPath)?;
    let branch = tree_search(cdt, t_s, t_f).ok_or(CorridorError::NoPath)?;
    let corners = |f: FixedFaceHandle<InnerTag>| cdt.face(f).positions().map(|p| [p.x, p.y]);
    let triangles = branch.iter().map(|&f| corners(f)).collect();
    let mesh = reachable(cdt, t_s).into_iter().map(corners).collect();
    Ok((cdt.num_inner_faces(), triangles, mesh))
}

/// Every inner face reachable from `t_s` across non-constraint edges, in visiting order.
fn reachable(cdt: &Cdt, t_s: FixedFaceHandle<InnerTag>) -> Vec<FixedFaceHandle<InnerTag>> {
    let mut seen = vec![false; cdt.num_all_faces()];
    seen[t_s.index()] = true;
    let mut out = vec![t_s];
    let mut k = 0;
    while k < out.len() {
        let f = out[k];
        k += 1;
        for e in cdt.face(f).adjacent_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            if let Some(c) = e.rev().face().as_inner() {
                let c = c.fix();
                if !seen[c.index()] {
                    seen[c.index()] = true;
                    out.push(c);
                }
            }
        }
    }
    out
}

/// Insert a closed polygon as constraint edges.
fn insert_polygon(cdt: &mut Cdt, corners: &[[f64; 2]]) -> Result<(), CorridorError> {
    let mut handles = Vec::with_capacity(corners.len());
    for c in corners {
        let h = cdt
            .insert(Point2::new(c[0], c[1]))
            .map_err(|e| CorridorError::Triangulation(format!("{e:?}")))?;
        handles.push(h);
    }
    for k in 0..handles.len() {
        let (a, b) = (handles[k], handles[(k + 1) % handles.len()]);
        if a != b {
            cdt.add_constraint_and_split(a, b, |p| p);
        }
    }
    Ok(())
}

/// Insert an axis-aligned rectangle [x0, x1, y0, y1] as four constraint edges.
fn insert_rectangle(cdt: &mut Cdt, r: &[f64; 4]) -> Result<(), CorridorError> {
    insert_polygon(
        cdt,
        &[[r[0], r[2]], [r[1], r[2]], [r[1], r[3]], [r[0], r[3]]],
    )
}

/// The inner face containing (x, y) that lies in free space (for a point on an edge or a
/// vertex, an adjacent face whose centre is free).
fn locate_free_face(
    cdt: &Cdt,
    x: f64,
    y: f64,
    free: &dyn Fn(f64, f64) -> bool,
) -> Option<FixedFaceHandle<InnerTag>> {
    let candidates: Vec<FixedFaceHandle<InnerTag>> = match cdt.locate(Point2::new(x, y)) {
        PositionInTriangulation::OnFace(f) => vec![f],
        PositionInTriangulation::OnEdge(e) => {
            let e = cdt.directed_edge(e);
            [e.face().as_inner(), e.rev().face().as_inner()]
                .into_iter()
                .flatten()
                .map(|f| f.fix())
                .collect()
        }
        PositionInTriangulation::OnVertex(v) => cdt
            .vertex(v)
            .out_edges()
            .filter_map(|e| e.face().as_inner())
            .map(|f| f.fix())
            .collect(),
        _ => Vec::new(),
    };
    candidates.into_iter().find(|&f| {
        let c = cdt.face(f).center();
        free(c.x, c.y)
    })
}

/// Algorithm 1: grow a breadth-first tree from T_s over adjacent triangles, never across a
/// constraint edge, until T_f is reached; return the branch T_s .. T_f.
///
/// The paper's adjacency matrix M is implicit in the triangulation: the neighbours of a
/// face are the faces across its three edges.
fn tree_search(
    cdt: &Cdt,
    t_s: FixedFaceHandle<InnerTag>,
    t_f: FixedFaceHandle<InnerTag>,
) -> Option<Vec<FixedFaceHandle<InnerTag>>> {
    let n = cdt.num_all_faces();
    // parent[i]: the father node of face i in the tree; usize::MAX when not inserted.
    let mut parent = vec![usize::MAX; n];
    let mut handle: Vec<Option<FixedFaceHandle<InnerTag>>> = vec![None; n];
    parent[t_s.index()] = t_s.index();
    handle[t_s.index()] = Some(t_s);
    let mut search = VecDeque::from([t_s]);
    while let Some(far) = search.pop_front() {
        if far == t_f {
            break;
        }
        for e in cdt.face(far).adjacent_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            if let Some(child) = e.rev().face().as_inner() {
                let c = child.fix();
                if parent[c.index()] == usize::MAX {
                    parent[c.index()] = far.index();
                    handle[c.index()] = Some(c);
                    search.push_back(c);
                }
            }
        }
    }
    if parent[t_f.index()] == usize::MAX {
        return None;
    }
    let mut branch = vec![t_f];
    let mut i = t_f.index();
    while i != t_s.index() {
        i = parent[i];
        branch.push(handle[i].expect("inserted faces have handles"));
    }
    branch.reverse();
    Some(branch)
}

/// The y-extent of the vertical line at `x` inside a triangle, if it crosses it.
fn triangle_slice(t: &[[f64; 2]; 3], x: f64) -> Option<(f64, f64)> {
    let mut ys = Vec::with_capacity(3);
    for k in 0..3 {
        let (a, b) = (t[k], t[(k + 1) % 3]);
        let (xa, xb) = (a[0].min(b[0]), a[0].max(b[0]));
        if x < xa || x > xb {
            continue;
        }
        if xb - xa < 1e-12 {
            ys.push(a[1]);
            ys.push(b[1]);
        } else {
            let s = (x - a[0]) / (b[0] - a[0]);
            ys.push(a[1] + s * (b[1] - a[1]));
        }
    }
    if ys.is_empty() {
        return None;
    }
    let lo = ys.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    Some((lo, hi))
}

/// The free interval at `x` that the triangle sequence passes through.
fn ray_interval(
    segments: &[[f64; 4]],
    triangles: &[[[f64; 2]; 3]],
    x: f64,
    y_ref: f64,
    y_lo: f64,
    y_hi: f64,
) -> (f64, f64) {
    // Crossings of the ray with the constraint edges (the region's own edges included).
    let mut ys = vec![y_lo, y_hi];
    for s in segments {
        let (xa, xb) = (s[0].min(s[2]), s[0].max(s[2]));
        if x < xa || x > xb {
            continue;
        }
        if xb - xa < 1e-12 {
            ys.push(s[1]);
            ys.push(s[3]);
        } else {
            let t = (x - s[0]) / (s[2] - s[0]);
            ys.push(s[1] + t * (s[3] - s[1]));
        }
    }
    ys.retain(|y| *y >= y_lo && *y <= y_hi);
    ys.sort_by(|a, b| a.total_cmp(b));
    ys.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    // Intervals the triangles pass through, scored by distance to the reference point.
    let mut best: Option<(f64, (f64, f64))> = None;
    for t in triangles {
        let Some((lo, hi)) = triangle_slice(t, x) else {
            continue;
        };
        if hi - lo < 1e-9 {
            // The ray only touches a vertex: no evidence which side the sequence is on.
            continue;
        }
        let mid = 0.5 * (lo + hi);
        let k = ys.partition_point(|y| *y <= mid);
        if k == 0 || k >= ys.len() {
            continue;
        }
        let iv = (ys[k - 1], ys[k]);
        let d = if y_ref < iv.0 {
            iv.0 - y_ref
        } else if y_ref > iv.1 {
            y_ref - iv.1
        } else {
            0.0
        };
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, iv));
        }
    }
    best.map(|(_, iv)| iv).unwrap_or((y_lo, y_lo))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::test_world::{table_ii, table_ii_index};

    fn build(
        ego: &EgoState,
        obstacles: &[Obstacle],
        road: &Road,
        m: &Manoeuvre,
        refine: Option<f64>,
    ) -> Result<Corridor, CorridorError> {
        // These tests are about the free-space bound; the channel has its own below.
        let cp = CorridorParams {
            channel: false,
            ..CorridorParams::default()
        };
        let vp = VehicleParams::default();
        let s = CorridorSettings {
            corridor: &cp,
            vehicle: &vp,
            d_o: 2.0,
            refine_max_area: refine,
        };
        Corridor::build(ego, obstacles, road, m, &s)
    }

    fn lane_change() -> Manoeuvre {
        Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(table_ii_index::LEADER),
        }
    }

    fn grown(o: &Obstacle) -> [f64; 4] {
        let cp = CorridorParams::default();
        let b = o.bounding_box();
        [
            b[0] - cp.margin_long,
            b[1] + cp.margin_long,
            b[2] - cp.margin_lat,
            b[3] + cp.margin_lat,
        ]
    }

    /// Every triangle lies outside every grown box (centroid and edge midpoints), and no
    /// sampled interval overlaps a box present at its x.
    fn assert_avoids(c: &Corridor, obstacles: &[Obstacle]) {
        for t in &c.triangles {
            let mut probes = vec![[
                (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0,
            ]];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                probes.push([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
            }
            for o in obstacles {
                let g = grown(o);
                for p in &probes {
                    assert!(!inside(&g, p[0], p[1]), "triangle {t:?} enters box {g:?}");
                }
            }
        }
        for s in &c.samples {
            assert!(s.y_low < s.y_up);
            for o in obstacles {
                let g = grown(o);
                if s.x > g[0] && s.x < g[1] {
                    let overlaps = s.y_low < g[3] - 1e-9 && s.y_up > g[2] + 1e-9;
                    assert!(!overlaps, "sample {s:?} overlaps box {g:?}");
                }
            }
        }
    }

    #[test]
    fn table_ii_lane_change_corridor_reaches_behind_the_leader() {
        let sc = table_ii(13.0, 4.5, 1.8);
        let c = build(&sc.ego, &sc.others, &sc.road, &lane_change(), None).unwrap();
        // Leader's rear at 2.25 + 5 = 7.25; front bumper 2 m behind it: centre at 3.0.
        assert!((c.goal[0] - 3.0).abs() < 1e-12 && c.goal[1] == 3.5);
        assert!(!c.triangles.is_empty());
        assert_avoids(&c, &sc.others);
        // Between the ego and the target point nothing is in the way: the whole road.
        for s in &c.samples {
            assert_eq!((s.y_low, s.y_up), (-1.75, 5.25));
        }
        // Past the target point the corridor is the target lane.
        assert_eq!(c.bounds_at(10.0), (1.75, 5.25));
        // The sequence starts at the ego and ends at the target.
        let contains = |t: &[[f64; 2]; 3], p: [f64; 2]| {
            let s = |a: [f64; 2], b: [f64; 2]| {
                (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
            };
            let d = [s(t[0], t[1]), s(t[1], t[2]), s(t[2], t[0])];
            d.iter().all(|v| *v >= -1e-9) || d.iter().all(|v| *v <= 1e-9)
        };
        assert!(contains(&c.triangles[0], c.start));
        assert!(contains(c.triangles.last().unwrap(), c.goal));
    }

    #[test]
    fn corridor_goes_round_an_obstacle_and_its_bounds_exclude_it() {
        // Lane change with a slow car 10 m ahead in the ego's lane and the leader 40 m
        // ahead in the target lane: the target point is past the slow car, so the corridor
        // must leave the ego's lane beside it.
        let road = Road::straight(3.5, 2);
        let ego = EgoState::straight(0.0, 0.0, 13.0);
        let others = vec![
            Obstacle::along_road(15.0, 0.0, 4.5, 1.8, 10.0),
            Obstacle::along_road(50.0, 3.5, 4.5, 1.8, 14.0),
        ];
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(1),
        };
        let c = build(&ego, &others, &road, &m, None).unwrap();
        assert_avoids(&c, &others);
        // Beside the slow car the corridor is the gap above it (its box ends at 0.9 + 0.2).
        let (lo, up) = c.bounds_at(15.0);
        assert!((lo - 1.1).abs() < 1e-9 && up == 5.25, "{lo} {up}");
        // Before it, the whole road.
        assert_eq!(c.bounds_at(5.0), (-1.75, 5.25));
    }

    #[test]
    fn reading_in_time_moves_the_target_region_and_the_other_cars() {
        // Lane change past a slow (5 m/s) car 10 m ahead; the leader (14 m/s) far ahead.
        let road = Road::straight(3.5, 2);
        let ego = EgoState::straight(0.0, 0.0, 13.0);
        let others = vec![
            Obstacle::along_road(15.0, 0.0, 4.5, 1.8, 5.0),
            Obstacle::along_road(50.0, 3.5, 4.5, 1.8, 14.0),
        ];
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(1),
        };
        let c = build(&ego, &others, &road, &m, None).unwrap();
        // At t = 0 the reading in time is the snapshot.
        for x in [0.0, 5.0, 12.0, 15.0, 20.0, 40.0] {
            assert_eq!(c.bounds_at_time(x, 0.0, 14.0), c.bounds_at(x), "x {x}");
        }
        // 0.5 s on, the slow car's box spans 14.25 .. 20.75: at x = 14.5 the snapshot (read
        // at 14.5 - 7 = 7.5 m, before the car) is the whole road, the moved car is not.
        assert_eq!(c.bounds_at(7.5), (-1.75, 5.25));
        let (lo, up) = c.bounds_at_time(14.5, 0.5, 14.0);
        assert!((lo - 1.1).abs() < 1e-9 && up == 5.25, "{lo} {up}");
        // Where the car has left (x = 12.5 < 14.25), the road is free again.
        assert_eq!(c.bounds_at_time(12.5, 0.5, 14.0), (-1.75, 5.25));
        // Table II: the leader moves 7 m on in 0.5 s, so x = 6.5 is clear in both lanes,
        // and the target region (3 m ahead now) is 10 m ahead then.
        let sc = table_ii(13.0, 4.5, 1.8);
        let c = build(&sc.ego, &sc.others, &sc.road, &lane_change(), None).unwrap();
        assert_eq!(c.bounds_at_time(6.5, 0.5, 14.0), (-1.75, 5.25));
        assert_eq!(c.bounds_at_time(10.5, 0.5, 14.0), (1.75, 5.25));
        // Read as a fixed snapshot, x = 6.5 is past the target point: the target lane.
        assert_eq!(c.bounds_at(6.5), (1.75, 5.25));
    }

    #[test]
    fn blocked_target_region_is_reported() {
        let sc = table_ii(13.0, 4.5, 1.8);
        let mut others = sc.others.clone();
        // A car parked on the target point (x = 3, y = 3.5).
        others.push(Obstacle::along_road(3.0, 3.5, 4.5, 1.8, 13.0));
        let err = build(&sc.ego, &others, &sc.road, &lane_change(), None).unwrap_err();
        assert_eq!(err, CorridorError::TargetBlocked);
    }

    #[test]
    fn a_gap_narrower_than_the_ego_is_no_corridor() {
        // Two cars side by side across both lanes between the ego and the target point:
        // the only opening (1.1 .. 2.4 m) is narrower than the 1.8 m ego.
        let road = Road::straight(3.5, 2);
        let ego = EgoState::straight(0.0, 0.0, 13.0);
        let others = vec![
            Obstacle::along_road(15.0, 0.0, 4.5, 1.8, 10.0),
            Obstacle::along_road(15.0, 3.5, 4.5, 1.8, 10.0),
            Obstacle::along_road(50.0, 3.5, 4.5, 1.8, 14.0),
        ];
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(2),
        };
        let err = build(&ego, &others, &road, &m, None).unwrap_err();
        assert!(matches!(err, CorridorError::TooNarrow { .. }), "{err:?}");
        // With the two cars overlapping (a wall across the road) there is no path at all.
        let wall = vec![
            Obstacle::along_road(15.0, 0.0, 4.5, 3.6, 10.0),
            Obstacle::along_road(15.5, 3.5, 4.5, 3.6, 10.0),
            Obstacle::along_road(50.0, 3.5, 4.5, 1.8, 14.0),
        ];
        let err = build(&ego, &wall, &road, &m, None).unwrap_err();
        assert_eq!(err, CorridorError::NoPath);
    }

    #[test]
    fn an_ego_inside_a_box_or_off_the_road_has_no_corridor() {
        let sc = table_ii(13.0, 4.5, 1.8);
        let mut others = sc.others.clone();
        others.push(Obstacle::along_road(0.5, 0.3, 4.5, 1.8, 13.0));
        let err = build(&sc.ego, &others, &sc.road, &lane_change(), None).unwrap_err();
        assert_eq!(err, CorridorError::StartBlocked);
        let off = EgoState::straight(0.0, -3.0, 13.0);
        let err = build(&off, &sc.others, &sc.road, &lane_change(), None).unwrap_err();
        assert_eq!(err, CorridorError::StartOffRoad);
    }

    #[test]
    fn refined_and_unrefined_meshes_give_the_same_bounds() {
        let road = Road::straight(3.5, 2);
        let ego = EgoState::straight(0.0, 0.0, 13.0);
        let others = vec![
            Obstacle::along_road(15.0, 0.0, 4.5, 1.8, 10.0),
            Obstacle::along_road(28.0, 0.2, 4.5, 1.8, 10.0),
            Obstacle::along_road(50.0, 3.5, 4.5, 1.8, 14.0),
            Obstacle::along_road(-20.0, 3.5, 4.5, 1.8, 12.0),
        ];
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(2),
        };
        let coarse = build(&ego, &others, &road, &m, None).unwrap();
        let fine = build(&ego, &others, &road, &m, Some(1.0)).unwrap();
        assert!(
            fine.face_count > 3 * coarse.face_count,
            "{} vs {}",
            fine.face_count,
            coarse.face_count
        );
        assert_ne!(fine.triangles.len(), coarse.triangles.len());
        assert_eq!(coarse.samples.len(), fine.samples.len());
        for (a, b) in coarse.samples.iter().zip(&fine.samples) {
            assert_eq!(a.x, b.x);
            assert!((a.y_low - b.y_low).abs() < 1e-9, "{a:?} vs {b:?}");
            assert!((a.y_up - b.y_up).abs() < 1e-9, "{a:?} vs {b:?}");
        }
        assert_eq!(coarse.ahead, fine.ahead);
        assert_avoids(&fine, &others);
    }

    #[test]
    fn overlapping_and_edge_crossing_boxes_do_not_panic() {
        let road = Road::straight(3.5, 2);
        let ego = EgoState::straight(0.0, 0.0, 13.0);
        let others = vec![
            // Overlapping pair in the target lane, one sticking out over the road edge.
            Obstacle::along_road(20.0, 3.5, 4.5, 1.8, 10.0),
            Obstacle::along_road(22.0, 4.8, 4.5, 1.8, 10.0),
            // A rotated car straddling the lane line.
            Obstacle {
                x: 30.0,
                y: 1.75,
                psi: 0.4,
                length: 4.5,
                width: 1.8,
                speed: 10.0,
                accel: 0.0,
            },
        ];
        let m = Manoeuvre::LaneKeep {
            lane: 0,
            preceding: Some(2),
        };
        let c = build(&ego, &others, &road, &m, None).unwrap();
        assert_avoids(&c, &others);
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: None,
        };
        // Whatever the answer, it is an answer, and a found corridor avoids the boxes.
        if let Ok(c) = build(&ego, &others, &road, &m, None) {
            assert_avoids(&c, &others);
        }
    }

    fn build_channel(
        ego: &EgoState,
        obstacles: &[Obstacle],
        road: &Road,
        m: &Manoeuvre,
    ) -> Result<Corridor, CorridorError> {
        let cp = CorridorParams::default();
        let vp = VehicleParams::default();
        let s = CorridorSettings {
            corridor: &cp,
            vehicle: &vp,
            d_o: 2.0,
            refine_max_area: None,
        };
        Corridor::build(ego, obstacles, road, m, &s)
    }

    /// The Table II geometry part-way to the decision: the leader 12 m ahead, the
    /// follower 27 m behind, the preceding car 31 m ahead.
    fn mid_scene() -> (Road, EgoState, Vec<Obstacle>) {
        (
            Road::straight(3.5, 2),
            EgoState::straight(35.0, 0.0, 13.0),
            vec![
                Obstacle::along_road(66.0, 0.0, 4.5, 1.8, 10.0),
                Obstacle::along_road(47.0, 3.5, 4.5, 1.8, 14.0),
                Obstacle::along_road(8.0, 3.5, 4.5, 1.8, 12.0),
            ],
        )
    }

    #[test]
    fn the_channel_is_the_branch_outline_through_the_funnel() {
        let (road, ego, others) = mid_scene();
        let c = build_channel(&ego, &others, &road, &lane_change()).unwrap();
        assert_eq!(c.bound, BoundKind::Channel, "{:?}", c.channel_refused);
        assert_avoids(&c, &others);
        // F_p: 2 m + half a car behind the leader's rear (47 - 2.25).
        assert!((c.goal[0] - 40.5).abs() < 1e-9);
        // At the ego: from its grown side (0 - 0.9 - 0.2) up; at the target region's rear
        // (F_p - 2.25) the target region [3.5 -+ 1.1]; linear in between.
        assert_eq!(c.bounds_at(35.0).0, -1.1);
        let (lo, up) = c.bounds_at(38.25);
        assert!(
            (lo - 2.4).abs() < 1e-9 && (up - 4.6).abs() < 1e-9,
            "{lo} {up}"
        );
        let (mid, _) = c.bounds_at(0.5 * (35.0 + 38.25));
        assert!((mid - 0.5 * (-1.1 + 2.4)).abs() < 1e-9, "{mid}");
        assert_eq!(c.ahead, [2.4, 4.6]);
        assert_eq!(c.bounds_at(45.0), (2.4, 4.6));
        // Every branch triangle is a mesh triangle, and the follower and the preceding car
        // are holes of the region (the mesh goes round the follower's box).
        for t in &c.triangles {
            assert!(c.mesh.contains(t));
        }
        assert!(c.mesh.len() > c.triangles.len());
        assert!(c.mesh.iter().flatten().any(|p| (p[0] - 11.25).abs() < 1e-9));
        // The same scene listed in another order gives the same channel.
        let mut shuffled = others.clone();
        shuffled.rotate_left(1);
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(0),
        };
        let d = build_channel(&ego, &shuffled, &road, &m).unwrap();
        assert_eq!(c.samples, d.samples);
        assert_eq!(c.triangles, d.triangles);
    }

    #[test]
    fn the_distance_to_the_channel_and_its_gradient_match_finite_differences() {
        let (road, ego, others) = mid_scene();
        let c = build_channel(&ego, &others, &road, &lane_change()).unwrap();
        for &(x, y) in &[
            (35.0, 0.0),
            (36.0, 0.5),
            (37.5, 2.0),
            (34.0, -0.5),
            (36.5, -1.0),
        ] {
            let (lo, up) = c.distances(x, y);
            let e = 1e-6;
            let num = |f: &dyn Fn(f64, f64) -> f64| {
                (
                    (f(x + e, y) - f(x - e, y)) / (2.0 * e),
                    (f(x, y + e) - f(x, y - e)) / (2.0 * e),
                )
            };
            let (lx, ly) = num(&|x, y| c.distances(x, y).0.r);
            let (ux, uy) = num(&|x, y| c.distances(x, y).1.r);
            for (a, b) in [(lo.dx, lx), (lo.dy, ly), (up.dx, ux), (up.dy, uy)] {
                assert!((a - b).abs() < 1e-5, "({x}, {y}): {a} vs {b}");
            }
            // Inside, the distance to a sloped bound is at most the lateral one.
            let (blo, _) = c.bounds_at(x);
            if y > blo {
                assert!(lo.r <= y - blo + 1e-12);
            }
        }
        // Below the bound the distance is negative and still points back in.
        let (lo, _) = c.distances(37.0, -1.0);
        assert!(lo.r < 0.0 && lo.dy > 0.0, "{lo:?}");
    }

    #[test]
    fn a_refused_channel_falls_back_to_the_free_space_bound_and_says_why() {
        // A car in the target lane beside the ego's front, drifting to the left, leaves the
        // funnel narrower than the ego plus its margin where it reaches the target region:
        // the channel is refused, the free-space bound is used.
        let (road, ego, mut others) = mid_scene();
        others.push(Obstacle::along_road(36.0, 4.3, 4.5, 1.8, 13.0));
        let c = build_channel(&ego, &others, &road, &lane_change()).unwrap();
        assert_eq!(c.bound, BoundKind::FreeSpace);
        let why = c.channel_refused.as_deref().unwrap();
        assert!(why.contains("channel"), "{why}");
        assert_avoids(&c, &others);
    }

    #[test]
    fn lane_keep_corridor_is_the_own_lane() {
        let sc = table_ii(13.0, 4.5, 1.8);
        let m = Manoeuvre::LaneKeep {
            lane: 0,
            preceding: Some(table_ii_index::PRECEDING),
        };
        let c = build(&sc.ego, &sc.others, &sc.road, &m, None).unwrap();
        // Preceding's rear at 2.25 + 35 = 37.25: target centre at 37.25 - 2 - 2.25 = 33.
        assert!((c.goal[0] - 33.0).abs() < 1e-12 && c.goal[1] == 0.0);
        for s in &c.samples {
            assert_eq!((s.y_low, s.y_up), (-1.75, 1.75));
        }
        assert_avoids(&c, &sc.others);
    }
}
