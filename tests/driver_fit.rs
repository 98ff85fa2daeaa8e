//! `lcsim calibrate --tracks`: the decision's parameters recovered from recordings of
//! drivers whose parameters are known. Fifty-odd egos of lcsim drive 120 s of the dense
//! three-lane scenario among SUMO's traffic with non-default `thresholds.beta_i` and
//! `gap_acceptance.eta_l`; `lcsim export` writes the run as a highD recording; the fit,
//! started from the defaults and told only the egos' role, finds both again and its
//! decision maker decides as the egos did.

#![cfg(feature = "sumo")]

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

/// The egos' parameters: both away from their defaults (1.25 and 1.127).
const BETA_I: f64 = 1.8;
const ETA_L: f64 = 2.8;

/// Tolerances of the recovery: a twentieth of beta_i's effect on where the intention
/// starts, and a tenth of ln(m) for eta_l (the median lead critical gap within 10 %).
const BETA_I_TOLERANCE: f64 = 0.05;
const ETA_L_TOLERANCE: f64 = 0.1;

fn lcsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .output()
        .expect("run lcsim")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_fit_to_recorded_egos_recovers_their_decision_parameters_and_decides_as_they_did() {
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.toml");
    std::fs::write(
        &truth,
        format!("[thresholds]\nbeta_i = {BETA_I}\n[gap_acceptance]\neta_l = {ETA_L}\n"),
    )
    .unwrap();
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let run = dir.path().join("run");
    ok(&lcsim(&[
        "run",
        "--sumocfg",
        path(&manifest.join("sumo_networks/dense_three_lane.sumocfg")),
        "--ego",
        "ego",
        "--random-departures",
        "cars,trucks",
        "--penetration",
        "0.18",
        "--seed",
        "5",
        "--duration",
        "120",
        // The export reads every vehicle from the main ego's trace: the fleet's own
        // traces (2.8 GB of result.json) are not needed.
        "--fleet-summaries-only",
        "--params",
        path(&truth),
        "--out",
        path(&run),
    ]));
    let highd = dir.path().join("highd");
    ok(&lcsim(&[
        "export",
        path(&run.join("result.json")),
        "--format",
        "highd",
        "--recording",
        "5",
        "--out",
        path(&highd),
    ]));
    // The run's own files are not needed any more (the FCD is ~100 MB).
    std::fs::remove_dir_all(&run).unwrap();

    let fitted = dir.path().join("fitted.toml");
    let report_path = dir.path().join("fit.json");
    let printed = ok(&lcsim(&[
        "calibrate",
        "--tracks",
        path(&highd),
        "--role",
        "ego",
        "--role",
        "fleet",
        "--fit",
        "thresholds.beta_i",
        "--fit",
        "gap_acceptance.eta_l",
        "--out",
        path(&fitted),
        "--report",
        path(&report_path),
    ]));
    let report: Value = serde_json::from_slice(&std::fs::read(&report_path).unwrap()).unwrap();
    let value = |key: &str| {
        report["fitted"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["key"] == key)
            .unwrap_or_else(|| panic!("{key} in {report}"))
    };
    // Started from the defaults, not from the truth.
    assert_eq!(value("thresholds.beta_i")["start"], 1.25);
    let beta_i = value("thresholds.beta_i")["value"].as_f64().unwrap();
    let eta_l = value("gap_acceptance.eta_l")["value"].as_f64().unwrap();
    assert!(
        (beta_i - BETA_I).abs() <= BETA_I_TOLERANCE,
        "beta_i {beta_i} against {BETA_I}\n{printed}"
    );
    assert!(
        (eta_l - ETA_L).abs() <= ETA_L_TOLERANCE,
        "eta_l {eta_l} against {ETA_L}\n{printed}"
    );

    // The refitted decision maker decides as the egos did: at >= 95 % of the events, and
    // at most of the events where an ego began a lane change.
    let events = report["events"].as_u64().unwrap();
    let changes = report["changes"].as_u64().unwrap();
    assert!(
        events > 1000 && changes >= 5,
        "{events} events, {changes} changes"
    );
    let fit = &report["at_fit"];
    assert!(fit["agreement"].as_f64().unwrap() >= 0.95, "{printed}");
    let reproduced = fit["changes_reproduced"].as_u64().unwrap();
    assert!(4 * reproduced >= 3 * changes, "{printed}");
    // And explains them better than the defaults and than a constant rate.
    let ll = fit["log_likelihood"].as_f64().unwrap();
    assert!(ll > report["at_start"]["log_likelihood"].as_f64().unwrap());
    assert!(ll > report["null_log_likelihood"].as_f64().unwrap());
    let auc = fit["auc"].as_f64().unwrap();
    assert!(auc > 0.9, "{printed}");
    // One aggressiveness per ego, estimated as the decision does.
    assert_eq!(
        report["per_driver"].as_array().unwrap().len() as u64,
        report["drivers"].as_u64().unwrap()
    );

    // The written set is one `lcsim run --params` takes, with the fitted values in it.
    let effective: Value = serde_json::from_str(&ok(&lcsim(&[
        "params",
        "--params",
        path(&fitted),
        "--format",
        "json",
    ])))
    .unwrap();
    assert_eq!(effective["thresholds"]["beta_i"].as_f64().unwrap(), beta_i);
    assert_eq!(
        effective["gap_acceptance"]["eta_l"].as_f64().unwrap(),
        eta_l
    );
    // The printed report names what it fitted, and is the README's.
    assert!(printed.contains("thresholds.beta_i") && printed.contains("ROC AUC"));
    readme_shows(&printed);
}

/// The README's fit report is this one (LCSIM_BLESS=1 writes it there).
fn readme_shows(report: &str) {
    let readme_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let start = "<!-- lcsim calibrate --tracks (tests/driver_fit.rs) -->";
    let end = "<!-- end of the identifiability fit -->";
    let section = readme
        .split(start)
        .nth(1)
        .and_then(|s| s.split(end).next())
        .expect("README has the identifiability fit");
    if std::env::var_os("LCSIM_BLESS").is_some() {
        let blessed = readme.replacen(
            &format!("{start}{section}{end}"),
            &format!("{start}\n{}\n{end}", report.trim()),
            1,
        );
        std::fs::write(&readme_path, blessed).unwrap();
    } else {
        assert_eq!(
            section.trim(),
            report.trim(),
            "README's identifiability fit is stale: rerun with LCSIM_BLESS=1"
        );
    }
}

#[test]
fn calibrate_refuses_what_it_cannot_fit_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = path(dir.path());
    // No recording in the directory.
    let out = lcsim(&["calibrate", "--tracks", tracks]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no recording"));
    // An unknown parameter, an array without its element, a role that is none.
    for (args, says) in [
        (vec!["--fit", "thresholds.nope"], "thresholds.nope"),
        (
            vec!["--fit", "aggressiveness.field_centres"],
            "fit an element",
        ),
        (vec!["--role", "pilot"], "--role pilot"),
    ] {
        let mut all = vec!["calibrate", "--tracks", tracks];
        all.extend(args);
        let out = lcsim(&all);
        assert_eq!(out.status.code(), Some(2), "{all:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{all:?}: {err}");
    }
    // --fit without --tracks is a usage error of its own.
    let out = lcsim(&["calibrate", "--fit", "thresholds.beta_i"]);
    assert_eq!(out.status.code(), Some(2));
}
