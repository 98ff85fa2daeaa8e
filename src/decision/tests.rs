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

/// lcsim's additions, stepped by hand: a motorway ego at 30 m/s closing in on a car at
/// 24 m/s 30 m ahead, with the left lane's leader and follower as each test sets them.
mod additions {
    use super::super::gap::GapRejection;
    use super::*;

    fn neighbour(id: &str, gap: f64, speed: f64) -> Neighbour {
        Neighbour {
            id: id.into(),
            gap,
            speed,
            accel: 0.0,
        }
    }

    fn input(t: f64, leader: Option<Neighbour>, follower: Option<Neighbour>) -> DecisionInput {
        DecisionInput {
            t,
            ego_speed: 30.0,
            ego_lane: 0,
            ego_lateral_offset: 0.0,
            target_lane: Some(1),
            target_reason: TargetReason::Overtake,
            desired_speed: 33.0,
            // Closing in from 30 m at 6 m/s: well past point B for any aggressiveness.
            preceding: Some(neighbour("slow", 30.0 - 6.0 * t, 24.0)),
            leader,
            follower,
            urgency: 0.0,
        }
    }

    fn paper_literal() -> Params {
        let mut p = Params::default();
        p.lane_change.incentive = false;
        p.lane_change.politeness = false;
        p.lane_change.abort = false;
        p.lane_change.lookahead = false;
        p
    }

    #[test]
    fn a_gap_that_will_close_during_the_change_is_refused() {
        // 14 m behind a leader at 26 m/s: Eq. (7) and the headway floor take it at the
        // decision (an aggressive ego, 0.47 s) ...
        let steady = Some(neighbour("left", 14.0, 26.0));
        let taken = first_change(Params::default(), steady, None);
        assert!(
            taken.last().unwrap().lane_change_started(),
            "{:?}",
            taken.last()
        );
        // ... but not behind the same leader braking at 4 m/s^2: the ego would have to
        // brake harder than 3 m/s^2 to stay behind it.
        let braking = Some(Neighbour {
            accel: -4.0,
            ..neighbour("left", 14.0, 26.0)
        });
        let refused = first_change(Params::default(), braking.clone(), None);
        let last = refused.last().unwrap();
        assert!(!last.lane_change_started());
        assert_eq!(last.gap_rejected_by, Some(GapRejection::LeadClosing));
        // Without the look-ahead the gap is taken as it is now.
        let mut now_only = Params::default();
        now_only.lane_change.lookahead = false;
        assert!(first_change(now_only, braking, None)
            .last()
            .unwrap()
            .lane_change_started());

        // A follower 45 m behind at 31 m/s is polite enough to pull in front of ...
        let steady = Some(neighbour("behind", 45.0, 31.0));
        assert!(first_change(Params::default(), None, steady)
            .last()
            .unwrap()
            .lane_change_started());
        // ... unless it accelerates at 2 m/s^2: 2.5 s on it is 8 m nearer at 36 m/s.
        let closing = Some(Neighbour {
            accel: 2.0,
            ..neighbour("behind", 45.0, 31.0)
        });
        let last = first_change(Params::default(), None, closing)
            .pop()
            .unwrap();
        assert!(!last.lane_change_started());
        assert_eq!(last.gap_rejected_by, Some(GapRejection::FollowerBraking));
    }

    /// Steps until a lane change starts (or 2 s pass): the step's output.
    fn first_change(
        p: Params,
        leader: Option<Neighbour>,
        follower: Option<Neighbour>,
    ) -> Vec<DecisionOutput> {
        let mut dm = DecisionMaker::new(p, Some(0.9));
        let mut outs = Vec::new();
        for k in 0..40 {
            let out = dm
                .step(&input(k as f64 * 0.05, leader.clone(), follower.clone()))
                .unwrap();
            let started = out.lane_change_started();
            outs.push(out);
            if started {
                break;
            }
        }
        outs
    }

    #[test]
    fn a_slower_target_lane_is_not_worth_a_lane_change() {
        // The left lane's leader drives 22 m/s, slower than the 24 m/s car ahead.
        let slow_lane = Some(neighbour("left", 60.0, 22.0));
        let outs = first_change(Params::default(), slow_lane.clone(), None);
        assert!(outs.iter().all(|o| o.decision == Decision::LaneKeep));
        let last = outs.last().unwrap();
        assert!(!last.lc_incentive && !last.lc_intention);
        assert!((last.speed_gain.unwrap() - (22.0 - 24.0)).abs() < 1e-12);
        // The paper alone changes lanes (its intention only asks about the car ahead) ...
        let paper = first_change(paper_literal(), slow_lane, None);
        assert!(paper.last().unwrap().lane_change_started());
        // ... and so does lcsim into a free, faster lane.
        let free = first_change(Params::default(), None, None);
        assert!(free.last().unwrap().lane_change_started());
        assert!((free.last().unwrap().speed_gain.unwrap() - (33.0 - 24.0)).abs() < 1e-12);
    }

    #[test]
    fn a_gap_whose_follower_would_brake_hard_is_rejected_and_says_why() {
        // 12 m ahead of a follower at 31 m/s: IDM wants 2.5 + 31 + 31/6.84 = 38 m, so the
        // follower would brake at 2.6 (38/12)^2 = 26 m/s^2.
        let follower = Some(neighbour("behind", 12.0, 31.0));
        let outs = first_change(Params::default(), None, follower.clone());
        let last = outs.last().unwrap();
        assert_eq!(last.decision, Decision::LaneKeep);
        assert!(
            last.gap_acceptance.unwrap().accept,
            "Eq. (7) alone accepts it"
        );
        assert_eq!(last.gap_rejected_by, Some(GapRejection::FollowerBraking));
        assert!(last.follower_braking.unwrap() > 20.0 && !last.lc_safety);
        // The paper's gap acceptance alone takes the gap.
        let paper = first_change(paper_literal(), None, follower);
        assert!(paper.last().unwrap().lane_change_started());
        // A gap the paper rejects names the weaker side.
        let tight = first_change(Params::default(), Some(neighbour("ahead", 0.5, 30.0)), None);
        assert_eq!(
            tight.last().unwrap().gap_rejected_by,
            Some(GapRejection::LeadGap)
        );
    }

    #[test]
    fn a_lane_change_whose_gap_closes_before_the_lane_line_is_aborted() {
        let mut dm = DecisionMaker::new(Params::default(), Some(0.9));
        let follower = |gap: f64| Some(neighbour("behind", gap, 31.0));
        // A wide gap: the change starts.
        let mut t = 0.0;
        let mut out = dm.step(&input(t, None, follower(60.0))).unwrap();
        while !out.lane_change_started() {
            t += 0.05;
            out = dm.step(&input(t, None, follower(60.0))).unwrap();
            assert!(t < 2.0, "never started");
        }
        // The follower closes the gap to 10 m while the ego is still in its lane.
        t += 0.05;
        let out = dm.step(&input(t, None, follower(10.0))).unwrap();
        assert!(out.lane_change_aborted, "{out:?}");
        assert_eq!((out.decision, out.drive_lane), (Decision::LaneKeep, 0));
        // No new lane change during the hold, even when the gap opens again.
        for k in 1..=40 {
            let o = dm
                .step(&input(t + 0.05 * k as f64, None, follower(60.0)))
                .unwrap();
            assert_eq!(o.decision, Decision::LaneKeep, "at +{} s", 0.05 * k as f64);
        }
        // Once past the lane line a lane change is carried through (no abort).
        let mut dm = DecisionMaker::new(Params::default(), Some(0.9));
        let mut t = 0.0;
        while !dm
            .step(&input(t, None, follower(60.0)))
            .unwrap()
            .lane_change_started()
        {
            t += 0.05;
        }
        let crossed = DecisionInput {
            ego_lane: 1,
            ego_lateral_offset: -1.0,
            ..input(t + 0.05, None, follower(10.0))
        };
        let out = dm.step(&crossed).unwrap();
        assert!(!out.lane_change_aborted && out.decision == Decision::LaneChange);
        // With the abort off, the paper's lane change goes on regardless.
        let mut p = Params::default();
        p.lane_change.abort = false;
        let mut dm = DecisionMaker::new(p, Some(0.9));
        let mut t = 0.0;
        while !dm
            .step(&input(t, None, follower(60.0)))
            .unwrap()
            .lane_change_started()
        {
            t += 0.05;
        }
        let out = dm.step(&input(t + 0.05, None, follower(10.0))).unwrap();
        assert_eq!(out.decision, Decision::LaneChange);
    }
}
