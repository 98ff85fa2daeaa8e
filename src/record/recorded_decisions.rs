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
//! **A decision event**: a frame at which the vehicle has a preceding vehicle and a lane
//! beside it on the side considered, outside its lane changes: every
//! [`EventRule::period_s`] of its track (`started` false), and the frame at which each of
//! its lane changes was decided (`started` true; the frames between are listed as well,
//! not `scored`, for a decision stepped frame by frame), dated [`EventRule::decision_lead_s`]
//! before the change's start (a decision precedes the motion it commands; the situation
//! then is the one decided in). A change occupies its track from its decision until
//! [`EventRule::settle_s`] after its crossing, or until the vehicle has settled in the new
//! lane if later.
//!
//! **An encounter** (point A of the decision) begins where the vehicle comes up behind
//! another preceding vehicle, or behind any once it has settled in a new lane (its centre
//! within [`EventRule::settle_tolerance`] of the lane's), as lcsim's decision starts one.
//! Gaps are bumper to bumper along the driving direction, from the bounding boxes; a
//! vehicle alongside in the target lane is its leader with a gap of 0 or less.

use super::highd::{Recording, TrackRow};
use crate::decision::Neighbour;
use std::collections::HashMap;

/// The rule's constants (see the module's documentation), from the parameters'
/// `recordings` and `decision` sections (where each has its unit and reason).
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
    /// How long a decision precedes the start of the lateral motion it commands (s).
    pub decision_lead_s: f64,
    /// Time between a vehicle's decision events (s).
    pub period_s: f64,
    /// Vehicles whose centre is farther ahead or behind than this are not seen (m): the
    /// decision's perception range, so a recorded driver and lcsim's ego perceive alike.
    pub perception_range: f64,
    /// A vehicle has settled in its new lane once its centre is this close to the lane's
    /// centre (m): where the decision ends a lane change and starts a new encounter.
    pub settle_tolerance: f64,
}

impl EventRule {
    /// The rule of a parameter set.
    pub fn of(params: &crate::params::Params) -> Self {
        let r = &params.recordings;
        EventRule {
            start_lateral_speed: r.start_lateral_speed,
            max_manoeuvre_s: r.max_manoeuvre,
            min_hold_s: r.min_hold,
            settle_s: r.settle_time,
            decision_lead_s: r.decision_lead,
            period_s: r.event_period,
            perception_range: params.decision.perception_range,
            settle_tolerance: params.decision.settle_tolerance,
        }
    }
}

impl Default for EventRule {
    fn default() -> Self {
        EventRule::of(&crate::params::Params::default())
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
    /// Whether a lane change to `side` was decided at this frame.
    pub started: bool,
    /// A decision event proper (every `period_s`, and each change's decision); the frames
    /// between them are listed too, with `scored` false, for whoever steps a decision
    /// through the track frame by frame (its state, a lane keeping locked at point C say,
    /// depends on every frame).
    pub scored: bool,
    /// Where the encounter with the current preceding vehicle began: the first frame of
    /// the unbroken run of frames behind it in this lane (point A of the decision).
    pub encounter: EncounterStart,
    /// The vehicle's first encounter in the recording, from which the decision estimates
    /// its aggressiveness once (Remark 3.1 of the paper).
    pub first_encounter: EncounterStart,
}

/// The situation when a vehicle came up behind a preceding vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncounterStart {
    /// The frame.
    pub frame: u32,
    /// The bumper-to-bumper gap to the preceding vehicle (m).
    pub gap: f64,
    /// The vehicle's own speed (m/s).
    pub speed: f64,
    /// The preceding vehicle's speed (m/s).
    pub preceding_speed: f64,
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
        let Some(first) = track.rows.first() else {
            continue;
        };
        let changes = track_lane_changes(track, rule, rate);
        // Where each change was decided: its start less the decision's lead.
        let lead = (rule.decision_lead_s * rate).round() as u32;
        let decided: Vec<u32> = changes
            .iter()
            .map(|c| c.start_frame.saturating_sub(lead).max(first.frame))
            .collect();
        // Settled in the new lane: the first frame from the crossing on with the centre
        // near the lane's.
        let settled: Vec<u32> = changes
            .iter()
            .map(|c| {
                track
                    .rows
                    .iter()
                    .filter(|r| r.frame >= c.crossing_frame)
                    .find(|r| {
                        lane_centre(recording, r.lane_id)
                            .is_some_and(|y| (r.centre()[1] - y).abs() <= rule.settle_tolerance)
                    })
                    .map_or(c.crossing_frame + settle, |r| r.frame)
            })
            .collect();
        let busy = |frame: u32| {
            changes
                .iter()
                .zip(&settled)
                .zip(&decided)
                .any(|((c, &settled), &decided)| {
                    frame > decided && frame < (c.crossing_frame + settle).max(settled)
                })
        };
        let lanes = &lanes_of_road[usize::from(track.heading < 0.0)];
        let mut encounter: Option<(u32, u32, u32, EncounterStart)> = None;
        let mut first_encounter: Option<EncounterStart> = None;
        for row in &track.rows {
            let seen = neighbour(track, row, row.preceding_id, &at, true, rule);
            // A new encounter: another preceding vehicle, another lane, or a break in the
            // track (the decision starts one on each of these).
            encounter = match (&seen, encounter) {
                (None, _) => None,
                (Some(_), Some((id, lane, frame, start)))
                    if id == row.preceding_id
                        && lane == row.lane_id
                        && frame + 1 == row.frame
                        && !settled.contains(&row.frame) =>
                {
                    Some((id, lane, row.frame, start))
                }
                (Some(p), _) => Some((
                    row.preceding_id,
                    row.lane_id,
                    row.frame,
                    EncounterStart {
                        frame: row.frame,
                        gap: p.gap,
                        speed: row.x_velocity.abs(),
                        preceding_speed: p.speed,
                    },
                )),
            };
            if first_encounter.is_none() {
                first_encounter = encounter.map(|e| e.3);
            }
            let on_grid = (row.frame - first.frame) % period == 0;
            if busy(row.frame) {
                continue;
            }
            let (Some(preceding), Some((.., encounter)), Some(first_encounter)) =
                (seen, encounter, first_encounter)
            else {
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
                    neighbour(track, row, beside, &at, true, rule)
                } else {
                    neighbour(track, row, ahead, &at, true, rule)
                };
                let started = changes
                    .iter()
                    .zip(&decided)
                    .any(|(c, &d)| c.side == side && d == row.frame);

                out.push(DecisionEvent {
                    vehicle: row.id,
                    frame: row.frame,
                    t: f64::from(row.frame - 1) / rate,
                    speed: row.x_velocity.abs(),
                    length: row.length,
                    side,
                    preceding: preceding.clone(),
                    leader,
                    follower: neighbour(track, row, behind, &at, false, rule),
                    started,
                    scored: on_grid || started,
                    encounter,
                    first_encounter,
                });
            }
        }
    }
    out
}

/// The lateral centre (`y`) of lane `lane_id`, from the markings around it.
fn lane_centre(recording: &Recording, lane_id: u32) -> Option<f64> {
    let upper = &recording.meta.upper_lane_markings;
    let lower = &recording.meta.lower_lane_markings;
    // Lane ids count the markings above: 2..=upper.len() on the upper road, then the
    // lower road's.
    let (markings, k) = if lane_id as usize <= upper.len() {
        (upper, (lane_id as usize).checked_sub(2)?)
    } else {
        (lower, (lane_id as usize).checked_sub(upper.len() + 2)?)
    };
    Some(0.5 * (markings.get(k)? + markings.get(k + 1)?))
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
/// driving direction (ahead of it for `ahead`, else behind), its speed and acceleration;
/// none beyond the rule's perception range.
fn neighbour(
    track: &RecordedTrack<'_>,
    row: &TrackRow,
    other: u32,
    at: &HashMap<(u32, u32), &TrackRow>,
    ahead: bool,
    rule: &EventRule,
) -> Option<Neighbour> {
    if other == 0 {
        return None;
    }
    let o = at.get(&(other, row.frame))?;
    if (o.centre()[0] - row.centre()[0]).abs() > rule.perception_range {
        return None;
    }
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
    fn events_before_the_change_have_the_preceding_gap_and_the_one_at_its_decision_is_started() {
        let rule = EventRule::default();
        let events = decision_events(&recording(), &rule);
        let all_left: Vec<&DecisionEvent> = events
            .iter()
            .filter(|e| e.vehicle == 1 && e.side == Side::Left)
            .collect();
        let left: Vec<&DecisionEvent> = all_left.iter().copied().filter(|e| e.scored).collect();
        // Frame 1 (every 10 frames), then the decision, dated `decision_lead_s` (3 frames
        // at 20 Hz) before the lateral motion's start at frame 11; the change runs from
        // there until a second past its crossing; after it the vehicle has no preceding
        // vehicle.
        let decided = 11 - (rule.decision_lead_s * 20.0).round() as u32;
        assert_eq!(
            left.iter().map(|e| e.frame).collect::<Vec<_>>(),
            vec![1, decided]
        );
        assert!(!left[0].started && left[1].started);
        // Every frame up to the decision is there for a decision stepped frame by frame.
        assert_eq!(
            all_left.iter().map(|e| e.frame).collect::<Vec<_>>(),
            (1..=decided).collect::<Vec<_>>()
        );
        // One encounter behind vehicle 2 from the first frame.
        assert_eq!(left[1].encounter.frame, 1);
        assert_eq!(left[1].first_encounter, left[0].encounter);
        assert!((left[1].encounter.gap - 35.5).abs() < 1e-9);
        // 140 - (100 + 4.5) = 35.5 m at any frame (both at 1.5 m a frame).
        assert!((left[0].preceding.gap - 35.5).abs() < 1e-9, "{:?}", left[0]);
        assert_eq!(left[0].leader, None);
        // The rightmost lane has no lane to its right.
        assert!(events.iter().all(|e| e.side == Side::Left));
    }
}
