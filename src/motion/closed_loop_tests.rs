//! Closed-loop acceptance tests on the Table II geometry (constant-speed world), the
//! controllers' fallbacks, and a property test of the controller's output.
//! Run with `--nocapture` to see the metrics.

use super::controller::{Controller, ControllerKind, Fallback};
use super::model::{EgoState, Input};
use super::mpc::QpStatus;
use super::test_world::{self as world, table_ii_index, RunMetrics, Scenario, TraceStep};
use super::{Manoeuvre, MotionConfig, Obstacle};
use proptest::prelude::*;

const STEPS: usize = 200; // 10 s

fn scenario(cfg: &MotionConfig) -> Scenario {
    world::table_ii(13.0, cfg.vehicle.length, cfg.vehicle.width)
}

fn forced_lane_change(kind: ControllerKind, cfg: MotionConfig) -> (RunMetrics, Vec<TraceStep>) {
    let sc = scenario(&cfg);
    let mut c = Controller::new(kind, cfg);
    let m = Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: Some(table_ii_index::LEADER),
    };
    let v = sc.others[table_ii_index::LEADER].speed;
    let trace = world::run(&mut c, &sc, &m, v, STEPS);
    (world::metrics(&trace, 1.75, 3.5, 0.2), trace)
}

fn assert_clean_lane_change(kind: ControllerKind, m: &RunMetrics) {
    println!("{kind:?} forced lane change: {m:?}");
    assert!(
        !m.collided && m.min_gap > 0.5,
        "{kind:?}: min gap {}",
        m.min_gap
    );
    assert!(!m.left_road, "{kind:?} left the road");
    assert_eq!(m.corridor_violations, 0, "{kind:?} left its corridor");
    assert_eq!(m.fallbacks, 0, "{kind:?} needed a fallback");
    let cross = m.lane_line_time.expect("crosses the lane line");
    let settle = m.settle_time.expect("settles in the target lane");
    assert!(
        cross > 0.0 && settle > cross && settle < 8.0,
        "{cross} {settle}"
    );
    assert!((m.final_y - 3.5).abs() < 0.2 && (m.final_speed - 14.0).abs() < 0.2);
    // A passenger-car manoeuvre, not a jump: well inside the tyres' linear range.
    assert!(
        m.peak_lateral_accel < 6.0,
        "{kind:?}: {}",
        m.peak_lateral_accel
    );
}

#[test]
fn cdt_apf_mpc_changes_lane_on_table_ii() {
    let (m, trace) = forced_lane_change(ControllerKind::CdtApfMpc, MotionConfig::default());
    assert_clean_lane_change(ControllerKind::CdtApfMpc, &m);
    // A corridor was found at every step, and the ego's body stayed within it.
    assert!(trace.iter().all(|s| s.in_corridor == Some(true)));
}

#[test]
fn apf_mpc_changes_lane_on_table_ii() {
    let (m, trace) = forced_lane_change(ControllerKind::ApfMpc, MotionConfig::default());
    assert_clean_lane_change(ControllerKind::ApfMpc, &m);
    assert!(trace.iter().all(|s| s.in_corridor.is_none()));
}

#[test]
fn cdt_with_a_fixed_snapshot_corridor_is_faster_but_harsher() {
    // `corridor.moving_target = false` reads the corridor as a fixed snapshot: the target
    // region 3 m ahead then covers most of the horizon and pulls the ego over hard.
    // The paper's MPC (no comfort limits): with them the snapshot's jump cannot be made
    // at all, and the ego runs into the leader's box instead of out of its lane.
    let mut paper = MotionConfig::default();
    paper.comfort.enabled = false;
    let mut cfg = paper.clone();
    cfg.corridor.moving_target = false;
    let (fixed, _) = forced_lane_change(ControllerKind::CdtApfMpc, cfg);
    let (moving, _) = forced_lane_change(ControllerKind::CdtApfMpc, paper);
    println!("CdtApfMpc fixed snapshot: {fixed:?}");
    assert!(!fixed.collided);
    assert!(fixed.lane_line_time.unwrap() < moving.lane_line_time.unwrap());
    assert!(fixed.peak_yaw_accel > moving.peak_yaw_accel);
}

#[test]
fn forced_lane_keep_stays_in_lane_behind_the_preceding_car() {
    for kind in [ControllerKind::CdtApfMpc, ControllerKind::ApfMpc] {
        let cfg = MotionConfig::default();
        let sc = scenario(&cfg);
        let (len, half_w) = (cfg.vehicle.length, 0.5 * cfg.vehicle.width);
        let mut c = Controller::new(kind, cfg);
        let m = Manoeuvre::LaneKeep {
            lane: 0,
            preceding: Some(table_ii_index::PRECEDING),
        };
        let v = sc.others[table_ii_index::PRECEDING].speed;
        let trace = world::run(&mut c, &sc, &m, v, 300);
        let met = world::metrics(&trace, 1.75, 0.0, 0.2);
        println!("{kind:?} forced lane keep: {met:?}");
        assert!(!met.collided && met.fallbacks == 0);
        for (k, s) in trace.iter().enumerate() {
            // Body inside lane 0 (|y| + w/2 <= 1.75).
            assert!(
                s.ego.y.abs() + half_w <= 1.75,
                "{kind:?} left its lane: {s:?}"
            );
            // Behind the preceding car, which started 35 m ahead at 10 m/s.
            let preceding_x = sc.others[table_ii_index::PRECEDING].x + 10.0 * 0.05 * k as f64;
            let gap = preceding_x - 0.5 * len - (s.ego.x + 0.5 * len);
            assert!(gap > 20.0, "{kind:?} gap {gap} at step {k}");
        }
        let last = trace.last().unwrap();
        assert!(
            (last.ego.vx - 10.0).abs() < 0.1,
            "{kind:?}: {}",
            last.ego.vx
        );
    }
}

#[test]
fn blocked_target_falls_back_to_keeping_the_lane() {
    // The leader's rear is at 17.75 m, so the target point is x = 13.5 m in lane 1; a car
    // driving there (13 m/s, like the ego) blocks it: no corridor.
    let cfg = MotionConfig::default();
    let road = world::table_ii(13.0, 4.5, 1.8).road;
    let ego = EgoState::straight(0.0, 0.0, 13.0);
    let others = vec![
        Obstacle::along_road(20.0, 3.5, 4.5, 1.8, 13.0),
        Obstacle::along_road(13.0, 3.5, 4.5, 1.8, 13.0),
    ];
    let m = Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: Some(0),
    };
    let mut c = Controller::new(ControllerKind::CdtApfMpc, cfg);
    let mut state = ego;
    let mut u = Input::default();
    let mut others = others;
    for _ in 0..40 {
        let out = c.step(&state, &u, &others, &road, &m, 14.0);
        for o in others.iter_mut() {
            o.x += o.speed * 0.05;
        }
        assert!(out.corridor.is_none());
        assert!(
            matches!(out.fallback, Some(Fallback::NoCorridor(_))),
            "{:?}",
            out.fallback
        );
        assert_eq!(out.solve_status, Some(QpStatus::Solved));
        // It keeps the lane and does not speed up.
        assert!(out.input.a_x <= 1e-6);
        u = out.input;
        state = out.predicted[1];
        assert!(state.y.abs() < 0.05, "{state:?}");
    }
}

#[test]
fn failed_qp_falls_back_to_braking_then_to_the_shifted_plan() {
    let sc = scenario(&MotionConfig::default());
    let m = Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: Some(table_ii_index::LEADER),
    };
    // An iteration limit Clarabel cannot meet, without and with a previous plan.
    let mut starved = MotionConfig::default();
    starved.mpc.qp_max_iter = 1;
    let mut fresh = Controller::new(ControllerKind::CdtApfMpc, starved.clone());
    let out = fresh.step(
        &sc.ego,
        &Input::new(0.01, 0.0),
        &sc.others,
        &sc.road,
        &m,
        14.0,
    );
    assert!(
        matches!(out.fallback, Some(Fallback::Braking { .. })),
        "{:?}",
        out.fallback
    );
    assert_eq!(out.input.delta_f, 0.01);
    assert_eq!(out.input.a_x, -starved.mpc.fallback_decel);
    assert_eq!(out.solve_status, Some(QpStatus::Failed));
    // With a previous plan, the shifted plan: its first input is the old second one.
    let mut warm = Controller::new(ControllerKind::CdtApfMpc, starved);
    let first = {
        let mut c2 = Controller::new(ControllerKind::CdtApfMpc, MotionConfig::default());
        let o = c2.step(&sc.ego, &Input::default(), &sc.others, &sc.road, &m, 14.0);
        warm.set_previous_plan(o.planned.clone());
        o
    };
    let out = warm.step(&sc.ego, &first.input, &sc.others, &sc.road, &m, 14.0);
    assert!(
        matches!(out.fallback, Some(Fallback::ShiftedPlan { .. })),
        "{:?}",
        out.fallback
    );
    assert_eq!(out.input, first.planned[1]);
    assert!(out.predicted.iter().all(|s| s.is_finite()));
}

#[test]
fn non_finite_state_brakes_straight() {
    let sc = scenario(&MotionConfig::default());
    let mut c = Controller::new(ControllerKind::ApfMpc, MotionConfig::default());
    let bad = EgoState {
        vy: f64::NAN,
        ..sc.ego
    };
    let m = Manoeuvre::LaneKeep {
        lane: 0,
        preceding: None,
    };
    let out = c.step(&bad, &Input::default(), &sc.others, &sc.road, &m, 13.0);
    assert_eq!(out.fallback, Some(Fallback::InvalidState));
    assert_eq!(out.input.delta_f, 0.0);
    assert!(out.input.a_x < 0.0);
}

fn kind_strategy() -> impl Strategy<Value = ControllerKind> {
    prop_oneof![
        Just(ControllerKind::CdtApfMpc),
        Just(ControllerKind::ApfMpc)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Whatever the state, the command is finite and within the Section V-A bounds, and
    /// so is the whole plan.
    #[test]
    fn controller_output_is_finite_and_bounded(
        kind in kind_strategy(),
        y in -1.5f64..5.0,
        psi in -0.4f64..0.4,
        vx in 0.0f64..35.0,
        vy in -1.5f64..1.5,
        r in -0.8f64..0.8,
        delta_prev in -0.6f64..0.6,
        a_prev in -6.0f64..6.0,
        leader_gap in -10.0f64..40.0,
        change in any::<bool>(),
        v_target in 0.0f64..35.0,
    ) {
        let cfg = MotionConfig::default();
        let sc = scenario(&cfg);
        let mut others = sc.others.clone();
        others[table_ii_index::LEADER].x = 4.5 + leader_gap;
        let ego = EgoState { x: 0.0, y, psi, vx, vy, r };
        let m = if change {
            Manoeuvre::LaneChange { from_lane: 0, to_lane: 1, leader: Some(table_ii_index::LEADER) }
        } else {
            Manoeuvre::LaneKeep { lane: sc.road.lane_of(y), preceding: None }
        };
        let dmax = cfg.mpc.steer_max_deg.to_radians();
        let (amin, amax) = (cfg.mpc.accel_min, cfg.mpc.accel_max);
        let mut c = Controller::new(kind, cfg);
        let mut u = Input::new(delta_prev, a_prev);
        let mut state = ego;
        for _ in 0..3 {
            let out = c.step(&state, &u, &others, &sc.road, &m, v_target);
            for p in out.planned.iter().chain(std::iter::once(&out.input)) {
                prop_assert!(p.delta_f.is_finite() && p.a_x.is_finite());
                prop_assert!(p.delta_f.abs() <= dmax + 1e-12, "{p:?}");
                prop_assert!(p.a_x >= amin - 1e-12 && p.a_x <= amax + 1e-12, "{p:?}");
            }
            prop_assert!(out.predicted.iter().all(|s| s.is_finite()));
            u = out.input;
            state = out.predicted[1];
        }
    }
}

#[test]
fn forced_lane_change_is_safe_at_every_table_ii_speed() {
    for v0 in [13.0, 15.0, 9.0] {
        for kind in [ControllerKind::CdtApfMpc, ControllerKind::ApfMpc] {
            let cfg = MotionConfig::default();
            let sc = world::table_ii(v0, cfg.vehicle.length, cfg.vehicle.width);
            let mut c = Controller::new(kind, cfg);
            let m = Manoeuvre::LaneChange {
                from_lane: 0,
                to_lane: 1,
                leader: Some(table_ii_index::LEADER),
            };
            let trace = world::run(&mut c, &sc, &m, 14.0, STEPS);
            let met = world::metrics(&trace, 1.75, 3.5, 0.2);
            println!("{kind:?} v0 {v0}: {met:?}");
            assert!(!met.collided && !met.left_road, "{kind:?} v0 {v0}");
            assert_eq!(met.corridor_violations, 0);
            assert!(met.settle_time.is_some(), "{kind:?} v0 {v0} never settled");
        }
    }
}

#[test]
fn control_output_round_trips_through_json() {
    let cfg = MotionConfig::default();
    let sc = scenario(&cfg);
    let mut c = Controller::new(ControllerKind::CdtApfMpc, cfg);
    let m = Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: Some(table_ii_index::LEADER),
    };
    let out = c.step(&sc.ego, &Input::default(), &sc.others, &sc.road, &m, 14.0);
    let text = serde_json::to_string(&out).unwrap();
    let back: super::ControlOutput = serde_json::from_str(&text).unwrap();
    assert_eq!(back.fallback, out.fallback);
    assert_eq!(back.solve_status, out.solve_status);
    assert_eq!(back.planned.len(), out.planned.len());
    assert_eq!(back.predicted.len(), out.predicted.len());
    assert!((back.input.delta_f - out.input.delta_f).abs() < 1e-15);
    let (a, b) = (back.corridor.unwrap(), out.corridor.unwrap());
    assert_eq!(a.samples.len(), b.samples.len());
    assert_eq!(a.triangles.len(), b.triangles.len());
    // The manoeuvre and scene types serialise too (the run trace stores them).
    let scene = serde_json::to_string(&(&sc, &m)).unwrap();
    let (sc2, m2): (Scenario, Manoeuvre) = serde_json::from_str(&scene).unwrap();
    assert_eq!(m2, m);
    assert_eq!(sc2.others.len(), sc.others.len());
}

/// A lane change on an empty two-lane road at `v0`, holding the speed: the metrics, the
/// peak lateral jerk (m/s^3), the largest overshoot past the target centre (m) and the
/// largest tyre slip angle (rad) along the way.
fn free_lane_change(
    kind: ControllerKind,
    cfg: MotionConfig,
    v0: f64,
) -> (RunMetrics, f64, f64, f64) {
    let sc = Scenario {
        road: super::Road::straight(3.5, 2),
        ego: EgoState::straight(0.0, 0.0, v0),
        others: Vec::new(),
    };
    let vp = cfg.vehicle.clone();
    let ts = cfg.mpc.ts;
    let mut c = Controller::new(kind, cfg);
    let m = Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: None,
    };
    let trace = world::run(&mut c, &sc, &m, v0, STEPS);
    let jerk = trace
        .windows(2)
        .map(|w| ((w[1].lateral_accel - w[0].lateral_accel) / ts).abs())
        .fold(0.0, f64::max);
    let overshoot = trace.iter().map(|s| s.ego.y - 3.5).fold(0.0, f64::max);
    let slip = trace
        .iter()
        .map(|s| {
            let st = s.ego.to_array();
            let (f, r) = super::model::tyre_forces(&vp, &st, s.input.delta_f);
            (f / vp.c_f).abs().max((r / vp.c_r).abs())
        })
        .fold(0.0, f64::max);
    (
        world::metrics(&trace, 1.75, 3.5, 0.2),
        jerk,
        overshoot,
        slip,
    )
}

#[test]
fn lane_change_keeps_the_comfort_limits_at_every_speed() {
    let mut lengths = Vec::new();
    for v0 in [10.0, 15.0, 20.0, 25.0, 30.0, 33.0] {
        let cfg = MotionConfig::default();
        let limit = cfg.comfort.lateral_accel_max;
        let (m, jerk, overshoot, slip) = free_lane_change(ControllerKind::CdtApfMpc, cfg, v0);
        println!("v0 {v0}: {m:?}, jerk {jerk:.2}, overshoot {overshoot:.2}, slip {slip:.4}");
        assert!(
            m.peak_lateral_accel <= limit + 0.2,
            "v0 {v0}: peak a_y {} over the {limit} limit",
            m.peak_lateral_accel
        );
        assert!(m.peak_yaw_rate <= 0.95, "v0 {v0}: {}", m.peak_yaw_rate);
        let settle = m.settle_time.expect("settles in the target lane");
        assert!(
            settle < 6.0 && overshoot < 0.2,
            "v0 {v0}: {settle} s, {overshoot} m"
        );
        assert_eq!(m.fallbacks, 0, "v0 {v0}");
        assert!(jerk < 15.0, "v0 {v0}: lateral jerk {jerk}");
        // From the start to the lane line in 1.2-2 s (1.85 s at 10 m/s, where the free
        // target region moves on with the ego).
        assert!((1.2..=2.0).contains(&m.lane_line_time.unwrap()), "v0 {v0}");
        // The plan stays where the linear tyre model holds (slip angles of a few degrees).
        assert!(slip < 3f64.to_radians(), "v0 {v0}: slip {slip} rad");
        lengths.push(v0 * m.lane_line_time.unwrap());
    }
    // Longer at speed, not steeper: the distance to the lane line grows with the speed.
    assert!(lengths.windows(2).all(|w| w[1] > w[0]), "{lengths:?}");

    // Without the limits (the paper's MPC) the same manoeuvre at 30 m/s is far harsher.
    let mut paper = MotionConfig::default();
    paper.comfort.enabled = false;
    let (m, ..) = free_lane_change(ControllerKind::CdtApfMpc, paper, 30.0);
    assert!(m.peak_lateral_accel > 6.0, "{}", m.peak_lateral_accel);
}
