//! One record per lane change of a run, from its trace alone: what the regression gate
//! and the comparison report measure a lane change by.
//!
//! A lane change starts at the step the decision starts it and ends when it completes
//! (settled in the target lane), is aborted, is cancelled (no corridor), or the run ends.
//! The surrogate safety measures follow the definitions of SUMO's SSM device
//! (sumo.dlr.de/docs/Simulation/Output/SSM_Device.html), between the ego and every vehicle
//! in its way at each step (sharing its lane, or both lanes while it crosses the line), in
//! both roles (the ego following, or being followed), with the space gap s measured bumper
//! to bumper along the road:
//! - TTC = s / (v_follower - v_leader), only while the follower is faster;
//! - time headway (the device's TGap) = s / v_follower;
//! - DRAC = (v_follower - v_leader)^2 / (2 s), only while the follower is faster.
//!
//! Induced braking: the hardest deceleration (speed drops over [`BRAKING_AVERAGE_S`]) of the new follower
//! (the nearest vehicle behind the ego in the target lane when the ego's centre entered
//! it) within [`INDUCED_BRAKING_WINDOW_S`] after that. Vehicles farther back brake for
//! the new follower, not for the ego, and are not counted.

use super::trace::TraceStep;
use crate::decision::{Phase, TargetReason};
use serde::{Deserialize, Serialize};

/// How long after the ego enters a lane a braking of that lane's followers is counted as
/// caused by it (s).
pub const INDUCED_BRAKING_WINDOW_S: f64 = 5.0;

/// The induced braking is the speed drop over this long, divided by it (s): SUMO's driver
/// imperfection (sigma > 0) makes single 0.05 s steps jump by up to a few m/s^2 without a
/// reason, which a braking measure should not count.
pub const BRAKING_AVERAGE_S: f64 = 0.5;

/// A follower's braking counts as caused by the ego only while it closes in on the ego or
/// follows it closer than this time headway (s, SUMO's default `tau`): a car that brakes
/// with the ego well ahead and pulling away brakes for something else (a lower speed limit
/// ahead, its own leader), as the exit's traffic does for the exit ramp's 80 km/h.
pub const INDUCED_HEADWAY_S: f64 = 1.0;

/// How a lane change ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneChangeOutcome {
    /// Settled in the target lane.
    Completed,
    /// Its gap closed before the lane line; the ego went back (lcsim's abort).
    Aborted,
    /// The motion layer found no corridor; the decision fell back to lane keeping.
    Cancelled,
    /// Still under way when the run ended.
    Unfinished,
}

/// One lane change and how it went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneChangeRecord {
    /// Lane left (0 = rightmost).
    pub from_lane: usize,
    /// Lane entered.
    pub to_lane: usize,
    /// Why the target lane was chosen; `None` when SUMO drove the ego (its reasons are
    /// its own).
    pub reason: Option<TargetReason>,
    /// How it ended.
    pub outcome: LaneChangeOutcome,
    /// The target lane's speed minus the own lane's when it was decided (m/s; the
    /// incentive's measure, see `lane_change.incentive`): negative is a slower lane.
    pub speed_gain: Option<f64>,
    /// Decided at (s).
    pub t_start: f64,
    /// The ego's centre entered the target lane at (s); `None` if it never did.
    pub t_lane_line: Option<f64>,
    /// Ended at (s).
    pub t_end: f64,
    /// t_end - t_start (s).
    pub duration_s: f64,
    /// Largest |lateral acceleration| of the ego during it (m/s^2).
    pub peak_lateral_accel: f64,
    /// Largest |yaw rate| (rad/s).
    pub peak_yaw_rate: f64,
    /// Largest |lateral jerk| (m/s^3), from consecutive lateral accelerations.
    pub peak_lateral_jerk: f64,
    /// Smallest TTC to a vehicle in the ego's way (s); `None` if no one was closing in.
    pub min_ttc_s: Option<f64>,
    /// Smallest time headway (s); `None` without vehicles in the ego's way.
    pub min_time_headway_s: Option<f64>,
    /// Largest DRAC (m/s^2); `None` if no one was closing in.
    pub max_drac: Option<f64>,
    /// Hardest braking of a vehicle the ego moved in front of, within 5 s (m/s^2);
    /// `None` if there was none (or the ego never entered the lane).
    pub induced_braking: Option<f64>,
    /// The vehicle that braked hardest.
    pub induced_braking_by: Option<String>,
}

/// Lateral acceleration of the ego at step i (m/s^2): dv_y/dt + v_x r, as the summary.
fn lateral_accel(trace: &[TraceStep], i: usize) -> Option<f64> {
    let (a, b) = (trace.get(i)?, trace.get(i + 1)?);
    let dt = b.t - a.t;
    (dt > 0.0).then(|| (b.ego.state.vy - a.ego.state.vy) / dt + a.ego.state.vx * a.ego.state.r)
}

/// Bumper-to-bumper gap along the road between the ego and `other` at a step, and whether
/// the other is ahead: their separation projected on the road's direction at the ego.
fn gap_along_road(step: &TraceStep, other: &crate::geometry::Vehicle) -> (f64, bool) {
    let e = &step.ego;
    let theta = e.state.psi - e.road.psi;
    let along = (other.x - e.state.x) * theta.cos() + (other.y - e.state.y) * theta.sin();
    (along.abs() - 0.5 * (e.length + other.length), along > 0.0)
}

/// Whether `other` is in the ego's way along the road: their lateral separation across the
/// road is less than half their widths plus [`crate::geometry::IN_THE_WAY_MARGIN_M`]
/// ([`crate::geometry::in_the_way_across`]). A car the ego passes
/// in the next lane is not (its "TTC" would measure nothing).
fn in_the_way(step: &TraceStep, other: &crate::geometry::Vehicle) -> bool {
    let e = &step.ego;
    let theta = e.state.psi - e.road.psi;
    let across = -(other.x - e.state.x) * theta.sin() + (other.y - e.state.y) * theta.cos();
    crate::geometry::in_the_way_across(across, e.width, other.width)
}

/// A step whose lateral offset from the road's reference line moves by more than this
/// (m) is part of a lane change SUMO drives: 1 mm per step is 2 cm/s at 0.05 s, far under
/// SL2015's lateral speeds (1 m/s by default) and over the numerical noise of a lane
/// centre.
const LATERAL_MOTION_M: f64 = 1e-3;

/// The lane changes of `trace`, in time order. Without a decision core (SUMO drove the
/// ego) each change of the ego's lane is one, over the steps around it in which the ego
/// moves laterally: with LC2013 (no sublanes) a jump between two steps, with SL2015 (the
/// sublane model) the whole lateral movement.
pub fn lane_changes(trace: &[TraceStep]) -> Vec<LaneChangeRecord> {
    if trace.iter().all(|s| s.decision.is_none()) {
        let moving =
            |k: usize| (trace[k + 1].ego.road.d - trace[k].ego.road.d).abs() > LATERAL_MOTION_M;
        let mut out: Vec<LaneChangeRecord> = Vec::new();
        let mut last_end = 0;
        for i in 0..trace.len().saturating_sub(1) {
            // A new lane number without lateral motion is the road's, not a lane change:
            // lanes are numbered per edge, and where lanes are added or dropped on the
            // right (an on-ramp's acceleration lane) the same band has another number.
            if trace[i].ego.lane == trace[i + 1].ego.lane || !moving(i) {
                continue;
            }
            let mut start = i;
            while start > last_end && moving(start - 1) {
                start -= 1;
            }
            let mut end = i + 1;
            while end + 1 < trace.len()
                && moving(end)
                && trace[end].ego.lane == trace[end + 1].ego.lane
            {
                end += 1;
            }
            out.push(record(
                trace,
                start,
                end,
                trace[i].ego.lane,
                trace[i + 1].ego.lane,
                None,
                LaneChangeOutcome::Completed,
            ));
            last_end = end;
        }
        return out;
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < trace.len() {
        let started = trace[i]
            .decision
            .as_ref()
            .filter(|d| d.lane_change_started());
        let Some(start) = started else {
            i += 1;
            continue;
        };
        let Phase::ChangingLanes { from, to, .. } = start.phase else {
            i += 1;
            continue;
        };
        let reason = Some(start.target_reason.unwrap_or_default());
        // The last step of the manoeuvre and how it ended.
        let mut end = trace.len() - 1;
        let mut outcome = LaneChangeOutcome::Unfinished;
        for (j, s) in trace.iter().enumerate().skip(i + 1) {
            let Some(d) = &s.decision else { continue };
            if d.lane_change_completed {
                (end, outcome) = (j, LaneChangeOutcome::Completed);
                break;
            }
            if d.lane_change_aborted {
                (end, outcome) = (j, LaneChangeOutcome::Aborted);
                break;
            }
            if !matches!(d.phase, Phase::ChangingLanes { .. }) {
                (end, outcome) = (j, LaneChangeOutcome::Cancelled);
                break;
            }
        }
        let mut r = record(trace, i, end, from, to, reason, outcome);
        r.speed_gain = start.speed_gain;
        out.push(r);
        i = end + 1;
    }
    out
}

fn record(
    trace: &[TraceStep],
    start: usize,
    end: usize,
    from: usize,
    to: usize,
    reason: Option<TargetReason>,
    outcome: LaneChangeOutcome,
) -> LaneChangeRecord {
    let steps = &trace[start..=end];
    let accels: Vec<(f64, f64)> = (start..=end)
        .filter_map(|i| Some((trace[i].t, lateral_accel(trace, i)?)))
        .collect();
    let peak_lateral_accel = accels.iter().map(|a| a.1.abs()).fold(0.0, f64::max);
    let peak_lateral_jerk = accels
        .windows(2)
        .filter(|w| w[1].0 > w[0].0)
        .map(|w| ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs())
        .fold(0.0, f64::max);
    let peak_yaw_rate = steps
        .iter()
        .map(|s| s.ego.state.r.abs())
        .fold(0.0, f64::max);

    let (mut min_ttc, mut min_thw, mut max_drac) = (None::<f64>, None::<f64>, None::<f64>);
    let keep_min = |m: &mut Option<f64>, v: f64| *m = Some(m.map_or(v, |m| m.min(v)));
    for s in steps {
        for o in s.others.iter().filter(|o| in_the_way(s, o)) {
            let (gap, ahead) = gap_along_road(s, o);
            if gap <= 0.0 {
                continue;
            }
            let (v_follower, v_leader) = if ahead {
                (s.ego.state.vx, o.speed)
            } else {
                (o.speed, s.ego.state.vx)
            };
            if v_follower > 0.0 {
                keep_min(&mut min_thw, gap / v_follower);
            }
            let closing = v_follower - v_leader;
            if closing > 0.0 {
                keep_min(&mut min_ttc, gap / closing);
                let drac = closing * closing / (2.0 * gap);
                max_drac = Some(max_drac.map_or(drac, |m: f64| m.max(drac)));
            }
        }
    }

    // Who the ego moved in front of, and how hard they braked afterwards.
    let entered = (start..=end).find(|&i| trace[i].ego.lane == to);
    let (mut induced, mut induced_by) = (None::<f64>, None::<String>);
    if let Some(e) = entered {
        let at = &trace[e];
        // The new follower: the nearest vehicle behind the ego in the lane it entered.
        let behind: Vec<&str> = at
            .others
            .iter()
            .filter(|o| o.lane == to && !gap_along_road(at, o).1)
            .min_by(|a, b| gap_along_road(at, a).0.total_cmp(&gap_along_road(at, b).0))
            .map(|o| o.id.as_str())
            .into_iter()
            .collect();
        let window = trace[e..]
            .iter()
            .take_while(|s| s.t <= at.t + INDUCED_BRAKING_WINDOW_S + 1e-9)
            .collect::<Vec<_>>();
        for (k, s0) in window.iter().enumerate() {
            let Some(s1) = window[k..]
                .iter()
                .find(|s| s.t >= s0.t + BRAKING_AVERAGE_S - 1e-9)
            else {
                break;
            };
            let dt = s1.t - s0.t;
            for id in &behind {
                fn other<'t>(s: &'t TraceStep, id: &str) -> Option<&'t crate::geometry::Vehicle> {
                    s.others.iter().find(|o| o.id == id)
                }
                let speed = |s: &TraceStep| other(s, id).map(|o| o.speed);
                let held_up = other(s0, id).is_some_and(|o| {
                    o.speed > s0.ego.state.vx
                        || gap_along_road(s0, o).0 < INDUCED_HEADWAY_S * o.speed
                });
                if !held_up {
                    continue;
                }
                if let (Some(v0), Some(v1)) = (speed(s0), speed(s1)) {
                    let decel = (v0 - v1) / dt;
                    if decel > induced.unwrap_or(0.0) {
                        induced = Some(decel);
                        induced_by = Some(id.to_string());
                    }
                }
            }
        }
        if induced.is_none() && !behind.is_empty() {
            induced = Some(0.0);
        }
    }

    LaneChangeRecord {
        from_lane: from,
        to_lane: to,
        reason,
        outcome,
        speed_gain: None,
        t_start: trace[start].t,
        t_lane_line: entered.map(|i| trace[i].t),
        t_end: trace[end].t,
        duration_s: trace[end].t - trace[start].t,
        peak_lateral_accel,
        peak_yaw_rate,
        peak_lateral_jerk,
        min_ttc_s: min_ttc,
        min_time_headway_s: min_thw,
        max_drac,
        induced_braking: induced,
        induced_braking_by: induced_by,
    }
}
