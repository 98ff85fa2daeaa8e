//! The safe corridor of Section IV-A: a constrained Delaunay triangulation (CDT) of the
//! driving region with the other vehicles as rectangular holes, a breadth-first tree
//! search over adjacent triangles (Algorithm 1) from the ego's triangle T_s to the
//! target triangle T_f, and the corridor's lower and upper bounds as functions of x.
//!
//! Decisions where the paper is silent:
//! - Driving region: the lanes the manoeuvre may use (its own lane for a lane keep, both
//!   lanes for a lane change), widened to contain the ego, never past the road edges;
//!   from just behind the ego to just past the target point.
//! - Obstacles: the axis-aligned bounding box of each other vehicle, grown by
//!   `corridor.margin_long` / `margin_lat`, clipped to the driving region. Overlapping
//!   boxes are inserted with `add_constraint_and_split`, so they merge instead of panicking.
//! - Target point F_p: on the target lane's centre, with the ego's front bumper d_o
//!   behind the rear of the leader (lane change) or preceding (lane keep) vehicle, at
//!   most `corridor.max_length` ahead; `free_lookahead` ahead without such a vehicle.
//! - Bounds: the paper reads them off the outline of the triangle sequence, which depends
//!   on the mesh. We cast vertical rays at fixed x (every `sample_spacing`) against the
//!   constraint edges; at each x the corridor is the free interval that the triangle
//!   sequence passes through (nearest the segment S_p F_p if it passes through several).
//!   The triangles thus choose *which* gap; the constraint edges alone fix its bounds,
//!   so a refined mesh gives the same corridor. Between samples the tighter neighbour
//!   holds (the bounds are piecewise constant and conservative).
//! - Past the target point (the prediction usually runs beyond it): the free interval at
//!   F_p intersected with the target lane, i.e. the target region itself; before the
//!   ego, the first sample.
//! - A corridor narrower than the ego's width anywhere is reported missing.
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
        let goal_x = match manoeuvre.target_vehicle() {
            Some(i) => {
                let v = obstacles.get(i).ok_or(CorridorError::BadManoeuvre)?;
                (v.rear() - settings.d_o - 0.5 * vp.length).min(ego.x + cp.max_length)
            }
            None => ego.x + cp.free_lookahead,
        };
        if !goal_x.is_finite() {
            return Err(CorridorError::BadManoeuvre);
        }
        let x_lo = ego.x.min(goal_x);
        let x_hi = ego.x.max(goal_x);
        let dom = [x_lo - vp.length, x_hi + vp.length, y_lo, y_hi];

        // Obstacle boxes, grown by the margins and clipped to the region.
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
            if inside(&g, ego.x, ego.y) {
                return Err(CorridorError::StartBlocked);
            }
            if inside(&g, goal_x, goal_y) {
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

        let mut cdt = Cdt::new();
        insert_rectangle(&mut cdt, &dom)?;
        for b in &boxes {
            insert_rectangle(&mut cdt, b)?;
        }
        if let Some(area) = settings.refine_max_area {
            cdt.refine(
                RefinementParameters::<f64>::new()
                    .with_max_allowed_area(area)
                    .keep_constraint_edges()
                    .with_max_additional_vertices(20_000),
            );
        }

        let free = |x: f64, y: f64| !boxes.iter().any(|b| inside(b, x, y));
        let t_s = locate_free_face(&cdt, ego.x, ego.y, &free).ok_or(CorridorError::NoPath)?;
        let t_f = locate_free_face(&cdt, goal_x, goal_y, &free).ok_or(CorridorError::NoPath)?;
        let branch = tree_search(&cdt, t_s, t_f).ok_or(CorridorError::NoPath)?;
        let triangles: Vec<[[f64; 2]; 3]> = branch
            .iter()
            .map(|&f| cdt.face(f).positions().map(|p| [p.x, p.y]))
            .collect();

        // Vertical rays against the constraint edges.
        let segments: Vec<[f64; 4]> = cdt
            .undirected_edges()
            .filter(|e| e.is_constraint_edge())
            .map(|e| {
                let [a, b] = e.positions();
                [a.x, a.y, b.x, b.y]
            })
            .collect();
        let count = ((x_hi - x_lo) / cp.sample_spacing).ceil().max(1.0) as usize;
        let mut samples = Vec::with_capacity(count + 1);
        for j in 0..=count {
            let x = x_lo + (x_hi - x_lo) * j as f64 / count as f64;
            let t = if x_hi > x_lo {
                (x - ego.x) / (goal_x - ego.x)
            } else {
                0.0
            };
            let y_ref = ego.y + t * (goal_y - ego.y);
            let (y_low, y_up) = ray_interval(&segments, &triangles, x, y_ref, y_lo, y_hi);
            if y_up - y_low < vp.width {
                return Err(CorridorError::TooNarrow {
                    x,
                    width: y_up - y_low,
                });
            }
            samples.push(BoundSample { x, y_low, y_up });
        }
        // Past the target point: the free interval at F_p within the target lane.
        let at_goal = if goal_x >= ego.x {
            samples[samples.len() - 1]
        } else {
            samples[0]
        };
        let band = road.lane_band(target_lane);
        let ahead = [at_goal.y_low.max(band[0]), at_goal.y_up.min(band[1])];

        Ok(Corridor {
            start: [ego.x, ego.y],
            goal: [goal_x, goal_y],
            triangles,
            samples,
            ahead,
            face_count: cdt.num_inner_faces(),
            band: [y_lo, y_hi],
            moving,
        })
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

    /// The bounds (y_low, y_up) at `x`: piecewise constant, the tighter of the two
    /// neighbouring samples; past the last sample the target region's.
    pub fn bounds_at(&self, x: f64) -> (f64, f64) {
        let s = &self.samples;
        let last = s[s.len() - 1];
        if x > last.x {
            return (self.ahead[0], self.ahead[1]);
        }
        if x <= s[0].x || s.len() == 1 {
            return (s[0].y_low, s[0].y_up);
        }
        // Samples are evenly spaced: index directly.
        let step = (last.x - s[0].x) / (s.len() - 1) as f64;
        let j = (((x - s[0].x) / step).floor() as usize).min(s.len() - 2);
        let (a, b) = (s[j], s[j + 1]);
        (a.y_low.max(b.y_low), a.y_up.min(b.y_up))
    }
}

/// Insert an axis-aligned rectangle [x0, x1, y0, y1] as four constraint edges.
fn insert_rectangle(cdt: &mut Cdt, r: &[f64; 4]) -> Result<(), CorridorError> {
    let corners = [[r[0], r[2]], [r[1], r[2]], [r[1], r[3]], [r[0], r[3]]];
    let mut handles = Vec::with_capacity(4);
    for c in corners {
        let h = cdt
            .insert(Point2::new(c[0], c[1]))
            .map_err(|e| CorridorError::Triangulation(format!("{e:?}")))?;
        handles.push(h);
    }
    for k in 0..4 {
        let (a, b) = (handles[k], handles[(k + 1) % 4]);
        if a != b {
            cdt.add_constraint_and_split(a, b, |p| p);
        }
    }
    Ok(())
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
        let cp = CorridorParams::default();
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
