#![cfg(feature = "sumo")]
//! Shared set-up of the SUMO tests: real worker processes (this crate's `lcsim` binary)
//! running the venv's libsumo, found relative to CARGO_MANIFEST_DIR.
#![allow(dead_code)]

use lcsim::params::Params;
use lcsim::record::TraceStep;
use lcsim::sumo::{Pool, PoolConfig};
use lcsim::world::{DriverSpec, RunSpec, Scenario};
use std::path::{Path, PathBuf};

pub fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn venv_python() -> PathBuf {
    manifest_dir().join(".venv/bin/python")
}

/// A program of the project's venv (`make setup` installs them); the test fails naming it
/// when it is missing.
pub fn venv_tool(name: &str) -> PathBuf {
    let path = manifest_dir().join(".venv/bin").join(name);
    assert!(
        path.exists(),
        "{} is missing: run `make setup`",
        path.display()
    );
    path
}

/// Runs `script` with the venv's Python (sumolib is there) on `args` and parses what it
/// prints as JSON; the test fails with Python's stderr if the script does.
pub fn python_json<T: serde::de::DeserializeOwned>(
    script: &str,
    args: impl IntoIterator<Item = impl AsRef<std::ffi::OsStr>>,
) -> T {
    let output = std::process::Command::new(venv_python())
        .args(["-c", script])
        .args(args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

pub fn pool(size: usize) -> Pool {
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), size);
    cfg.python = Some(venv_python());
    Pool::new(cfg)
}

pub fn spec(scenario: Scenario, driver: DriverSpec, duration_s: f64) -> RunSpec {
    RunSpec {
        scenario,
        driver,
        seed: 1,
        duration_s,
        params: Params::default(),
        fleet: Vec::new(),
        penetration: 0.0,
        fleet_aggressiveness: None,
        threads: 0,
        fleet_summaries_only: false,
        fcd_export: Default::default(),
    }
}

/// The bumper-to-bumper gap along x from the ego to vehicle `id` at this step, computed
/// from the recorded rectangles (independently of the pilot's own neighbour search).
pub fn gap_to(step: &TraceStep, id: &str) -> f64 {
    let other = step.others.iter().find(|o| o.id == id).unwrap();
    step.ego.footprint().longitudinal_gap(&other.footprint())
}

/// A `lcsim worker` process spoken to over its protocol, as the pool does, for tests that
/// need to hand it a job directly.
pub struct WorkerProcess {
    child: std::process::Child,
    input: std::io::BufWriter<std::process::ChildStdin>,
    output: std::io::BufReader<std::process::ChildStdout>,
    line: String,
    stderr_path: PathBuf,
}

impl WorkerProcess {
    /// Spawn `cmd` (a `lcsim worker` command with its environment) with its stderr in
    /// `stderr_path`; returns it with its first message (Ready, if it started).
    pub fn start(
        mut cmd: std::process::Command,
        stderr_path: &Path,
    ) -> (Self, Result<lcsim::sumo::protocol::Reply, String>) {
        use std::process::Stdio;
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(stderr_path).unwrap())
            .spawn()
            .unwrap();
        let mut worker = WorkerProcess {
            input: std::io::BufWriter::new(child.stdin.take().unwrap()),
            output: std::io::BufReader::new(child.stdout.take().unwrap()),
            child,
            line: String::new(),
            stderr_path: stderr_path.to_path_buf(),
        };
        let ready = worker.read();
        (worker, ready)
    }

    fn read(&mut self) -> Result<lcsim::sumo::protocol::Reply, String> {
        lcsim::sumo::protocol::read_message(&mut self.output, &mut self.line)
            .map_err(|e| format!("{e:?}"))
    }

    /// What the worker printed so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    /// Send `job` and return the worker's final reply (progress messages skipped).
    pub fn run(
        &mut self,
        job: lcsim::sumo::scenario::PreparedRun,
    ) -> Result<lcsim::sumo::protocol::Reply, String> {
        use lcsim::sumo::protocol::{write_message, Reply, Request};
        write_message(&mut self.input, &Request::Run(Box::new(job))).unwrap();
        loop {
            match self.read() {
                Ok(Reply::Progress(_)) => continue,
                other => return other,
            }
        }
    }

    /// Ask the worker to exit and wait for it; whether it exited cleanly.
    pub fn shutdown(mut self) -> bool {
        use lcsim::sumo::protocol::{write_message, Request};
        let _ = write_message(&mut self.input, &Request::Shutdown);
        self.child.wait().is_ok_and(|s| s.success())
    }
}

/// netconvert `nodes` + `edges` (plain XML bodies) in `dir` into a network; its contents.
pub fn netconvert(dir: &Path, name: &str, nodes: &str, edges: &str) -> String {
    let nod = dir.join(format!("{name}.nod.xml"));
    let edg = dir.join(format!("{name}.edg.xml"));
    let net = dir.join(format!("{name}.net.xml"));
    std::fs::write(&nod, format!("<nodes>\n{nodes}</nodes>\n")).unwrap();
    std::fs::write(&edg, format!("<edges>\n{edges}</edges>\n")).unwrap();
    run_netconvert(
        &[
            "--node-files".as_ref(),
            nod.as_os_str(),
            "--edge-files".as_ref(),
            edg.as_os_str(),
        ],
        &net,
    )
}

/// netconvert an OpenStreetMap file as users import a motorway (`--ramps.guess`,
/// `--geometry.remove`, `--junctions.join`) into `dir`; the network's contents.
pub fn netconvert_osm(dir: &Path, osm: &Path) -> String {
    let net = dir.join("osm.net.xml");
    let mut args: Vec<&std::ffi::OsStr> = vec!["--osm-files".as_ref(), osm.as_os_str()];
    for a in [
        "--ramps.guess",
        "true",
        "--geometry.remove",
        "true",
        "--junctions.join",
        "true",
    ] {
        args.push(a.as_ref());
    }
    run_netconvert(&args, &net)
}

/// The venv's netconvert with `args` writing `net`; its contents (the test fails with
/// netconvert's stderr if it does).
fn run_netconvert(args: &[&std::ffi::OsStr], net: &Path) -> String {
    let out = std::process::Command::new(venv_python().parent().unwrap().join("netconvert"))
        .args(args)
        .arg("-o")
        .arg(net)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "netconvert: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(net).unwrap()
}

/// A two-lane road that bends: 100 m along +x, a left quarter circle of radius 300 m, 300 m
/// along +y (netconvert's defaults: 3.2 m lanes to the right of the edge line). The route
/// starts on the bend with the ego (`ego`, 18 m/s) behind a slower car (11 m/s) in the
/// right lane, so the pilot changes lanes on the bend. (net, routes) contents.
pub fn bend_road(dir: &Path) -> (String, String) {
    let r = 300.0_f64;
    let arc: Vec<String> = (0..=45)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / 45.0;
            format!("{:.3},{:.3}", 100.0 + r * a.sin(), r - r * a.cos())
        })
        .collect();
    let nodes = "    <node id=\"n0\" x=\"0\" y=\"0\"/>\n    <node id=\"n1\" x=\"100\" y=\"0\"/>\n    <node id=\"n2\" x=\"400\" y=\"300\"/>\n    <node id=\"n3\" x=\"400\" y=\"600\"/>\n";
    let edges = format!(
        "    <edge id=\"e0\" from=\"n0\" to=\"n1\" numLanes=\"2\" speed=\"33.33\"/>\n    <edge id=\"e1\" from=\"n1\" to=\"n2\" numLanes=\"2\" speed=\"33.33\" shape=\"{}\"/>\n    <edge id=\"e2\" from=\"n2\" to=\"n3\" numLanes=\"2\" speed=\"33.33\"/>\n",
        arc.join(" ")
    );
    let net = netconvert(dir, "bend", nodes, &edges);
    let mut routes = "<routes>\n    <route id=\"r\" edges=\"e1 e2\"/>\n".to_string();
    for (id, pos, speed) in [("ego", 30.0, 18.0), ("slow", 75.0, 11.0)] {
        routes += &format!(
            "    <vType id=\"{id}_t\" length=\"4.5\" width=\"1.8\" desiredMaxSpeed=\"{speed}\" speedDev=\"0\" sigma=\"0\"/>\n    <vehicle id=\"{id}\" type=\"{id}_t\" route=\"r\" depart=\"0\" departLane=\"0\" departPos=\"{pos}\" departSpeed=\"{speed}\" insertionChecks=\"none\"/>\n"
        );
    }
    (net, routes + "</routes>\n")
}

/// Reads SUMO's FCD output (`fcd`, streamed with Python's ElementTree: sumolib's reader
/// takes ten times as long on a motorway's 12 MB) and lists, at every timestep, the
/// vehicles whose rectangle overlaps the ego's (`ego`; every vehicle `length` x `width`,
/// placed by its front bumper and navigational angle): a separating-axis test written
/// here, not lcsim's geometry. Only vehicles whose front bumper is within 50 m of the
/// ego's are passed on (none farther can touch it). Returns (time, id) of each overlap.
pub fn fcd_ego_overlaps(fcd: &Path, ego: &str, length: f64, width: f64) -> Vec<(f64, String)> {
    let script = r#"
import json, math, sys
import xml.etree.ElementTree as ET
out = []
for _, el in ET.iterparse(sys.argv[1], events=("end",)):
    if el.tag != "timestep":
        continue
    vs = [[v.get("id"), float(v.get("x")), float(v.get("y")), float(v.get("angle"))]
          for v in el.iter("vehicle")]
    e = [v for v in vs if v[0] == sys.argv[2]]
    if e:
        near = [v for v in vs if math.hypot(v[1] - e[0][1], v[2] - e[0][2]) < 50.0]
        out.append([float(el.get("time")), near])
    elif vs:
        out.append([float(el.get("time")), []])
    el.clear()
print(json.dumps(out))
"#;
    /// (time, [(id, x, y, angle)]) per FCD timestep.
    type FcdStep = (f64, Vec<(String, f64, f64, f64)>);
    let steps: Vec<FcdStep> = python_json(script, [fcd.as_os_str(), std::ffi::OsStr::new(ego)]);
    assert!(!steps.is_empty(), "{} has no timestep", fcd.display());
    let (hl, hw) = (0.5 * length, 0.5 * width);
    let corners = |x: f64, y: f64, angle: f64| -> [[f64; 2]; 4] {
        let yaw = (90.0 - angle).to_radians();
        let (c, s) = (yaw.cos(), yaw.sin());
        let (cx, cy) = (x - hl * c, y - hl * s);
        [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
            .map(|(a, b)| [cx + a * c - b * s, cy + a * s + b * c])
    };
    let separated = |p: &[[f64; 2]; 4], q: &[[f64; 2]; 4]| {
        [p, q].iter().any(|poly| {
            (0..4).any(|i| {
                let (a, b) = (poly[i], poly[(i + 1) % 4]);
                let axis = [b[1] - a[1], a[0] - b[0]];
                let proj = |r: &[[f64; 2]; 4]| {
                    r.iter()
                        .map(|v| v[0] * axis[0] + v[1] * axis[1])
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| {
                            (lo.min(d), hi.max(d))
                        })
                };
                let (p0, p1) = proj(p);
                let (q0, q1) = proj(q);
                p1 <= q0 || q1 <= p0
            })
        })
    };
    let mut overlaps = Vec::new();
    for (t, vehicles) in &steps {
        let Some(e) = vehicles.iter().find(|v| v.0 == ego) else {
            continue;
        };
        let e = corners(e.1, e.2, e.3);
        for v in vehicles.iter().filter(|v| v.0 != ego) {
            if !separated(&e, &corners(v.1, v.2, v.3)) {
                overlaps.push((*t, v.0.clone()));
            }
        }
    }
    overlaps
}

/// A trace as JSON with the wall times taken out: what must not depend on the machine or
/// the number of threads.
pub fn without_wall_times(trace: &[TraceStep]) -> String {
    let mut trace = trace.to_vec();
    for s in &mut trace {
        s.step_time_us = 0.0;
    }
    serde_json::to_string(&trace).unwrap()
}

/// Two runs recorded the same: the ego's trace and every fleet ego's, in the same order,
/// wall times aside.
pub fn assert_same_records(one: &lcsim::sumo::SumoOutcome, two: &lcsim::sumo::SumoOutcome) {
    assert_eq!(
        without_wall_times(&one.outcome.trace),
        without_wall_times(&two.outcome.trace)
    );
    assert_eq!(two.outcome.fleet.len(), one.outcome.fleet.len());
    for (x, y) in one.outcome.fleet.iter().zip(&two.outcome.fleet) {
        assert_eq!(x.id, y.id);
        assert_eq!(
            without_wall_times(&x.trace),
            without_wall_times(&y.trace),
            "{}",
            x.id
        );
    }
}
