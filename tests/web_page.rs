#![cfg(feature = "sumo")]
//! The web page end to end: the real `lcsim serve` binary on a loopback port, headless
//! Chromium (Debian's, installed by `make setup`) driven by pinned Playwright for Python
//! (tests/web_page.py). The page launches two paper-medium SUMO runs from its form,
//! follows them through the live view until they finish, and draws their figures; this
//! test then checks each figure against the run's trace from the API (the trajectory's
//! drawn points map back onto the trace's x and y, each series has one point per step),
//! that an API error is shown to the user, that the form fits a 400 px window, and saves
//! screenshots under the target directory. A sweep over aggressiveness is drawn as Fig. 9
//! side by side (each column on its run's trace), and a SUMO run on a road that bends
//! (netconvert) is drawn with its lanes and its corridor on the bend, where the recorded
//! road puts the corridor's (s, d). The replay and Fig. 8 draw the step's planned
//! horizon (checked point by point at the slider's step, at the step playback stopped on,
//! and on the bend), and Fig. 10 the lateral repulsive force along x of both runs. A
//! penetration sweep's figure is drawn from the sweep view's rows, which are checked
//! against the runs' own traffic measures.

mod common;
mod server_support;

use serde_json::{json, Value};
use server_support::{client, http_wait_final, ServerProcess};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// tests/web_page.py with the venv's Python (checked before a test does any work), and
/// the directory its screenshots go to.
struct BrowserScript {
    python: PathBuf,
    script: PathBuf,
    shots: PathBuf,
}

impl BrowserScript {
    fn ready() -> BrowserScript {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let python = common::venv_tool("python");
        let shots = Path::new(env!("CARGO_TARGET_TMPDIR")).join("web-page");
        std::fs::create_dir_all(&shots).unwrap();
        BrowserScript {
            python,
            script: root.join("tests/web_page.py"),
            shots,
        }
    }

    /// Run the script with `args`; what the page drew, its last line of output. Each
    /// screenshot it took holds more than `min_shot_bytes` (a blank one is smaller).
    fn run(&self, args: &[&str], min_shot_bytes: u64) -> Value {
        let output = Command::new(&self.python)
            .arg(&self.script)
            .args(args)
            .env("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
            .env("NO_PROXY", "127.0.0.1")
            .output()
            .expect("run tests/web_page.py");
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "the browser script failed:\n{stdout}\n{stderr}"
        );
        let page: Value = serde_json::from_str(stdout.lines().last().unwrap_or_default())
            .unwrap_or_else(|e| panic!("{e}: {stdout}\n{stderr}"));
        for shot in page["screenshots"].as_array().unwrap() {
            let shot = shot.as_str().unwrap();
            assert!(
                std::fs::metadata(shot).unwrap().len() > min_shot_bytes,
                "{shot}"
            );
            eprintln!("screenshot: {shot}");
        }
        page
    }
}

/// One drawn series' points mapped back to data coordinates through the plot's box.
fn data_points(fig: &Value, series: &str) -> Vec<(f64, f64)> {
    let b = &fig["box"];
    let f = |k: &str| b[k].as_f64().unwrap();
    let (x0, x1, y0, y1) = (f("x0"), f("x1"), f("y0"), f("y1"));
    let (left, top, w, h) = (f("left"), f("top"), f("width"), f("height"));
    fig["series"][series]["points"]
        .as_array()
        .unwrap_or_else(|| panic!("no series {series} in {fig}"))
        .iter()
        .map(|p| {
            let (px, py) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            (
                x0 + (px - left) / w * (x1 - x0),
                y0 + (top + h - py) / h * (y1 - y0),
            )
        })
        .collect()
}

/// Half a drawn pixel (points are written with 2 decimals) in data units, with margin.
fn tolerance(fig: &Value, axis: &str) -> f64 {
    let b = &fig["box"];
    let span = b[format!("{axis}1")].as_f64().unwrap() - b[format!("{axis}0")].as_f64().unwrap();
    let px = if axis == "x" {
        b["width"].as_f64().unwrap()
    } else {
        b["height"].as_f64().unwrap()
    };
    0.01 * span / px
}

fn n_of(fig: &Value, series: &str) -> usize {
    fig["series"][series]["n"]
        .as_u64()
        .unwrap_or_else(|| panic!("no series {series} in {fig}")) as usize
}

/// The step of `trace` a figure shows, from its title's "t = ... s".
fn step_of_title<'a>(fig: &Value, trace: &'a [Value]) -> &'a Value {
    let title = fig["title"]
        .as_str()
        .unwrap_or_else(|| panic!("no title: {fig}"));
    let t: f64 = title
        .split("t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no instant in {title:?}"));
    trace
        .iter()
        .find(|s| (s["t"].as_f64().unwrap() - t).abs() < 0.006)
        .unwrap_or_else(|| panic!("no step at {t} s"))
}

/// The planned horizon drawn in `fig` is the step's `plan` (road frame) where `road` puts
/// each (s, d), one drawn point per planned point.
fn assert_plan_drawn(fig: &Value, step: &Value, road: &lcsim::road::RoadLayout, name: &str) {
    let plan = step["plan"]
        .as_array()
        .unwrap_or_else(|| panic!("{name}: no plan at t = {}", step["t"]));
    assert!(plan.len() > 1, "{name}: {plan:?}");
    assert_eq!(n_of(fig, "plan"), plan.len(), "{name}");
    let (tx, ty) = (tolerance(fig, "x"), tolerance(fig, "y"));
    for (k, (p, q)) in data_points(fig, "plan").iter().zip(plan).enumerate() {
        let (s, d) = (q[0].as_f64().unwrap(), q[1].as_f64().unwrap());
        let (q, _) = road.reference.to_network(s, d);
        assert!(
            (p.0 - q[0]).abs() <= tx && (p.1 - q[1]).abs() <= ty,
            "{name} plan {k}: drawn {p:?}, (s, d) = ({s}, {d}) is {q:?}"
        );
    }
}

#[test]
fn the_page_launches_runs_and_draws_their_figures() {
    let script = BrowserScript::ready();
    let shots = script.shots.clone();
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("web.sqlite"), &["--workers", "1"]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let http = client();

    // A small sweep for the sweep view (constant-speed world: quick).
    let sweep: Value = rt.block_on(async {
        let accepted: Value = http
            .post(format!("{}/api/sweeps", server.base))
            .json(&json!({"scenarios": ["paper-medium"], "seeds": [2, 1], "world": "kinematic"}))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        for id in accepted["runs"].as_array().unwrap() {
            http_wait_final(&http, &server.base, id.as_str().unwrap()).await;
        }
        accepted
    });
    let sweep_id = sweep["id"].as_str().unwrap();
    // Fig. 9 side by side: a sweep over aggressiveness that keeps its traces.
    let levels: Value = rt.block_on(async {
        let accepted: Value = http
            .post(format!("{}/api/sweeps", server.base))
            .json(
                &json!({"scenarios": ["paper-medium"], "aggressiveness": [0.9, 0.1, 0.5],
                          "world": "kinematic", "keep_traces": true}),
            )
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        for id in accepted["runs"].as_array().unwrap() {
            http_wait_final(&http, &server.base, id.as_str().unwrap()).await;
        }
        accepted
    });
    let levels_id = levels["id"].as_str().unwrap();
    // A SUMO run on a road that bends (the API takes the files' contents).
    let (net, routes) = common::bend_road(dir.path());
    let (bend_id, bend_view, bend_trace) = rt.block_on(async {
        let accepted: Value = http
            .post(format!("{}/api/runs", server.base))
            .json(
                &json!({"net": net, "routes": routes, "ego": "ego", "world": "sumo",
                          "duration_s": 16}),
            )
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let id = accepted["id"]
            .as_str()
            .unwrap_or_else(|| panic!("{accepted}"))
            .to_string();
        let view = http_wait_final(&http, &server.base, &id).await;
        assert_eq!(view["status"], "succeeded", "{view}");
        let view: Value = http
            .get(format!("{}/api/runs/{id}", server.base))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let trace: Vec<Value> = http
            .get(format!("{}/api/runs/{id}/trace", server.base))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        (id, view, trace)
    });
    // The step the page shows: the middle one of those with a corridor (the lane change,
    // on the bend).
    let with_corridor: Vec<usize> = (0..bend_trace.len())
        .filter(|&i| bend_trace[i]["corridor"].is_object())
        .collect();
    assert!(!with_corridor.is_empty(), "a lane change on the bend");
    let bend_step = with_corridor[with_corridor.len() / 2];

    let started = Instant::now();
    let bend_t = format!("{:.2} s", bend_trace[bend_step]["t"].as_f64().unwrap());
    let page = script.run(
        &[
            &server.base,
            shots.to_str().unwrap(),
            sweep_id,
            levels_id,
            &bend_id,
            &bend_step.to_string(),
            &bend_t,
        ],
        10_000,
    );
    eprintln!(
        "the browser part took {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(page["page_errors"], json!([]), "JavaScript errors");
    // The page works under the server's Content-Security-Policy: the browser reports no
    // breach and logs no error but the one the test provokes (the refused seed's 422).
    let csp = page["csp"].as_str().expect("the page carries a CSP");
    assert!(
        csp.contains("script-src 'self'") && csp.contains("frame-ancestors 'none'"),
        "{csp}"
    );
    assert_eq!(page["csp_violations"], json!([]), "CSP violations");
    for message in page["console_errors"].as_array().unwrap() {
        let message = message.as_str().unwrap();
        assert!(
            message.contains("status of 422"),
            "console error: {message}"
        );
    }
    assert_eq!(page["inline_script_ran"], false, "the CSP is not in force");
    assert_eq!(
        page["launch_link"],
        json!({"scenario": "seed:7", "controller": "apf-mpc", "world": "sumo",
               "lane_rule": "free", "duration": "12", "seed": "0"}),
        "a launch link fills the form"
    );
    let stored: Value = rt.block_on(async {
        http.get(format!("{}/api/runs?limit=100", server.base))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap()
    });
    assert!(
        stored["runs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["request"]["scenario"] != "seed:7"),
        "a launch link launched a run"
    );
    assert!(page["csp_violations_after_inline"].as_u64().unwrap() >= 1);
    assert_eq!(page["title"], "lcsim");
    assert!(page["scenarios"]
        .as_array()
        .unwrap()
        .contains(&json!("paper-medium")));
    assert_eq!(
        page["unlabelled"],
        json!([]),
        "form controls without a label"
    );

    // Both runs were launched from the form, in SUMO, and finished in the live view.
    assert_eq!(page["status"], "finished: succeeded", "{page}");
    assert_eq!(page["base_status"], "finished: succeeded", "{page}");
    assert_eq!(page["progress"].as_f64(), Some(1.0));
    let run_id = page["run_id"].as_str().unwrap();
    let base_id = page["base_id"].as_str().unwrap();
    let (run, trace, base_trace): (Value, Vec<Value>, Vec<Value>) = rt.block_on(async {
        let get = |path: String| {
            let http = http.clone();
            async move {
                let r = http.get(path).send().await.unwrap();
                assert!(r.status().is_success());
                r.json::<Value>().await.unwrap()
            }
        };
        let base = &server.base;
        (
            get(format!("{base}/api/runs/{run_id}")).await,
            serde_json::from_value(get(format!("{base}/api/runs/{run_id}/trace")).await).unwrap(),
            serde_json::from_value(get(format!("{base}/api/runs/{base_id}/trace")).await).unwrap(),
        )
    });
    assert_eq!(run["request"]["world"], "sumo");
    assert_eq!(run["request"]["scenario"], "paper-medium");
    assert_eq!(run["request"]["controller"], "cdt-apf-mpc");
    let n = trace.len();
    assert_eq!(n, 400, "a 20 s run at 0.05 s");
    assert!(page["run_summary"].as_str().unwrap().contains("400 steps"));

    // Fig. 8: the trajectory has one drawn point per step, each on the trace's (x, y).
    let fig8 = &page["fig-8"];
    assert_eq!(n_of(fig8, "trajectory"), n);
    let (tx, ty) = (tolerance(fig8, "x"), tolerance(fig8, "y"));
    for (k, (p, step)) in data_points(fig8, "trajectory")
        .iter()
        .zip(&trace)
        .enumerate()
    {
        let (x, y) = (
            step["ego"]["x"].as_f64().unwrap(),
            step["ego"]["y"].as_f64().unwrap(),
        );
        assert!(
            (p.0 - x).abs() <= tx && (p.1 - y).abs() <= ty,
            "step {k}: drawn ({}, {}), trace ({x}, {y})",
            p.0,
            p.1
        );
    }
    // ... and at the slider's step, every vehicle, the ego highlighted, and the corridor.
    let at = &trace[page["slider_step"].as_u64().unwrap() as usize];
    let others = at["others"].as_array().unwrap().len();
    for fig in [fig8, &page["fig-replay"]] {
        assert_eq!(fig["vehicles"], json!(others + 1), "{fig}");
        assert_eq!(fig["ego"], json!(1));
        assert!(fig["lanes"].as_u64().unwrap() >= 2);
        let corridor = at["corridor"]["x"]
            .as_array()
            .expect("a corridor at 3 s")
            .len();
        assert_eq!(n_of(fig, "corridor-upper"), corridor);
        assert_eq!(n_of(fig, "corridor-lower"), corridor);
        let ty = tolerance(fig, "y");
        for (p, up) in data_points(fig, "corridor-upper")
            .iter()
            .zip(at["corridor"]["upper"].as_array().unwrap())
        {
            assert!((p.1 - up.as_f64().unwrap()).abs() <= ty, "{p:?} {up}");
        }
    }

    // The replay's (and Fig. 8's) planned horizon: the step's plan, at the slider's step
    // and at the step playback stopped on.
    let run_road: lcsim::road::RoadLayout =
        serde_json::from_value(run["road"].clone()).unwrap_or_else(|e| panic!("{e}: {run}"));
    for name in ["fig-replay", "fig-8"] {
        assert_eq!(
            step_of_title(&page[name], &trace)["t"],
            at["t"],
            "{name} at the slider's step"
        );
        assert_plan_drawn(&page[name], at, &run_road, name);
    }
    let played = step_of_title(&page["play-replay"], &trace);
    assert!(played["t"].as_f64().unwrap() > 0.1, "{played}");
    assert_plan_drawn(&page["play-replay"], played, &run_road, "play-replay");

    // Fig. 9: each flag has one sample per step and holds the trace's flag.
    for fig in ["fig-9-time", "fig-9-x"] {
        for (row, flag) in ["lk_safety", "lc_safety", "lc_intention"]
            .iter()
            .enumerate()
        {
            assert_eq!(n_of(&page[fig], flag), n, "{fig} {flag}");
            let ty = tolerance(&page[fig], "y");
            for (p, step) in data_points(&page[fig], flag).iter().zip(&trace) {
                let on = step["decision"][flag].as_bool().unwrap();
                let expected = row as f64 + if on { 0.8 } else { 0.0 };
                assert!(
                    (p.1 - expected).abs() <= ty,
                    "{fig} {flag} at t = {}",
                    step["t"]
                );
            }
        }
    }
    let flag_x = data_points(&page["fig-9-x"], "lc_intention");
    let tx = tolerance(&page["fig-9-x"], "x");
    for (p, step) in flag_x.iter().zip(&trace) {
        assert!((p.0 - step["ego"]["x"].as_f64().unwrap()).abs() <= tx);
    }
    assert_eq!(n_of(&page["fig-9-speed"], "vx"), n);
    let with_preceding = trace.iter().filter(|s| !s["preceding"].is_null()).count();
    assert_eq!(n_of(&page["fig-9-speed"], "v_preceding"), with_preceding);

    // The decision quantities: as many samples as steps that have them.
    let count = |f: &dyn Fn(&Value) -> &Value| trace.iter().filter(|s| f(s).is_number()).count();
    assert_eq!(n_of(&page["fig-u"], "u"), count(&|s| &s["decision"]["u"]));
    assert_eq!(
        n_of(&page["fig-u"], "u_b"),
        count(&|s| &s["decision"]["u_b"])
    );
    assert_eq!(
        n_of(&page["fig-gaps"], "g_l"),
        count(&|s| &s["decision"]["gap_acceptance"]["g_l"])
    );
    assert_eq!(
        n_of(&page["fig-gaps"], "gap_lag"),
        count(&|s| &s["decision"]["gap_acceptance"]["gap_lag"])
    );
    let p_lc = count(&|s| &s["decision"]["gap_acceptance"]["p_lc"]);
    assert!(p_lc > 0);
    assert_eq!(n_of(&page["fig-plc"], "p_lc"), p_lc);
    assert_eq!(page["play_label"], "Play", "paused again");

    // Fig. 10: both runs' trajectories and yaw rates, one point per step each, and the
    // lateral repulsive force along x: one point per step with a field, on its x, force_y.
    let force = &page["fig-10-f"];
    let (fx, fy) = (tolerance(force, "x"), tolerance(force, "y"));
    for (series, t) in [("A", &trace), ("B", &base_trace)] {
        let with: Vec<(f64, f64)> = t
            .iter()
            .filter(|s| s["field"].is_object())
            .map(|s| {
                (
                    s["ego"]["x"].as_f64().unwrap(),
                    s["field"]["force_y"].as_f64().unwrap(),
                )
            })
            .collect();
        assert!(
            with.len() * 2 > t.len(),
            "{series}: most steps have a field"
        );
        assert!(
            with.iter().any(|p| p.1.abs() > 1e-6),
            "{series}: some force"
        );
        assert_eq!(n_of(force, series), with.len(), "{series}");
        for (k, (p, q)) in data_points(force, series).iter().zip(&with).enumerate() {
            assert!(
                (p.0 - q.0).abs() <= fx && (p.1 - q.1).abs() <= fy,
                "{series} force {k}: drawn {p:?}, trace {q:?}"
            );
        }
    }
    for (series, t) in [("A", &trace), ("B", &base_trace)] {
        assert_eq!(n_of(&page["fig-10-y"], series), t.len());
        assert_eq!(n_of(&page["fig-10-r"], series), t.len());
        let ty = tolerance(&page["fig-10-r"], "y");
        for (p, step) in data_points(&page["fig-10-r"], series).iter().zip(t.iter()) {
            assert!((p.1 - step["ego"]["r"].as_f64().unwrap()).abs() <= ty);
        }
    }

    // The sweep view: both runs, sorted by the clicked column, and the metric's plot.
    let seeds: Vec<&str> = page["sweep_seeds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    match page["sweep_sort"].as_str() {
        Some("ascending") => assert_eq!(seeds, ["1", "2"]),
        Some("descending") => assert_eq!(seeds, ["2", "1"]),
        other => panic!("aria-sort {other:?}"),
    }
    assert_eq!(n_of(&page["fig-sweep"], "min_gap_m"), 2);

    // Fig. 9 side by side: one column per run of the aggressiveness sweep, ordered by
    // rho_e, each drawing its own run's flags and speed.
    let columns = page["levels"].as_array().unwrap();
    assert_eq!(columns.len(), 3, "{columns:?}");
    let rhos: Vec<f64> = columns
        .iter()
        .map(|c| c["rho"].as_str().unwrap().parse().unwrap())
        .collect();
    assert_eq!(rhos, [0.1, 0.5, 0.9]);
    let mut intentions = Vec::new();
    for column in columns {
        let id = column["run"].as_str().unwrap();
        assert!(levels["runs"].as_array().unwrap().contains(&json!(id)));
        let trace: Vec<Value> = rt.block_on(async {
            http.get(format!("{}/api/runs/{id}/trace", server.base))
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap()
        });
        let (time, x, speed) = (&column["time"], &column["x"], &column["speed"]);
        for (row, flag) in ["lk_safety", "lc_safety", "lc_intention"]
            .iter()
            .enumerate()
        {
            assert_eq!(n_of(time, flag), trace.len(), "{id} {flag}");
            let ty = tolerance(time, "y");
            let tx = tolerance(x, "x");
            for ((p, q), step) in data_points(time, flag)
                .iter()
                .zip(data_points(x, flag))
                .zip(&trace)
            {
                let on = step["decision"][flag].as_bool().unwrap();
                let expected = row as f64 + if on { 0.8 } else { 0.0 };
                assert!((p.1 - expected).abs() <= ty, "{id} {flag} at {}", step["t"]);
                assert!((q.0 - step["ego"]["x"].as_f64().unwrap()).abs() <= tx);
            }
        }
        let tv = tolerance(speed, "y");
        for (p, step) in data_points(speed, "vx").iter().zip(&trace) {
            assert!((p.1 - step["ego"]["vx"].as_f64().unwrap()).abs() <= tv);
        }
        // The columns share their axes.
        assert_eq!(speed["box"], columns[0]["speed"]["box"]);
        intentions.push(
            trace
                .iter()
                .position(|s| s["decision"]["lc_intention"] == true)
                .map(|i| trace[i]["t"].as_f64().unwrap()),
        );
    }
    eprintln!("first LC_intention by rho_e 0.1, 0.5, 0.9: {intentions:?}");
    let error = page["levels_error"].as_str().unwrap();
    assert!(error.contains("pick"), "{error}");
    assert_eq!(page["levels_error_after"], false, "the error is cleared");

    // The bend: the lanes from SUMO's shapes, the trajectory on the trace, and the
    // corridor (recorded in the road frame) drawn where the recorded road puts it.
    let road: lcsim::road::RoadLayout = serde_json::from_value(bend_view["road"].clone())
        .unwrap_or_else(|e| panic!("{e}: {bend_view}"));
    let at = &bend_trace[bend_step];
    for name in ["bend-fig-8", "bend-replay"] {
        let fig = &page[name];
        assert_eq!(fig["lanes"], json!(road.lanes.len()), "{name}");
        let (tx, ty) = (tolerance(fig, "x"), tolerance(fig, "y"));
        let mut off_the_straight = 0;
        for bound in ["upper", "lower"] {
            let drawn = data_points(fig, &format!("corridor-{bound}"));
            let c = &at["corridor"];
            assert_eq!(drawn.len(), c["x"].as_array().unwrap().len(), "{name}");
            for (k, p) in drawn.iter().enumerate() {
                let (s, d) = (c["x"][k].as_f64().unwrap(), c[bound][k].as_f64().unwrap());
                let (q, _) = road.reference.to_network(s, d);
                assert!(
                    (p.0 - q[0]).abs() <= tx && (p.1 - q[1]).abs() <= ty,
                    "{name} {bound} {k}: drawn {p:?}, (s, d) = ({s}, {d}) is {q:?}"
                );
                if (p.1 - d).abs() > 5.0 {
                    off_the_straight += 1;
                }
            }
        }
        assert!(
            off_the_straight > 0,
            "{name}: drawn as if the road were straight"
        );
    }
    // ... and its planned horizon, converted the same way.
    for name in ["bend-fig-8", "bend-replay"] {
        assert_plan_drawn(&page[name], at, &road, name);
    }
    let bend8 = &page["bend-fig-8"];
    assert_eq!(n_of(bend8, "trajectory"), bend_trace.len());
    let (tx, ty) = (tolerance(bend8, "x"), tolerance(bend8, "y"));
    for (p, step) in data_points(bend8, "trajectory").iter().zip(&bend_trace) {
        let (x, y) = (
            step["ego"]["x"].as_f64().unwrap(),
            step["ego"]["y"].as_f64().unwrap(),
        );
        assert!((p.0 - x).abs() <= tx && (p.1 - y).abs() <= ty);
    }

    // The API's refusal is shown to the user, naming the field.
    let error = page["launch_error"].as_str().unwrap();
    assert!(error.contains("422") && error.contains("seed"), "{error}");
    assert_eq!(page["seed_invalid"], "true");

    // 400 px wide: no horizontal overflow, every control inside the window.
    let narrow = &page["narrow"];
    assert!(
        narrow["scroll"].as_f64() <= narrow["client"].as_f64(),
        "{narrow}"
    );
    assert_eq!(narrow["outside"], json!([]), "{narrow}");
}

/// A drawn polygon's centre (the mean of its corners) in data coordinates.
fn centre_of(fig: &Value, polygon: &Value) -> (f64, f64) {
    let b = &fig["box"];
    let f = |k: &str| b[k].as_f64().unwrap();
    let (x0, x1, y0, y1) = (f("x0"), f("x1"), f("y0"), f("y1"));
    let (left, top, w, h) = (f("left"), f("top"), f("width"), f("height"));
    let points = polygon["points"].as_array().unwrap();
    let n = points.len() as f64;
    let (px, py) = points.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + p[0].as_f64().unwrap(), b + p[1].as_f64().unwrap())
    });
    let (px, py) = (px / n, py / n);
    (
        x0 + (px - left) / w * (x1 - x0),
        y0 + (top + h - py) / h * (y1 - y0),
    )
}

/// Fig. 8's trajectory and Fig. 9's flags are those of `trace`, one drawn point per step.
fn assert_figures_of(page: &Value, trace: &[Value], name: &str) {
    let fig8 = &page["fig-8"];
    assert_eq!(n_of(fig8, "trajectory"), trace.len(), "{name}");
    let (tx, ty) = (tolerance(fig8, "x"), tolerance(fig8, "y"));
    for (k, (p, step)) in data_points(fig8, "trajectory")
        .iter()
        .zip(trace)
        .enumerate()
    {
        let (x, y) = (
            step["ego"]["x"].as_f64().unwrap(),
            step["ego"]["y"].as_f64().unwrap(),
        );
        assert!(
            (p.0 - x).abs() <= tx && (p.1 - y).abs() <= ty,
            "{name} step {k}: drawn {p:?}, trace ({x}, {y})"
        );
    }
    let time = &page["fig-9-time"];
    let ty = tolerance(time, "y");
    for (row, flag) in ["lk_safety", "lc_safety", "lc_intention"]
        .iter()
        .enumerate()
    {
        assert_eq!(n_of(time, flag), trace.len(), "{name} {flag}");
        for (p, step) in data_points(time, flag).iter().zip(trace) {
            let on = step["decision"][flag].as_bool().unwrap();
            let expected = row as f64 + if on { 0.8 } else { 0.0 };
            assert!(
                (p.1 - expected).abs() <= ty,
                "{name} {flag} at t = {}",
                step["t"]
            );
        }
    }
    let speed = &page["fig-9-speed"];
    let tv = tolerance(speed, "y");
    for (p, step) in data_points(speed, "vx").iter().zip(trace) {
        assert!(
            (p.1 - step["ego"]["vx"].as_f64().unwrap()).abs() <= tv,
            "{name} vx"
        );
    }
}

/// Every ego is drawn in the replay at the step: in the ego style, where its own record
/// has it, labelled with its id and the rho_e `/egos` reports; `selected` is the one whose
/// record the figures show.
fn assert_egos_drawn(
    page: &Value,
    egos: &[Value],
    traces: &[(&str, &[Value])],
    step: usize,
    selected: &str,
) {
    let replay = &page["fig-replay"];
    let drawn = &replay["egos"];
    let polygons = drawn["polygons"].as_array().unwrap();
    let ids: Vec<&str> = polygons.iter().map(|p| p["id"].as_str().unwrap()).collect();
    assert_eq!(ids.len(), egos.len(), "{drawn}");
    assert!(
        egos.iter().any(|e| e["rho_e"].is_f64()),
        "an ego behind another estimates rho_e: {egos:?}"
    );
    assert_eq!(
        replay["ego"],
        json!(egos.len()),
        "every ego in the ego style"
    );
    let (tx, ty) = (tolerance(replay, "x"), tolerance(replay, "y"));
    let b = &replay["box"];
    for ego in egos {
        let id = ego["id"].as_str().unwrap();
        let polygon = polygons
            .iter()
            .find(|p| p["id"] == id)
            .unwrap_or_else(|| panic!("{id} not drawn: {drawn}"));
        assert_eq!(polygon["role"], ego["role"]);
        assert_eq!(polygon["selected"], json!(id == selected), "{id}");
        let trace = traces.iter().find(|(t, _)| *t == id).unwrap().1;
        let at = &trace[step];
        let (x, y) = (
            at["ego"]["x"].as_f64().unwrap(),
            at["ego"]["y"].as_f64().unwrap(),
        );
        let c = centre_of(replay, polygon);
        assert!(
            (c.0 - x).abs() <= 4.0 * tx && (c.1 - y).abs() <= 4.0 * ty,
            "{id} drawn at {c:?}, its record at ({x}, {y})"
        );
        assert!(
            (b["x0"].as_f64().unwrap()..=b["x1"].as_f64().unwrap()).contains(&x),
            "{id} is inside the replay's window: {x} in {b}"
        );
        let label = drawn["labels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["id"] == id)
            .unwrap_or_else(|| panic!("{id} not labelled: {drawn}"));
        // An ego with no vehicle ahead to estimate from reports no rho_e: labelled "-".
        match ego["rho_e"].as_f64() {
            Some(rho) => {
                assert_eq!(label["rho"].as_str().unwrap().parse::<f64>().unwrap(), rho);
                assert_eq!(label["text"], format!("{id} rho_e {rho:.2}"));
            }
            None => {
                assert_eq!(label["rho"], "", "{id}: {ego}");
                assert_eq!(label["text"], format!("{id} rho_e -"));
            }
        }
    }
    // The others are drawn once each, none of them an ego.
    let at = &traces.iter().find(|(t, _)| *t == selected).unwrap().1[step];
    let others = at["others"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| !egos.iter().any(|e| e["id"] == o["id"]))
        .count();
    assert_eq!(replay["vehicles"], json!(others + egos.len()), "{replay}");
}

#[test]
fn the_replay_draws_every_ego_of_a_run_and_a_click_shows_a_fleet_egos_record() {
    let script = BrowserScript::ready();
    let shots = script.shots.clone();
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("fleet.sqlite"), &["--workers", "1"]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let http = client();
    let get = |path: String| {
        let http = http.clone();
        async move {
            let r = http.get(path).send().await.unwrap();
            assert!(r.status().is_success());
            r.json::<Value>().await.unwrap()
        }
    };
    let base = server.base.clone();
    let (id, egos, trace_a, trace_b) = rt.block_on(async {
        let accepted: Value = http
            .post(format!("{base}/api/runs"))
            .json(&server_support::fleet_request(10.0))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let id = accepted["id"]
            .as_str()
            .unwrap_or_else(|| panic!("{accepted}"))
            .to_string();
        let view = http_wait_final(&http, &base, &id).await;
        assert_eq!(view["status"], "succeeded", "{view}");
        let egos = get(format!("{base}/api/runs/{id}/egos")).await;
        let trace = |ego: &str| get(format!("{base}/api/runs/{id}/egos/{ego}/trace"));
        let a: Vec<Value> = serde_json::from_value(trace("a").await).unwrap();
        let b: Vec<Value> = serde_json::from_value(trace("b").await).unwrap();
        (id, egos["egos"].as_array().unwrap().clone(), a, b)
    });
    assert_eq!(egos.len(), 2);
    // One second in: both egos in the replay's window (b 15 m ahead of a).
    let step = 20;
    let t = format!("{:.2} s", trace_a[step]["t"].as_f64().unwrap());
    assert_eq!(trace_a[step]["t"], trace_b[step]["t"]);

    let page = script.run(
        &[
            "--fleet",
            &server.base,
            shots.to_str().unwrap(),
            &id,
            "b",
            &step.to_string(),
            &t,
        ],
        5_000,
    );
    assert_eq!(page["page_errors"], json!([]), "JavaScript errors");
    assert_eq!(page["console_errors"], json!([]), "console errors");
    assert_eq!(page["opened_ego"], "a", "a run opens on its main ego");
    let traces: [(&str, &[Value]); 2] = [("a", &trace_a), ("b", &trace_b)];

    // The main ego's record, both egos drawn and labelled.
    let main = &page["main"];
    assert_eq!(main["ego_options"], json!(["a", "b"]));
    assert_eq!(main["ego_select_visible"], true);
    assert_egos_drawn(main, &egos, &traces, step, "a");
    assert_figures_of(main, &trace_a, "a");
    // A click on b: the figures are drawn from b's record, the replay follows b.
    let fleet = &page["fleet"];
    assert_egos_drawn(fleet, &egos, &traces, step, "b");
    assert_figures_of(fleet, &trace_b, "b");
    assert!(
        fleet["run_summary"]
            .as_str()
            .unwrap()
            .starts_with("ego b (fleet, cdt-apf-mpc)"),
        "{}",
        fleet["run_summary"]
    );
    assert_ne!(main["fig-8"]["series"], fleet["fig-8"]["series"], "redrawn");
    // ... and the select shows a's again.
    assert_figures_of(&page["back"], &trace_a, "back to a");
}

/// (mean, 95 % half-width) of `values`, computed here independently of the server.
fn mean_interval(values: &[f64]) -> (f64, Option<f64>) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let half = (values.len() > 1).then(|| {
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        1.96 * (var / n).sqrt()
    });
    (mean, half)
}

#[test]
fn a_penetration_sweep_is_drawn_against_the_share_from_its_runs_traffic_measures() {
    let script = BrowserScript::ready();
    let shots = script.shots.clone();
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("pen.sqlite"), &["--workers", "2"]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let http = client();
    let base = server.base.clone();
    let shares = [0.0, 0.5, 1.0];
    let (sweep_id, view, runs) = rt.block_on(async {
        let accepted: Value = http
            .post(format!("{base}/api/sweeps"))
            .json(&json!({
                "scenarios": ["seed:3", "seed:4", "seed:5"],
                "controllers": ["sumo", "cdt-apf-mpc"],
                "penetrations": shares, "duration_s": 10,
            }))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let id = accepted["id"]
            .as_str()
            .unwrap_or_else(|| panic!("{accepted}"))
            .to_string();
        let mut runs = Vec::new();
        for run in accepted["runs"].as_array().unwrap() {
            let run = http_wait_final(&http, &base, run.as_str().unwrap()).await;
            assert_eq!(run["status"], "succeeded", "{run}");
            runs.push(run);
        }
        let view: Value = http
            .get(format!("{base}/api/sweeps/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        (id, view, runs)
    });
    // SUMO's model at 0 % only (its own row), lcsim's controller at each share.
    assert_eq!(runs.len(), 3 + 3 * 3);

    // The view's rows are the runs' own measures (GET /api/runs/{id}'s `traffic`),
    // averaged per (controller, share) here.
    let pen = &view["penetration"];
    let keys: Vec<&str> = pen["measures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["key"].as_str().unwrap())
        .collect();
    let k_flow = keys.iter().position(|k| *k == "flow_veh_h").unwrap();
    let k_brake = keys
        .iter()
        .position(|k| *k == "harsh_braking_per_veh_km")
        .unwrap();
    let rows = pen["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{pen}");
    let cell_values = |controller: &str, share: f64, group: &str, key: &str| -> Vec<f64> {
        runs.iter()
            .filter(|r| {
                r["request"]["controller"] == controller
                    && r["request"]["penetration"].as_f64() == Some(share)
            })
            .filter_map(|r| r["traffic"][group][key].as_f64())
            .collect()
    };
    for row in rows {
        let (controller, share) = (
            row["controller"].as_str().unwrap(),
            row["share"].as_f64().unwrap(),
        );
        assert_eq!(row["runs"], 3, "{row}");
        assert_eq!(row["failed"], 0, "{row}");
        for (group, field, k, key) in [
            ("all", "all", k_flow, "flow_veh_h"),
            ("egos", "egos_only", k_brake, "harsh_braking_per_veh_km"),
        ] {
            let values = cell_values(controller, share, group, key);
            let cell = &row[field][k];
            if values.is_empty() {
                assert!(cell.is_null(), "{controller} {share} {group}: {cell}");
                continue;
            }
            let (mean, half) = mean_interval(&values);
            assert!(
                (cell["mean"].as_f64().unwrap() - mean).abs() < 1e-9 * mean.abs().max(1.0),
                "{cell}"
            );
            assert_eq!(
                cell["half_width"].as_f64().is_some(),
                half.is_some(),
                "{cell}"
            );
            if let (Some(h), Some(served)) = (half, cell["half_width"].as_f64()) {
                assert!((served - h).abs() < 1e-9 * h.max(1.0), "{cell}: {h}");
            }
        }
    }
    let lcsim_egos: Vec<f64> = shares
        .iter()
        .map(|&s| {
            rows.iter()
                .find(|r| r["controller"] == "cdt-apf-mpc" && r["share"].as_f64() == Some(s))
                .unwrap()["egos"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert!(
        lcsim_egos[0] == 1.0 && lcsim_egos[0] < lcsim_egos[1] && lcsim_egos[1] < lcsim_egos[2],
        "lcsim drives more of the vehicles at a higher share: {lcsim_egos:?}"
    );
    // Each row of the table says its share.
    for r in view["runs"].as_array().unwrap() {
        assert!(shares.contains(&r["penetration"].as_f64().unwrap()), "{r}");
    }

    let page = script.run(
        &[
            "--penetration",
            &server.base,
            shots.to_str().unwrap(),
            &sweep_id,
        ],
        5_000,
    );
    assert_eq!(page["page_errors"], json!([]), "JavaScript errors");
    assert_eq!(page["console_errors"], json!([]), "console errors");
    assert_eq!(page["measures"].as_array().unwrap().len(), keys.len());
    assert!(page["table_columns"]
        .as_array()
        .unwrap()
        .contains(&json!("penetration")));

    // Each drawn point is the row's mean at its share, each bar its interval.
    for (name, field, k) in [
        ("flow", "all", k_flow),
        ("egos_harsh_braking", "egos_only", k_brake),
    ] {
        let fig = &page[name];
        assert!(
            fig["title"]
                .as_str()
                .unwrap()
                .starts_with(pen["measures"][k]["label"].as_str().unwrap()),
            "{}",
            fig["title"]
        );
        let (tx, ty) = (tolerance(fig, "x"), tolerance(fig, "y"));
        // SUMO's model, run at 0 % only: a level line across the shares at its mean.
        let sumo = rows.iter().find(|r| r["controller"] == "sumo").unwrap();
        match sumo[field][k]["mean"].as_f64() {
            Some(mean) => {
                let drawn = data_points(fig, "sumo");
                assert_eq!(drawn.len(), 2, "{name}: {drawn:?}");
                assert!((drawn[0].0 - 0.0).abs() <= tx && (drawn[1].0 - 1.0).abs() <= tx);
                for (_, y) in drawn {
                    assert!((y - mean).abs() <= ty, "{name} sumo: y {y} vs {mean}");
                }
            }
            // SUMO drove every vehicle: its egos have no measure to draw.
            None => assert_eq!(n_of(fig, "sumo"), 0, "{name}"),
        }
        assert_eq!(
            fig["intervals"]["sumo"],
            json!([]),
            "a level line has no bars"
        );
        {
            let controller = "cdt-apf-mpc";
            let expected: Vec<(f64, &Value)> = rows
                .iter()
                .filter(|r| r["controller"] == controller && !r[field][k].is_null())
                .map(|r| (r["share"].as_f64().unwrap(), &r[field][k]))
                .collect();
            let drawn = data_points(fig, controller);
            assert_eq!(
                drawn.len(),
                expected.len(),
                "{name} {controller}: {drawn:?}"
            );
            for ((x, y), (share, cell)) in drawn.iter().zip(&expected) {
                assert!(
                    (x - share).abs() <= tx,
                    "{name} {controller}: x {x} vs {share}"
                );
                let mean = cell["mean"].as_f64().unwrap();
                assert!(
                    (y - mean).abs() <= ty,
                    "{name} {controller}: y {y} vs {mean}"
                );
            }
            let bars = fig["intervals"][controller].as_array().unwrap();
            let with_interval = expected
                .iter()
                .filter(|(_, c)| !c["half_width"].is_null())
                .count();
            assert_eq!(bars.len(), with_interval, "{name} {controller}: {bars:?}");
            for bar in bars {
                let share = bar[0].as_f64().unwrap();
                let (_, cell) = expected.iter().find(|(s, _)| *s == share).unwrap();
                let (mean, half) = (
                    cell["mean"].as_f64().unwrap(),
                    cell["half_width"].as_f64().unwrap(),
                );
                assert!(
                    (bar[1].as_f64().unwrap() - (mean - half)).abs() < 1e-9 * mean.abs().max(1.0)
                );
                assert!(
                    (bar[2].as_f64().unwrap() - (mean + half)).abs() < 1e-9 * mean.abs().max(1.0)
                );
            }
        }
    }
}
