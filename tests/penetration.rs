#![cfg(feature = "sumo")]
//! Penetration studies through the real binary on real SUMO: `lcsim report --penetration`
//! on the shipped dense three-lane motorway gives one row per share and per SUMO model,
//! its 0 % rows are SUMO's own models run by `lcsim run` on the same seeds, and its
//! figures draw every row; the README's study is the stored one, re-rendered, and a cell
//! of it re-run gives the same measures.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn lcsim(args: &[&str], out: &Path) {
    let output = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .arg("--out")
        .arg(out)
        .env("LCSIM_PYTHON", common::venv_python())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "lcsim {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// `lcsim run` of the dense scenario as the study runs each cell: SUMO's vehicles
/// changing lanes, the flows' departures random, summaries only.
fn run_cell(out: &Path, seed: u64, controller: &str, share: f64, duration: &str) -> Value {
    let cfg = common::manifest_dir().join("sumo_networks/dense_three_lane.sumocfg");
    let params = out.with_extension("toml");
    std::fs::write(&params, "[cosim]\ntraffic_lane_changes = true\n").unwrap();
    lcsim(
        &[
            "run",
            "--sumocfg",
            cfg.to_str().unwrap(),
            "--ego",
            "ego",
            "--random-departures",
            "cars,trucks",
            "--controller",
            controller,
            "--penetration",
            &share.to_string(),
            "--seed",
            &seed.to_string(),
            "--duration",
            duration,
            "--params",
            params.to_str().unwrap(),
            "--fleet-summaries-only",
        ],
        out,
    );
    json(&out.join("result.json"))
}

/// The study's run of (seed, controller, share).
fn study_run<'a>(report: &'a Value, seed: u64, controller: &str, share: f64) -> &'a Value {
    report["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["seed"] == seed && r["controller"] == controller && r["share"].as_f64() == Some(share)
        })
        .unwrap_or_else(|| panic!("no run of seed {seed} under {controller} at {share}"))
}

#[test]
fn a_penetration_study_has_a_row_per_share_and_its_zero_rows_are_sumos_own_models() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    lcsim(
        &[
            "report",
            "--penetration",
            "0,0.2",
            "--seeds",
            "3..5",
            "--duration",
            "5",
        ],
        &out,
    );
    let report = json(&out.join("penetration.json"));
    let rows: Vec<(String, f64, u64, u64)> = report["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["controller"].as_str().unwrap().to_string(),
                r["share"].as_f64().unwrap(),
                r["runs"].as_u64().unwrap(),
                r["failed"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        rows,
        vec![
            ("sumo".into(), 0.0, 2, 0),
            ("sumo-sl2015".into(), 0.0, 2, 0),
            ("cdt-apf-mpc".into(), 0.0, 2, 0),
            ("cdt-apf-mpc".into(), 0.2, 2, 0),
        ]
    );
    let egos = |k: usize| report["rows"][k]["egos"].as_f64().unwrap();
    assert_eq!(egos(0), 0.0, "LC2013 drives everyone");
    assert_eq!(egos(2), 1.0, "at 0 % lcsim drives the ego alone");
    assert!(egos(3) >= 20.0, "a fifth of the dense flow: {}", egos(3));

    // The 0 % rows are SUMO's own models on the same seeds, measure for measure.
    for seed in [3, 4] {
        for controller in ["sumo", "sumo-sl2015"] {
            let alone = run_cell(
                &dir.path().join(format!("{controller}-{seed}")),
                seed,
                controller,
                0.0,
                "5",
            );
            assert_eq!(
                study_run(&report, seed, controller, 0.0)["traffic"],
                alone["traffic"],
                "seed {seed} under {controller}"
            );
        }
    }
    // And the mean of a row is the mean of its seeds.
    let flows: Vec<f64> = [3, 4]
        .iter()
        .map(|&s| {
            study_run(&report, s, "cdt-apf-mpc", 0.2)["traffic"]["all"]["flow_veh_h"]
                .as_f64()
                .unwrap()
        })
        .collect();
    let mean = report["rows"][3]["all"][0]["mean"].as_f64().unwrap();
    assert!((mean - (flows[0] + flows[1]) / 2.0).abs() < 1e-9);

    // A figure per measure, drawing a point per lcsim row and a level line per SUMO model.
    let md = std::fs::read_to_string(out.join("penetration.md")).unwrap();
    for stem in [
        "flow",
        "density",
        "mean-speed",
        "lane-changes",
        "harsh-braking",
        "conflicts",
        "min-ttc",
    ] {
        let name = format!("penetration-{stem}.svg");
        assert!(md.contains(&format!("(plots/{name})")), "{name} linked");
        let svg = std::fs::read_to_string(out.join("plots").join(&name)).unwrap();
        assert!(
            svg.contains("SUMO LC2013") && svg.contains("SUMO SL2015"),
            "{name}"
        );
        assert!(
            svg.matches("<circle").count() >= 2,
            "{name}: a point per share"
        );
    }
    assert!(out.join("penetration.html").exists());
}

#[test]
fn a_penetration_study_refuses_bad_shares_and_sumo_as_lcsims_controller() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (vec!["--penetration", "0,1.5"], "in [0, 1]"),
        (
            vec!["--penetration", "0.5", "--controllers", "sumo"],
            "own 0 % rows",
        ),
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args(["report", "--seeds", "0..1"])
            .args(&args)
            .arg("--out")
            .arg(dir.path())
            .env("LCSIM_PYTHON", common::venv_python())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
}

/// The README's study, stored as `lcsim report --penetration` wrote it.
const STUDY: &str = "tests/data/penetration-dense-0-50.json";
const STUDY_COMMAND: &str =
    "lcsim report --penetration 0,0.1,0.3,0.5,1 --seeds 0..50 --duration 20";

#[test]
fn the_readmes_penetration_table_is_the_stored_study_and_a_cell_of_it_reruns_the_same() {
    let stored = json(&common::manifest_dir().join(STUDY));
    let report: lcsim::record::penetration::PenetrationReport =
        serde_json::from_value(stored.clone()).unwrap();
    let tables = report.tables();
    let readme_path = common::manifest_dir().join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let start = format!("<!-- {STUDY_COMMAND} -->");
    let end = "<!-- end of penetration study -->";
    let section = readme
        .split(start.as_str())
        .nth(1)
        .and_then(|s| s.split(end).next())
        .expect("README has the penetration study's table");
    if std::env::var_os("LCSIM_BLESS").is_some() {
        let blessed = readme.replacen(
            &format!("{start}{section}{end}"),
            &format!("{start}\n{tables}{end}"),
            1,
        );
        std::fs::write(&readme_path, blessed).unwrap();
    } else {
        assert_eq!(
            section.trim(),
            tables.trim(),
            "README's penetration table is not {STUDY}'s: rerun with LCSIM_BLESS=1"
        );
    }

    // The README's figures are the stored study's.
    for (name, svg) in lcsim::plot::penetration_svgs(&report).unwrap() {
        if !["penetration-flow.svg", "penetration-harsh-braking.svg"].contains(&name.as_str()) {
            continue;
        }
        let path = common::manifest_dir().join("docs/figures").join(&name);
        if std::env::var_os("LCSIM_BLESS").is_some() {
            std::fs::write(&path, &svg).unwrap();
        } else {
            assert_eq!(
                std::fs::read_to_string(&path).unwrap_or_default(),
                svg,
                "{} is not {STUDY}'s figure: rerun with LCSIM_BLESS=1",
                path.display()
            );
        }
    }

    // The stored study is what this code makes: a cell of it run again measures the same.
    let dir = tempfile::tempdir().unwrap();
    let again = run_cell(&dir.path().join("cell"), 0, "cdt-apf-mpc", 0.1, "20");
    assert_eq!(
        study_run(&stored, 0, "cdt-apf-mpc", 0.1)["traffic"],
        again["traffic"],
        "{STUDY} is stale: rerun `{STUDY_COMMAND} --out DIR` and copy DIR/penetration.json there"
    );
}
