//! The road's own frame: a curvilinear (Frenet) frame along the ego's route, and the lane
//! layout in it.
//!
//! The decision and motion cores work on a straight road ([`Road`]: lanes are bands of `y`,
//! the road runs along `+x`). On a SUMO network that straight road is the route *unrolled*:
//! `x` is `s`, the distance along a reference line, and `y` is `d`, the signed offset from it
//! (positive to the left).
//!
//! **Bands.** The reference line runs along one lane border of each edge of the route, joined
//! across junctions, and the lanes are numbered by *band*: band `k` is `d` in
//! `[k w, (k + 1) w]` for the edge's lane width `w`, and lane `i` of an edge is band
//! `first_band + i` ([`LaneSection::first_band`]). Which border carries the line on each
//! edge follows SUMO's connections between the route's consecutive edges (see
//! `sumo::sumo_world::road_layout`): a lane and the lane it connects to are the same band, so
//! `d` does not jump where lanes are added, dropped or split on either side (an on-ramp's
//! lane becomes the acceleration lane, the main line's lanes keep their bands past it, a
//! diverge keeps the bands of the lanes the route follows). On a plain motorway the line is
//! the left border of the leftmost lane, where netconvert draws an edge with its default
//! `spreadType="right"`: lane `i` of `n` is then band `i - n`.
//!
//! A lane *leads on* when SUMO connects it to the route's next edge; a lane that does not
//! (an acceleration lane, a lane that turns off the route) ends with its edge. Together with
//! the bands this says, for each lane, how far it can be driven along the route and how many
//! lane changes the route still needs ([`RoadLayout::route_lanes`]), the strategic input that
//! SUMO's LC2013 takes from `getBestLanes`.
//!
//! The frame is exact and invertible: each vertex of the reference polyline carries a miter
//! normal (the bisector, scaled so that the offset lines stay parallel to their segments), and
//! a point at fraction `t` of a segment with offset `d` is
//! `(1 - t) (p_i + d n_i) + t (p_i+1 + d n_i+1)`. Within a segment's sector `d` is the
//! perpendicular distance to the segment; across vertices the frame is continuous (no gap or
//! fold for `|d|` below the radius of the bend), so a pose round-trips network <-> road
//! coordinates to rounding error, also on a bend.

use serde::{Deserialize, Serialize};

/// A straight road along +x: `lane_count` lanes of `lane_width` between `y_min` (the right
/// edge) and `y_max` (the left edge), lane 0 the rightmost, and the curvature of the real road
/// at the ego (the motion core's prediction runs on it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Road {
    /// Right road edge, m.
    pub y_min: f64,
    /// Left road edge, m.
    pub y_max: f64,
    /// Lane width, m.
    pub lane_width: f64,
    /// Number of lanes.
    pub lane_count: usize,
    /// Curvature of the reference line at the ego (1/m, positive when the road turns left).
    pub curvature: f64,
}

impl Road {
    /// `lane_count` lanes of `lane_width`, lane 0 centred on y = 0, no curvature: the frame of
    /// the cores' own tests.
    pub fn straight(lane_width: f64, lane_count: usize) -> Self {
        let y_min = -0.5 * lane_width;
        Self {
            y_min,
            y_max: y_min + lane_width * lane_count as f64,
            lane_width,
            lane_count,
            curvature: 0.0,
        }
    }

    /// Centre line of a lane.
    pub fn lane_centre(&self, lane: usize) -> f64 {
        self.y_min + (lane as f64 + 0.5) * self.lane_width
    }

    /// [right edge, left edge] of a lane.
    pub fn lane_band(&self, lane: usize) -> [f64; 2] {
        let lo = self.y_min + lane as f64 * self.lane_width;
        [lo, lo + self.lane_width]
    }

    /// The lane containing y, or None when y is more than `tolerance` (m) beside the road:
    /// a vehicle on another road (a ramp before it joins) is in none of this road's lanes.
    pub fn lane_at(&self, y: f64, tolerance: f64) -> Option<usize> {
        (y >= self.y_min - tolerance && y <= self.y_max + tolerance).then(|| self.lane_of(y))
    }

    /// The lane containing y (clamped to the road).
    pub fn lane_of(&self, y: f64) -> usize {
        let k = ((y - self.y_min) / self.lane_width).floor();
        if k.is_nan() || k < 0.0 {
            0
        } else {
            (k as usize).min(self.lane_count.saturating_sub(1))
        }
    }
}

/// Why a road frame could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot build the road frame: {0}")]
pub struct RoadError(pub String);

/// A point in the road frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FramePoint {
    /// Distance along the reference line (m).
    pub s: f64,
    /// Offset from it (m, positive to the left).
    pub d: f64,
    /// Heading of the frame's longitudinal axis there (rad, CCW from +x).
    pub heading: f64,
}

/// A polyline with miter normals: the reference line of a road frame (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceLine {
    points: Vec<[f64; 2]>,
    /// Arc length at each vertex.
    s: Vec<f64>,
    /// Miter normal at each vertex (unit on straight stretches, longer at a bend).
    normals: Vec<[f64; 2]>,
    /// The line's turns for the curvature: (start, end, angle) per turning vertex of the
    /// given points, each turn spread over half of each adjacent segment.
    turns: Vec<[f64; 3]>,
}

/// The turn at every interior vertex of `pts` as (s_start, s_end, signed angle): the angle
/// spread from the middle of the segment before to the middle of the one after. On a bend
/// sampled at equal spacing this gives exactly 1 / R between the vertices.
fn turn_spread(pts: &[[f64; 2]]) -> Vec<[f64; 3]> {
    // Vertices on a straight stretch (such as those `localise_turns` adds) do not count:
    // the spread reaches to the neighbouring turning vertices.
    let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
    let mut kept: Vec<[f64; 2]> = vec![pts[0]];
    for i in 1..pts.len() {
        if i + 1 == pts.len()
            || crate::geometry::wrap_angle(
                heading(pts[i], pts[i + 1]) - heading(pts[i - 1], pts[i]),
            )
            .abs()
                > 1e-9
        {
            kept.push(pts[i]);
        }
    }
    let pts = kept;
    let mut s = 0.0;
    let mut out = Vec::new();
    for w in pts.windows(3) {
        let (a, b, c) = (w[0], w[1], w[2]);
        let l1 = (b[0] - a[0]).hypot(b[1] - a[1]);
        let l2 = (c[0] - b[0]).hypot(c[1] - b[1]);
        s += l1;
        let h1 = (b[1] - a[1]).atan2(b[0] - a[0]);
        let h2 = (c[1] - b[1]).atan2(c[0] - b[0]);
        let turn = crate::geometry::wrap_angle(h2 - h1);
        if turn != 0.0 {
            out.push([s - 0.5 * l1, s + 0.5 * l2, turn]);
        }
    }
    out
}

/// Vertices closer than this are merged (m): SUMO's shapes repeat points at edge joins.
const MIN_SEGMENT_M: f64 = 1e-3;

/// How far before and after a vertex where the line turns the frame's normal turns (m).
/// The normal is interpolated along each segment; without extra vertices next to a turn, a
/// long straight segment before a kink would rotate the frame along its whole length.
const TURN_TRANSITION_M: f64 = 1.0;

/// `pts` with a vertex inserted [`TURN_TRANSITION_M`] (at most a third of the segment) on
/// each side of every vertex where the line turns, so the frame turns only there.
fn localise_turns(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = pts.len();
    let dir = |a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        ([dx / l, dy / l], l)
    };
    let turns = |i: usize| {
        i > 0 && i + 1 < n && {
            let (u, _) = dir(pts[i - 1], pts[i]);
            let (v, _) = dir(pts[i], pts[i + 1]);
            (u[0] * v[1] - u[1] * v[0]).abs() > 1e-9
        }
    };
    let mut out = Vec::with_capacity(3 * n);
    for i in 0..n {
        out.push(pts[i]);
        if i + 1 == n {
            break;
        }
        let (u, len) = dir(pts[i], pts[i + 1]);
        let step = TURN_TRANSITION_M.min(len / 3.0);
        if turns(i) {
            out.push([pts[i][0] + step * u[0], pts[i][1] + step * u[1]]);
        }
        if turns(i + 1) {
            out.push([pts[i + 1][0] - step * u[0], pts[i + 1][1] - step * u[1]]);
        }
    }
    out
}

impl ReferenceLine {
    /// The line through `points` (at least two distinct ones, finite, no reversal).
    pub fn new(points: &[[f64; 2]]) -> Result<Self, RoadError> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for p in points {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(RoadError(format!("non-finite point {p:?}")));
            }
            if pts
                .last()
                .is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= MIN_SEGMENT_M)
            {
                pts.push(*p);
            }
        }
        if pts.len() < 2 {
            return Err(RoadError(
                "the reference line needs two distinct points".into(),
            ));
        }
        let turns = turn_spread(&pts);
        let pts = localise_turns(&pts);
        let seg_normal = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = dx.hypot(dy);
            [-dy / l, dx / l]
        };
        let n = pts.len();
        let mut normals = Vec::with_capacity(n);
        for i in 0..n {
            let before = (i > 0).then(|| seg_normal(pts[i - 1], pts[i]));
            let after = (i + 1 < n).then(|| seg_normal(pts[i], pts[i + 1]));
            normals.push(match (before, after) {
                (Some(a), Some(b)) => {
                    let c = 1.0 + a[0] * b[0] + a[1] * b[1];
                    if c < 0.5 {
                        // a turn of more than 120 degrees between two segments
                        return Err(RoadError(format!(
                            "the reference line turns back on itself at ({:.2}, {:.2})",
                            pts[i][0], pts[i][1]
                        )));
                    }
                    [(a[0] + b[0]) / c, (a[1] + b[1]) / c]
                }
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => unreachable!("two points at least"),
            });
        }
        let mut s = Vec::with_capacity(n);
        let mut acc = 0.0;
        s.push(0.0);
        for w in pts.windows(2) {
            acc += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            s.push(acc);
        }
        Ok(ReferenceLine {
            points: pts,
            s,
            normals,
            turns,
        })
    }

    /// A straight line from `start` along `heading` (rad) of `length` m.
    pub fn straight(start: [f64; 2], heading: f64, length: f64) -> Self {
        let end = [
            start[0] + length * heading.cos(),
            start[1] + length * heading.sin(),
        ];
        Self::new(&[start, end]).expect("a straight line of positive length")
    }

    /// The vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Total length (m).
    pub fn length(&self) -> f64 {
        *self.s.last().expect("two points at least")
    }

    fn segment_count(&self) -> usize {
        self.points.len() - 1
    }

    /// Network point of segment `i` at fraction `t` (any real) and offset `d`.
    fn point_on(&self, i: usize, t: f64, d: f64) -> [f64; 2] {
        let (a, b) = (self.points[i], self.points[i + 1]);
        let (na, nb) = (self.normals[i], self.normals[i + 1]);
        [
            (1.0 - t) * (a[0] + d * na[0]) + t * (b[0] + d * nb[0]),
            (1.0 - t) * (a[1] + d * na[1]) + t * (b[1] + d * nb[1]),
        ]
    }

    /// Heading of the frame on segment `i` at fraction `t`: the interpolated normal turned
    /// by -90 degrees (continuous across vertices).
    fn heading_on(&self, i: usize, t: f64) -> f64 {
        let (na, nb) = (self.normals[i], self.normals[i + 1]);
        let t = t.clamp(0.0, 1.0);
        let n = [(1.0 - t) * na[0] + t * nb[0], (1.0 - t) * na[1] + t * nb[1]];
        n[1].atan2(n[0]) - std::f64::consts::FRAC_PI_2
    }

    /// Segment and fraction of arc length `s` (beyond the ends: the end segments, extended).
    fn locate(&self, s: f64) -> (usize, f64) {
        let last = self.segment_count() - 1;
        let i = match self.s.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(k) => k.min(last),
            Err(k) => k.saturating_sub(1).min(last),
        };
        let len = self.s[i + 1] - self.s[i];
        (i, (s - self.s[i]) / len)
    }

    /// Network coordinates of road-frame `(s, d)`, and the frame's heading there.
    pub fn to_network(&self, s: f64, d: f64) -> ([f64; 2], f64) {
        let (i, t) = self.locate(s);
        (self.point_on(i, t, d), self.heading_on(i, t))
    }

    /// (t, d) of `p` in segment `i`'s parametrisation, if `p` is in that segment's sector
    /// (t in [0, 1], or beyond for the end segments).
    fn solve_segment(&self, i: usize, p: [f64; 2]) -> Option<(f64, f64)> {
        let (a, b) = (self.points[i], self.points[i + 1]);
        let (na, nb) = (self.normals[i], self.normals[i + 1]);
        let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
        let w = [p[0] - a[0], p[1] - a[1]];
        let e = [b[0] - a[0], b[1] - a[1]];
        let m = [nb[0] - na[0], nb[1] - na[1]];
        // cross(w - t e, na + t m) = 0, a quadratic in t.
        let qa = -cross(e, m);
        let qb = cross(w, m) - cross(e, na);
        let qc = cross(w, na);
        let t = if qa.abs() < 1e-12 * qb.abs().max(1e-12) {
            if qb.abs() < 1e-300 {
                return None;
            }
            -qc / qb
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return None;
            }
            let sq = disc.sqrt();
            // The numerically stable pair of roots; take the one nearest the segment.
            let q = -0.5 * (qb + qb.signum() * sq);
            let r1 = q / qa;
            let r2 = if q != 0.0 { qc / q } else { r1 };
            let dist = |t: f64| (t - t.clamp(0.0, 1.0)).abs();
            if dist(r1) <= dist(r2) {
                r1
            } else {
                r2
            }
        };
        let first = i == 0;
        let last = i + 1 == self.segment_count();
        let tol = 1e-9;
        if (t < -tol && !first) || (t > 1.0 + tol && !last) || !t.is_finite() {
            return None;
        }
        let n = [(1.0 - t) * na[0] + t * nb[0], (1.0 - t) * na[1] + t * nb[1]];
        let foot = [a[0] + t * e[0], a[1] + t * e[1]];
        let r = [p[0] - foot[0], p[1] - foot[1]];
        let d = (r[0] * n[0] + r[1] * n[1]) / (n[0] * n[0] + n[1] * n[1]);
        Some((t, d))
    }

    /// Road-frame coordinates of network point `(x, y)`: of all segments whose sector holds
    /// the point, the one nearest to it.
    pub fn project(&self, x: f64, y: f64) -> FramePoint {
        let p = [x, y];
        let mut best: Option<(usize, f64, f64)> = None;
        for i in 0..self.segment_count() {
            if let Some((t, d)) = self.solve_segment(i, p) {
                if best.is_none_or(|(_, _, bd)| d.abs() < bd.abs()) {
                    best = Some((i, t, d));
                }
            }
        }
        let (i, t, d) = best.unwrap_or_else(|| {
            // Not in any sector (only far beyond a sharp bend's inner side): nearest vertex.
            let (k, _) = self
                .points
                .iter()
                .enumerate()
                .map(|(k, q)| (k, (q[0] - x).hypot(q[1] - y)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("two points at least");
            let i = k.min(self.segment_count() - 1);
            let t = if k == i { 0.0 } else { 1.0 };
            let n = self.normals[k];
            let q = self.points[k];
            let d = ((x - q[0]) * n[0] + (y - q[1]) * n[1]) / (n[0] * n[0] + n[1] * n[1]);
            (i, t, d)
        });
        let len = self.s[i + 1] - self.s[i];
        FramePoint {
            s: self.s[i] + t * len,
            d,
            heading: self.heading_on(i, t),
        }
    }

    /// Heading of the frame at arc length `s` (rad).
    pub fn heading_at(&self, s: f64) -> f64 {
        let (i, t) = self.locate(s);
        self.heading_on(i, t)
    }

    /// Mean curvature over [s - half_window, s + half_window] (1/m, positive = left turn).
    /// SUMO's shapes are polylines, so a pointwise curvature would be a train of spikes at
    /// the vertices: each vertex's turn is spread over half of each adjacent segment (see
    /// `turn_spread`) and the spread turns are averaged over the window.
    pub fn curvature_at(&self, s: f64, half_window: f64) -> f64 {
        let (lo, hi) = (s - half_window, s + half_window);
        if hi - lo < 1e-6 {
            return 0.0;
        }
        let turned: f64 = self
            .turns
            .iter()
            .map(|&[a, b, angle]| {
                let overlap = (hi.min(b) - lo.max(a)).max(0.0);
                angle * overlap / (b - a).max(1e-9)
            })
            .sum();
        turned / (hi - lo)
    }

    /// The line offset by `d` (m, positive = left): a lane border from a lane's centre.
    pub fn offset(&self, d: f64) -> Result<ReferenceLine, RoadError> {
        let pts: Vec<[f64; 2]> = self
            .points
            .iter()
            .zip(&self.normals)
            .map(|(p, n)| [p[0] + d * n[0], p[1] + d * n[1]])
            .collect();
        ReferenceLine::new(&pts)
    }
}

/// One stretch of the route with a constant lane layout (one SUMO edge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneSection {
    /// The SUMO edge (or a name for a built-in road).
    pub edge: String,
    /// Where the stretch begins along the reference line (m); it lasts until the next
    /// section begins.
    pub s_start: f64,
    /// Lanes on it.
    pub lane_count: usize,
    /// Their width (m).
    pub lane_width: f64,
    /// The band of lane 0 (module doc). None: `-lane_count`, the reference line on the
    /// section's left edge (as every layout recorded before bands were).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_band: Option<i32>,
    /// Per lane, whether it leads on into the next section along the route (SUMO connects
    /// it to the route's next edge). Empty: every lane does.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leads_on: Vec<bool>,
    /// Per lane, whether it goes on past the section but off the route (SUMO connects it
    /// only to edges the route does not take). Empty: none does.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub off_route: Vec<bool>,
    /// Per lane, the s at which its centre line ends (m): where a lane that does not lead
    /// on must be left, before the junction. Empty: at the section's end.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lane_ends: Vec<f64>,
    /// The section's speed limit (m/s, the fastest of its lanes'), where the world says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_limit: Option<f64>,
}

impl LaneSection {
    /// A section whose reference line is its left edge and whose lanes all lead on.
    pub fn plain(edge: &str, s_start: f64, lane_count: usize, lane_width: f64) -> Self {
        LaneSection {
            edge: edge.into(),
            s_start,
            lane_count,
            lane_width,
            first_band: None,
            leads_on: Vec::new(),
            off_route: Vec::new(),
            lane_ends: Vec::new(),
            speed_limit: None,
        }
    }

    /// The band of lane 0.
    pub fn first_band(&self) -> i32 {
        self.first_band.unwrap_or(-(self.lane_count as i32))
    }

    /// The band of `lane`.
    pub fn band_of(&self, lane: usize) -> i32 {
        self.first_band() + lane as i32
    }

    /// The lane that is `band` here, if the section has it.
    pub fn lane_of_band(&self, band: i32) -> Option<usize> {
        let k = band - self.first_band();
        (k >= 0 && (k as usize) < self.lane_count).then_some(k as usize)
    }

    /// Whether `lane` leads on into the next section.
    pub fn leads_on(&self, lane: usize) -> bool {
        self.leads_on.get(lane).copied().unwrap_or(true)
    }
}

/// Why the route needs the ego out of its lane (see [`RoadLayout::route_lanes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneEndKind {
    /// The lane stops (a lane drop).
    LaneEnds,
    /// The lane stops where lanes of another road joined it: an acceleration lane.
    AccelerationLane,
    /// The lane goes on, but not along the route (the route turns off, or stays on the
    /// main line where this lane leaves it).
    Route,
}

/// What the route asks of the ego in one lane at one point (LC2013's `getBestLanes`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RouteLanes {
    /// Lane changes still needed to stay on the route (0: the lane serves the route).
    pub changes: usize,
    /// The adjacent lane, here, that needs one change less, if there is one now (None
    /// while the lane the route needs has not begun yet).
    pub toward: Option<usize>,
    /// Distance to where the ego's lane stops serving the route (m): the deadline of the
    /// changes. None: it reaches the route's end.
    pub lane_end: Option<f64>,
    /// Why the lane stops serving the route there.
    pub kind: Option<LaneEndKind>,
}

/// The road along the ego's route: the reference line and the lane layout along it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadLayout {
    /// The frame's reference line: the left border of the leftmost lane.
    pub reference: ReferenceLine,
    /// Stretches in order of `s_start` (the first starts at or before 0).
    pub sections: Vec<LaneSection>,
    /// Half the window over which the curvature is averaged (m).
    pub curvature_half_window: f64,
    /// Every lane's centre line along the route, network coordinates (for drawing).
    #[serde(default)]
    pub lanes: Vec<LaneShape>,
    /// Where the ego's route ends (m of s): a run ends when the ego arrives there. None:
    /// the road has no end (a built-in straight road).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub route_end: Option<f64>,
}

/// One lane's centre line in network coordinates (for drawing the road).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneShape {
    /// SUMO's lane id (or a name for a built-in road).
    pub id: String,
    /// Index on its edge (0 = rightmost).
    pub index: usize,
    /// m
    pub width: f64,
    /// Centre line, network coordinates (m).
    pub shape: Vec<[f64; 2]>,
}

/// Half the window over which the reference line's curvature is averaged (m): a few of
/// SUMO's shape points on a bend, short against the 300 m and more of a motorway radius.
pub const CURVATURE_HALF_WINDOW_M: f64 = 10.0;

/// A vehicle pose in the road frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoadPose {
    /// Distance along the reference line (m).
    pub s: f64,
    /// Offset from it (m, positive = left).
    pub d: f64,
    /// Heading relative to the road (rad).
    pub psi: f64,
}

impl RoadLayout {
    /// A straight road along +x that is its own frame (s = x, d = y): the left road edge on
    /// y = 0 and `lane_count` lanes of `lane_width` below it, as netconvert draws an edge
    /// along +x. The lanes' shapes (for drawing) span x in [`x_from`, `x_to`]; the frame
    /// itself extends exactly beyond both ends (a straight line).
    pub fn straight(lane_width: f64, lane_count: usize, x_from: f64, x_to: f64) -> Self {
        let sections = vec![LaneSection::plain("road", 0.0, lane_count, lane_width)];
        let mut layout = RoadLayout {
            reference: ReferenceLine::straight([0.0, 0.0], 0.0, x_to.max(1.0)),
            sections,
            curvature_half_window: CURVATURE_HALF_WINDOW_M,
            lanes: Vec::new(),
            route_end: None,
        };
        let road = layout.road_at(0.0);
        layout.lanes = (0..lane_count)
            .map(|i| LaneShape {
                id: format!("road_{i}"),
                index: i,
                width: lane_width,
                shape: vec![[x_from, road.lane_centre(i)], [x_to, road.lane_centre(i)]],
            })
            .collect();
        layout
    }

    /// The section at `s`.
    pub fn section_at(&self, s: f64) -> &LaneSection {
        let k = self.sections.partition_point(|sec| sec.s_start <= s);
        &self.sections[k.saturating_sub(1)]
    }

    /// The straight road the cores see at `s`: its lanes and the curvature there.
    pub fn road_at(&self, s: f64) -> Road {
        Road {
            curvature: self.reference.curvature_at(s, self.curvature_half_window),
            ..self.lanes_at(s)
        }
    }

    /// Index of the section at `s`.
    fn section_index(&self, s: f64) -> usize {
        self.sections
            .partition_point(|sec| sec.s_start <= s)
            .saturating_sub(1)
    }

    /// Where section `k` ends (m; infinite for the last).
    fn section_end(&self, k: usize) -> f64 {
        self.sections
            .get(k + 1)
            .map_or(f64::INFINITY, |n| n.s_start)
    }

    /// Whether band `band`, in section `k`, carries on into section `k + 1`.
    fn band_leads_on(&self, k: usize, band: i32) -> bool {
        let (Some(sec), Some(next)) = (self.sections.get(k), self.sections.get(k + 1)) else {
            return false;
        };
        sec.lane_of_band(band).is_some_and(|l| sec.leads_on(l)) && next.lane_of_band(band).is_some()
    }

    /// Where the band of `lane` at `s` stops along the route: the section it stops in, or
    /// None when it reaches the route's end.
    fn band_end(&self, s: f64, lane: usize) -> Option<usize> {
        let k0 = self.section_index(s);
        let band = self.sections[k0].band_of(lane);
        (k0..self.sections.len() - 1).find(|&k| !self.band_leads_on(k, band))
    }

    /// The s at which `band` stops in section `k` (where [`Self::band_end`] found it
    /// stopping): the end of its lane's centre line when the section records it (a lane
    /// with no connection onward has no junction lane to drive into), else the section's
    /// end.
    fn band_stop(&self, k: usize, band: i32) -> f64 {
        let sec = &self.sections[k];
        let end = self.section_end(k);
        sec.lane_of_band(band)
            .filter(|&l| !sec.leads_on(l))
            .and_then(|l| sec.lane_ends.get(l).copied())
            .map_or(end, |e| e.min(end))
    }

    /// Distance from `s` to where the band of `lane` (as numbered at `s`) stops.
    fn stop_distance(&self, s: f64, lane: usize) -> Option<f64> {
        let band = self.section_at(s).band_of(lane);
        self.band_end(s, lane).map(|k| self.band_stop(k, band) - s)
    }

    /// Whether the lane that is lane `lane` at `s` exists, along the route, all the way
    /// over [s, s + length].
    pub fn lane_continues(&self, s: f64, lane: usize, length: f64) -> bool {
        let here = self.section_at(s);
        if lane >= here.lane_count {
            return false;
        }
        self.stop_distance(s, lane).is_none_or(|d| d >= length)
    }

    /// Distance from `s` to where lane `lane` (as numbered at `s`) stops along the route.
    pub fn lane_end(&self, s: f64, lane: usize) -> Option<f64> {
        if lane >= self.section_at(s).lane_count {
            return Some(0.0);
        }
        self.stop_distance(s, lane)
    }

    /// The nearest lower speed limit ahead of `s` within `horizon` along the route: the
    /// distance to where it begins (m) and its ratio to the limit at `s` (a driver's desired
    /// speed scales with the limit where the limit binds, as SUMO's speed factor does).
    pub fn lower_limit_ahead(&self, s: f64, horizon: f64) -> Option<(f64, f64)> {
        let k0 = self.section_index(s);
        let here = self.sections[k0].speed_limit?;
        self.sections[k0 + 1..]
            .iter()
            .take_while(|sec| sec.s_start <= s + horizon)
            .find_map(|sec| {
                sec.speed_limit
                    .filter(|&v| v < here - 1e-6)
                    .map(|v| (sec.s_start - s, v / here))
            })
    }

    /// Distance from `s` to where lane `lane` (as numbered at `s`) ends, if within `horizon`.
    pub fn lane_ends_within(&self, s: f64, lane: usize, horizon: f64) -> Option<f64> {
        self.lane_end(s, lane).filter(|&d| d <= horizon)
    }

    /// What the route asks of an ego in `lane` at `s`: how many lane changes it still
    /// needs, which adjacent lane brings it closer, and by when. Computed backwards from
    /// the route's end (every lane of the last section serves it): a band's cost in a
    /// section is the fewest changes, made in that section, to a band that carries on,
    /// plus that band's cost in the next section.
    pub fn route_lanes(&self, s: f64, lane: usize) -> RouteLanes {
        let k0 = self.section_index(s);
        let here = &self.sections[k0];
        const UNREACHABLE: usize = usize::MAX / 4;
        // cost[b - first_band] of each band of the section, from the last section back.
        let last = self.sections.len() - 1;
        let mut cost: Vec<usize> = vec![0; self.sections[last].lane_count];
        for k in (k0..last).rev() {
            let (sec, next) = (&self.sections[k], &self.sections[k + 1]);
            let next_cost = |b: i32| next.lane_of_band(b).map_or(UNREACHABLE, |l| cost[l]);
            let carried: Vec<(i32, usize)> = (0..sec.lane_count)
                .map(|l| sec.band_of(l))
                .filter(|&b| self.band_leads_on(k, b))
                .map(|b| (b, next_cost(b)))
                .collect();
            cost = (0..sec.lane_count)
                .map(|l| {
                    let b = sec.band_of(l);
                    carried
                        .iter()
                        .map(|&(h, c)| c.saturating_add(b.abs_diff(h) as usize))
                        .min()
                        .unwrap_or(UNREACHABLE)
                        .min(UNREACHABLE)
                })
                .collect();
        }
        let Some(&own) = cost.get(lane) else {
            return RouteLanes {
                changes: 0,
                toward: None,
                lane_end: Some(0.0),
                kind: Some(LaneEndKind::LaneEnds),
            };
        };
        let toward = [lane.checked_sub(1), Some(lane + 1)]
            .into_iter()
            .flatten()
            .filter(|&l| cost.get(l).is_some_and(|&c| c < own))
            .min_by_key(|&l| cost[l]);
        let end = self.band_end(s, lane);
        let kind = end.map(|k| {
            let band = here.band_of(lane);
            let sec = &self.sections[k];
            let turns_off = sec
                .lane_of_band(band)
                .is_some_and(|l| sec.off_route.get(l).copied().unwrap_or(false));
            if turns_off || self.sections[k + 1].lane_of_band(band).is_some() {
                LaneEndKind::Route
            } else {
                // The lanes the ego has to move into began where lanes of another road
                // joined its own: an acceleration lane. Otherwise a lane drop.
                let side = toward.map_or(band + 1, |t| here.band_of(t));
                let joined = k > 0 && self.sections[k - 1].lane_of_band(side).is_none();
                if joined {
                    LaneEndKind::AccelerationLane
                } else {
                    LaneEndKind::LaneEnds
                }
            }
        });
        RouteLanes {
            changes: if own >= UNREACHABLE { 0 } else { own },
            toward,
            lane_end: self.stop_distance(s, lane),
            kind,
        }
    }

    /// The road-frame pose of a network pose (x, y, yaw).
    pub fn to_road(&self, x: f64, y: f64, psi: f64) -> RoadPose {
        let p = self.reference.project(x, y);
        RoadPose {
            s: p.s,
            d: p.d,
            psi: crate::geometry::wrap_angle(psi - p.heading),
        }
    }

    /// The road-frame pose of a network pose (x, y, yaw) as an ego at `s_ego` sees it: as
    /// [`Self::to_road`], except that a point whose projection falls before the start of
    /// the ego's section is measured along that section's start direction, extended
    /// straight back. Behind an on-ramp's junction the reference line follows the ramp,
    /// which meets the main line at an angle; the main line's vehicles there are the ego's
    /// followers in its target lane, and seen along the main line's direction they are in
    /// their lanes rather than metres beside them.
    pub fn to_road_seen_from(&self, x: f64, y: f64, psi: f64, s_ego: f64) -> RoadPose {
        let pose = self.to_road(x, y, psi);
        let k = self.section_index(s_ego);
        let s0 = self.sections[k].s_start;
        if k == 0 || pose.s >= s0 {
            return pose;
        }
        let (q, h) = self.reference.to_network(s0, 0.0);
        let (dx, dy) = (x - q[0], y - q[1]);
        let (c, sn) = (h.cos(), h.sin());
        let along = dx * c + dy * sn;
        if along >= 0.0 {
            return pose;
        }
        RoadPose {
            s: s0 + along,
            d: -dx * sn + dy * c,
            psi: crate::geometry::wrap_angle(psi - h),
        }
    }

    /// The network pose (x, y, yaw) of a road-frame pose.
    pub fn to_network(&self, pose: &RoadPose) -> (f64, f64, f64) {
        let (p, heading) = self.reference.to_network(pose.s, pose.d);
        (p[0], p[1], crate::geometry::wrap_angle(pose.psi + heading))
    }

    /// The lane under road-frame point (s, d), numbered as at s (0 = rightmost).
    pub fn lane_of(&self, s: f64, d: f64) -> usize {
        self.lanes_at(s).lane_of(d)
    }

    /// [`Self::road_at`] without the curvature (cheaper, for lane look-ups).
    fn lanes_at(&self, s: f64) -> Road {
        let sec = self.section_at(s);
        let right = sec.lane_width * sec.first_band() as f64;
        Road {
            y_min: right,
            y_max: right + sec.lane_width * sec.lane_count as f64,
            lane_width: sec.lane_width,
            lane_count: sec.lane_count,
            curvature: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    /// An arc of radius `r` turning left by `angle`, from the origin heading +x, sampled
    /// every `step` m (as SUMO samples a bend).
    fn arc(r: f64, angle: f64, step: f64) -> Vec<[f64; 2]> {
        let n = ((r * angle) / step).ceil() as usize;
        (0..=n)
            .map(|k| {
                let a = angle * k as f64 / n as f64;
                [r * a.sin(), r - r * a.cos()]
            })
            .collect()
    }

    #[test]
    fn straight_line_is_the_plain_frame() {
        let l = ReferenceLine::straight([10.0, 2.0], 0.0, 100.0);
        let p = l.project(30.0, -1.5);
        assert!((p.s - 20.0).abs() < 1e-12 && (p.d + 3.5).abs() < 1e-12 && p.heading == 0.0);
        // beyond the ends the frame extends
        let p = l.project(5.0, 2.0);
        assert!((p.s + 5.0).abs() < 1e-12 && p.d.abs() < 1e-12);
    }

    #[test]
    fn a_line_at_thirty_degrees_and_one_along_minus_x() {
        for heading in [PI / 6.0, PI, -2.0] {
            let l = ReferenceLine::straight([0.0, 0.0], heading, 500.0);
            let (p, h) = l.to_network(120.0, -5.25);
            let back = l.project(p[0], p[1]);
            assert!((back.s - 120.0).abs() < 1e-9 && (back.d + 5.25).abs() < 1e-9);
            assert!(crate::geometry::wrap_angle(h - heading).abs() < 1e-12);
        }
    }

    #[test]
    fn on_an_arc_d_is_the_radial_offset_and_the_curvature_is_one_over_r() {
        let r = 300.0;
        let l = ReferenceLine::new(&arc(r, 1.0, 2.0)).unwrap();
        assert!((l.length() - r).abs() < 0.01 * r);
        // A point 5 m outside the arc (to the right of a left turn) at angle 0.5 rad.
        let a: f64 = 0.5;
        let (x, y) = ((r + 5.0) * a.sin(), r - (r + 5.0) * a.cos());
        let p = l.project(x, y);
        assert!((p.d + 5.0).abs() < 1e-3, "{p:?}");
        assert!((p.s - r * a).abs() < 0.05, "{p:?}");
        assert!((p.heading - a).abs() < 0.01, "{p:?}");
        let k = l.curvature_at(150.0, 10.0);
        assert!((k - 1.0 / r).abs() < 0.02 / r, "{k}");
    }

    #[test]
    fn lane_layout_counts_from_the_left_border() {
        let mut road = RoadLayout::straight(3.5, 3, 0.0, 1000.0);
        road.sections.push(LaneSection::plain("two", 400.0, 2, 3.5));
        // lane 0 of three at s = 100 is the one that ends at 400
        let d0 = road.road_at(100.0).lane_centre(0);
        assert_eq!(road.lane_of(100.0, d0), 0);
        assert_eq!(road.lane_of(500.0, d0), 0, "clamped: that lane is gone");
        assert!(!road.lane_continues(100.0, 0, 400.0));
        assert!(road.lane_continues(100.0, 0, 250.0));
        assert!(road.lane_continues(100.0, 1, 400.0));
        assert_eq!(road.lane_ends_within(100.0, 0, 500.0), Some(300.0));
        assert_eq!(road.lane_ends_within(100.0, 1, 500.0), None);
        // lane 1 of three is lane 0 of two: the same band
        let d1 = road.road_at(100.0).lane_centre(1);
        assert_eq!(road.lane_of(500.0, d1), 0);
    }

    proptest! {
        #[test]
        fn poses_round_trip_on_a_bend(sf in 0.0..1.0f64, d in -12.0..2.0f64, psi in -0.5..0.5f64,
                                     r in 300.0..1000.0f64, step in 0.5..10.0f64) {
            let mut pts = vec![[-200.0, 0.0]];
            pts.extend(arc(r, 0.8, step));
            let mut road = RoadLayout::straight(3.5, 3, 0.0, 10.0);
            road.reference = ReferenceLine::new(&pts).unwrap();
            let s = sf * road.reference.length();
            let pose = RoadPose { s, d, psi };
            let (x, y, yaw) = road.to_network(&pose);
            let back = road.to_road(x, y, yaw);
            prop_assert!((back.s - s).abs() < 1e-7, "{back:?} vs {pose:?}");
            prop_assert!((back.d - d).abs() < 1e-7, "{back:?} vs {pose:?}");
            prop_assert!((back.psi - psi).abs() < 1e-9);
        }
    }
}
