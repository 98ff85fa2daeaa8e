//! The summary of a run, computed from its trace alone (so any world gives the same
//! definitions).

use super::manoeuvres::{lane_changes, LaneChangeRecord};
use super::trace::TraceStep;
use crate::decision::{Decision, Level, Phase};
use serde::{Deserialize, Serialize};

/// Percentiles of the per-step compute time (us).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepTimes {
    /// Median (us).
    pub p50: f64,
    /// 95th percentile (us).
    pub p95: f64,
    /// 99th percentile (us).
    pub p99: f64,
    /// Slowest step (us).
    pub max: f64,
}

/// The figures a run is judged by. Times in s, distances in m; `None` (JSON null) where an
/// event did not happen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of trace steps.
    pub steps: usize,
    /// Time from the first to the last step (s).
    pub duration_s: f64,
    /// rho_e at the last step; `None` without a decision core or encounter.
    pub rho_e: Option<f64>,
    /// Aggressiveness level at the last step.
    pub level: Option<Level>,
    /// `lane_change` if a lane change was decided at any step, else `lane_keep`.
    pub decision: Decision,
    /// First step with LC_intention.
    pub t_intention: Option<f64>,
    /// The distance the ego had driven along the road from its start by that step (m): the
    /// paper's x of the intention, whose ego starts at x = 0.
    pub x_intention: Option<f64>,
    /// When the decision was taken: a lane change decided, or lane keeping locked at C.
    pub t_decision: Option<f64>,
    /// The ego's centre crosses the lane line (its lane index changes).
    pub t_lane_departure: Option<f64>,
    /// The ego has settled in the target lane (the decision core's criterion).
    pub t_lane_change_done: Option<f64>,
    /// When the ego arrived at the end of its route (the run's end `arrived`); the trace
    /// alone does not say, so [`summarise`] leaves it None and the run fills it in.
    #[serde(default)]
    pub t_arrived: Option<f64>,
    /// How the run ended (`duration`, `arrived`, `failed`), as `result.json`'s `end`;
    /// filled in by the run like `t_arrived`.
    #[serde(default)]
    pub end: Option<super::EndReason>,
    /// Number of collision onsets (a vehicle starting to overlap the ego).
    pub collisions: usize,
    /// Smallest bumper-to-bumper gap to a vehicle sharing lateral extent with the ego.
    pub min_gap_m: Option<f64>,
    /// Smallest time-to-collision to such a vehicle while closing in.
    pub min_ttc_s: Option<f64>,
    /// Largest |r|, the yaw rate (rad/s).
    pub max_abs_yaw_rate: f64,
    /// Largest |dr/dt| between consecutive steps (rad/s^2).
    pub max_abs_yaw_accel: f64,
    /// a_y = dv_y/dt + v_x r.
    pub max_abs_lat_accel: f64,
    /// Largest |da_y/dt|, the lateral jerk between consecutive a_y (m/s^3).
    #[serde(default)]
    pub max_abs_lat_jerk: f64,
    /// Largest distance between the commanded and the world's ego pose (co-simulation).
    pub max_sync_error_m: Option<f64>,
    /// Steps at which the controller fell back (failed QP or no corridor).
    pub controller_fallbacks: usize,
    /// Percentiles of the per-step compute time.
    pub step_time_us: StepTimes,
    /// Every lane change, with its comfort and surrogate safety measures (see
    /// [`super::manoeuvres`]).
    #[serde(default)]
    pub lane_changes: Vec<LaneChangeRecord>,
}

/// Nearest-rank percentile of an ascending-sorted, non-empty slice.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn max_abs(values: impl Iterator<Item = f64>) -> f64 {
    values.map(f64::abs).fold(0.0, f64::max)
}

/// Compute the summary of `trace` (steps in time order).
pub fn summarise(trace: &[TraceStep]) -> Summary {
    let first = |pred: &dyn Fn(&TraceStep) -> bool| trace.iter().find(|s| pred(s));
    let flag = |s: &TraceStep, f: fn(&crate::decision::DecisionOutput) -> bool| {
        s.decision.as_ref().is_some_and(f)
    };
    let intention = first(&|s| flag(s, |d| d.lc_intention));
    let start_lane = trace.first().map(|s| s.ego.lane);

    let mut colliding: Vec<&str> = Vec::new();
    let mut collisions = 0;
    let (mut min_gap, mut min_ttc) = (None::<f64>, None::<f64>);
    for step in trace {
        for id in &step.collisions {
            if !colliding.contains(&id.as_str()) {
                collisions += 1;
            }
        }
        colliding = step.collisions.iter().map(String::as_str).collect();

        let ego = step.ego.footprint();
        for other in &step.others {
            let fp = other.footprint();
            if !ego.shares_lane_with(&fp) {
                continue;
            }
            let gap = ego.longitudinal_gap(&fp);
            min_gap = Some(min_gap.map_or(gap, |m| m.min(gap)));
            let closing = if fp.x > ego.x {
                step.ego.state.vx - other.speed
            } else {
                other.speed - step.ego.state.vx
            };
            if closing > 0.0 && gap > 0.0 {
                let ttc = gap / closing;
                min_ttc = Some(min_ttc.map_or(ttc, |m| m.min(ttc)));
            }
        }
    }

    let pairs = || trace.windows(2).filter(|w| w[1].t > w[0].t);
    let max_abs_yaw_accel =
        max_abs(pairs().map(|w| (w[1].ego.state.r - w[0].ego.state.r) / (w[1].t - w[0].t)));
    let lat_accel: Vec<(f64, f64)> = pairs()
        .map(|w| {
            let a = (w[1].ego.state.vy - w[0].ego.state.vy) / (w[1].t - w[0].t)
                + w[0].ego.state.vx * w[0].ego.state.r;
            (w[0].t, a)
        })
        .collect();
    let max_abs_lat_accel = max_abs(lat_accel.iter().map(|a| a.1));
    let max_abs_lat_jerk = max_abs(
        lat_accel
            .windows(2)
            .filter(|w| w[1].0 > w[0].0)
            .map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0)),
    );

    let mut times: Vec<f64> = trace.iter().map(|s| s.step_time_us).collect();
    times.sort_by(f64::total_cmp);
    let step_time_us = if times.is_empty() {
        StepTimes {
            p50: 0.0,
            p95: 0.0,
            p99: 0.0,
            max: 0.0,
        }
    } else {
        StepTimes {
            p50: percentile(&times, 0.50),
            p95: percentile(&times, 0.95),
            p99: percentile(&times, 0.99),
            max: *times.last().unwrap_or(&0.0),
        }
    };

    let last = trace.last();
    let t_lane_departure = first(&|s| Some(s.ego.lane) != start_lane).map(|s| s.t);
    Summary {
        steps: trace.len(),
        duration_s: match (trace.first(), last) {
            (Some(a), Some(b)) => b.t - a.t,
            _ => 0.0,
        },
        rho_e: last.and_then(|s| s.decision.as_ref()?.rho_e),
        level: last.and_then(|s| s.decision.as_ref()?.level),
        // Without a decision core (SUMO drove the ego) the lane change is read off the lane.
        decision: if trace
            .iter()
            .any(|s| flag(s, |d| d.decision == Decision::LaneChange))
            || (trace.iter().all(|s| s.decision.is_none()) && t_lane_departure.is_some())
        {
            Decision::LaneChange
        } else {
            Decision::LaneKeep
        },
        t_intention: intention.map(|s| s.t),
        x_intention: intention
            .zip(trace.first())
            .map(|(s, first)| s.ego.road.s - first.ego.road.s),
        t_decision: first(&|s| {
            flag(s, |d| {
                d.decision == Decision::LaneChange || d.phase == Phase::KeepingLane
            })
        })
        .map(|s| s.t),
        t_lane_departure,
        t_lane_change_done: first(&|s| flag(s, |d| d.lane_change_completed)).map(|s| s.t),
        t_arrived: None,
        end: None,
        collisions,
        min_gap_m: min_gap,
        min_ttc_s: min_ttc,
        max_abs_yaw_rate: max_abs(trace.iter().map(|s| s.ego.state.r)),
        max_abs_yaw_accel,
        max_abs_lat_accel,
        max_abs_lat_jerk,
        max_sync_error_m: trace.iter().filter_map(|s| s.sync_error_m).reduce(f64::max),
        controller_fallbacks: trace
            .iter()
            .filter(|s| s.controller_fallback.is_some())
            .count(),
        step_time_us,
        lane_changes: lane_changes(trace),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decision::{DecisionInput, DecisionMaker};
    use crate::geometry::Vehicle;
    use crate::motion::{EgoState, Input};
    use crate::params::Params;
    use crate::record::EgoSample;

    fn step(t: f64, ego_y: f64, r: f64, other_x: f64, collide: bool, time_us: f64) -> TraceStep {
        let mut dm = DecisionMaker::new(Params::default(), None);
        let decision = dm
            .step(&DecisionInput {
                t,
                ego_speed: 13.0,
                ego_lane: 0,
                ego_lateral_offset: 0.0,
                target_lane: None,
                preceding: None,
                target_reason: Default::default(),
                desired_speed: 13.0,
                leader: None,
                follower: None,
                urgency: 0.0,
            })
            .unwrap();
        TraceStep {
            t,
            ego: EgoSample {
                state: EgoState {
                    x: 13.0 * t,
                    y: ego_y,
                    psi: 0.0,
                    vx: 13.0,
                    vy: 0.0,
                    r,
                },
                input: Input::default(),
                road: crate::road::RoadPose {
                    s: 13.0 * t,
                    d: ego_y - 5.25,
                    psi: 0.0,
                },
                lane: (ego_y / 3.5).round() as usize,
                length: 4.5,
                width: 1.8,
            },
            others: vec![Vehicle {
                id: "p".into(),
                x: other_x,
                y: 0.0,
                psi: 0.0,
                speed: 10.0,
                lane: 0,
                length: 4.5,
                width: 1.8,
            }],
            decision: Some(decision),
            desired_speed: None,
            preceding: None,
            leader: None,
            follower: None,
            lane_choice: None,
            corridor: None,
            plan: Vec::new(),
            field: None,
            controller_fallback: None,
            step_time_us: time_us,
            sync_error_m: None,
            sync_yaw_error_rad: None,
            sumo_lane: None,
            collisions: if collide { vec!["p".into()] } else { vec![] },
        }
    }

    #[test]
    fn a_lane_change_sumo_drives_spans_its_lateral_movement() {
        // No decision core: SUMO drove the ego. A jump (LC2013) is one step long; a
        // sublane change (SL2015) at 1 m/s over 3.5 m lasts as long as the ego moves.
        let world_driven = |y: &[f64]| -> Vec<TraceStep> {
            y.iter()
                .enumerate()
                .map(|(k, &y)| TraceStep {
                    decision: None,
                    ..step(k as f64 * 0.05, y, 0.0, 500.0, false, 0.0)
                })
                .collect()
        };
        let mut jump = vec![0.0; 10];
        jump.extend([3.5; 10]);
        let lcs = lane_changes(&world_driven(&jump));
        assert_eq!(lcs.len(), 1);
        assert!(
            (lcs[0].duration_s - 0.05).abs() < 1e-9,
            "{}",
            lcs[0].duration_s
        );

        let mut sublane = vec![0.0; 10];
        sublane.extend((1..=70).map(|k| 0.05 * k as f64));
        sublane.extend([3.5; 10]);
        let lcs = lane_changes(&world_driven(&sublane));
        assert_eq!(lcs.len(), 1);
        assert_eq!((lcs[0].from_lane, lcs[0].to_lane), (0, 1));
        assert!(
            (lcs[0].duration_s - 3.5).abs() < 0.051,
            "{}",
            lcs[0].duration_s
        );
    }

    #[test]
    fn summary_by_hand() {
        let trace = vec![
            step(0.0, 0.0, 0.0, 20.0, false, 100.0),
            step(0.05, 0.0, 0.1, 19.0, true, 300.0),
            step(0.10, 2.0, -0.1, 18.0, true, 200.0),
            step(0.15, 3.5, 0.0, 17.0, false, 400.0),
            step(0.20, 3.5, 0.0, 17.0, true, 50.0),
        ];
        let s = summarise(&trace);
        assert_eq!(s.collisions, 2, "two onsets");
        assert_eq!(s.t_lane_departure, Some(0.10));
        // Gap at t = 0.05: ego x 0.65, other at 19 -> 19 - 0.65 - 4.5 = 13.85 m;
        // at t = 0 it is 20 - 4.5 = 15.5; later the ego no longer shares its lane.
        assert!(
            (s.min_gap_m.unwrap() - 13.85).abs() < 1e-9,
            "{:?}",
            s.min_gap_m
        );
        assert!((s.min_ttc_s.unwrap() - 13.85 / 3.0).abs() < 1e-9);
        assert_eq!(s.max_abs_yaw_rate, 0.1);
        assert!(
            (s.max_abs_yaw_accel - 4.0).abs() < 1e-9,
            "(−0.1 − 0.1) / 0.05"
        );
        assert!((s.max_abs_lat_accel - 1.3).abs() < 1e-9, "v_x r = 13 * 0.1");
        // a_y at t = 0, 0.05, 0.1, 0.15: 0, 1.3, -1.3, 0; its steepest change 2.6 / 0.05.
        assert!(
            (s.max_abs_lat_jerk - 52.0).abs() < 1e-9,
            "{}",
            s.max_abs_lat_jerk
        );
        assert_eq!(s.step_time_us.p50, 200.0);
        assert_eq!(s.step_time_us.max, 400.0);
        assert_eq!(s.decision, Decision::LaneKeep);
        assert_eq!(s.t_intention, None);
    }

    #[test]
    fn empty_trace_has_a_summary() {
        let s = summarise(&[]);
        assert_eq!(s.steps, 0);
        assert_eq!(s.min_gap_m, None);
    }
}
