#![cfg(feature = "sumo")]
//! Runs in real SUMO, through the real bridge and real worker processes.

mod common;

use common::{gap_to, pool, python_json, spec};
use lcsim::params::{Network, PaperCase};
use lcsim::record::EndReason;
use lcsim::sumo::frames::{centre_to_sumo, CentrePose};
use lcsim::sumo::{Pool, SumoOutcome};
use lcsim::world::{DriverSpec, RunSpec, Scenario};

fn lane_keeping() -> DriverSpec {
    DriverSpec::LaneKeeping { speed: None }
}

fn run(pool: &Pool, spec: &RunSpec) -> SumoOutcome {
    let dir = tempfile::tempdir().unwrap();
    pool.run(spec, dir.path()).unwrap()
}

#[test]
fn lane_keeping_paper_medium_is_synchronised_within_1cm_at_every_step() {
    let pool = pool(1);
    let r = run(
        &pool,
        &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 20.0),
    );
    let o = &r.outcome;
    assert_eq!(o.end, EndReason::Duration);
    assert_eq!(o.trace.len(), 400, "one record per step");
    // Table II as SUMO has it after insertion: ego centre 200 m into the road (past the
    // run-in) on the centre of lane 0 (d = -5.25: lanes lie right of the edge line) at
    // 13 m/s, gaps 35 / 5 / 20 m bumper to bumper, in lanes 0 / 1 / 1.
    let first = &o.trace[0];
    assert!(
        (first.ego.road.s - 200.0).abs() < 1e-6 && (first.ego.road.d + 5.25).abs() < 1e-6,
        "{:?}",
        first.ego
    );
    assert_eq!(first.ego.state.vx, 13.0);
    assert_eq!(first.sumo_lane.as_ref().unwrap().index, 0);
    let lane_of = |id: &str| first.others.iter().find(|v| v.id == id).unwrap().lane;
    assert_eq!(
        (lane_of("preceding"), lane_of("leader"), lane_of("follower")),
        (0, 1, 1)
    );
    assert!((gap_to(first, "preceding") - 35.0).abs() < 1e-6);
    assert!((gap_to(first, "leader") - 5.0).abs() < 1e-6);
    assert!((gap_to(first, "follower") - 20.0).abs() < 1e-6);
    // Every step: SUMO's ego is where the driver put it.
    for s in &o.trace {
        let e = s.sync_error_m.expect("every step is commanded");
        assert!(e < 0.01, "sync error {e} m at t = {}", s.t);
        assert!(s.sync_yaw_error_rad.unwrap() < 1e-4);
        assert!(
            (s.ego.state.vx - 13.0).abs() < 1e-9,
            "SUMO sees the commanded speed"
        );
        assert_eq!(s.sumo_lane.as_ref().unwrap().index, 0);
    }
    assert_eq!(o.sync_violations, 0);
    assert!(o.max_sync_error < 0.01);
    let last = o.trace.last().unwrap();
    assert!(
        (last.ego.road.s - first.ego.road.s - 13.0 * 19.95).abs() < 1e-6,
        "{}",
        last.ego.road.s
    );
    assert!((last.t - 19.95).abs() < 1e-6);
    assert!(first.t.abs() < 1e-9, "the insertion state is t = 0");
}

#[test]
fn sumo_controller_drives_paper_medium_without_collision() {
    let pool = pool(1);
    let r = run(
        &pool,
        &spec(Scenario::paper(PaperCase::Medium), DriverSpec::Sumo, 20.0),
    );
    let o = &r.outcome;
    assert_eq!(o.end, EndReason::Duration);
    assert!(o.collisions.is_empty(), "{:?}", o.collisions);
    assert!(o.trace.iter().all(|s| s.sync_error_m.is_none()));
    // SUMO drove it: it moved forward, and never closer than bumper contact to anyone.
    assert!(o.trace.last().unwrap().ego.state.x > 100.0);
    // LC2013 overtakes the slower preceding vehicle through the left lane.
    assert!(
        o.trace.iter().any(|s| s.ego.lane == 1),
        "the SUMO ego never changed lanes"
    );
    for s in &o.trace {
        for other in &s.others {
            let ego = s.ego.footprint();
            assert!(
                !ego.overlaps(&other.footprint()),
                "t = {}: overlaps {}",
                s.t,
                other.id
            );
        }
    }
}

#[test]
fn same_seed_same_trace_and_the_seed_matters() {
    let pool = pool(1);
    let trace = |seed| {
        let mut s = spec(Scenario::paper(PaperCase::High), DriverSpec::Sumo, 10.0);
        s.seed = seed;
        // SUMO's default driver imperfection, so that the random number stream matters
        s.params.scenario.driver_sigma = 0.5;
        // Everything but the wall time each step took.
        let mut trace = run(&pool, &s).outcome.trace;
        for step in &mut trace {
            step.step_time_us = 0.0;
        }
        trace
    };
    let a = trace(7);
    let b = trace(7);
    assert!(a == b, "same scenario + seed must give the same trace");
    let c = trace(8);
    assert!(
        a != c,
        "with driver imperfection (sigma) the trace should depend on the seed"
    );
}

#[test]
fn three_lane_network_runs_with_the_left_lane_as_target() {
    let pool = pool(1);
    let scenario = Scenario::Paper {
        case: PaperCase::Low,
        network: Network::ThreeLane,
    };
    let r = run(&pool, &spec(scenario, lane_keeping(), 5.0));
    assert_eq!(r.outcome.trace.len(), 100);
    assert_eq!(r.outcome.sync_violations, 0);
    let first = &r.outcome.trace[0];
    assert_eq!(first.ego.state.vx, 9.0);
    assert!(first.others.iter().filter(|v| v.lane == 1).count() == 2);
    // the SUMO driver can use all three lanes without incident
    let scenario = Scenario::Paper {
        case: PaperCase::High,
        network: Network::ThreeLane,
    };
    let r = run(&pool, &spec(scenario, DriverSpec::Sumo, 20.0));
    assert!(
        r.outcome.collisions.is_empty(),
        "{:?}",
        r.outcome.collisions
    );
}

#[test]
fn fcd_output_is_valid_sumo_fcd_and_agrees_with_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let driver = DriverSpec::ScriptedLaneChange {
        start_time: 1.0,
        duration: 3.0,
        lateral_offset: 3.5,
    };
    let r = pool
        .run(
            &spec(Scenario::paper(PaperCase::Medium), driver, 6.0),
            dir.path(),
        )
        .unwrap();
    let trace = &r.outcome.trace;
    let fcd = r.fcd_path.clone().expect("FCD output is on by default");
    assert!(fcd.starts_with(dir.path().canonicalize().unwrap()));
    let script = r#"
import json, sys
import sumolib
out = []
for ts in sumolib.xml.parse(sys.argv[1], "timestep"):
    for v in ts.getChild("vehicle") if ts.hasChild("vehicle") else []:
        if v.id == "ego":
            out.append([float(ts.time), float(v.x), float(v.y), float(v.angle), float(v.speed), v.lane])
print(json.dumps(out))
"#;
    let rows: Vec<(f64, f64, f64, f64, f64, String)> = python_json(script, [&fcd]);
    // FCD has a row for the insertion state and for each step after it; the trace records
    // every state a command was computed from (all but the last).
    assert_eq!(rows.len(), trace.len() + 1, "one FCD row per state");
    let mut lanes = std::collections::BTreeSet::new();
    for ((t, x, y, angle, speed, lane), s) in rows.iter().zip(trace) {
        assert!((t - s.t).abs() < 1e-6, "time {t} vs {}", s.t);
        let front = centre_to_sumo(
            CentrePose {
                x: s.ego.state.x,
                y: s.ego.state.y,
                psi: s.ego.state.psi,
            },
            s.ego.length,
        );
        // FCD rounds to 2 decimals
        assert!(
            (x - front.x).abs() < 0.006 && (y - front.y).abs() < 0.006,
            "t = {t}"
        );
        assert!(
            (angle - front.angle).abs() < 0.006,
            "t = {t}: {angle} vs {}",
            front.angle
        );
        assert!((speed - s.ego.state.vx).abs() < 0.006);
        assert_eq!(&s.sumo_lane.as_ref().unwrap().id, lane, "t = {t}");
        lanes.insert(lane.clone());
    }
    // the scripted lane change shows in SUMO's own output
    assert!(
        lanes.contains("e0_0") && lanes.contains("e0_1"),
        "{lanes:?}"
    );
    // and in SUMO's lateral lane position: centred before, centred in the new lane after.
    // SUMO's lane is the one under the front bumper (its reference point), not under the
    // centre: it switches when the front bumper crosses the lane line at y = 1.75.
    let sumo = |k: usize| trace[k].sumo_lane.clone().unwrap();
    assert!(sumo(0).lateral_offset.abs() < 1e-6 && sumo(0).id == "e0_0");
    let last = sumo(trace.len() - 1);
    assert!(
        last.lateral_offset.abs() < 1e-6 && last.id == "e0_1",
        "{last:?}"
    );
    let mut centre_disagrees = false;
    for s in trace {
        let sumo = s.sumo_lane.as_ref().unwrap();
        // The road frame: the lane line between lanes 0 and 1 is d = -3.5.
        let d = s.ego.road.d;
        let front_y = d + 0.5 * s.ego.length * s.ego.road.psi.sin();
        let expected = if front_y < -3.5 - 0.01 {
            0
        } else if front_y > -3.5 + 0.01 {
            1
        } else {
            sumo.index
        };
        assert_eq!(sumo.index, expected, "t = {}: front d = {front_y}", s.t);
        assert!((sumo.lateral_offset - (front_y + 5.25 - 3.5 * expected as f64)).abs() < 1e-6);
        assert_eq!(s.ego.lane, usize::from(d >= -3.5), "lane under the centre");
        centre_disagrees |= (d < -3.5) != (front_y < -3.5);
    }
    assert!(
        centre_disagrees,
        "the front bumper crosses the line before the centre"
    );
}

#[test]
fn sumo_traffic_reacts_to_the_moved_ego_unless_held() {
    let pool = pool(1);
    // The slow ego (9 m/s) moves into the left lane ahead of the 12 m/s follower. SUMO's
    // car-following must see it (sumo #11877, #6140: a moved vehicle can be invisible):
    // the follower brakes within a second of the ego entering its lane, and ends slower than
    // in a run in which the ego stays in its lane.
    let follower = |driver: DriverSpec, hold: bool| {
        let mut s = spec(Scenario::paper(PaperCase::Low), driver, 8.0);
        s.params.cosim.hold_traffic_speed = hold;
        run(&pool, &s)
            .outcome
            .trace
            .iter()
            .map(|s| {
                let f = s.others.iter().find(|v| v.id == "follower").unwrap();
                (s.t, s.sumo_lane.as_ref().unwrap().index, f.speed)
            })
            .collect::<Vec<(f64, usize, f64)>>()
    };
    let change = DriverSpec::ScriptedLaneChange {
        start_time: 0.5,
        duration: 2.0,
        lateral_offset: 3.5,
    };
    let with_change = follower(change.clone(), false);
    let without = follower(lane_keeping(), false);
    let entered = with_change
        .iter()
        .find(|(_, lane, _)| *lane == 1)
        .map(|(t, _, _)| *t)
        .expect("the ego enters the left lane");
    let braked = with_change
        .iter()
        .find(|(t, _, v)| *t >= entered && *v < 12.0 - 0.05)
        .map(|(t, _, _)| *t);
    assert!(
        braked.is_some_and(|t| t - entered <= 1.0),
        "the follower should brake within 1 s of the ego entering its lane at t = {entered}: {braked:?}"
    );
    let at_end_with = with_change.last().unwrap().2;
    let at_end_without = without.last().unwrap().2;
    assert!(
        at_end_with < at_end_without - 1.0,
        "follower should slow down behind the slow ego: {at_end_with} vs {at_end_without}"
    );
    // held traffic keeps its departure speed whatever the ego does
    let held = follower(change, true);
    assert!(held.iter().all(|(_, _, v)| (v - 12.0).abs() < 1e-9));
}

#[test]
fn fcd_output_can_be_switched_off() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let mut s = spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 1.0);
    s.params.cosim.fcd_output = false;
    let r = pool.run(&s, dir.path()).unwrap();
    assert_eq!(r.fcd_path, None);
    assert!(!r.run_dir.join("fcd.xml").exists());
    assert!(r.run_dir.join("run.sumocfg").exists());
}

#[test]
fn sumo_reports_the_collision_when_the_bumper_gap_closes() {
    // Lane keeping at 13 m/s behind the 10 m/s preceding vehicle, 35 m ahead: the gap closes
    // at 3 m/s. SUMO (collision.action warn) must report the ego hitting it in the step in
    // which our bumper-to-bumper gap first goes below zero, and keep the run going.
    let pool = pool(1);
    let r = run(
        &pool,
        &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 15.0),
    );
    let o = &r.outcome;
    assert_eq!(o.end, EndReason::Duration);
    let first_overlap = o
        .trace
        .iter()
        .position(|s| gap_to(s, "preceding") < 0.0)
        .expect("the gap closes within 15 s");
    let c = o.collisions.first().expect("SUMO reports the collision");
    // SUMO's own warning reaches the run's result
    assert!(
        r.stderr_tail.contains("collision with vehicle 'preceding'"),
        "{}",
        r.stderr_tail
    );
    assert_eq!(
        (c.collider.as_str(), c.victim.as_str()),
        ("ego", "preceding")
    );
    let overlap_t = o.trace[first_overlap].t;
    assert!(
        (c.t - overlap_t).abs() < 1e-6,
        "SUMO saw the collision at t = {}, the gap went negative at t = {overlap_t}",
        c.t
    );
    // The record of the step that led into the overlap carries it.
    assert_eq!(o.trace[first_overlap - 1].collisions, vec!["preceding"]);
    // and the preceding vehicle's gap decreased at the closing speed until then
    let g0 = gap_to(&o.trace[0], "preceding");
    let before = &o.trace[first_overlap - 1];
    let g1 = gap_to(before, "preceding");
    assert!(
        ((g0 - g1) / before.t - 3.0).abs() < 0.05,
        "{g0} -> {g1} in {} s",
        before.t
    );
}

#[test]
fn a_pool_serves_runs_from_several_threads_with_at_most_size_workers() {
    fn send_sync<T: Send + Sync>(_: &T) {}
    let pool = pool(2);
    send_sync(&pool);
    let dir = tempfile::tempdir().unwrap();
    let results: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = PaperCase::ALL
            .into_iter()
            .chain([PaperCase::Medium])
            .enumerate()
            .map(|(k, case)| {
                let (pool, dir) = (&pool, dir.path());
                scope.spawn(move || {
                    let r = pool.run(
                        &spec(Scenario::paper(case), lane_keeping(), 2.0),
                        &dir.join(format!("run{k}")),
                    );
                    assert!(pool.live_workers() <= 2);
                    (case, r)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (case, r) in results {
        let r = r.unwrap();
        assert_eq!(
            r.outcome.trace[0].ego.state.vx,
            case.ego_speed(&Default::default())
        );
        assert_eq!(r.outcome.sync_violations, 0);
    }
    assert!(pool.live_workers() <= 2);
    assert_eq!(pool.idle_pids().len(), pool.live_workers());
}

#[test]
fn an_external_ego_may_drive_faster_than_its_sumo_desired_speed_without_warnings() {
    // paper-low gives the ego a desired speed of 9 m/s for SUMO; a controller going 20 m/s
    // must be followed exactly and must not flood the worker's stderr with SUMO warnings.
    let pool = pool(1);
    let r = run(
        &pool,
        &spec(
            Scenario::paper(PaperCase::Low),
            DriverSpec::LaneKeeping { speed: Some(20.0) },
            2.0,
        ),
    );
    let o = &r.outcome;
    assert_eq!(o.sync_violations, 0);
    assert!(o.trace[1..]
        .iter()
        .all(|s| (s.ego.state.vx - 20.0).abs() < 1e-9));
    assert!(
        (o.trace.last().unwrap().ego.state.x - o.trace[0].ego.state.x - 20.0 * 1.95).abs() < 1e-6
    );
    // the worker's messages of this run are in the result, and SUMO had nothing to warn about
    assert!(
        r.stderr_tail.contains("starting SUMO on"),
        "{}",
        r.stderr_tail
    );
    assert!(!r.stderr_tail.contains("Warning"), "{}", r.stderr_tail);
}
