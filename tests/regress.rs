#![cfg(feature = "sumo")]
//! The traffic-seed gate through the real binary and real SUMO: the committed baseline
//! passes unchanged, a perturbed parameter makes `lcsim regress` exit 3 and name the seeds
//! and metrics that moved (in its Markdown, JSON and JUnit), and only `--update` writes a
//! baseline.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

const BASELINE: &str = "tests/baselines/seeds-0-20.json";

/// `lcsim regress --seeds 0..20 --baseline BASELINE --out OUT` plus `extra`: exit code.
fn regress(out: &Path, baseline: &Path, extra: &[&str]) -> i32 {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(["regress", "--seeds", "0..20", "--baseline"])
        .arg(baseline)
        .arg("--out")
        .arg(out)
        .args(extra)
        .status()
        .unwrap()
        .code()
        .unwrap()
}

#[test]
fn the_committed_baseline_passes_and_a_perturbed_controller_fails_by_name() {
    let baseline = common::manifest_dir().join(BASELINE);
    let committed = std::fs::read(&baseline).unwrap();
    let b: Value = serde_json::from_slice(&committed).unwrap();
    assert_eq!(b["lcsim_version"], env!("CARGO_PKG_VERSION"));
    assert!(b["params"]["comfort"]["enabled"].as_bool().unwrap());

    // Unperturbed: the same seeds give the same results.
    let same = tempfile::tempdir().unwrap();
    assert_eq!(
        regress(same.path(), &baseline, &[]),
        0,
        "{}",
        std::fs::read_to_string(same.path().join("regress.md")).unwrap_or_default()
    );
    let junit = std::fs::read_to_string(same.path().join("junit.xml")).unwrap();
    assert!(junit.contains("tests=\"21\" failures=\"0\""), "{junit}");

    // A tighter lateral limit moves the lane changes: exit 3, seeds and metrics named.
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("perturbed.toml");
    std::fs::write(&params, "[comfort]\nlateral_accel_max = 2.0\n").unwrap();
    let out = dir.path().join("out");
    assert_eq!(
        regress(&out, &baseline, &["--params", params.to_str().unwrap()]),
        3
    );
    let result: Value =
        serde_json::from_slice(&std::fs::read(out.join("regress.json")).unwrap()).unwrap();
    assert_eq!(
        result["params_changed"],
        serde_json::json!(["comfort.lateral_accel_max"])
    );
    let regressions: Vec<&Value> = result["changes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["regression"] == true)
        .collect();
    assert!(regressions.len() >= 3, "{regressions:?}");
    // Each names its seed and metric, and the baseline's lane changes it moved exist.
    for c in &regressions {
        assert!(c["metric"].as_str().unwrap().len() > 3, "{c}");
        if let Some(seed) = c["seed"].as_u64() {
            assert!(seed < 20);
        }
    }
    assert!(regressions
        .iter()
        .any(|c| c["metric"].as_str().unwrap().contains("lane line at")));
    let md = std::fs::read_to_string(out.join("regress.md")).unwrap();
    assert!(md.starts_with("FAILED"), "{md}");
    // The same as web pages: the gate's result with a row per change, the seed report
    // with its table and its figures.
    let page = std::fs::read_to_string(out.join("regress.html")).unwrap();
    assert!(
        page.starts_with("<!doctype html>") && page.contains("<table>"),
        "{page}"
    );
    let md_rows = md.lines().filter(|l| l.starts_with("| ")).count();
    let separators = md.lines().filter(|l| l.starts_with("| --- ")).count();
    assert!(separators >= 1);
    assert_eq!(
        page.matches("<tr>").count(),
        md_rows - separators,
        "one row per table row"
    );
    for c in &regressions {
        if let Some(seed) = c["seed"].as_u64() {
            assert!(
                page.contains(&format!("<td>{seed}</td>")),
                "seed {seed} in {page}"
            );
        }
    }
    let report_page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(report_page.contains("<table>"), "{report_page}");
    for img in ["peak-lateral-accel", "duration", "min-ttc"] {
        let src = format!("src=\"plots/{img}.svg\"");
        assert!(report_page.contains(&src), "{src} in {report_page}");
        assert!(out.join(format!("plots/{img}.svg")).exists());
    }
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("<failure message="), "{junit}");

    // The baseline file was not touched by either run.
    assert_eq!(std::fs::read(&baseline).unwrap(), committed);
}

#[test]
fn update_writes_a_baseline_that_then_passes() {
    let dir = tempfile::tempdir().unwrap();
    let baseline = dir.path().join("new/baseline.json");
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args([
                "regress",
                "--seeds",
                "3..=5",
                "--duration",
                "10",
                "--baseline",
            ])
            .arg(&baseline)
            .arg("--out")
            .arg(dir.path().join("out"))
            .args(extra)
            .status()
            .unwrap()
            .code()
            .unwrap()
    };
    // No baseline yet: a usage error, not a pass.
    assert_eq!(run(&[]), 2);
    assert_eq!(run(&["--update"]), 0);
    let b: Value = serde_json::from_slice(&std::fs::read(&baseline).unwrap()).unwrap();
    assert_eq!(b["seeds"], serde_json::json!([3, 4, 5]));
    assert_eq!(b["duration_s"], 10.0);
    assert_eq!(run(&[]), 0);
}

#[test]
fn a_missed_target_fails_the_gate_whatever_the_baseline_and_replays_in_one_command() {
    // The committed baseline with a TTC target no lane change meets: every seed's runs are
    // unchanged, so nothing regresses against it, yet each lane change misses the target.
    let committed: Value =
        serde_json::from_slice(&std::fs::read(common::manifest_dir().join(BASELINE)).unwrap())
            .unwrap();
    let mut strict = committed.clone();
    strict["limits"]["min_ttc"] = serde_json::json!(1000.0);
    // The committed pass rates are those of the default limits; under the strict one only
    // the seeds without a lane change pass, which the set's pass-rate check would call a
    // regression of the runs: the strict baseline expects no pass rate.
    for a in strict["aggregate"].as_array_mut().unwrap() {
        a["pass_rate"] = serde_json::json!(0.0);
    }
    let dir = tempfile::tempdir().unwrap();
    let baseline = dir.path().join("strict.json");
    std::fs::write(&baseline, serde_json::to_vec(&strict).unwrap()).unwrap();

    let out = dir.path().join("out");
    assert_eq!(regress(&out, &baseline, &[]), 3);
    let result: Value =
        serde_json::from_slice(&std::fs::read(out.join("regress.json")).unwrap()).unwrap();
    assert!(
        result["changes"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["regression"] == false),
        "{result}"
    );
    let misses = result["misses"].as_array().unwrap();
    assert!(!misses.is_empty());
    let md = std::fs::read_to_string(out.join("regress.md")).unwrap();
    assert!(md.starts_with("FAILED"), "{md}");
    for m in misses {
        assert_eq!(
            m["controller"], "cdt-apf-mpc",
            "only the held controller: {m}"
        );
        assert!(m["what"].as_str().unwrap().contains("min TTC"), "{m}");
        assert!(md.contains(m["replay"].as_str().unwrap()), "{md}");
        let page = m["page"].as_str().unwrap();
        assert!(
            page.starts_with("http://127.0.0.1:8080/#launch?scenario=seed:"),
            "{page}"
        );
    }
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("target missed"), "{junit}");

    // The replay is the run the gate saw: the same lane changes, the same minimum TTC.
    let miss = &misses[0];
    let seed = miss["seed"].as_u64().unwrap();
    let replay = miss["replay"].as_str().unwrap();
    let args: Vec<&str> = replay.split_whitespace().collect();
    assert_eq!(args[0], "lcsim");
    let status = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(&args[1..])
        .current_dir(dir.path())
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "{replay}");
    let out_dir = args[args.iter().position(|a| *a == "--out").unwrap() + 1];
    let replayed: Value = serde_json::from_slice(
        &std::fs::read(dir.path().join(out_dir).join("result.json")).unwrap(),
    )
    .unwrap();
    let report: Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let gated = report["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["seed"] == seed && r["controller"] == "cdt-apf-mpc")
        .unwrap();
    assert_eq!(
        replayed["summary"]["lane_changes"], gated["summary"]["lane_changes"],
        "seed {seed}: the replay differs from the gated run"
    );

    // Holding no controller, the same baseline passes.
    let free = dir.path().join("free");
    assert_eq!(regress(&free, &baseline, &["--targets", ""]), 0);
}

/// `lcsim run` of one traffic seed with `extra`: its result.json.
fn single_run(out: &Path, seed: u64, extra: &[&str]) -> Value {
    let status = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args([
            "run",
            "--world",
            "sumo",
            "--scenario",
            &format!("seed:{seed}"),
        ])
        .args(extra)
        .arg("--out")
        .arg(out)
        .status()
        .unwrap();
    assert!(status.success());
    serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap()
}

/// A summary without its compute times (the machine's, not the run's).
fn without_timing(mut summary: Value) -> Value {
    summary.as_object_mut().unwrap().remove("step_time_us");
    summary
}

#[test]
fn the_lane_rule_reaches_every_run_of_a_report_and_of_the_gate() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let common_flags = ["--seeds", "0..3", "--duration", "12", "--lane-rule", "free"];
    let status = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .arg("report")
        .args(common_flags)
        .arg("--keep-runs")
        .arg("--out")
        .arg(&report)
        .status()
        .unwrap();
    assert!(status.success());
    let json: Value =
        serde_json::from_slice(&std::fs::read(report.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["lane_rule"], "free");
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(md.contains("lane rule free"), "{md}");
    for seed in 0..3u64 {
        let kept: Value = serde_json::from_slice(
            &std::fs::read(report.join(format!("runs/cdt-apf-mpc/seed-{seed}/result.json")))
                .unwrap(),
        )
        .unwrap();
        assert_eq!(kept["lane_rule"], "free", "seed {seed}");
        // The matrix's run is the single run with the same settings.
        let single = single_run(
            &dir.path().join(format!("single-{seed}")),
            seed,
            &["--duration", "12", "--lane-rule", "free"],
        );
        assert_eq!(
            without_timing(kept["summary"].clone()),
            without_timing(single["summary"].clone()),
            "seed {seed}: the report's run differs from `lcsim run --lane-rule free`"
        );
    }

    // The gate records the rule, holds a run under another rule to its own baseline, and
    // passes the same rule unchanged.
    let baseline = dir.path().join("free.json");
    let gate = |extra: &[&str], out: &str| {
        Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args([
                "regress",
                "--seeds",
                "0..3",
                "--duration",
                "12",
                "--baseline",
            ])
            .arg(&baseline)
            .arg("--out")
            .arg(dir.path().join(out))
            .args(extra)
            .output()
            .unwrap()
    };
    let update = gate(&["--lane-rule", "free", "--update"], "update");
    assert!(update.status.success());
    let b: Value = serde_json::from_slice(&std::fs::read(&baseline).unwrap()).unwrap();
    assert_eq!(b["lane_rule"], "free");
    let other = gate(&[], "keep-right");
    assert_eq!(other.status.code(), Some(2));
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(err.contains("--lane-rule free"), "{err}");
    let same = gate(&["--lane-rule", "free"], "free");
    assert_eq!(
        same.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&same.stdout)
    );
}
