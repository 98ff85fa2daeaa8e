//! `lcsim plot` on real paper-medium results (the constant-speed world, both controllers,
//! made by the real `lcsim run`): every figure is written and holds the trace's data (the
//! trajectory's polyline has one point per step, on the trace's x and y; Fig. 10's lateral
//! repulsive force over x; the planned horizon in Fig. 8 and the replay), bad input is a
//! usage error, and the figure committed under docs/figures/ is what the command makes.
//! Fig. 9 of several aggressiveness levels side by side; PNG output decoded and checked
//! where the trajectory is drawn; and (SUMO) a run on a road that bends, whose corridor is
//! drawn where the recorded road puts its (s, d), and so is the planned horizon.

mod common;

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
    run_with(dir, controller, controller, &[])
}

fn run_with(dir: &Path, name: &str, controller: &str, extra: &[&str]) -> (PathBuf, Vec<Value>) {
    let out = dir.join(name);
    let mut args = vec![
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
    ];
    args.extend_from_slice(extra);
    let o = lcsim(&args);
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
    // Fig. 10: both trajectories, both lateral repulsive forces along x (every step of
    // the pilot has Eq. (10) at the ego) and both yaw rates.
    let fig10 = out.join("fig10.svg");
    let fig10_text = std::fs::read_to_string(&fig10).unwrap();
    assert!(
        fig10_text.contains("lateral repulsive force"),
        "{fig10_text}"
    );
    for tr in [&trace, &base] {
        let (tx, ty) = (field(tr, |s| &s["ego"]["x"]), field(tr, |s| &s["ego"]["y"]));
        assert!(drawing(&fig10, &tx, &ty) >= 1);
        let force = field(tr, |s| &s["field"]["force_y"]);
        assert!(force.iter().any(|f| f.abs() > 1e-6), "some force");
        assert!(drawing(&fig10, &tx, &force) >= 1, "force_y over x");
        let (tt, tr_) = (field(tr, |s| &s["t"]), field(tr, |s| &s["ego"]["r"]));
        assert!(drawing(&fig10, &tt, &tr_) >= 1);
    }
    // The two runs' forces differ (the corridor against the road edges), so each line is
    // its own run's, not one drawn twice.
    assert_ne!(
        field(&trace, |s| &s["field"]["force_y"]),
        field(&base, |s| &s["field"]["force_y"])
    );

    // Fig. 8's planned horizon: the plan of its instant, on the chart's own map.
    let fig8 = out.join("fig8.svg");
    let svg8 = std::fs::read_to_string(&fig8).unwrap();
    let at: f64 = svg8
        .split("corridor at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("Fig. 8's instant");
    let step = trace
        .iter()
        .find(|s| (s["t"].as_f64().unwrap() - at).abs() < 0.006)
        .unwrap();
    let plan = step["plan"].as_array().expect("a plan at Fig. 8's instant");
    assert!(plan.len() > 1);
    let ((ax, bx), (ay, by)) = chart_maps(&fig8, &x, &y);
    let expected: Vec<(f64, f64)> = plan
        .iter()
        .map(|p| {
            (
                ax * p[0].as_f64().unwrap() + bx,
                ay * p[1].as_f64().unwrap() + by,
            )
        })
        .collect();
    assert!(
        polylines(&fig8).iter().any(|p| p.len() == expected.len()
            && p.iter()
                .zip(&expected)
                .all(|(a, b)| (a.0 - b.0).abs() <= 1.5 && (a.1 - b.1).abs() <= 1.5)),
        "the planned horizon at {expected:?}"
    );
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
    // Each snapshot draws its step's planned horizon.
    for key in ["t_intention", "t_lane_departure", "t_lane_change_done"] {
        let t = s[key].as_f64().unwrap();
        // The snapshot's step: the first at or after the instant (as `lcsim plot` picks it).
        let step = trace
            .iter()
            .find(|st| st["t"].as_f64().unwrap() >= t - 1e-9)
            .unwrap();
        let plan = step["plan"].as_array().unwrap();
        let px: Vec<f64> = plan.iter().map(|p| p[0].as_f64().unwrap()).collect();
        let py: Vec<f64> = plan.iter().map(|p| p[1].as_f64().unwrap()).collect();
        assert!(
            drawing(&out.join("replay.svg"), &px, &py) >= 1,
            "the plan at {key}"
        );
    }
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

/// The linear map from data to pixels that draws `data` as `pixels` (x or y): (a, b) with
/// pixel = a data + b, from the two extreme samples.
fn linear_map(pixels: &[f64], data: &[f64]) -> (f64, f64) {
    let lo = (0..data.len())
        .min_by(|&i, &j| data[i].total_cmp(&data[j]))
        .unwrap();
    let hi = (0..data.len())
        .max_by(|&i, &j| data[i].total_cmp(&data[j]))
        .unwrap();
    let a = (pixels[hi] - pixels[lo]) / (data[hi] - data[lo]);
    (a, pixels[lo] - a * data[lo])
}

/// The trajectory's polyline in `svg` (one point per step on the trace's x, y) and the
/// chart's maps (x, y) it gives.
fn chart_maps(svg: &Path, xs: &[f64], ys: &[f64]) -> ((f64, f64), (f64, f64)) {
    let traj = polylines(svg)
        .into_iter()
        .find(|p| {
            p.len() == xs.len() && {
                let px: Vec<f64> = p.iter().map(|q| q.0).collect();
                let py: Vec<f64> = p.iter().map(|q| q.1).collect();
                maps_linearly(&px, xs) && maps_linearly(&py, ys)
            }
        })
        .expect("the trajectory");
    let px: Vec<f64> = traj.iter().map(|q| q.0).collect();
    let py: Vec<f64> = traj.iter().map(|q| q.1).collect();
    (linear_map(&px, xs), linear_map(&py, ys))
}

#[test]
fn fig9_draws_several_aggressiveness_levels_side_by_side_and_png_is_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let levels: Vec<(PathBuf, Vec<Value>)> = ["0.9", "0.1", "0.5"]
        .iter()
        .map(|rho| {
            run_with(
                dir.path(),
                &format!("rho-{rho}"),
                "cdt-apf-mpc",
                &["--aggressiveness", rho],
            )
        })
        .collect();
    let out = dir.path().join("figures");
    let o = lcsim(&[
        "plot",
        "--run",
        levels[0].0.to_str().unwrap(),
        "--compare",
        levels[1].0.to_str().unwrap(),
        levels[2].0.to_str().unwrap(),
        "--format",
        "both",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Fig. 9 side by side: every run's flags over t and x and its speed, once each.
    let fig = out.join("fig9-levels.svg");
    let text = std::fs::read_to_string(&fig).unwrap();
    let columns: Vec<usize> = [
        "rho_e 0.10 (fixed)",
        "rho_e 0.50 (fixed)",
        "rho_e 0.90 (fixed)",
    ]
    .iter()
    .map(|c| text.find(c).unwrap_or_else(|| panic!("{c}")))
    .collect();
    assert!(columns.windows(2).all(|w| w[0] < w[1]), "ordered by rho_e");
    for (_, trace) in &levels {
        let t = field(trace, |s| &s["t"]);
        let x = field(trace, |s| &s["ego"]["x"]);
        for (row, name) in ["lk_safety", "lc_safety", "lc_intention"]
            .iter()
            .enumerate()
        {
            let f: Vec<f64> = trace
                .iter()
                .map(|s| {
                    row as f64
                        + if s["decision"][name] == true {
                            0.8
                        } else {
                            0.0
                        }
                })
                .collect();
            assert!(drawing(&fig, &t, &f) >= 1, "{name} over t");
            assert!(drawing(&fig, &x, &f) >= 1, "{name} over x");
        }
        assert!(drawing(&fig, &t, &field(trace, |s| &s["ego"]["vx"])) >= 1);
    }
    // The figure under docs/ is this one (LCSIM_BLESS=1 rewrites it).
    let committed =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/figures/fig9-levels-paper-medium.svg");
    if std::env::var_os("LCSIM_BLESS").is_some() {
        std::fs::write(&committed, &text).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&committed).unwrap_or_default(),
        text,
        "{} is not what `lcsim plot` makes of paper-medium at rho_e 0.1, 0.5, 0.9 (kinematic); rerun with LCSIM_BLESS=1",
        committed.display()
    );

    // PNG: each figure's SVG rendered at twice its size, with its text and its data.
    for name in ["replay", "fig8", "fig9", "decision", "fig10", "fig9-levels"] {
        assert!(out.join(format!("{name}.svg")).exists(), "{name}.svg");
        assert!(out.join(format!("{name}.png")).exists(), "{name}.png");
    }
    let png = std::fs::read(out.join("fig8.png")).unwrap();
    let image = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
    assert_eq!((image.width(), image.height()), (2000, 640));
    let trace = &levels[0].1;
    let (x, y) = (
        field(trace, |s| &s["ego"]["x"]),
        field(trace, |s| &s["ego"]["y"]),
    );
    let ((ax, bx), (ay, by)) = chart_maps(&out.join("fig8.svg"), &x, &y);
    let pixel = |px: f64, py: f64| {
        let p = image
            .pixel((2.0 * px).round() as u32, (2.0 * py).round() as u32)
            .unwrap()
            .demultiply();
        (p.red(), p.green(), p.blue())
    };
    // The trajectory's blue (31, 95, 191) under (nearly) every step's point.
    let blue = |(r, g, b): (u8, u8, u8)| b > 150 && r < 110 && g < 150;
    let on_line = x
        .iter()
        .zip(&y)
        .filter(|(x, y)| {
            let (px, py) = (ax * **x + bx, ay * **y + by);
            (-2..=2).any(|dx| {
                (-2..=2).any(|dy| blue(pixel(px + 0.5 * dx as f64, py + 0.5 * dy as f64)))
            })
        })
        .count();
    assert!(
        on_line * 10 >= x.len() * 9,
        "{on_line} of {} steps",
        x.len()
    );
    // The background is white, and the title's text is drawn (dark pixels in its band).
    assert_eq!(pixel(2.0, 2.0), (255, 255, 255));
    let dark = (0..2000)
        .flat_map(|px| (0..40).map(move |py| (px, py)))
        .filter(|&(px, py)| {
            let p = image.pixel(px, py).unwrap().demultiply();
            p.red() < 100 && p.green() < 100 && p.blue() < 100
        })
        .count();
    assert!(dark > 500, "the title's text: {dark} dark pixels");

    // `--format png` writes no SVG.
    let only = dir.path().join("png-only");
    let o = lcsim(&[
        "plot",
        "--run",
        levels[0].0.to_str().unwrap(),
        "--format",
        "png",
        "--out",
        only.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(only.join("fig8.png").exists() && !only.join("fig8.svg").exists());
}

/// A SUMO run on a road that bends: Fig. 8 draws the corridor (recorded in the road frame)
/// where the recorded road puts each (s, d), on the chart's own map (the trajectory's).
#[cfg(feature = "sumo")]
#[test]
fn the_corridor_is_drawn_on_the_bend() {
    let dir = tempfile::tempdir().unwrap();
    let (net, routes) = common::bend_road(dir.path());
    let (net_file, rou_file) = (dir.path().join("b.net.xml"), dir.path().join("b.rou.xml"));
    std::fs::write(&net_file, net).unwrap();
    std::fs::write(&rou_file, routes).unwrap();
    let run_dir = dir.path().join("bend");
    let o = lcsim(&[
        "run",
        "--net",
        net_file.to_str().unwrap(),
        "--routes",
        rou_file.to_str().unwrap(),
        "--ego",
        "ego",
        "--duration",
        "16",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let result_path = run_dir.join("result.json");
    let text = std::fs::read_to_string(&result_path).unwrap();
    let result: lcsim::record::RunResult = serde_json::from_str(&text).unwrap();
    let road = result.road.as_ref().expect("the recorded road");
    let out = dir.path().join("figures");
    let o = lcsim(&[
        "plot",
        "--run",
        result_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fig8 = out.join("fig8.svg");
    let svg = std::fs::read_to_string(&fig8).unwrap();
    // The step Fig. 8 shows, from its caption.
    let t: f64 = svg
        .split("corridor at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("Fig. 8's instant");
    let step = result
        .trace
        .iter()
        .find(|s| (s.t - t).abs() < 0.006)
        .unwrap();
    let c = step
        .corridor
        .as_ref()
        .expect("a corridor at Fig. 8's instant");
    let x: Vec<f64> = result.trace.iter().map(|s| s.ego.state.x).collect();
    let y: Vec<f64> = result.trace.iter().map(|s| s.ego.state.y).collect();
    let ((ax, bx), (ay, by)) = chart_maps(&fig8, &x, &y);
    let lines = polylines(&fig8);
    for bound in [&c.upper, &c.lower] {
        let expected: Vec<(f64, f64)> =
            c.x.iter()
                .zip(bound)
                .map(|(&s, &d)| {
                    let (q, _) = road.reference.to_network(s, d);
                    (ax * q[0] + bx, ay * q[1] + by)
                })
                .collect();
        let drawn = lines.iter().find(|p| {
            p.len() == expected.len()
                && p.iter()
                    .zip(&expected)
                    .all(|(a, b)| (a.0 - b.0).abs() <= 1.5 && (a.1 - b.1).abs() <= 1.5)
        });
        assert!(drawn.is_some(), "a corridor boundary at {expected:?}");
        // Not where (s, d) taken as (x, y) would be.
        let straight =
            c.x.iter()
                .zip(bound)
                .map(|(&s, &d)| (ax * s + bx, ay * d + by));
        assert!(straight
            .zip(&expected)
            .any(|(a, b)| (a.0 - b.0).abs() > 5.0 || (a.1 - b.1).abs() > 5.0));
    }
    // The planned horizon (road frame too) where the recorded road puts it.
    assert!(step.plan.len() > 1, "a plan at Fig. 8's instant");
    let expected: Vec<(f64, f64)> = step
        .plan
        .iter()
        .map(|&[s, d]| {
            let (q, _) = road.reference.to_network(s, d);
            (ax * q[0] + bx, ay * q[1] + by)
        })
        .collect();
    assert!(
        lines.iter().any(|p| p.len() == expected.len()
            && p.iter()
                .zip(&expected)
                .all(|(a, b)| (a.0 - b.0).abs() <= 1.5 && (a.1 - b.1).abs() <= 1.5)),
        "the planned horizon at {expected:?}"
    );
}
