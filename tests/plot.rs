//! `lcsim plot` on real paper-medium results (the constant-speed world, both controllers,
//! made by the real `lcsim run`): every figure is written and holds the trace's data (the
//! trajectory's polyline has one point per step, on the trace's x and y), bad input is a
//! usage error, and the figure committed under docs/figures/ is what the command makes.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn lcsim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .output()
        .expect("run lcsim")
}

fn run(dir: &Path, controller: &str) -> (PathBuf, Vec<Value>) {
    let out = dir.join(controller);
    let o = lcsim(&[
        "run",
        "--scenario",
        "paper-medium",
        "--world",
        "kinematic",
        "--controller",
        controller,
        // The paper's manoeuvre only (no keep-right return), so the car ahead and the
        // decision quantities exist at every step and each draws as one polyline.
        "--lane-rule",
        "free",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let path = out.join("result.json");
    let result: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    (path, result["trace"].as_array().unwrap().clone())
}

/// Every polyline of an SVG file, as its points.
fn polylines(path: &Path) -> Vec<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .map(|n| {
            n.attribute("points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// Whether `pixels` are `data` under one linear map (plotters rounds to whole pixels).
fn maps_linearly(pixels: &[f64], data: &[f64]) -> bool {
    let (lo, hi) = (0..data.len()).fold((0, 0), |(lo, hi), i| {
        (
            if data[i] < data[lo] { i } else { lo },
            if data[i] > data[hi] { i } else { hi },
        )
    });
    if data[hi] - data[lo] < 1e-9 {
        return pixels.iter().all(|p| (p - pixels[0]).abs() <= 1.0);
    }
    let a = (pixels[hi] - pixels[lo]) / (data[hi] - data[lo]);
    pixels
        .iter()
        .zip(data)
        .all(|(p, d)| (pixels[lo] + a * (d - data[lo]) - p).abs() <= 1.5)
}

fn field(trace: &[Value], f: impl Fn(&Value) -> &Value) -> Vec<f64> {
    trace.iter().map(|s| f(s).as_f64().unwrap()).collect()
}

/// The polylines of `path` with one point per step that draw `(xs, ys)`.
fn drawing(path: &Path, xs: &[f64], ys: &[f64]) -> usize {
    polylines(path)
        .iter()
        .filter(|p| p.len() == xs.len())
        .filter(|p| {
            let px: Vec<f64> = p.iter().map(|q| q.0).collect();
            let py: Vec<f64> = p.iter().map(|q| q.1).collect();
            maps_linearly(&px, xs) && maps_linearly(&py, ys)
        })
        .count()
}

#[test]
fn plot_writes_the_figures_with_the_traces_data() {
    let dir = tempfile::tempdir().unwrap();
    let (a, trace) = run(dir.path(), "cdt-apf-mpc");
    let (b, base) = run(dir.path(), "apf-mpc");
    let out = dir.path().join("figures");
    let o = lcsim(&[
        "plot",
        "--run",
        a.to_str().unwrap(),
        "--compare",
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let listed = String::from_utf8_lossy(&o.stdout);
    for name in ["replay", "fig8", "fig9", "decision", "fig10"] {
        let f = out.join(format!("{name}.svg"));
        assert!(listed.contains(f.to_str().unwrap()), "{listed}");
        assert!(std::fs::metadata(&f).unwrap().len() > 2000, "{name}");
    }
    let n = trace.len();
    assert_eq!(n, 400);
    let t = field(&trace, |s| &s["t"]);
    let x = field(&trace, |s| &s["ego"]["x"]);
    let y = field(&trace, |s| &s["ego"]["y"]);

    // Fig. 8: one trajectory through every step's (x, y).
    assert_eq!(drawing(&out.join("fig8.svg"), &x, &y), 1);
    // Fig. 9: the three flags over t and over x, and the speed over t.
    let flag = |name: &str, row: f64| -> Vec<f64> {
        trace
            .iter()
            .map(|s| {
                row + if s["decision"][name].as_bool().unwrap() {
                    0.8
                } else {
                    0.0
                }
            })
            .collect()
    };
    let fig9 = out.join("fig9.svg");
    for (row, name) in ["lk_safety", "lc_safety", "lc_intention"]
        .iter()
        .enumerate()
    {
        let f = flag(name, row as f64);
        assert!(drawing(&fig9, &t, &f) >= 1, "{name} over t");
        assert!(drawing(&fig9, &x, &f) >= 1, "{name} over x");
    }
    assert!(drawing(&fig9, &t, &field(&trace, |s| &s["ego"]["vx"])) >= 1);
    assert!(drawing(&fig9, &t, &field(&trace, |s| &s["preceding"]["speed"])) >= 1);
    // The decision quantities.
    let decision = out.join("decision.svg");
    assert!(drawing(&decision, &t, &field(&trace, |s| &s["decision"]["u"])) >= 1);
    assert!(
        drawing(
            &decision,
            &t,
            &field(&trace, |s| &s["decision"]["gap_acceptance"]["p_lc"])
        ) >= 1
    );
    // Fig. 10: both trajectories and both yaw rates.
    let fig10 = out.join("fig10.svg");
    for tr in [&trace, &base] {
        let (tx, ty) = (field(tr, |s| &s["ego"]["x"]), field(tr, |s| &s["ego"]["y"]));
        assert!(drawing(&fig10, &tx, &ty) >= 1);
        let (tt, tr_) = (field(tr, |s| &s["t"]), field(tr, |s| &s["ego"]["r"]));
        assert!(drawing(&fig10, &tt, &tr_) >= 1);
    }
    // The replay: one snapshot per instant (start, intention, departure, done).
    let replay = std::fs::read_to_string(out.join("replay.svg")).unwrap();
    assert_eq!(replay.matches("Replay at t = ").count(), 4, "{replay}");
    let result: Value = serde_json::from_str(&std::fs::read_to_string(&a).unwrap()).unwrap();
    let s = &result["summary"];
    for key in ["t_intention", "t_lane_departure", "t_lane_change_done"] {
        let instant = format!("{:.2} s", s[key].as_f64().unwrap());
        assert!(
            replay.contains(&format!("Replay at t = {instant}")),
            "{key} {instant}"
        );
    }
    assert!(replay.contains("Replay at t = 0.00 s"));
    // Without --compare there is no Fig. 10.
    let solo = dir.path().join("solo");
    let o = lcsim(&[
        "plot",
        "--run",
        a.to_str().unwrap(),
        "--out",
        solo.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert!(solo.join("fig8.svg").exists() && !solo.join("fig10.svg").exists());

    // The figure under docs/ is what `lcsim plot` makes of this run (LCSIM_BLESS=1 rewrites it).
    let committed =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/figures/fig8-paper-medium.svg");
    let made = std::fs::read_to_string(out.join("fig8.svg")).unwrap();
    if std::env::var_os("LCSIM_BLESS").is_some() {
        std::fs::write(&committed, &made).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&committed).unwrap_or_default(),
        made,
        "{} is not what `lcsim plot` makes of paper-medium (kinematic); rerun with LCSIM_BLESS=1",
        committed.display()
    );
}

#[test]
fn plot_refuses_a_missing_or_malformed_result() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let missing = dir.path().join("missing.json");
    let o = lcsim(&[
        "plot",
        "--run",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.json"));
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"trace": 3}"#).unwrap();
    let o = lcsim(&[
        "plot",
        "--run",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.json"));
    assert!(!out.join("fig8.svg").exists());
}
