//! Scenario-level tests of the decision core on Table II.

use super::*;
use crate::params::{PaperCase, Params};

/// The level the paper reports for each Table II case (Section V-B).
fn reported_level(case: PaperCase) -> Level {
    match case {
        PaperCase::Medium => Level::Medium,
        PaperCase::High => Level::High,
        PaperCase::Low => Level::Low,
    }
}

#[test]
fn paper_cases_give_the_reported_aggressiveness() {
    let params = Params::default();
    let s = params.scenario.clone();
    for case in PaperCase::ALL {
        let e = estimate_case(
            &params,
            case.ego_speed(&s),
            s.preceding_speed,
            s.preceding_gap,
            None,
        );
        assert!(
            (e.rho_e - case.reported_rho_e()).abs() < 1e-3,
            "{}: rho_e {} vs reported {}",
            case.name(),
            e.rho_e,
            case.reported_rho_e()
        );
        assert_eq!(e.level, reported_level(case), "{}", case.name());
    }
}

/// The shipped breakpoints are what the calibration produces: refitting from them moves
/// nothing that matters, and reproduces the paper to well under the 0.01 asked for.
#[test]
fn shipped_breakpoints_are_the_calibration_fixed_point() {
    let params = Params::default();
    let fit = calibrate_to_paper(&params);
    assert!(fit.max_error < 1e-4, "max error {}", fit.max_error);
    for (got, shipped) in fit
        .field_centres
        .iter()
        .zip(params.aggressiveness.field_centres)
    {
        assert!((got - shipped).abs() < 2e-3, "{got} vs {shipped}");
    }
    for (got, shipped) in fit
        .velocity_centres
        .iter()
        .zip(params.aggressiveness.velocity_centres)
    {
        assert!((got - shipped).abs() < 2e-2, "{got} vs {shipped}");
    }
}

/// Changing the DPF moves U0; the calibration follows it and restores the paper's values.
#[test]
fn calibration_recovers_the_paper_after_a_dpf_change() {
    let mut params = Params::default();
    params.dpf.sigma_x = 30.0;
    let s = params.scenario.clone();
    let before = estimate_case(&params, 13.0, s.preceding_speed, s.preceding_gap, None).rho_e;
    let fit = calibrate_to_paper(&params);
    params.aggressiveness.field_centres = fit.field_centres;
    params.aggressiveness.velocity_centres = fit.velocity_centres;
    let s = params.scenario.clone();
    for case in PaperCase::ALL {
        let e = estimate_case(
            &params,
            case.ego_speed(&s),
            s.preceding_speed,
            s.preceding_gap,
            None,
        );
        assert!(
            (e.rho_e - case.reported_rho_e()).abs() < 1e-3,
            "{}: {}",
            case.name(),
            e.rho_e
        );
    }
    assert!(
        (before - 0.5139).abs() > 1e-3,
        "the DPF change should have moved rho_e"
    );
}

// A decision-only constant-speed Table II world (no motion core), for these tests.
use super::test_world::{DecisionWorld as World, OtherVehicle};

#[derive(Debug, Default)]
struct Events {
    intention: Option<(f64, f64)>, // time, ego x
    lane_change: Option<f64>,
    lane_keep_locked: Option<f64>,
    completed: Option<f64>,
    intention_after_crossing: bool,
    always_lk_safe: bool,
}

fn run(ego_speed: f64, fixed_rho: Option<f64>) -> Events {
    let mut world = World::table_ii(ego_speed);
    let mut dm = DecisionMaker::new(Params::default(), fixed_rho);
    let mut ev = Events {
        always_lk_safe: true,
        ..Events::default()
    };
    let mut target = None;
    for _ in 0..400 {
        let out = dm.step(&world.input(target)).unwrap();
        target = (out.decision == Decision::LaneChange).then_some(out.drive_lane);
        if out.lc_intention && ev.intention.is_none() {
            ev.intention = Some((out.t, world.ego_x));
        }
        if out.decision == Decision::LaneChange && ev.lane_change.is_none() {
            ev.lane_change = Some(out.t);
        }
        if out.phase == Phase::KeepingLane && ev.lane_keep_locked.is_none() {
            ev.lane_keep_locked = Some(out.t);
        }
        if out.lane_change_completed {
            ev.completed = Some(out.t);
        }
        if world.ego_lane() == 1 && out.lc_intention {
            ev.intention_after_crossing = true;
        }
        ev.always_lk_safe &= out.lk_safety;
        world.advance(&out);
    }
    ev
}

#[test]
fn medium_ego_intends_near_35_m_and_changes_lanes() {
    let ev = run(13.0, None);
    let (t, x) = ev.intention.expect("an intention");
    assert!(
        (30.0..=40.0).contains(&x),
        "intention at x = {x} m (t = {t} s)"
    );
    let t_lc = ev.lane_change.expect("a lane change");
    assert!(t_lc >= t, "decided at {t_lc} before the intention at {t}");
    assert!(ev.completed.is_some(), "the lane change completes");
    assert!(
        !ev.intention_after_crossing,
        "LC_intention drops after the lane line"
    );
    assert!(ev.lane_keep_locked.is_none());
}

#[test]
fn high_ego_intends_earlier_than_medium_and_changes_lanes() {
    let medium = run(13.0, None);
    let high = run(15.0, None);
    let (t_high, _) = high.intention.expect("an intention");
    let (t_medium, _) = medium.intention.expect("an intention");
    assert!(t_high < t_medium, "high {t_high} s vs medium {t_medium} s");
    assert!(high.lane_change.expect("a lane change") < medium.lane_change.unwrap());
}

#[test]
fn low_ego_keeps_its_lane_safely() {
    let ev = run(9.0, None);
    assert!(ev.intention.is_none());
    assert!(ev.lane_change.is_none());
    assert!(ev.always_lk_safe, "LK_safety = 1 throughout (Fig. 9c)");
}

/// A cautious ego (fixed rho_e = 0) closing on a slow car with the target lane blocked
/// reaches point C and locks lane keeping; it then follows the preceding car.
#[test]
fn blocked_target_lane_leads_to_lane_keeping_at_point_c() {
    let mut world = World::table_ii(13.0);
    // A follower right beside the ego, as fast: the lag gap is an overlap all along.
    world.others[2] = OtherVehicle::new("follower", 1, 0.0, 13.0);
    world.others[1] = OtherVehicle::new("leader", 1, 6.0, 13.0);
    let mut dm = DecisionMaker::new(Params::default(), Some(0.0));
    let mut locked_at_gap = None;
    for _ in 0..400 {
        let input = world.input(None);
        let out = dm.step(&input).unwrap();
        assert_eq!(out.decision, Decision::LaneKeep);
        if out.phase == Phase::KeepingLane && locked_at_gap.is_none() {
            locked_at_gap = Some((input.preceding.unwrap().gap, out.thresholds.unwrap().d_c));
            assert!(out.lk_safety);
            assert!(!out.lc_safety);
        }
        world.advance(&out);
    }
    let (gap, d_c) = locked_at_gap.expect("lane keeping locked");
    assert!(
        gap <= d_c && gap > d_c - 0.5,
        "locked at gap {gap} for d_C {d_c}"
    );
}

#[test]
fn missing_neighbours_are_handled() {
    let mut dm = DecisionMaker::new(Params::default(), None);
    let mut input = World::table_ii(13.0).input(None);
    input.preceding = None;
    input.leader = None;
    input.follower = None;
    let out = dm.step(&input).unwrap();
    assert!(!out.lc_intention);
    assert_eq!(out.u, None);
    assert_eq!(out.rho_e, None, "no encounter yet");
    let g = out.gap_acceptance.unwrap();
    assert_eq!((g.p_lead, g.p_lag, g.gap_lead), (1.0, 1.0, None));
    // No adjacent lane: a lane change is never judged safe.
    input.target_lane = None;
    let out = dm.step(&input).unwrap();
    assert!(!out.lc_safety && out.gap_acceptance.is_none());
}

#[test]
fn a_cancelled_lane_change_is_decided_afresh() {
    let mut world = World::table_ii(13.0);
    let mut dm = DecisionMaker::new(Params::default(), None);
    let decided = loop {
        let out = dm.step(&world.input(None)).unwrap();
        if out.decision == Decision::LaneChange {
            break out;
        }
        world.advance(&out);
    };
    dm.cancel_lane_change();
    assert_eq!(dm.phase(), Phase::Cruising);
    // The situation is unchanged, so the next step decides the lane change again.
    let again = dm.step(&world.input(None)).unwrap();
    assert_eq!(again.decision, Decision::LaneChange);
    assert!(matches!(again.phase, Phase::ChangingLanes { since, .. } if since >= decided.t));
}

#[test]
fn fixed_rho_replaces_the_estimate() {
    let mut dm = DecisionMaker::new(Params::default(), Some(0.9));
    let out = dm.step(&World::table_ii(13.0).input(None)).unwrap();
    assert_eq!(out.rho_e, Some(0.9));
    assert_eq!(out.level, Some(Level::High));
    assert!(dm.rho_is_fixed());
}

#[test]
fn invalid_input_is_an_error_not_a_panic() {
    let mut dm = DecisionMaker::new(Params::default(), None);
    let mut input = World::table_ii(13.0).input(None);
    input.ego_speed = f64::NAN;
    let err = dm.step(&input).unwrap_err();
    assert_eq!(err.field, "ego_speed");
    input.ego_speed = 13.0;
    input.leader.as_mut().unwrap().speed = -1.0;
    assert_eq!(dm.step(&input).unwrap_err().field, "leader");
}

/// Same inputs, same outputs: the decision core is deterministic.
#[test]
fn decisions_are_reproducible() {
    let a = format!("{:?}", run(13.0, None));
    let b = format!("{:?}", run(13.0, None));
    assert_eq!(a, b);
}
