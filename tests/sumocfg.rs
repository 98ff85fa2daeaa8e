#![cfg(feature = "sumo")]
//! A user's SUMO scenario as users keep one: a `.sumocfg` naming a netconvert network, two
//! route files (background demand in a sub-folder, the ego), an additional file with a vType
//! distribution and one with induction loops; `begin` at 07:00 (25200 s) and the ego
//! departing a minute later, after the road has filled. Run by the real binary (`lcsim run
//! --sumocfg`, `lcsim report --sumocfg`) and over a real HTTP socket (`lcsim serve`).

mod common;
#[path = "server_support/mod.rs"]
mod server_support;

use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// When the scenario begins (07:00, SUMO's seconds) and when the ego departs.
const BEGIN: f64 = 25200.0;
const EGO_DEPART: f64 = 25260.0;

const VTYPES: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <vTypeDistribution id="mix">
        <vType id="car" length="4.5" width="1.8" maxSpeed="36.1" speedFactor="normc(1,0.1,0.8,1.2)" probability="0.85"/>
        <vType id="truck" vClass="truck" length="12.0" width="2.5" maxSpeed="25.0" probability="0.15"/>
    </vTypeDistribution>
    <vType id="egoType" length="4.8" width="1.8" maxSpeed="40.0"/>
</additional>
"#;

const DETECTORS: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<additional>
    <inductionLoop id="loop_0" lane="e0_0" pos="400" period="30" file="loops.xml"/>
    <inductionLoop id="loop_1" lane="e0_1" pos="400" period="30" file="loops.xml"/>
</additional>
"#;

const BACKGROUND: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <route id="main" edges="e0 e1"/>
    <flow id="bg" type="mix" route="main" begin="25200" end="25600" vehsPerHour="1500" departLane="random" departSpeed="max"/>
</routes>
"#;

const EGO: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<routes>
    <vehicle id="ego" type="egoType" depart="25260" departLane="0" departSpeed="22">
        <route edges="e0 e1"/>
    </vehicle>
</routes>
"#;

/// The configuration, with `extra` inside `<configuration>` and `routes` as its route files.
fn sumocfg(routes: &str, extra: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/sumoConfiguration.xsd">
    <input>
        <net-file value="motorway.net.xml"/>
        <route-files value="{routes}"/>
        <additional-files value="vtypes.add.xml,detectors.add.xml"/>
    </input>
    <time>
        <begin value="07:00:00"/>
        <step-length value="0.05"/>
    </time>
    <processing>
        <time-to-teleport value="300"/>
    </processing>
    <report>
        <verbose value="false"/>
    </report>
    <gui_only>
        <start value="true"/>
    </gui_only>{extra}
</configuration>
"#
    )
}

const ROUTE_FILES: &str = "demand/background.rou.xml,ego.rou.xml";

/// The scenario's folder, as a user has it: the network made by netconvert from plain
/// node and edge files, the route and additional files, and `scenario.sumocfg`.
fn scenario_folder(dir: &Path) -> PathBuf {
    let nodes = "    <node id=\"a\" x=\"0\" y=\"0\"/>\n    <node id=\"b\" x=\"1000\" y=\"0\"/>\n    <node id=\"c\" x=\"2500\" y=\"0\"/>\n";
    let edges = "    <edge id=\"e0\" from=\"a\" to=\"b\" numLanes=\"2\" speed=\"33.33\"/>\n    <edge id=\"e1\" from=\"b\" to=\"c\" numLanes=\"2\" speed=\"33.33\"/>\n";
    common::netconvert(dir, "motorway", nodes, edges);
    std::fs::create_dir_all(dir.join("demand")).unwrap();
    std::fs::write(dir.join("demand/background.rou.xml"), BACKGROUND).unwrap();
    std::fs::write(dir.join("ego.rou.xml"), EGO).unwrap();
    std::fs::write(dir.join("vtypes.add.xml"), VTYPES).unwrap();
    std::fs::write(dir.join("detectors.add.xml"), DETECTORS).unwrap();
    let cfg = dir.join("scenario.sumocfg");
    std::fs::write(&cfg, sumocfg(ROUTE_FILES, "")).unwrap();
    cfg
}

fn lcsim(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

/// Every file beneath `dir` with its size and modification time.
fn listing(dir: &Path) -> BTreeMap<PathBuf, (u64, std::time::SystemTime)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let entry = entry.unwrap();
            let meta = entry.metadata().unwrap();
            if meta.is_dir() {
                stack.push(entry.path());
            } else {
                out.insert(entry.path(), (meta.len(), meta.modified().unwrap()));
            }
        }
    }
    out
}

#[test]
fn a_users_sumocfg_runs_as_it_is_with_warm_up_and_its_detectors() {
    let scenario = tempfile::tempdir().unwrap();
    let cfg = scenario_folder(scenario.path());
    let before = listing(scenario.path());
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("run");
    let cwd = tempfile::tempdir().unwrap();
    let o = lcsim(
        &[
            "run",
            "--sumocfg",
            cfg.to_str().unwrap(),
            "--ego",
            "ego",
            "--duration",
            "30",
            "--out",
            out.to_str().unwrap(),
        ],
        cwd.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let result: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();

    // Taken over when it departed (SUMO may insert it a little late if the flow's car is
    // in the way): the run's clock starts there, and the duration counts from it.
    let takeover = result["takeover_time_s"].as_f64().unwrap();
    assert!(
        (EGO_DEPART..EGO_DEPART + 10.0).contains(&takeover),
        "takeover at {takeover}"
    );
    let trace = result["trace"].as_array().unwrap();
    assert_eq!(trace[0]["t"].as_f64().unwrap(), 0.0);
    assert_eq!(trace.len(), 600, "30 s of 0.05 s steps after the takeover");
    // Driven from its departure: the first step is at the start of the road, and lcsim's
    // decision ran at every step.
    let x0 = trace[0]["ego"]["x"].as_f64().unwrap();
    assert!(x0 < 10.0, "the ego was taken over at x = {x0}");
    assert!(trace.iter().all(|s| s["decision"].is_object()));
    // Traffic filled the road during the warm-up: the ego meets SUMO's cars at once.
    assert!(
        !trace[0]["others"].as_array().unwrap().is_empty(),
        "no background traffic at the takeover"
    );
    assert_eq!(result["end"], "duration");

    // The detectors' output, redirected into the run directory and named in the record.
    let outputs: Vec<&str> = result["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(outputs.len(), 1, "{outputs:?}: both loops write one file");
    let loops = std::fs::read_to_string(out.join("outputs").join(outputs[0])).unwrap();
    let counted: f64 = loops
        .lines()
        .filter(|l| l.contains("<interval") && l.contains("id=\"loop_"))
        .map(|l| attr(l, "nVehContrib"))
        .sum();
    assert!(
        counted >= 10.0,
        "the loops counted {counted} vehicles:\n{loops}"
    );
    // The first interval begins at the scenario's begin, not at 0.
    assert!(loops.contains(&format!("begin=\"{BEGIN:.2}\"")), "{loops}");

    // Nothing written outside the run directory: the scenario's folder is as it was, the
    // working directory is empty.
    assert_eq!(listing(scenario.path()), before);
    assert_eq!(std::fs::read_dir(cwd.path()).unwrap().count(), 0);

    // The run's directory holds the scenario as it ran: SUMO alone reproduces its side.
    let copy = work.path().join("copy");
    copy_dir(&out, &copy);
    std::fs::remove_dir_all(copy.join("outputs")).unwrap();
    std::fs::create_dir(copy.join("outputs")).unwrap();
    let sumo = common::venv_python().parent().unwrap().join("sumo");
    let end = format!("{}", takeover + 30.0);
    let o = Command::new(sumo)
        .args(["-c", "run.sumocfg", "--end", &end])
        .current_dir(&copy)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again = std::fs::read_to_string(copy.join("outputs").join(outputs[0])).unwrap();
    assert!(again.contains("id=\"loop_0\""), "{again}");
}

/// A numeric attribute of one XML line.
fn attr(line: &str, name: &str) -> f64 {
    let key = format!("{name}=\"");
    let at = line.find(&key).unwrap() + key.len();
    line[at..].split('"').next().unwrap().parse().unwrap()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.metadata().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn outputs_and_paths_outside_the_folder_are_refused_naming_them() {
    let scenario = tempfile::tempdir().unwrap();
    let cfg = scenario_folder(scenario.path());
    let cwd = tempfile::tempdir().unwrap();
    let run = |config: &str| {
        std::fs::write(&cfg, config).unwrap();
        lcsim(
            &["run", "--sumocfg", cfg.to_str().unwrap(), "--ego", "ego"],
            cwd.path(),
        )
    };
    let o = run(&sumocfg(
        ROUTE_FILES,
        "\n    <output>\n        <fcd-output value=\"/tmp/x\"/>\n    </output>",
    ));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("fcd-output"), "{err}");

    let o = run(&sumocfg("../outside.rou.xml,ego.rou.xml", ""));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("../outside.rou.xml"), "{err}");
    assert_eq!(std::fs::read_dir(cwd.path()).unwrap().count(), 0);
}

/// The scenario as the API takes it: the configuration's text and every file by name.
fn api_scenario(dir: &Path, config: &str) -> Value {
    let mut files = serde_json::Map::new();
    for name in [
        "motorway.net.xml",
        "demand/background.rou.xml",
        "ego.rou.xml",
        "vtypes.add.xml",
        "detectors.add.xml",
    ] {
        files.insert(
            name.into(),
            Value::String(std::fs::read_to_string(dir.join(name)).unwrap()),
        );
    }
    json!({"config": config, "files": files})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_runs_a_scenario_and_serves_its_outputs() {
    let scenario = tempfile::tempdir().unwrap();
    scenario_folder(scenario.path());
    let db = tempfile::tempdir().unwrap();
    let server = server_support::ServerProcess::start(&db.path().join("lcsim.sqlite"), &[]);
    let client = server_support::client();
    let post = |body: Value| {
        let client = client.clone();
        let url = format!("{}/api/runs", server.base);
        async move {
            let r = client.post(url).json(&body).send().await.unwrap();
            let status = r.status().as_u16();
            (status, r.json::<Value>().await.unwrap())
        }
    };
    let files = api_scenario(scenario.path(), &sumocfg(ROUTE_FILES, ""));
    let (status, body) = post(json!({"sumocfg": files, "ego": "ego", "duration_s": 10})).await;
    assert_eq!(status, 202, "{body}");
    let id = body["id"].as_str().unwrap().to_string();
    let run = server_support::http_wait_final(&client, &server.base, &id).await;
    assert_eq!(run["status"], "succeeded", "{run}");
    // The stored request keeps the sizes, not the files.
    let stored = run["request"]["sumocfg"]["files"]["ego.rou.xml"]
        .as_str()
        .unwrap();
    assert!(stored.ends_with("bytes>"), "{stored}");
    let list: Value = client
        .get(format!("{}/api/runs/{id}/outputs", server.base))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let entries = list["outputs"].as_array().unwrap();
    assert_eq!(entries.len(), 1, "{list}");
    let name = entries[0]["name"].as_str().unwrap();
    let xml = client
        .get(format!("{}/api/runs/{id}/outputs/{name}", server.base))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(xml.contains("<interval") && xml.contains("loop_1"), "{xml}");
    assert_eq!(xml.len() as u64, entries[0]["bytes"].as_u64().unwrap());
    let missing = client
        .get(format!("{}/api/runs/{id}/outputs/nope.xml", server.base))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status().as_u16(), 404);

    // Refusals name the field and what is wrong, before anything runs.
    let refused = |config: String, extra: Value| {
        let mut files = api_scenario(scenario.path(), &config);
        if let (Value::Object(f), Value::Object(e)) = (&mut files["files"], extra) {
            f.extend(e);
        }
        post(json!({"sumocfg": files, "ego": "ego"}))
    };
    let (status, body) = refused(
        sumocfg(
            ROUTE_FILES,
            "\n    <output><fcd-output value=\"/tmp/x\"/></output>",
        ),
        json!({}),
    )
    .await;
    assert_eq!(status, 422, "{body}");
    assert_eq!(body["error"]["field"], "sumocfg", "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("fcd-output"),
        "{body}"
    );
    let (status, body) = refused(sumocfg(ROUTE_FILES, "").replace("0.05", "0.1"), json!({})).await;
    assert_eq!(status, 422, "{body}");
    assert!(
        body["error"]["message"].as_str().unwrap().contains("step"),
        "{body}"
    );
    let (status, body) = refused(
        sumocfg(ROUTE_FILES, ""),
        json!({"stray.rou.xml": "<routes/>"}),
    )
    .await;
    assert_eq!(status, 422, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("stray.rou.xml"),
        "{body}"
    );
    let (status, body) = post(json!({"sumocfg": api_scenario(scenario.path(), &sumocfg(ROUTE_FILES, "")), "ego": "nobody"})).await;
    assert_eq!(status, 422, "{body}");
    assert_eq!(body["error"]["field"], "ego", "{body}");
}

#[test]
fn a_scenario_is_a_seed_family_for_the_report() {
    let scenario = tempfile::tempdir().unwrap();
    let cfg = scenario_folder(scenario.path());
    let out = tempfile::tempdir().unwrap();
    let o = lcsim(
        &[
            "report",
            "--sumocfg",
            cfg.to_str().unwrap(),
            "--ego",
            "ego",
            "--seeds",
            "0..2",
            "--duration",
            "8",
            "--out",
            out.path().to_str().unwrap(),
        ],
        out.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap())
            .unwrap();
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{report}");
    for r in runs {
        assert!(r["error"].is_null(), "{r}");
    }
    // SUMO's seed is what varies: the two runs see different traffic.
    assert_ne!(runs[0]["summary"], runs[1]["summary"]);
}

/// The departure times of the background flow's vehicles, from the run's FCD output.
fn departures(run: &Path) -> Vec<f64> {
    let fcd = std::fs::read_to_string(run.join("fcd.xml")).unwrap();
    let mut first: BTreeMap<u32, f64> = BTreeMap::new();
    let mut time = 0.0;
    for line in fcd.lines() {
        let line = line.trim();
        if line.starts_with("<timestep") {
            time = attr(line, "time");
        } else if let Some(rest) = line.strip_prefix("<vehicle id=\"bg.") {
            let n: u32 = rest.split('"').next().unwrap().parse().unwrap();
            first.entry(n).or_insert(time);
        }
    }
    first.into_values().collect()
}

/// Standard deviation of the times between consecutive departures (s).
fn headway_spread(departures: &[f64]) -> f64 {
    let h: Vec<f64> = departures.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = h.iter().sum::<f64>() / h.len() as f64;
    (h.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / h.len() as f64).sqrt()
}

#[test]
fn a_flow_can_depart_at_random_so_that_the_seed_varies_it() {
    let scenario = tempfile::tempdir().unwrap();
    let cfg = scenario_folder(scenario.path());
    let work = tempfile::tempdir().unwrap();
    let run = |seed: &str, random: bool| {
        let out = work.path().join(format!("{seed}-{random}"));
        let mut args = vec![
            "run",
            "--sumocfg",
            cfg.to_str().unwrap(),
            "--ego",
            "ego",
            "--seed",
            seed,
            "--duration",
            "2",
            "--out",
            out.to_str().unwrap(),
        ];
        if random {
            args.extend(["--random-departures", "bg"]);
        }
        let o = lcsim(&args, work.path());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    // 1500 veh/h: one car every 2.4 s, whatever the seed.
    let even = departures(&run("1", false));
    assert!(even.len() > 20, "{even:?}");
    assert!(headway_spread(&even) < 0.5, "{even:?}");
    // At random: the same rate, Poisson headways, a different draw per seed.
    let one = run("1", true);
    let flows = std::fs::read_to_string(one.join("scenario/demand/background.rou.xml")).unwrap();
    assert!(flows.contains("period=\"exp(0.416666667)\""), "{flows}");
    let (a, b) = (departures(&one), departures(&run("2", true)));
    assert!(headway_spread(&a) > 1.0, "{a:?}");
    assert_ne!(a, b);
    // An id that is not a flow of the scenario is refused, naming the field.
    let o = lcsim(
        &[
            "run",
            "--sumocfg",
            cfg.to_str().unwrap(),
            "--ego",
            "ego",
            "--random-departures",
            "nope",
        ],
        work.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--random-departures") && err.contains("\"nope\""),
        "{err}"
    );
}
