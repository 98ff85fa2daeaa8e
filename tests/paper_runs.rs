#![cfg(feature = "sumo")]
//! The paper's decision making and controller on Table II, end to end: in real SUMO
//! (through the real bridge and worker processes) and in the constant-speed world.

mod common;

use lcsim::decision::Decision;
use lcsim::params::{Network, PaperCase};
use lcsim::record::RunResult;
use lcsim::run::{execute, ControllerChoice, RunRequest, WorldKind as World};
use lcsim::world::Scenario;
use std::sync::atomic::AtomicBool;

fn run(case: PaperCase, network: Network, world: World, controller: ControllerChoice) -> RunResult {
    run_with(case, network, world, controller, None)
}

/// The parameter overrides of `params/paper-literal.toml` (lcsim's additions off).
fn paper_literal() -> serde_json::Value {
    let path = common::manifest_dir().join("params/paper-literal.toml");
    let table: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    serde_json::to_value(table).unwrap()
}

fn run_with(
    case: PaperCase,
    network: Network,
    world: World,
    controller: ControllerChoice,
    params: Option<serde_json::Value>,
) -> RunResult {
    let dir = tempfile::tempdir().unwrap();
    let pool = common::pool(1);
    let req = RunRequest {
        scenario: Some(Scenario::Paper { case, network }.name()),
        world,
        controller,
        params,
        ..RunRequest::default()
    };
    let run = req.validate().unwrap();
    execute(
        &run,
        Some(&pool),
        dir.path(),
        &mut |_| {},
        &AtomicBool::new(false),
    )
    .unwrap_or_else(|e| panic!("{case:?} {world:?} {controller:?}: {e}"))
    .result
}

/// Checks every step: on the road, inside the corridor when there is one, no collision.
fn assert_safe(r: &RunResult) {
    let s = &r.summary;
    assert_eq!(s.collisions, 0, "{}: collisions", r.scenario);
    for step in &r.trace {
        assert!(
            step.collisions.is_empty(),
            "t = {}: {:?}",
            step.t,
            step.collisions
        );
        // In the road's frame the left border of the road is d = 0 and the right one
        // d = -lane_count * 3.5 (lcsim's frame, see src/road.rs).
        let half = 0.5 * step.ego.width;
        let right_edge = -3.5 * lane_count(r) as f64;
        let d = step.ego.road.d;
        assert!(
            d - half >= right_edge - 1e-6 && d + half <= 1e-6,
            "t = {}: off the road (d = {d})",
            step.t,
        );
        if let Some(c) = &step.corridor {
            if let Some(k) = c.x.iter().position(|x| *x >= step.ego.road.s) {
                assert!(
                    d >= c.lower[k] - 0.05 && d <= c.upper[k] + 0.05,
                    "t = {}: ego centre d {d} outside the corridor [{}, {}]",
                    step.t,
                    c.lower[k],
                    c.upper[k]
                );
            }
        }
    }
}

/// Lanes of the run's road.
fn lane_count(r: &RunResult) -> usize {
    r.road.as_ref().expect("a run records its road").sections[0].lane_count
}

/// d of the centre of `lane` on a road of `lanes` lanes of 3.5 m.
fn lane_centre(lane: usize, lanes: usize) -> f64 {
    -3.5 * (lanes - lane) as f64 + 1.75
}

fn check_table_ii(world: World) {
    let medium = run(
        PaperCase::Medium,
        Network::TwoLane,
        world,
        ControllerChoice::CdtApfMpc,
    );
    let high = run(
        PaperCase::High,
        Network::TwoLane,
        world,
        ControllerChoice::CdtApfMpc,
    );
    let low = run(
        PaperCase::Low,
        Network::TwoLane,
        world,
        ControllerChoice::CdtApfMpc,
    );
    for r in [&medium, &high, &low] {
        assert_safe(r);
        assert!(
            r.summary.controller_fallbacks == 0,
            "{}: fallbacks",
            r.scenario
        );
    }
    for r in [&medium, &high] {
        let s = &r.summary;
        assert_eq!(s.decision, Decision::LaneChange, "{}", r.scenario);
        assert!(
            s.t_lane_departure.is_some() && s.t_lane_change_done.is_some(),
            "{}: {s:?}",
            r.scenario
        );
        // Settled in the target lane when the lane change completes. (Under the default
        // keep-right rule the ego later returns to the right lane once it has passed the
        // slower car: the paper's runs end before that, see the README.)
        let done = s.t_lane_change_done.unwrap();
        let settled = r.trace.iter().find(|t| (t.t - done).abs() < 1e-9).unwrap();
        assert!(
            settled.ego.lane == 1 && (settled.ego.road.d - lane_centre(1, 2)).abs() < 0.2,
            "{} settles at d = {}",
            r.scenario,
            settled.ego.road.d
        );
    }
    let x_medium = medium.summary.x_intention.unwrap();
    assert!(
        (30.0..=40.0).contains(&x_medium),
        "medium intention at x = {x_medium}"
    );
    assert!(high.summary.t_intention.unwrap() < medium.summary.t_intention.unwrap());
    assert_eq!(low.summary.decision, Decision::LaneKeep);
    assert!(
        low.trace
            .iter()
            .all(|s| (s.ego.road.d - lane_centre(0, 2)).abs() < 0.1),
        "the low ego keeps its lane"
    );
    assert!(low
        .trace
        .iter()
        .all(|s| s.decision.as_ref().unwrap().lk_safety));
    // The README's table is SUMO's; the constant-speed world gives the same figures.
    check_readme(&[("", &medium), ("", &high), ("", &low)]);

    // The paper's method alone (lcsim's additions off) reproduces Table II as well, with
    // the same decisions; the README's paper-literal rows are these runs.
    let literal = |case| {
        run_with(
            case,
            Network::TwoLane,
            world,
            ControllerChoice::CdtApfMpc,
            Some(paper_literal()),
        )
    };
    let (medium_literal, high_literal) = (literal(PaperCase::Medium), literal(PaperCase::High));
    for (with, without) in [(&medium, &medium_literal), (&high, &high_literal)] {
        assert_safe(without);
        assert_eq!(with.summary.decision, without.summary.decision);
        assert_eq!(with.summary.t_intention, without.summary.t_intention);
        // The comfort limits are what keeps the default's lateral acceleration lower.
        assert!(with.summary.max_abs_lat_accel < without.summary.max_abs_lat_accel);
    }
    check_readme(&[
        (" (paper-literal)", &medium_literal),
        (" (paper-literal)", &high_literal),
    ]);
}

/// The README's Table II row of `case` (with its label, e.g. " (paper-literal)"), as cells.
fn readme_row(case: &str) -> Vec<String> {
    let readme = std::fs::read_to_string(common::manifest_dir().join("README.md")).unwrap();
    let line = readme
        .lines()
        .find(|l| l.starts_with(&format!("| {case}, ")))
        .unwrap_or_else(|| panic!("README has no Table II row for {case}"));
    line.trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// The first number in a cell (`"2.70 s, x = 35.1 m"` -> 2.70), or None for `-`/`none`.
fn number(cell: &str) -> Option<f64> {
    cell.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .find(|t| !t.is_empty())
        .and_then(|t| t.parse().ok())
}

/// The README's Table II figures are what the runs give (times within one step).
fn check_readme(runs: &[(&str, &RunResult)]) {
    for (label, r) in runs {
        let row = readme_row(&format!("{}{label}", r.scenario));
        let s = &r.summary;
        let close = |cell: &str, got: Option<f64>, tol: f64, what: &str| match (number(cell), got) {
            (None, None) => {}
            (Some(want), Some(got)) => assert!(
                (want - got).abs() <= tol,
                "{}: README says {what} {want}, the run gives {got}",
                r.scenario
            ),
            (want, got) => panic!("{}: README {what} {want:?}, run {got:?}", r.scenario),
        };
        close(&row[2], s.rho_e, 5e-5, "rho_e");
        close(&row[4], s.t_intention, 0.051, "intention time");
        if let Some(x) = row[4].split("x = ").nth(1) {
            close(x, s.x_intention, 0.051, "intention x (printed to 0.1 m)");
        }
        close(&row[6], s.t_lane_departure, 0.051, "lane line crossed");
        close(&row[7], s.t_lane_change_done, 0.051, "settled");
        close(&row[8], Some(s.collisions as f64), 0.0, "collisions");
        close(&row[9], s.min_gap_m, 0.005, "min gap");
    }
}

#[test]
fn table_ii_in_real_sumo() {
    check_table_ii(World::Sumo);
}

#[test]
fn table_ii_in_the_constant_speed_world() {
    check_table_ii(World::Kinematic);
}

/// SUMO's ego is where the controller put it, within 1 cm, at every step.
#[test]
fn sumo_follows_the_controller_within_a_centimetre() {
    let r = run(
        PaperCase::Medium,
        Network::TwoLane,
        World::Sumo,
        ControllerChoice::CdtApfMpc,
    );
    assert_eq!(r.trace.len(), 400);
    let errors: Vec<f64> = r
        .trace
        .iter()
        .map(|s| s.sync_error_m.expect("a sync error per commanded step"))
        .collect();
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 0.01, "max sync error {worst} m");
    assert_eq!(r.summary.max_sync_error_m, Some(worst));
}

#[test]
fn the_three_lane_network_runs_with_both_controllers() {
    for controller in [ControllerChoice::CdtApfMpc, ControllerChoice::ApfMpc] {
        let r = run(
            PaperCase::Medium,
            Network::ThreeLane,
            World::Sumo,
            controller,
        );
        assert_safe(&r);
        assert_eq!(r.summary.decision, Decision::LaneChange, "{controller:?}");
    }
}

#[test]
fn sumo_controller_is_the_reference_run() {
    let r = run(
        PaperCase::Medium,
        Network::TwoLane,
        World::Sumo,
        ControllerChoice::Sumo,
    );
    assert_eq!(r.summary.collisions, 0);
    assert!(r.trace.iter().all(|s| s.decision.is_none()));
    assert_eq!(r.summary.steps, r.trace.len());
}

#[test]
fn same_request_same_trace() {
    let a = run(
        PaperCase::High,
        Network::TwoLane,
        World::Sumo,
        ControllerChoice::CdtApfMpc,
    );
    let b = run(
        PaperCase::High,
        Network::TwoLane,
        World::Sumo,
        ControllerChoice::CdtApfMpc,
    );
    let strip = |r: &RunResult| {
        r.trace
            .iter()
            .map(|s| {
                (
                    s.t,
                    s.ego.state.x,
                    s.ego.state.y,
                    s.ego.state.vx,
                    s.decision.as_ref().map(|d| d.decision),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&a), strip(&b));
}

#[test]
fn the_cli_writes_result_and_fcd() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args([
            "run",
            "--scenario",
            "paper-medium",
            "--duration",
            "8",
            "--out",
        ])
        .arg(dir.path())
        .env("LCSIM_PYTHON", common::venv_python())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("result.json")).unwrap()).unwrap();
    for key in [
        "rho_e",
        "level",
        "decision",
        "t_intention",
        "x_intention",
        "t_decision",
        "t_lane_departure",
        "t_lane_change_done",
        "collisions",
        "min_gap_m",
        "min_ttc_s",
        "max_abs_yaw_rate",
        "max_abs_yaw_accel",
        "max_abs_lat_accel",
        "max_sync_error_m",
    ] {
        assert!(result["summary"].get(key).is_some(), "summary lacks {key}");
    }
    for key in ["p50", "p95", "p99", "max"] {
        assert!(result["summary"]["step_time_us"][key].is_number());
    }
    assert_eq!(
        result["params"]["thresholds"]["d_o"], 2.0,
        "the exact parameters are recorded"
    );
    assert_eq!(result["trace"].as_array().unwrap().len(), 160);
    let fcd = std::fs::read_to_string(dir.path().join("fcd.xml")).unwrap();
    assert!(fcd.contains("<fcd-export") && fcd.contains("id=\"ego\""));
}

#[test]
fn the_cli_rejects_bad_runs_with_exit_code_2() {
    let lcsim = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args(args)
            .output()
            .unwrap()
    };
    for (args, needle) in [
        (&["run", "--scenario", "paper-nope"][..], "unknown scenario"),
        (
            &[
                "run",
                "--scenario",
                "paper-low",
                "--world",
                "kinematic",
                "--controller",
                "sumo",
            ][..],
            "needs the sumo world",
        ),
        (
            &["run", "--scenario", "paper-low", "--duration", "-1"][..],
            "duration",
        ),
        (
            &["run", "--scenario", "paper-low", "--rho", "2"][..],
            "rho_e",
        ),
        (
            &[
                "run",
                "--net",
                "/nonexistent.net.xml",
                "--routes",
                "/x.rou.xml",
                "--ego",
                "ego",
            ][..],
            "nonexistent",
        ),
    ] {
        let out = lcsim(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}
