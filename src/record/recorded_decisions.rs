//! Recorded drivers' lane-change decisions: from a recording (`super::highd`), every
//! vehicle's lane changes, found from its lateral motion, and its decision events, the
//! frames at which the paper's inputs exist (its speed, the preceding vehicle, the target
//! lane's leader and follower with their gaps and speeds) with whether a lane change
//! toward that lane began there. What a fit of the decision's parameters to recorded
//! drivers is made of. Pure: a recording in, events out.
//!
//! **A lane change** (the rule, decided here): the vehicle's centre crosses a lane
//! marking (its `laneId` changes), having been in the old lane and staying in the new one
//! for at least [`EventRule::min_hold_s`] each (a shorter visit is a wobble across the
//! line, and its way back no change either).
//! It *begins* at the first frame of the unbroken run of frames before the crossing in
//! which its lateral velocity points to the new lane at more than
//! [`EventRule::start_lateral_speed`], at most [`EventRule::max_manoeuvre_s`] before the
//! crossing; the lane id alone would date it half a manoeuvre late.
//!
//! **A decision event**: a frame, every [`EventRule::period_s`] of a vehicle's track,
//! outside its lane changes (after a change's start until [`EventRule::settle_s`] after
//! its crossing), at which it has a preceding vehicle and a lane beside it on the side
//! considered; `started` is whether a change to that side begins within the period.
//! Gaps are bumper to bumper along the driving direction, from the bounding boxes; a
//! vehicle alongside in the target lane is its leader with a gap of 0 or less.

use super::highd::{Recording, TrackRow};
use crate::decision::Neighbour;
use std::collections::HashMap;

/// The rule's constants (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRule {
    /// Lateral speed toward the new lane above which a lane change is under way (m/s).
    pub start_lateral_speed: f64,
    /// Longest a lane change may take from its start to the crossing (s).
    pub max_manoeuvre_s: f64,
    /// Least time in the new lane for a crossing to be a lane change (s).
    pub min_hold_s: f64,
    /// Time after the crossing still counted as the lane change (s).
    pub settle_s: f64,
    /// Time between a vehicle's decision events (s): the decision's own period would make
    /// neighbouring events copies of each other.
    pub period_s: f64,
}

impl Default for EventRule {
    fn default() -> Self {
        EventRule {
            // 0.1 m/s: above the drift of a vehicle keeping its lane in highD's tracks
            // (their lateral velocity is smoothed; a lane change reaches 0.5-1 m/s).
            start_lateral_speed: 0.1,
            max_manoeuvre_s: 5.0,
            min_hold_s: 1.0,
            settle_s: 1.0,
            period_s: 0.5,
        }
    }
}

/// To which side of the driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The lane to the driver's left (overtaking on a keep-right motorway).
    Left,
    /// The lane to the driver's right.
    Right,
}

/// One lane change of a recorded vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedLaneChange {
    /// The vehicle's id in the recording.
    pub vehicle: u32,
    /// Where it began (the rule above) and where the centre crossed the marking.
    pub start_frame: u32,
    /// The first frame in the new lane.
    pub crossing_frame: u32,
    /// The lane ids before and after.
    pub from_lane: u32,
    /// The lane id after.
    pub to_lane: u32,
    /// To which side of the driver.
    pub side: Side,
}

/// One decision of a recorded driver.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionEvent {
    /// The vehicle's id in the recording.
    pub vehicle: u32,
    /// The frame.
    pub frame: u32,
    /// Its time in the recording (s, frame 1 at 0).
    pub t: f64,
    /// The vehicle's speed along the road (m/s).
    pub speed: f64,
    /// The vehicle's length (m).
    pub length: f64,
    /// The side of the target lane.
    pub side: Side,
    /// The vehicle ahead in its lane.
    pub preceding: Neighbour,
    /// The nearest vehicle ahead in the target lane (or beside it, gap <= 0).
    pub leader: Option<Neighbour>,
    /// The nearest vehicle behind in the target lane.
    pub follower: Option<Neighbour>,
    /// Whether a lane change to `side` began within the event's period.
    pub started: bool,
}

/// A vehicle's rows with what the rule needs, in frame order.
struct RecordedTrack<'a> {
    rows: Vec<&'a TrackRow>,
    /// +1 moving to +x, -1 moving to -x.
    heading: f64,
}

impl RecordedTrack<'_> {
    /// Lateral velocity toward the driver's left (m/s): y points down in the image, so
    /// for traffic moving to +x the left is -y.
    fn lateral_to_left(&self, row: &TrackRow) -> f64 {
        -row.y_velocity * self.heading
    }

    /// The side a lane id change goes to.
    fn side(&self, from: u32, to: u32) -> Side {
        // Lane ids grow downwards: for +x traffic down is the right.
        if (to > from) == (self.heading > 0.0) {
            Side::Right
        } else {
            Side::Left
        }
    }
}

fn tracks(recording: &Recording) -> Vec<RecordedTrack<'_>> {
    let heading: HashMap<u32, f64> = recording
        .tracks
        .iter()
        .map(|m| (m.id, if m.driving_direction == 1 { -1.0 } else { 1.0 }))
        .collect();
    let mut index: HashMap<u32, usize> = HashMap::new();
    let mut out: Vec<RecordedTrack<'_>> = Vec::new();
    for row in &recording.rows {
        let k = *index.entry(row.id).or_insert_with(|| {
            out.push(RecordedTrack {
                rows: Vec::new(),
                heading: heading.get(&row.id).copied().unwrap_or_else(|| {
                    if row.x_velocity < 0.0 {
                        -1.0
                    } else {
                        1.0
                    }
                }),
            });
            out.len() - 1
        });
        out[k].rows.push(row);
    }
    for t in &mut out {
        t.rows.sort_by_key(|r| r.frame);
    }
    out
}

fn track_lane_changes(
    track: &RecordedTrack<'_>,
    rule: &EventRule,
    frame_rate: f64,
) -> Vec<RecordedLaneChange> {
    let rows = &track.rows;
    let hold = (rule.min_hold_s * frame_rate).round() as usize;
    let longest = (rule.max_manoeuvre_s * frame_rate).round() as usize;
    let mut out = Vec::new();
    for i in 1..rows.len() {
        let (before, after) = (rows[i - 1], rows[i]);
        if before.lane_id == after.lane_id || after.frame != before.frame + 1 {
            continue;
        }
        // In the lane it leaves and in the lane it enters for `min_hold_s` each: the
        // way back of a wobble across the line is no lane change either.
        let stays =
            rows.len() - i >= hold && rows[i..i + hold].iter().all(|r| r.lane_id == after.lane_id);
        let was = i >= hold
            && rows[i - hold..i]
                .iter()
                .all(|r| r.lane_id == before.lane_id);
        if !stays || !was {
            continue;
        }
        let side = track.side(before.lane_id, after.lane_id);
        let toward = |r: &TrackRow| {
            let left = track.lateral_to_left(r);
            match side {
                Side::Left => left,
                Side::Right => -left,
            }
        };
        let mut start = i;
        while start > 0
            && i - (start - 1) <= longest
            && rows[start - 1].lane_id == before.lane_id
            && toward(rows[start - 1]) > rule.start_lateral_speed
        {
            start -= 1;
        }
        out.push(RecordedLaneChange {
            vehicle: after.id,
            start_frame: rows[start].frame.min(before.frame),
            crossing_frame: after.frame,
            from_lane: before.lane_id,
            to_lane: after.lane_id,
            side,
        });
    }
    out
}

/// Every lane change of every vehicle of `recording`, by the rule.
pub fn recorded_lane_changes(recording: &Recording, rule: &EventRule) -> Vec<RecordedLaneChange> {
    tracks(recording)
        .iter()
        .flat_map(|t| track_lane_changes(t, rule, recording.meta.frame_rate))
        .collect()
}

/// Every decision event of every vehicle of `recording`, by the rule, in the order of the
/// vehicles' tracks and frames.
pub fn decision_events(recording: &Recording, rule: &EventRule) -> Vec<DecisionEvent> {
    let rate = recording.meta.frame_rate;
    let tracks = tracks(recording);
    // Every row by (vehicle, frame), for the neighbours.
    let at: HashMap<(u32, u32), &TrackRow> = recording
        .rows
        .iter()
        .map(|r| ((r.id, r.frame), r))
        .collect();
    let lanes_of_road = lane_ids_by_direction(recording);
    let period = ((rule.period_s * rate).round() as u32).max(1);
    let settle = (rule.settle_s * rate).round() as u32;
    let mut out = Vec::new();
    for track in &tracks {
        let changes = track_lane_changes(track, rule, rate);
        // Under way from just after its start (the start's own frame decides it) until
        // `settle_s` past the crossing.
        let busy = |frame: u32| {
            changes
                .iter()
                .any(|c| frame > c.start_frame && frame < c.crossing_frame + settle)
        };
        let Some(first) = track.rows.first() else {
            continue;
        };
        let lanes = &lanes_of_road[usize::from(track.heading < 0.0)];
        for row in &track.rows {
            if (row.frame - first.frame) % period != 0 || busy(row.frame) {
                continue;
            }
            let Some(preceding) = neighbour(track, row, row.preceding_id, &at, true) else {
                continue;
            };
            for side in [Side::Left, Side::Right] {
                // Lane ids grow downwards; the driver's left is up for +x traffic.
                let up = (side == Side::Left) == (track.heading > 0.0);
                let target = if up {
                    row.lane_id.checked_sub(1)
                } else {
                    Some(row.lane_id + 1)
                };
                if !target.is_some_and(|l| lanes.contains(&l)) {
                    continue;
                }
                let (ahead, beside, behind) = match side {
                    Side::Left => (
                        row.left_preceding_id,
                        row.left_alongside_id,
                        row.left_following_id,
                    ),
                    Side::Right => (
                        row.right_preceding_id,
                        row.right_alongside_id,
                        row.right_following_id,
                    ),
                };
                let leader = if beside != 0 {
                    neighbour(track, row, beside, &at, true)
                } else {
                    neighbour(track, row, ahead, &at, true)
                };
                let started = changes.iter().any(|c| {
                    c.side == side
                        && c.start_frame >= row.frame
                        && c.start_frame < row.frame + period
                });
                out.push(DecisionEvent {
                    vehicle: row.id,
                    frame: row.frame,
                    t: f64::from(row.frame - 1) / rate,
                    speed: row.x_velocity.abs(),
                    length: row.length,
                    side,
                    preceding: preceding.clone(),
                    leader,
                    follower: neighbour(track, row, behind, &at, false),
                    started,
                });
            }
        }
    }
    out
}

/// The lane ids of each road (lower road's traffic moving to +x first, then the upper
/// road's), from the markings.
fn lane_ids_by_direction(recording: &Recording) -> [Vec<u32>; 2] {
    let upper = recording.meta.upper_lane_markings.len() as u32;
    let lower = recording.meta.lower_lane_markings.len() as u32;
    // 1 + the markings above: the upper road's lanes are 2..=upper, the lower road's
    // upper + 2 ..= upper + lower.
    let upper_lanes = (2..=upper).collect();
    let lower_lanes = (upper + 2..=upper + lower).collect();
    [lower_lanes, upper_lanes]
}

/// Vehicle `other` as a neighbour of `row`'s vehicle: bumper-to-bumper gap along the
/// driving direction (ahead of it for `ahead`, else behind), its speed and acceleration.
fn neighbour(
    track: &RecordedTrack<'_>,
    row: &TrackRow,
    other: u32,
    at: &HashMap<(u32, u32), &TrackRow>,
    ahead: bool,
) -> Option<Neighbour> {
    if other == 0 {
        return None;
    }
    let o = at.get(&(other, row.frame))?;
    let h = track.heading;
    // Along the driving direction: front = the larger (h x).
    let front = |r: &TrackRow| if h > 0.0 { r.x + r.length } else { -r.x };
    let rear = |r: &TrackRow| if h > 0.0 { r.x } else { -(r.x + r.length) };
    let gap = if ahead {
        rear(o) - front(row)
    } else {
        rear(row) - front(o)
    };
    Some(Neighbour {
        id: other.to_string(),
        gap,
        speed: o.x_velocity.abs(),
        accel: o.x_acceleration * h,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::highd::{RecordingMeta, TrackMeta};

    fn row(id: u32, frame: u32, x: f64, y: f64, vy: f64, lane: u32) -> TrackRow {
        TrackRow {
            frame,
            id,
            x,
            y,
            length: 4.5,
            width: 1.8,
            x_velocity: 30.0,
            y_velocity: vy,
            x_acceleration: 0.0,
            y_acceleration: 0.0,
            preceding_id: 0,
            following_id: 0,
            left_preceding_id: 0,
            left_alongside_id: 0,
            left_following_id: 0,
            right_preceding_id: 0,
            right_alongside_id: 0,
            right_following_id: 0,
            lane_id: lane,
        }
    }

    /// Vehicle 1 moves left from frame 11 (2 m/s up, y falling), crosses the marking at
    /// y = 3.5 at frame 21 and stays; vehicle 2 drives ahead of it in its first lane.
    fn recording() -> Recording {
        let mut rows = Vec::new();
        let mut y = 4.35;
        for f in 1..=60u32 {
            let vy = if (11..=30).contains(&f) { -2.0 } else { 0.0 };
            y += vy / 20.0;
            let lane = if y + 0.9 < 3.5 { 2 } else { 3 };
            let mut r = row(1, f, 100.0 + 1.5 * f64::from(f), y, vy, lane);
            if lane == 3 {
                r.preceding_id = 2;
            }
            rows.push(r);
        }
        for f in 1..=60u32 {
            let mut r = row(2, f, 140.0 + 1.5 * f64::from(f), 4.35, 0.0, 3);
            r.following_id = 1;
            rows.push(r);
        }
        Recording {
            meta: RecordingMeta {
                id: 1,
                frame_rate: 20.0,
                speed_limit: -1.0,
                duration_s: 3.0,
                num_vehicles: 2,
                upper_lane_markings: Vec::new(),
                lower_lane_markings: vec![0.0, 3.5, 7.0],
            },
            tracks: (1..=2)
                .map(|id| TrackMeta {
                    id,
                    length: 4.5,
                    width: 1.8,
                    initial_frame: 1,
                    final_frame: 60,
                    num_frames: 60,
                    class: "Car".into(),
                    driving_direction: 2,
                    num_lane_changes: 0,
                })
                .collect(),
            rows,
        }
    }

    #[test]
    fn a_lane_change_begins_where_the_lateral_motion_toward_the_marking_does() {
        let changes = recorded_lane_changes(&recording(), &EventRule::default());
        assert_eq!(changes.len(), 1, "{changes:?}");
        let c = &changes[0];
        assert_eq!(
            (c.vehicle, c.from_lane, c.to_lane, c.side),
            (1, 3, 2, Side::Left)
        );
        assert_eq!(c.start_frame, 11);
        assert!(c.crossing_frame > 11 && c.crossing_frame < 31, "{c:?}");
    }

    #[test]
    fn a_short_visit_across_the_line_is_no_lane_change() {
        let mut rec = recording();
        // Back in lane 3 ten frames after the crossing: a wobble.
        let crossing = recorded_lane_changes(&rec, &EventRule::default())[0].crossing_frame;
        for r in rec.rows.iter_mut().filter(|r| r.id == 1) {
            if r.frame >= crossing + 10 {
                r.lane_id = 3;
            }
        }
        assert!(recorded_lane_changes(&rec, &EventRule::default()).is_empty());
    }

    #[test]
    fn events_before_the_change_have_the_preceding_gap_and_the_one_at_its_start_is_started() {
        let events = decision_events(&recording(), &EventRule::default());
        let left: Vec<&DecisionEvent> = events
            .iter()
            .filter(|e| e.vehicle == 1 && e.side == Side::Left)
            .collect();
        // Frames 1 and 11 (every 10 frames), then the change runs until a second past its
        // crossing; after it the vehicle has no preceding vehicle.
        assert_eq!(
            left.iter().map(|e| e.frame).collect::<Vec<_>>(),
            vec![1, 11]
        );
        assert!(!left[0].started && left[1].started);
        // 140 - (100 + 4.5) = 35.5 m at any frame (both at 1.5 m a frame).
        assert!((left[0].preceding.gap - 35.5).abs() < 1e-9, "{:?}", left[0]);
        assert_eq!(left[0].leader, None);
        // The rightmost lane has no lane to its right.
        assert!(events.iter().all(|e| e.side == Side::Left));
    }
}
