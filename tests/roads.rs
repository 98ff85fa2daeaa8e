//! Users' roads: networks made in the test with SUMO's own netconvert from plain node and
//! edge files (its defaults: lanes to the right of the edge line, normalised coordinates),
//! driven by the pilot through real SUMO. Every run is checked for collisions on SUMO's
//! FCD output with rectangles built here, independently of lcsim's own detector.
#![cfg(feature = "sumo")]

mod common;

use common::{fcd_ego_overlaps, netconvert, pool, spec};
use lcsim::decision::{Decision, TargetReason};
use lcsim::motion::ControllerKind;
use lcsim::params::{PaperCase, Params};
use lcsim::pilot::LaneRule;
use lcsim::sumo::scenario::paper_routes;
use lcsim::sumo::SumoOutcome;
use lcsim::world::{DriverSpec, Scenario};
use std::path::Path;

/// Nodes n0.. at the given arc lengths along a straight line from the origin at `heading`.
fn straight_nodes(heading_deg: f64, at: &[f64]) -> String {
    let h = heading_deg.to_radians();
    at.iter()
        .enumerate()
        .map(|(i, s)| {
            format!(
                "    <node id=\"n{i}\" x=\"{:.3}\" y=\"{:.3}\" type=\"priority\"/>\n",
                s * h.cos(),
                s * h.sin()
            )
        })
        .collect()
}

fn pilot(lane_rule: LaneRule) -> DriverSpec {
    DriverSpec::Pilot {
        controller: ControllerKind::CdtApfMpc,
        fixed_rho: None,
        lane_rule,
    }
}

fn run_custom(net: String, routes: String, driver: DriverSpec, duration: f64) -> SumoOutcome {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Scenario::Custom {
        net,
        routes,
        ego: "ego".into(),
    };
    let r = pool(1)
        .run(&spec(scenario, driver, duration), dir.path())
        .unwrap_or_else(|e| panic!("run failed: {e}"));
    assert_no_collision_in_fcd(&r);
    r
}

/// A route file: one vType per vehicle (4.5 m x 1.8 m, sigma 0) and the vehicles
/// `(id, departLane, departPos, speed)` on `edges`.
fn routes(edges: &str, vehicles: &[(&str, usize, f64, f64)]) -> String {
    let mut out = format!("<routes>\n    <route id=\"r\" edges=\"{edges}\"/>\n");
    let mut sorted = vehicles.to_vec();
    sorted.sort_by(|a, b| a.2.total_cmp(&b.2));
    for (id, _, _, speed) in &sorted {
        out += &format!(
            "    <vType id=\"{id}_t\" length=\"4.5\" width=\"1.8\" desiredMaxSpeed=\"{speed}\" speedDev=\"0\" sigma=\"0\"/>\n"
        );
    }
    for (id, lane, pos, speed) in &sorted {
        out += &format!(
            "    <vehicle id=\"{id}\" type=\"{id}_t\" route=\"r\" depart=\"0\" departLane=\"{lane}\" departPos=\"{pos}\" departSpeed=\"{speed}\" insertionChecks=\"none\"/>\n"
        );
    }
    out + "</routes>\n"
}

/// SUMO's FCD output shows the ego overlapping no one, and SUMO reported no collision.
fn assert_no_collision_in_fcd(r: &SumoOutcome) {
    let fcd = r.fcd_path.clone().expect("FCD output on");
    let overlaps = fcd_ego_overlaps(&fcd, "ego", 4.5, 1.8);
    assert!(
        overlaps.is_empty(),
        "the ego overlaps in SUMO's FCD: {overlaps:?}"
    );
    assert_eq!(r.outcome.collisions.len(), 0, "SUMO reported collisions");
}

/// Table II medium on the built-in network and on the same road drawn along -x and at 30
/// degrees (netconvert's defaults): the same decisions and lane-change times.
#[test]
fn table_ii_on_rotated_roads_matches_the_built_in_network() {
    let dir = tempfile::tempdir().unwrap();
    let params = Params::default();
    let medium_routes = paper_routes(PaperCase::Medium, &params.scenario);
    let reference = {
        let d = tempfile::tempdir().unwrap();
        pool(1)
            .run(
                &spec(
                    Scenario::paper(PaperCase::Medium),
                    pilot(LaneRule::KeepRight),
                    15.0,
                ),
                d.path(),
            )
            .unwrap()
    };
    let edges = "    <edge id=\"e0\" from=\"n0\" to=\"n1\" numLanes=\"2\" speed=\"33.33\" width=\"3.5\"/>\n    <edge id=\"e1\" from=\"n1\" to=\"n2\" numLanes=\"2\" speed=\"33.33\" width=\"3.5\"/>\n    <edge id=\"e2\" from=\"n2\" to=\"n3\" numLanes=\"2\" speed=\"33.33\" width=\"3.5\"/>\n";
    let s_ref = lcsim::record::summarise(&reference.outcome.trace);
    assert_eq!(s_ref.decision, Decision::LaneChange);
    for (name, heading) in [("minus_x", 180.0), ("thirty", 30.0)] {
        let net = netconvert(
            dir.path(),
            name,
            &straight_nodes(heading, &[0.0, 600.0, 1200.0, 2000.0]),
            edges,
        );
        let r = run_custom(net, medium_routes.clone(), pilot(LaneRule::KeepRight), 15.0);
        let s = lcsim::record::summarise(&r.outcome.trace);
        assert_eq!(s.decision, s_ref.decision, "{name}");
        for (what, a, b) in [
            ("t_intention", s.t_intention, s_ref.t_intention),
            (
                "t_lane_departure",
                s.t_lane_departure,
                s_ref.t_lane_departure,
            ),
            (
                "t_lane_change_done",
                s.t_lane_change_done,
                s_ref.t_lane_change_done,
            ),
        ] {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!((a - b).abs() <= 0.05 + 1e-9, "{name}: {what} {a} vs {b}");
        }
        assert!(r.outcome.max_sync_error < 0.01, "{name}");
    }
}

/// A left bend of radius 500 m with a slower car ahead: the ego changes lanes on the bend
/// and settles in the target lane.
#[test]
fn a_lane_change_on_a_bend() {
    let dir = tempfile::tempdir().unwrap();
    let r_bend: f64 = 500.0;
    // e0: 100 m straight along +x; e1: a quarter circle of radius 500 m to the left
    // (netconvert takes the edge's shape); e2: 300 m straight.
    let arc: Vec<String> = (0..=45)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / 45.0;
            format!(
                "{:.3},{:.3}",
                100.0 + r_bend * a.sin(),
                r_bend - r_bend * a.cos()
            )
        })
        .collect();
    let nodes = "    <node id=\"n0\" x=\"0\" y=\"0\"/>\n    <node id=\"n1\" x=\"100\" y=\"0\"/>\n    <node id=\"n2\" x=\"600\" y=\"500\"/>\n    <node id=\"n3\" x=\"600\" y=\"800\"/>\n".to_string();
    let edges = format!(
        "    <edge id=\"e0\" from=\"n0\" to=\"n1\" numLanes=\"2\" speed=\"33.33\"/>\n    <edge id=\"e1\" from=\"n1\" to=\"n2\" numLanes=\"2\" speed=\"33.33\" shape=\"{}\"/>\n    <edge id=\"e2\" from=\"n2\" to=\"n3\" numLanes=\"2\" speed=\"33.33\"/>\n",
        arc.join(" ")
    );
    let net = netconvert(dir.path(), "bend", &nodes, &edges);
    // The route starts on the bend: departPos is along e1.
    let rou = routes("e1 e2", &[("ego", 0, 30.0, 18.0), ("slow", 0, 75.0, 11.0)]);
    let r = run_custom(net, rou, pilot(LaneRule::Free), 16.0);
    let trace = &r.outcome.trace;
    let s = lcsim::record::summarise(trace);
    assert_eq!(s.decision, Decision::LaneChange, "{s:?}");
    assert!(s.t_lane_change_done.is_some(), "{s:?}");
    assert!(
        r.outcome.max_sync_error < 0.01,
        "sync {}",
        r.outcome.max_sync_error
    );
    // On the bend: SUMO has the ego on e1 while it changes lanes.
    let changing: Vec<_> = trace
        .iter()
        .filter(|t| {
            t.decision
                .as_ref()
                .is_some_and(|d| d.decision == Decision::LaneChange)
        })
        .collect();
    assert!(changing
        .iter()
        .all(|t| t.sumo_lane.as_ref().unwrap().id.starts_with("e1_")));
    // Settled: the last 3 s in lane 1, within 0.2 m of its centre (d = -1.6: netconvert's
    // default 3.2 m lanes), and SUMO agrees.
    let last_t = trace.last().unwrap().t;
    for t in trace.iter().filter(|t| t.t >= last_t - 3.0) {
        assert_eq!(t.ego.lane, 1, "t = {}", t.t);
        assert!(
            (t.ego.road.d + 1.6).abs() < 0.2,
            "t = {}: d = {}",
            t.t,
            t.ego.road.d
        );
        assert_eq!(t.sumo_lane.as_ref().unwrap().index, 1);
    }
    // The road was recorded with its bend: the curvature at the ego is 1/R.
    let road = r.outcome.road.as_ref().unwrap();
    let mid = trace[trace.len() / 2].ego.road.s;
    let k = road.reference.curvature_at(mid, 10.0);
    assert!(
        (k - 1.0 / (r_bend + 0.0)).abs() < 0.1 / r_bend,
        "curvature {k}"
    );
}

/// A route over two edges joined at a junction with a 4 degree kink: the lane change
/// starts on the first edge and ends on the second.
#[test]
fn a_lane_change_across_a_junction() {
    let dir = tempfile::tempdir().unwrap();
    let kink = 4.0f64.to_radians();
    let nodes = format!(
        "    <node id=\"n0\" x=\"0\" y=\"0\"/>\n    <node id=\"n1\" x=\"250\" y=\"0\"/>\n    <node id=\"n2\" x=\"{:.3}\" y=\"{:.3}\"/>\n",
        250.0 + 800.0 * kink.cos(),
        800.0 * kink.sin()
    );
    let edges = "    <edge id=\"a\" from=\"n0\" to=\"n1\" numLanes=\"2\" speed=\"33.33\"/>\n    <edge id=\"b\" from=\"n1\" to=\"n2\" numLanes=\"2\" speed=\"33.33\"/>\n";
    let net = netconvert(dir.path(), "junction", &nodes, edges);
    let rou = routes("a b", &[("ego", 0, 200.0, 13.0), ("slow", 0, 239.5, 10.0)]);
    let r = run_custom(net, rou, pilot(LaneRule::Free), 14.0);
    let trace = &r.outcome.trace;
    let s = lcsim::record::summarise(trace);
    assert!(s.t_lane_change_done.is_some(), "{s:?}");
    let edges_during: std::collections::BTreeSet<String> = trace
        .iter()
        .filter(|t| {
            t.decision
                .as_ref()
                .is_some_and(|d| d.decision == Decision::LaneChange)
        })
        .map(|t| {
            let id = &t.sumo_lane.as_ref().unwrap().id;
            id[..id.rfind('_').unwrap()].to_string()
        })
        .collect();
    assert!(
        edges_during.contains("a") && edges_during.contains("b"),
        "the manoeuvre crosses the junction: {edges_during:?}"
    );
    assert!(r.outcome.max_sync_error < 0.01);
    let last = trace.last().unwrap();
    assert_eq!(last.ego.lane, 1);
    assert!((last.ego.road.d + 1.6).abs() < 0.2, "{}", last.ego.road.d);
}

fn three_lanes(dir: &Path) -> String {
    netconvert(
        dir,
        "three",
        &straight_nodes(0.0, &[0.0, 2000.0]),
        "    <edge id=\"m\" from=\"n0\" to=\"n1\" numLanes=\"3\" speed=\"33.33\"/>\n",
    )
}

/// Three lanes, the ego in the middle behind a slower car, the left lane full at the ego's
/// speed, the right lane empty: keep-right never moves into the full lane (nor passes on
/// the right), `free` changes right.
#[test]
fn three_lanes_keep_right_and_free() {
    let dir = tempfile::tempdir().unwrap();
    let net = three_lanes(dir.path());
    let mut vehicles = vec![("ego", 1, 200.0, 15.0), ("slow", 1, 239.5, 10.0)];
    let platoon: Vec<String> = (0..14).map(|k| format!("p{k}")).collect();
    for (k, id) in platoon.iter().enumerate() {
        vehicles.push((id.as_str(), 2, 120.0 + 12.5 * k as f64, 15.0));
    }
    let rou = routes("m", &vehicles);
    let keep = run_custom(net.clone(), rou.clone(), pilot(LaneRule::KeepRight), 15.0);
    assert!(
        keep.outcome.trace.iter().all(|t| t.ego.lane != 2),
        "keep-right changed into the full lane"
    );
    assert!(keep.outcome.trace.iter().all(|t| t.ego.lane == 1));
    let free = run_custom(net, rou, pilot(LaneRule::Free), 15.0);
    let t = &free.outcome.trace;
    assert_eq!(t.last().unwrap().ego.lane, 0, "free changes right");
    assert!(t.iter().all(|s| s.ego.lane != 2));
    let choice = t
        .iter()
        .find(|s| s.decision.as_ref().is_some_and(|d| d.lane_change_started()))
        .and_then(|s| s.lane_choice.clone())
        .expect("the trace records the lane choice");
    assert_eq!(choice.target, Some(0));
    assert_eq!(choice.options.len(), 2, "{choice:?}");
    let p = |l: usize| choice.options.iter().find(|o| o.lane == l).unwrap().p_lc;
    assert!(p(0) > p(2), "{choice:?}");
}

/// Two lanes, an empty left lane: under keep-right the ego overtakes the slower car and
/// returns to the right lane once past it; under `free` it stays left.
#[test]
fn keep_right_returns_after_overtaking() {
    let dir = tempfile::tempdir().unwrap();
    let net = netconvert(
        dir.path(),
        "two",
        &straight_nodes(0.0, &[0.0, 2000.0]),
        "    <edge id=\"m\" from=\"n0\" to=\"n1\" numLanes=\"2\" speed=\"33.33\"/>\n",
    );
    let rou = routes("m", &[("ego", 0, 200.0, 15.0), ("slow", 0, 239.5, 10.0)]);
    let keep = run_custom(net.clone(), rou.clone(), pilot(LaneRule::KeepRight), 40.0);
    let t = &keep.outcome.trace;
    let reasons: Vec<TargetReason> = t
        .iter()
        .filter(|s| s.decision.as_ref().is_some_and(|d| d.lane_change_started()))
        .map(|s| s.decision.as_ref().unwrap().target_reason.unwrap())
        .collect();
    assert_eq!(
        reasons,
        [TargetReason::Overtake, TargetReason::ReturnToPreferredLane],
        "overtake, then return"
    );
    let last = t.last().unwrap();
    assert_eq!(last.ego.lane, 0);
    let slow = last.others.iter().find(|v| v.id == "slow").unwrap();
    assert!(
        last.ego.state.x > slow.x + 10.0,
        "the ego is past the slow car"
    );
    let free = run_custom(net, rou, pilot(LaneRule::Free), 40.0);
    assert_eq!(free.outcome.trace.last().unwrap().ego.lane, 1);
}

/// A 3-to-2 lane drop with the ego in the lane that ends: it changes out in time; the run
/// finishes, no collision.
#[test]
fn a_lane_drop_ahead() {
    let dir = tempfile::tempdir().unwrap();
    let net = netconvert(
        dir.path(),
        "drop",
        &straight_nodes(0.0, &[0.0, 500.0, 1500.0]),
        "    <edge id=\"wide\" from=\"n0\" to=\"n1\" numLanes=\"3\" speed=\"33.33\"/>\n    <edge id=\"narrow\" from=\"n1\" to=\"n2\" numLanes=\"2\" speed=\"33.33\"/>\n",
    );
    let rou = routes(
        "wide narrow",
        &[("ego", 0, 250.0, 20.0), ("car", 1, 200.0, 20.0)],
    );
    let r = run_custom(net, rou, pilot(LaneRule::KeepRight), 25.0);
    let t = &r.outcome.trace;
    assert_eq!(t.len(), 500, "the run finishes its 25 s");
    let started = t
        .iter()
        .find(|s| s.decision.as_ref().is_some_and(|d| d.lane_change_started()))
        .expect("the ego changes out of the ending lane");
    assert_eq!(
        started.decision.as_ref().unwrap().target_reason,
        Some(TargetReason::LaneEnds)
    );
    // After the drop the ego is on one of the two remaining lanes of `narrow`.
    let after: Vec<_> = t
        .iter()
        .filter(|s| s.sumo_lane.as_ref().unwrap().id.starts_with("narrow_"))
        .collect();
    assert!(!after.is_empty(), "the ego reaches the narrow edge");
    assert!(r.outcome.max_sync_error < 0.01);
}
