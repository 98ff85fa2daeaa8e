#![cfg(feature = "sumo")]
//! Traffic seeds through the real binary: `lcsim report` over 500 seeds in real SUMO, the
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

const CONTROLLERS: [&str; 4] = ["cdt-apf-mpc", "apf-mpc", "sumo", "sumo-sl2015"];

#[test]
fn five_hundred_seeds_meet_the_motorway_targets_and_match_the_readme() {
    let dir = tempfile::tempdir().unwrap();
    let controllers = CONTROLLERS.join(",");
    let r = report(
        dir.path(),
        &[
            "--seeds",
            "0..500",
            "--controllers",
            &controllers,
            "--keep-runs",
        ],
    );

    // The README's table is this report's (all but the compute times); LCSIM_BLESS=1
    // writes it there.
    let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    let readme_path = common::manifest_dir().join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let (start, end) = (
        "<!-- lcsim report --seeds 0..500 -->",
        "<!-- end of report -->",
    );
    let section = readme
        .split(start)
        .nth(1)
        .and_then(|s| s.split(end).next())
        .expect("README has the seed report's table");
    if std::env::var_os("LCSIM_BLESS").is_some() {
        let table: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).collect();
        let blessed = readme.replacen(section, &format!("\n{}\n", table.join("\n")), 1);
        std::fs::write(&readme_path, blessed).unwrap();
    } else {
        assert_eq!(
            deterministic_rows(section),
            deterministic_rows(&md),
            "README's seed table is stale: rerun with LCSIM_BLESS=1 (or paste the output of \
             `lcsim report --seeds 0..500 --controllers {controllers}`)"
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

    // The motorway targets, on every CDT-APF-MPC run and lane change of seeds 0..100 (the
    // issue's own set); over seeds 100..500 the misses are listed (the README names them)
    // and their number must match the table's. Zero collisions on all 500.
    let mut lane_changes = 0;
    let mut misses: Vec<String> = Vec::new();
    for run in r["runs"].as_array().unwrap() {
        if run["controller"] != "cdt-apf-mpc" {
            continue;
        }
        let seed = run["seed"].as_u64().unwrap();
        let s = &run["summary"];
        assert!(s.is_object(), "seed {seed} failed: {}", run["error"]);
        assert_eq!(s["collisions"], 0, "seed {seed}: SUMO reported a collision");
        let mut miss = |what: String| {
            assert!(seed >= 100, "seed {seed}: {what}");
            misses.push(format!("seed {seed}: {what}"));
        };
        let peak = s["max_abs_lat_accel"].as_f64().unwrap();
        if peak > 4.0 {
            miss(format!("peak lateral acceleration {peak:.2} m/s^2"));
        }
        for lc in s["lane_changes"].as_array().unwrap() {
            lane_changes += 1;
            if lc["reason"] == "overtake" {
                let gain = lc["speed_gain"].as_f64().unwrap();
                if gain < 0.0 {
                    miss(format!("into a slower lane ({gain:.2} m/s)"));
                }
            }
            if let Some(ttc) = lc["min_ttc_s"].as_f64() {
                if ttc < 1.5 {
                    miss(format!("min TTC {ttc:.2} s"));
                }
            }
            if let Some(b) = lc["induced_braking"].as_f64() {
                if b > 4.0 {
                    miss(format!(
                        "{} braked at {b:.2} m/s^2",
                        lc["induced_braking_by"]
                    ));
                }
            }
        }

        // Independently of lcsim (and of SUMO's own collision check): the ego's rectangle
        // in SUMO's FCD output overlaps no one at any step.
        let fcd = dir
            .path()
            .join(format!("runs/cdt-apf-mpc/seed-{seed}/fcd.xml"));
        let overlaps = common::fcd_ego_overlaps(&fcd, "ego", 4.5, 1.8);
        assert!(overlaps.is_empty(), "seed {seed}: {overlaps:?}");
    }
    eprintln!(
        "the motorway targets missed over seeds 100..500:\n  {}",
        misses.join("\n  ")
    );
    let cdt = &r["controllers"][0];
    assert_eq!(cdt["controller"], "cdt-apf-mpc");
    let counted =
        cdt["ttc_under_1_5_s"].as_u64().unwrap() + cdt["induced_braking_over_4"].as_u64().unwrap();
    let listed = misses
        .iter()
        .filter(|m| m.contains("TTC") || m.contains("braked"))
        .count() as u64;
    assert_eq!(counted, listed, "{misses:?}");
    assert!(
        lane_changes >= 50,
        "the seeds make lane changes: {lane_changes}"
    );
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
