#![cfg(feature = "sumo")]
//! Several lcsim-driven vehicles in one SUMO run (the fleet): each has its own driver and
//! record, and sees the others as it sees SUMO's vehicles. Real SUMO through the real
//! worker; collisions checked on SUMO's FCD output with rectangles built in the test.

mod common;

use common::{fcd_ego_overlaps, pool, spec};
use lcsim::motion::ControllerKind;
use lcsim::pilot::LaneRule;
use lcsim::record::TraceStep;
use lcsim::world::{DriverSpec, Scenario};

const TWO_LANE: &str = include_str!("../sumo_networks/two_lane.net.xml");

/// A route file on the built-in two-lane road (edges of 600, 600 and 800 m): one vType
/// per vehicle (4.5 m x 1.8 m, no speed deviation, sigma 0) and the vehicles `(id,
/// departLane, departPos, speed)`, each on the route `r` (from e0) or, for an id starting
/// with `b`, `r1` (from e1).
fn routes(vehicles: &[(&str, usize, f64, f64)]) -> String {
    let mut out = "<routes>\n    <route id=\"r\" edges=\"e0 e1 e2\"/>\n    <route id=\"r1\" edges=\"e1 e2\"/>\n".to_string();
    let mut sorted = vehicles.to_vec();
    sorted.sort_by(|a, b| a.2.total_cmp(&b.2));
    for (id, _, _, speed) in &sorted {
        out += &format!(
            "    <vType id=\"{id}_t\" length=\"4.5\" width=\"1.8\" desiredMaxSpeed=\"{speed}\" speedDev=\"0\" sigma=\"0\"/>\n"
        );
    }
    for (id, lane, pos, speed) in &sorted {
        let route = if id.starts_with('b') { "r1" } else { "r" };
        out += &format!(
            "    <vehicle id=\"{id}\" type=\"{id}_t\" route=\"{route}\" depart=\"0\" departLane=\"{lane}\" departPos=\"{pos}\" departSpeed=\"{speed}\" insertionChecks=\"none\"/>\n"
        );
    }
    out + "</routes>\n"
}

/// Each ego at 25 m/s in the right lane 40 m behind its own car at 18 m/s; the second
/// pair 800 m ahead of the first (300 m into e1, on a route of its own), beyond each
/// other's neighbour range.
const FIRST: [(&str, usize, f64, f64); 2] = [("a", 0, 100.0, 25.0), ("a_slow", 0, 140.0, 18.0)];
const SECOND: [(&str, usize, f64, f64); 2] = [("b", 0, 300.0, 25.0), ("b_slow", 0, 340.0, 18.0)];

fn pilot() -> DriverSpec {
    DriverSpec::Pilot {
        controller: ControllerKind::CdtApfMpc,
        fixed_rho: None,
        lane_rule: LaneRule::KeepRight,
    }
}

/// When the ego is first in the left lane (s), from its own record.
fn in_left_lane(trace: &[TraceStep]) -> Option<f64> {
    trace.iter().find(|s| s.ego.lane == 1).map(|s| s.t)
}

#[test]
fn two_egos_each_decide_as_a_single_ego_would() {
    let pool = pool(1);
    let dir = tempfile::tempdir().unwrap();
    let run = |vehicles: Vec<(&str, usize, f64, f64)>, ego: &str, fleet: &[&str], name: &str| {
        let mut s = spec(
            Scenario::Custom {
                net: TWO_LANE.into(),
                routes: routes(&vehicles),
                ego: ego.into(),
            },
            pilot(),
            15.0,
        );
        s.fleet = fleet.iter().map(|f| f.to_string()).collect();
        pool.run(&s, &dir.path().join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let alone_a = run(FIRST.to_vec(), "a", &[], "a");
    let alone_b = run(SECOND.to_vec(), "b", &[], "b");
    let both = run([FIRST, SECOND].concat(), "a", &["b"], "both");

    // Each overtakes its own slow car.
    let a_left = in_left_lane(&alone_a.outcome.trace).expect("a changes lanes alone");
    let b_left = in_left_lane(&alone_b.outcome.trace).expect("b changes lanes alone");
    assert_eq!(both.outcome.fleet.len(), 1);
    let fleet_b = &both.outcome.fleet[0];
    assert_eq!(fleet_b.id, "b");
    assert_eq!(fleet_b.end, lcsim::record::EndReason::Duration);
    assert_eq!(in_left_lane(&both.outcome.trace), Some(a_left));
    assert_eq!(in_left_lane(&fleet_b.trace), Some(b_left));
    // ... and drives exactly as it does alone: the other pair is out of its range.
    for (alone, together) in [
        (&alone_a.outcome.trace, &both.outcome.trace),
        (&alone_b.outcome.trace, &fleet_b.trace),
    ] {
        assert_eq!(alone.len(), together.len());
        for (x, y) in alone.iter().zip(together.iter()) {
            let moved = (x.ego.state.x - y.ego.state.x).hypot(x.ego.state.y - y.ego.state.y);
            assert!(moved < 1e-6, "t = {}: {moved} m apart", x.t);
            assert_eq!(
                x.decision.as_ref().map(|d| d.decision),
                y.decision.as_ref().map(|d| d.decision),
                "t = {}",
                x.t
            );
        }
    }
    // The fleet ego is written into SUMO like the ego: SUMO's FCD has it where its record
    // says, and neither overlaps anyone.
    let fcd = both.fcd_path.clone().expect("FCD output on");
    for ego in ["a", "b"] {
        let overlaps = fcd_ego_overlaps(&fcd, ego, 4.5, 1.8);
        assert!(
            overlaps.is_empty(),
            "{ego} overlaps in SUMO's FCD: {overlaps:?}"
        );
    }
    assert!(
        both.outcome.collisions.is_empty(),
        "{:?}",
        both.outcome.collisions
    );
}

#[test]
fn a_fleet_names_vehicles_of_the_users_own_files() {
    let mut s = spec(
        Scenario::Custom {
            net: TWO_LANE.into(),
            routes: routes(&FIRST),
            ego: "a".into(),
        },
        pilot(),
        5.0,
    );
    for (fleet, why) in [
        (vec!["nobody"], "no vehicle"),
        (vec!["a"], "twice"),
        (vec!["a_slow", "a_slow"], "twice"),
    ] {
        s.fleet = fleet.iter().map(|f| f.to_string()).collect();
        let err = s.check().unwrap_err();
        assert_eq!(err.field, "egos");
        assert!(err.message.contains(why), "{err}");
    }
    let mut paper = spec(
        Scenario::paper(lcsim::params::PaperCase::Medium),
        pilot(),
        5.0,
    );
    paper.fleet = vec!["preceding".into()];
    assert_eq!(paper.check().unwrap_err().field, "egos");
}

/// A flow of 12 cars (one every 2 s) behind the ego, and one car whose vType carries
/// `lcsim.controller`: the marked car and a share of the flow are driven by lcsim.
fn mixed_routes() -> String {
    "<routes>
    <route id=\"r\" edges=\"e0 e1 e2\"/>
    <vType id=\"car\" length=\"4.5\" width=\"1.8\" maxSpeed=\"33\" speedDev=\"0\" sigma=\"0\"/>
    <vType id=\"marked\" length=\"4.5\" width=\"1.8\" maxSpeed=\"33\" speedDev=\"0\" sigma=\"0\">
        <param key=\"lcsim.controller\" value=\"apf-mpc\"/>
    </vType>
    <vehicle id=\"a\" type=\"car\" route=\"r\" depart=\"0\" departLane=\"0\" departPos=\"300\" departSpeed=\"25\"/>
    <vehicle id=\"m\" type=\"marked\" route=\"r\" depart=\"0\" departLane=\"1\" departPos=\"200\" departSpeed=\"25\"/>
    <flow id=\"f\" type=\"car\" route=\"r\" begin=\"0\" number=\"12\" period=\"2\" departLane=\"random\" departSpeed=\"max\"/>
</routes>
"
    .to_string()
}

#[test]
fn marked_vehicles_and_a_share_of_the_others_are_driven_by_lcsim() {
    let pool = pool(1);
    let dir = tempfile::tempdir().unwrap();
    let run = |penetration: f64, seed: u32, name: &str| {
        let mut s = spec(
            Scenario::Custom {
                net: TWO_LANE.into(),
                routes: mixed_routes(),
                ego: "a".into(),
            },
            pilot(),
            30.0,
        );
        s.penetration = penetration;
        s.seed = seed;
        let r = pool
            .run(&s, &dir.path().join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let fcd = r.fcd_path.clone().expect("FCD output on");
        for f in &r.outcome.fleet {
            let overlaps = fcd_ego_overlaps(&fcd, &f.id, 4.5, 1.8);
            assert!(
                overlaps.is_empty(),
                "{name}: {} overlaps: {overlaps:?}",
                f.id
            );
            assert!(!f.trace.is_empty(), "{name}: {} has no record", f.id);
        }
        assert!(
            r.outcome.collisions.is_empty(),
            "{name}: {:?}",
            r.outcome.collisions
        );
        r.outcome.fleet
    };
    let ids = |fleet: &[lcsim::world::FleetOutcome]| -> Vec<String> {
        fleet.iter().map(|f| f.id.clone()).collect()
    };
    // No share: only the marked car, with the controller its vType names.
    let none = run(0.0, 1, "none");
    assert_eq!(ids(&none), vec!["m".to_string()]);
    assert_eq!(none[0].driver, "apf-mpc");
    // Half: the marked car and some of the flow, the same ones for the same seed.
    let half = run(0.5, 1, "half");
    let again = run(0.5, 1, "again");
    let other = run(0.5, 2, "other");
    assert_eq!(ids(&half), ids(&again));
    let flow = |fleet: &[lcsim::world::FleetOutcome]| {
        fleet.iter().filter(|f| f.id.starts_with("f.")).count()
    };
    assert!((2..=10).contains(&flow(&half)), "{:?}", ids(&half));
    assert_ne!(ids(&half), ids(&other), "another seed draws other vehicles");
    for f in half.iter().filter(|f| f.id.starts_with("f.")) {
        assert_eq!(f.driver, "cdt-apf-mpc", "{}", f.id);
    }
    // All: every vehicle of the flow that departed.
    let all = run(1.0, 1, "all");
    assert_eq!(flow(&all), 12, "{:?}", ids(&all));
}

/// A flow of 6 cars behind the ego and one car whose vType sets its driver in full:
/// `lcsim.controller`, `lcsim.rho_e` and `lcsim.lane_rule`.
fn tuned_routes(rho_e: &str) -> String {
    format!(
        "<routes>
    <route id=\"r\" edges=\"e0 e1 e2\"/>
    <vType id=\"car\" length=\"4.5\" width=\"1.8\" maxSpeed=\"33\" speedDev=\"0\" sigma=\"0\"/>
    <vType id=\"tuned\" length=\"4.5\" width=\"1.8\" maxSpeed=\"33\" speedDev=\"0\" sigma=\"0\">
        <param key=\"lcsim.controller\" value=\"cdt-apf-mpc\"/>
        <param key=\"lcsim.rho_e\" value=\"{rho_e}\"/>
        <param key=\"lcsim.lane_rule\" value=\"free\"/>
    </vType>
    <vehicle id=\"a\" type=\"car\" route=\"r\" depart=\"0\" departLane=\"0\" departPos=\"300\" departSpeed=\"25\"/>
    <vehicle id=\"t\" type=\"tuned\" route=\"r\" depart=\"0\" departLane=\"1\" departPos=\"200\" departSpeed=\"25\"/>
    <flow id=\"f\" type=\"car\" route=\"r\" begin=\"0\" number=\"6\" period=\"2\" departLane=\"random\" departSpeed=\"max\"/>
</routes>
"
    )
}

#[test]
fn each_fleet_ego_drives_as_its_files_and_the_fleets_distribution_say_on_any_number_of_threads() {
    use lcsim::world::FleetAggressiveness;
    let pool = pool(1);
    let dir = tempfile::tempdir().unwrap();
    let levels = FleetAggressiveness::Levels {
        low: 1.0,
        medium: 0.0,
        high: 1.0,
    };
    let spec_of = |rho_e: &str, threads: usize| {
        let mut s = spec(
            Scenario::Custom {
                net: TWO_LANE.into(),
                routes: tuned_routes(rho_e),
                ego: "a".into(),
            },
            pilot(),
            20.0,
        );
        s.penetration = 1.0;
        s.seed = 3;
        s.fleet_aggressiveness = Some(levels);
        s.threads = threads;
        s
    };
    let one = pool
        .run(&spec_of("0.25", 1), &dir.path().join("one"))
        .unwrap();
    let two = pool
        .run(&spec_of("0.25", 2), &dir.path().join("two"))
        .unwrap();

    let fleet = &one.outcome.fleet;
    assert_eq!(fleet.len(), 7, "the tuned car and the flow's 6");
    for f in fleet {
        let (rho, rule) = if f.id == "t" {
            (0.25, lcsim::pilot::LaneRule::Free)
        } else {
            let drawn = levels.rho_for(3, &f.id).expect("levels fix rho_e");
            assert!(drawn == 0.2969 || drawn == 0.7163, "{}: {drawn}", f.id);
            (drawn, lcsim::pilot::LaneRule::KeepRight)
        };
        assert_eq!(f.fixed_rho_e, Some(rho), "{}", f.id);
        assert_eq!(f.lane_rule, Some(rule), "{}", f.id);
        // The decision core drives with that value at every step it reports one.
        let used: Vec<f64> = f
            .trace
            .iter()
            .filter_map(|s| s.decision.as_ref().and_then(|d| d.rho_e))
            .collect();
        assert!(used.iter().all(|r| *r == rho), "{}: {used:?}", f.id);
    }
    let levels_drawn: std::collections::BTreeSet<String> = fleet
        .iter()
        .filter(|f| f.id != "t")
        .map(|f| format!("{:?}", f.fixed_rho_e))
        .collect();
    assert_eq!(
        levels_drawn.len(),
        2,
        "both levels drawn over 6 cars: {levels_drawn:?}"
    );

    // Two threads give the same run as one: the ego's and every fleet ego's trace.
    common::assert_same_records(&one, &two);

    // A value lcsim cannot read fails the run, naming the vehicle and the param.
    let err = pool
        .run(&spec_of("high", 1), &dir.path().join("bad"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"t\"") && err.contains("lcsim.rho_e"),
        "{err}"
    );
}
