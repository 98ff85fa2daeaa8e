//! Tests only: forced manoeuvres (no decision core) in a constant-speed scene, to check
//! the controller on its own. Runs with the decision core use `crate::world`.

use super::controller::{ControlOutput, Controller, Fallback};
use super::model::{self, EgoState, Input};
use super::{Manoeuvre, Obstacle, Road};
use crate::geometry::Footprint;
use serde::{Deserialize, Serialize};

/// A scene: road, ego, other vehicles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    pub road: Road,
    pub ego: EgoState,
    pub others: Vec<Obstacle>,
}

/// Indices of the Table II vehicles in [`table_ii`]'s `others`.
pub mod table_ii_index {
    pub const PRECEDING: usize = 0;
    pub const LEADER: usize = 1;
    pub const FOLLOWER: usize = 2;
}

/// Table II (Section V-A, from `params.scenario`): two 3.5 m lanes, ego at (0, 0) at
/// `ego_speed`, the preceding car, the leader and the follower at their gaps (bumper to
/// bumper) and speeds; every car is `length` x `width`.
pub fn table_ii(ego_speed: f64, length: f64, width: f64) -> Scenario {
    let params = crate::params::ScenarioParams {
        vehicle_length: length,
        ..Default::default()
    };
    let road = Road::straight(3.5, 2);
    Scenario {
        road,
        ego: EgoState::straight(0.0, 0.0, ego_speed),
        others: params
            .table_ii()
            .iter()
            .map(|v| {
                let x = params.centre_offset(v.gap, length);
                Obstacle::along_road(x, road.lane_centre(v.lane), length, width, v.speed)
            })
            .collect(),
    }
}

/// One closed-loop step's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// Time at the start of the step, s.
    pub t: f64,
    /// Ego state at t.
    pub ego: EgoState,
    /// Command applied over [t, t + T_s].
    pub input: Input,
    /// Yaw acceleration at t under the command, rad/s^2.
    pub yaw_accel: f64,
    /// Lateral acceleration at t under the command, m/s^2.
    pub lateral_accel: f64,
    /// Smallest body-to-body distance to another vehicle at t, m.
    pub min_gap: f64,
    /// The ego's body lies between the road edges.
    pub on_road: bool,
    /// The centre was inside the corridor at its x (CDT-APF-MPC with a corridor only).
    pub in_corridor: Option<bool>,
    /// The controller's fallback, if any.
    pub fallback: Option<Fallback>,
    pub qp_iterations: u32,
}

/// Summary of a closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// First time the ego's centre crosses `line_y`, s.
    pub lane_line_time: Option<f64>,
    /// Time from which the ego stays within the tolerance of the target centre, s.
    pub settle_time: Option<f64>,
    pub peak_yaw_rate: f64,
    pub peak_yaw_accel: f64,
    pub peak_lateral_accel: f64,
    pub peak_steer: f64,
    pub min_gap: f64,
    pub collided: bool,
    pub left_road: bool,
    /// Steps where a corridor existed but the ego's body was outside it.
    pub corridor_violations: usize,
    pub fallbacks: usize,
    pub final_y: f64,
    pub final_speed: f64,
}

/// Run `controller` for `steps` periods with a fixed `manoeuvre` and `v_target`.
pub fn run(
    controller: &mut Controller,
    scenario: &Scenario,
    manoeuvre: &Manoeuvre,
    v_target: f64,
    steps: usize,
) -> Vec<TraceStep> {
    let cfg = controller.config().clone();
    let vp = cfg.vehicle.clone();
    let ts = cfg.mpc.ts;
    let mut ego = scenario.ego;
    let mut others = scenario.others.clone();
    let mut u_prev = Input::default();
    let mut trace = Vec::with_capacity(steps);
    for k in 0..steps {
        let out: ControlOutput =
            controller.step(&ego, &u_prev, &others, &scenario.road, manoeuvre, v_target);
        let s = ego.to_array();
        let u = out.input.to_array();
        let body = Footprint::new(ego.x, ego.y, ego.psi, vp.length, vp.width);
        let min_gap = others
            .iter()
            .map(|o| body.distance(&o.footprint()))
            .fold(f64::INFINITY, f64::min);
        let body = body.corners();
        let on_road = body
            .iter()
            .all(|c| c[1] >= scenario.road.y_min && c[1] <= scenario.road.y_max);
        // The centre against the bounds at its x: Eq. (10) bounds the centre (its offset
        // w/2 + d_c keeps the body off the bound); the channel hugs the ego's grown
        // footprint and ramps up from its centre, so the body overhangs it there by design.
        let in_corridor = out.corridor.as_ref().map(|c| {
            let (lo, up) = c.bounds_at(ego.x);
            ego.y > lo && ego.y < up
        });
        trace.push(TraceStep {
            t: k as f64 * ts,
            ego,
            input: out.input,
            yaw_accel: model::yaw_acceleration(&vp, &s, &u),
            lateral_accel: model::lateral_acceleration(&vp, &s, &u),
            min_gap,
            on_road,
            in_corridor,
            fallback: out.fallback.clone(),
            qp_iterations: out.qp_iterations,
        });
        ego = EgoState::from_array(&model::step(&vp, &s, &u, ts, 0.0));
        for o in others.iter_mut() {
            o.x += o.speed * o.psi.cos() * ts;
            o.y += o.speed * o.psi.sin() * ts;
        }
        u_prev = out.input;
    }
    trace
}

/// Metrics of a trace: lane line at `line_y`, target centre `target_y` within `tolerance`.
pub fn metrics(trace: &[TraceStep], line_y: f64, target_y: f64, tolerance: f64) -> RunMetrics {
    let upward = target_y > line_y;
    let lane_line_time = trace
        .iter()
        .find(|s| {
            if upward {
                s.ego.y >= line_y
            } else {
                s.ego.y <= line_y
            }
        })
        .map(|s| s.t);
    let last_out = trace
        .iter()
        .rposition(|s| (s.ego.y - target_y).abs() > tolerance);
    let settle_time = match last_out {
        None => trace.first().map(|s| s.t),
        Some(i) if i + 1 < trace.len() => Some(trace[i + 1].t),
        Some(_) => None,
    };
    let peak = |f: &dyn Fn(&TraceStep) -> f64| trace.iter().map(f).fold(0.0, f64::max);
    let min_gap = trace
        .iter()
        .map(|s| s.min_gap)
        .fold(f64::INFINITY, f64::min);
    let last = trace.last();
    RunMetrics {
        lane_line_time,
        settle_time,
        peak_yaw_rate: peak(&|s| s.ego.r.abs()),
        peak_yaw_accel: peak(&|s| s.yaw_accel.abs()),
        peak_lateral_accel: peak(&|s| s.lateral_accel.abs()),
        peak_steer: peak(&|s| s.input.delta_f.abs()),
        min_gap,
        collided: min_gap <= 0.0,
        left_road: trace.iter().any(|s| !s.on_road),
        corridor_violations: trace
            .iter()
            .filter(|s| s.in_corridor == Some(false))
            .count(),
        fallbacks: trace.iter().filter(|s| s.fallback.is_some()).count(),
        final_y: last.map_or(f64::NAN, |s| s.ego.y),
        final_speed: last.map_or(f64::NAN, |s| s.ego.vx),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_ii_gaps_are_bumper_to_bumper() {
        let s = table_ii(13.0, 4.5, 1.8);
        let ego_front = s.ego.x + 2.25;
        let ego_rear = s.ego.x - 2.25;
        let p = &s.others[table_ii_index::PRECEDING];
        let l = &s.others[table_ii_index::LEADER];
        let f = &s.others[table_ii_index::FOLLOWER];
        assert!((p.x - 2.25 - ego_front - 35.0).abs() < 1e-12);
        assert!((l.x - 2.25 - ego_front - 5.0).abs() < 1e-12);
        assert!((ego_rear - (f.x + 2.25) - 20.0).abs() < 1e-12);
        assert_eq!((p.y, l.y, f.y), (0.0, 3.5, 3.5));
    }
}
