#![cfg(feature = "sumo")]
//! Traffic seeds through the real binary: `lcsim report` over 2000 seeds in real SUMO, the
//! README's table kept in step with it, the motorway targets checked on every
//! lane change, collisions checked on SUMO's FCD output with a test of our own; and a seed
//! giving the same trace twice and with one worker or two.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// `lcsim report` with these arguments; its report.json.
fn report(out: &Path, args: &[&str]) -> Value {
    let status = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .arg("report")
        .args(args)
        .arg("--out")
        .arg(out)
        .env("LCSIM_PYTHON", common::venv_python())
        .status()
        .unwrap();
    assert!(status.success(), "lcsim report {args:?}");
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// The rows of a Markdown table whose first cell is not `compute per step` (timing is the
/// machine's, everything else is the seeds').
fn deterministic_rows(markdown: &str) -> Vec<String> {
    markdown
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| compute per step"))
        .map(str::to_string)
        .collect()
}

/// The number of points of every `<polyline>` of an SVG.
fn polyline_lengths(svg: &str) -> Vec<usize> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|p| p.split("points=\"").nth(1)?.split('"').next())
        .map(|points| points.split_whitespace().count())
        .collect()
}

const CONTROLLERS: [&str; 2] = ["cdt-apf-mpc", "apf-mpc"];
const SEEDS: &str = "0..2000";

/// CDT-APF-MPC's completed lane changes over seeds 0..2000 before the look-ahead, the
/// Krauss-aware politeness and the in-the-way speed cap (`lcsim report --seeds 0..2000
/// --controllers cdt-apf-mpc` on that code: 1766): the safety must not come from never
/// changing lanes, so at least 90 % of them must still be made.
const COMPLETED_BEFORE: usize = 1766;

/// `lcsim run --scenario seed:N` (its FCD output) for the independent collision check.
fn run_seed(out: &Path, seed: u64) {
    let status = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args([
            "run",
            "--scenario",
            &format!("seed:{seed}"),
            "--duration",
            "30",
            "--out",
        ])
        .arg(out)
        .env("LCSIM_PYTHON", common::venv_python())
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "lcsim run seed:{seed}");
}

#[test]
fn two_thousand_seeds_meet_the_motorway_targets_and_match_the_readme() {
    let dir = tempfile::tempdir().unwrap();
    let controllers = CONTROLLERS.join(",");
    let r = report(
        dir.path(),
        &["--seeds", SEEDS, "--controllers", &controllers],
    );

    // The README's table is this report's (all but the compute times); LCSIM_BLESS=1
    // writes it there.
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let readme_path = common::manifest_dir().join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let start = format!("<!-- lcsim report --seeds {SEEDS} -->");
    let end = "<!-- end of report -->";
    let section = readme
        .split(start.as_str())
        .nth(1)
        .and_then(|s| s.split(end).next())
        .expect("README has the seed report's table");
    if std::env::var_os("LCSIM_BLESS").is_some() {
        let table: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).collect();
        // The markers with what lies between: unique even when that is empty.
        let blessed = readme.replacen(
            &format!("{start}{section}{end}"),
            &format!("{start}\n{}\n{end}", table.join("\n")),
            1,
        );
        std::fs::write(&readme_path, blessed).unwrap();
    } else {
        assert_eq!(
            deterministic_rows(section),
            deterministic_rows(&md),
            "README's seed table is stale: rerun with LCSIM_BLESS=1 (or paste the output of \
             `lcsim report --seeds {SEEDS} --controllers {controllers}`)"
        );
    }

    // The report's figures: one distribution function per measure, a staircase of two
    // points per lane change for every controller that has the measure.
    for measure in [
        "peak-lateral-accel",
        "peak-lateral-jerk",
        "peak-yaw-rate",
        "duration",
        "induced-braking",
        "min-ttc",
        "min-time-headway",
    ] {
        let name = format!("{measure}.svg");
        assert!(
            md.contains(&format!("(plots/{name})")),
            "report.md links {name}"
        );
        let svg = std::fs::read_to_string(dir.path().join("plots").join(&name)).unwrap();
        let lengths = polyline_lengths(&svg);
        for c in r["controllers"].as_array().unwrap() {
            let controller = c["controller"].as_str().unwrap();
            let n = r["runs"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|run| run["controller"] == controller)
                .flat_map(|run| {
                    run["summary"]["lane_changes"]
                        .as_array()
                        .cloned()
                        .unwrap_or_default()
                })
                .filter(|lc| {
                    let key = match measure {
                        "peak-lateral-accel" => "peak_lateral_accel",
                        "peak-lateral-jerk" => "peak_lateral_jerk",
                        "peak-yaw-rate" => "peak_yaw_rate",
                        "duration" => "duration_s",
                        "induced-braking" => "induced_braking",
                        "min-ttc" => "min_ttc_s",
                        _ => "min_time_headway_s",
                    };
                    lc[key].is_number() && (measure != "duration" || lc["outcome"] == "completed")
                })
                .count();
            if n >= 2 {
                assert!(
                    lengths.contains(&(2 * n)),
                    "{name}: no staircase of {n} lane changes for {controller} in {lengths:?}"
                );
            }
        }
    }

    // The motorway targets on every CDT-APF-MPC run and lane change of all 2000 seeds: no
    // collision, peak lateral acceleration <= 4 m/s^2, no overtaking into a slower lane,
    // TTC >= 1.5 s, no new follower braking harder than 4 m/s^2; fewer than 3 % of the
    // lane changes aborted, and at least 90 % as many completed as before.
    let (mut lane_changes, mut aborted, mut completed) = (0, 0, 0);
    let mut misses: Vec<String> = Vec::new();
    // The closest encounters, replayed below for the check on SUMO's FCD.
    let mut closest: Vec<u64> = (0..100).collect();
    for run in r["runs"].as_array().unwrap() {
        if run["controller"] != "cdt-apf-mpc" {
            continue;
        }
        let seed = run["seed"].as_u64().unwrap();
        let s = &run["summary"];
        assert!(s.is_object(), "seed {seed} failed: {}", run["error"]);
        if s["collisions"] != 0 {
            misses.push(format!("seed {seed}: SUMO reported a collision"));
        }
        let peak = s["max_abs_lat_accel"].as_f64().unwrap();
        if peak > 4.0 {
            misses.push(format!(
                "seed {seed}: peak lateral acceleration {peak:.2} m/s^2"
            ));
        }
        if s["min_gap_m"].as_f64().is_some_and(|g| g < 2.0) && !closest.contains(&seed) {
            closest.push(seed);
        }
        for lc in s["lane_changes"].as_array().unwrap() {
            lane_changes += 1;
            aborted += usize::from(lc["outcome"] == "aborted");
            completed += usize::from(lc["outcome"] == "completed");
            if lc["reason"] == "overtake" {
                let gain = lc["speed_gain"].as_f64().unwrap();
                if gain < 0.0 {
                    misses.push(format!("seed {seed}: into a slower lane ({gain:.2} m/s)"));
                }
            }
            if let Some(ttc) = lc["min_ttc_s"].as_f64() {
                if ttc < 1.5 {
                    misses.push(format!("seed {seed}: min TTC {ttc:.2} s"));
                }
                if ttc < 2.5 && !closest.contains(&seed) {
                    closest.push(seed);
                }
            }
            if let Some(b) = lc["induced_braking"].as_f64() {
                if b > 4.0 {
                    misses.push(format!(
                        "seed {seed}: {} braked at {b:.2} m/s^2",
                        lc["induced_braking_by"]
                    ));
                }
            }
        }
    }
    assert!(
        misses.is_empty(),
        "the motorway targets missed:\n  {}",
        misses.join("\n  ")
    );
    assert!(
        lane_changes >= 1000,
        "the seeds make lane changes: {lane_changes}"
    );
    assert!(
        (aborted as f64) < 0.03 * lane_changes as f64,
        "{aborted} of {lane_changes} lane changes aborted"
    );
    assert!(
        completed * 10 >= COMPLETED_BEFORE * 9,
        "{completed} lane changes completed, against {COMPLETED_BEFORE} before"
    );
    let cdt = &r["controllers"][0];
    assert_eq!(cdt["controller"], "cdt-apf-mpc");
    assert_eq!(cdt["ttc_under_1_5_s"], 0);
    assert_eq!(cdt["induced_braking_over_4"], 0);

    // Independently of lcsim (and of SUMO's own collision check): in SUMO's FCD output the
    // ego's rectangle overlaps no one at any step, on seeds 0..100 and on every seed with
    // a lane change under 2.5 s of TTC or a gap under 2 m.
    eprintln!("FCD checked on {} seeds", closest.len());
    for seed in closest {
        let out = dir.path().join(format!("fcd-{seed}"));
        run_seed(&out, seed);
        let overlaps = common::fcd_ego_overlaps(&out.join("fcd.xml"), "ego", 4.5, 1.8);
        assert!(overlaps.is_empty(), "seed {seed}: {overlaps:?}");
        std::fs::remove_dir_all(&out).unwrap();
    }
}

/// Every step of a kept run's trace without its compute time (the only field that is the
/// machine's, not the run's).
fn trace_without_timing(dir: &Path, seed: u64) -> Vec<Value> {
    let path = dir.join(format!("runs/cdt-apf-mpc/seed-{seed}/result.json"));
    let result: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    result["trace"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let mut s = s.clone();
            s.as_object_mut().unwrap().remove("step_time_us");
            s
        })
        .collect()
}

#[test]
fn a_seed_gives_the_same_trace_twice_and_with_any_number_of_workers() {
    let (one, two, again) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let args = |workers: &'static str| {
        vec![
            "--seeds",
            "10..16",
            "--duration",
            "15",
            "--workers",
            workers,
            "--keep-runs",
        ]
    };
    report(one.path(), &args("1"));
    report(two.path(), &args("2"));
    report(again.path(), &args("2"));
    for seed in 10..16 {
        let a = trace_without_timing(one.path(), seed);
        assert!(a.len() > 200, "seed {seed}: {} steps", a.len());
        assert_eq!(
            a,
            trace_without_timing(two.path(), seed),
            "seed {seed}: 1 vs 2 workers"
        );
        assert_eq!(
            a,
            trace_without_timing(again.path(), seed),
            "seed {seed}: second run"
        );
    }
}
