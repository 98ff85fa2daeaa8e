//! What a client gets from the real binary: `lcsim serve --workers 2` with default settings
//! otherwise, spoken to over HTTP on 127.0.0.1 as any client would.
//!
//! `cargo bench --bench serve_throughput -- --bench [--runs N] [--no-large]`, which builds
//! and spawns `target/release/lcsim`:
//! 1. POST N (120) paper-medium SUMO runs at once, wait for all, then N constant-speed
//!    (`"world": "kinematic"`) runs: runs per minute of each, from the first POST to the
//!    last run's end, and GET /api/health p50/p99 sampled every 20 ms during each load;
//!    the peak memory of the server (VmHWM of its process) and of its SUMO workers.
//! 2. On a fresh server, the largest run it accepts with heavy traffic: 600 simulated
//!    seconds (`world::MAX_DURATION_S`) on a 12 km two-lane motorway (built with the
//!    venv's netconvert) with 50 vehicles (the ego and 49 others); wall time, trace size
//!    and the same peak memory figures, before and after streaming its trace.
//!
//! Without `--bench` (as `cargo test --all-targets` runs it) it does a smoke run: 2 runs
//! of each world and a 5 s run of the large scenario. Prints figures; asserts only that
//! every run succeeded, never a timing.

mod support;
use futures_util::future::join_all;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use support::{arg, flag, percentile};

/// Period of the GET /api/health sampler during a load.
const HEALTH_PERIOD: Duration = Duration::from_millis(20);
/// Period of the memory sampler (VmRSS of the server and its workers).
const RSS_PERIOD: Duration = Duration::from_millis(50);
/// Vehicles in the large run, the ego included.
const LARGE_VEHICLES: usize = 50;
/// Simulated seconds of the large run: the server's limit.
const LARGE_DURATION_S: f64 = 600.0;

/// A `/proc/PID/status` field in kB (VmHWM: peak resident set; VmRSS: now).
fn status_kb(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Pids of the processes whose parent is `pid` (the server's SUMO workers).
fn children(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Some(child) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after its ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push(child);
        }
    }
    out
}

/// Peak memory of a server and its workers, as far as it has been sampled.
#[derive(Default, Clone)]
struct Memory {
    /// VmHWM of the server process (kB): exact, since its start.
    server_hwm_kb: u64,
    /// The largest VmHWM seen of each worker pid (kB).
    worker_hwm_kb: std::collections::BTreeMap<u32, u64>,
    /// The largest sum of VmRSS of the server and its workers seen by the sampler (kB).
    total_rss_peak_kb: u64,
}

impl Memory {
    fn sample(&mut self, server: u32) {
        let mut total = status_kb(server, "VmRSS:").unwrap_or(0);
        self.server_hwm_kb = self
            .server_hwm_kb
            .max(status_kb(server, "VmHWM:").unwrap_or(0));
        for w in children(server) {
            total += status_kb(w, "VmRSS:").unwrap_or(0);
            if let Some(hwm) = status_kb(w, "VmHWM:") {
                let e = self.worker_hwm_kb.entry(w).or_insert(0);
                *e = (*e).max(hwm);
            }
        }
        self.total_rss_peak_kb = self.total_rss_peak_kb.max(total);
    }

    fn report(&self, what: &str) {
        let workers: u64 = self.worker_hwm_kb.values().sum();
        println!(
            "  peak memory, {what}: server VmHWM {:.0} MB; workers' VmHWM {:.0} MB summed over \
             {} worker(s) ({}); server + workers VmRSS sampled peak {:.0} MB",
            self.server_hwm_kb as f64 / 1024.0,
            workers as f64 / 1024.0,
            self.worker_hwm_kb.len(),
            self.worker_hwm_kb
                .values()
                .map(|k| format!("{:.0}", *k as f64 / 1024.0))
                .collect::<Vec<_>>()
                .join(" + "),
            self.total_rss_peak_kb as f64 / 1024.0
        );
    }
}

/// `lcsim serve --workers 2 --addr 127.0.0.1:PORT --db DB`, defaults otherwise.
struct Server {
    child: Child,
    base: String,
    memory: Arc<std::sync::Mutex<Memory>>,
    stop: Arc<AtomicBool>,
    sampler: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    fn start(exe: &Path, db: &Path) -> Server {
        // A free port: bound and released (the server binds it right after).
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let addr = format!("127.0.0.1:{port}");
        let mut child = Command::new(exe)
            .args(["serve", "--workers", "2", "--addr", &addr, "--db"])
            .arg(db)
            .env("RUST_LOG", "warn")
            .env_remove("LCSIM_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start lcsim serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert!(line.starts_with("lcsim serving on"), "{line:?}");
        let memory = Arc::new(std::sync::Mutex::new(Memory::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let sampler = {
            let (memory, stop, pid) = (memory.clone(), stop.clone(), child.id());
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    memory.lock().unwrap().sample(pid);
                    std::thread::sleep(RSS_PERIOD);
                }
            })
        };
        Server {
            child,
            base: format!("http://{addr}"),
            memory,
            stop,
            sampler: Some(sampler),
        }
    }

    fn memory(&self) -> Memory {
        let mut m = self.memory.lock().unwrap();
        m.sample(self.child.id());
        m.clone()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(s) = self.sampler.take() {
            let _ = s.join();
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// GET /api/health every HEALTH_PERIOD until `stop`; the latencies (ms).
async fn sample_health(http: reqwest::Client, base: String, stop: Arc<AtomicBool>) -> Vec<f64> {
    let mut out = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let t = Instant::now();
        let res = http.get(format!("{base}/api/health")).send().await.unwrap();
        assert!(res.status().is_success());
        let _ = res.bytes().await.unwrap();
        out.push(t.elapsed().as_secs_f64() * 1e3);
        tokio::time::sleep(HEALTH_PERIOD).await;
    }
    out
}

async fn get_json(http: &reqwest::Client, url: String) -> Value {
    http.get(url).send().await.unwrap().json().await.unwrap()
}

/// POST `n` copies of `body` (seeds 0..n) at once, wait until every one has finished;
/// runs per minute, health latencies (ms), the run ids.
async fn load(
    http: &reqwest::Client,
    base: &str,
    body: &Value,
    n: usize,
) -> (f64, Vec<f64>, Vec<String>) {
    let stop = Arc::new(AtomicBool::new(false));
    let sampler = tokio::spawn(sample_health(http.clone(), base.to_string(), stop.clone()));
    let started = Instant::now();
    let posts = (0..n).map(|seed| {
        let mut body = body.clone();
        body["seed"] = json!(seed);
        let req = http.post(format!("{base}/api/runs")).json(&body).send();
        async move {
            let res = req.await.unwrap();
            assert_eq!(res.status().as_u16(), 202, "{:?}", res.text().await);
            let v: Value = res.json().await.unwrap();
            v["id"].as_str().unwrap().to_string()
        }
    });
    let ids: Vec<String> = join_all(posts).await;
    loop {
        let h = get_json(http, format!("{base}/api/health")).await;
        if h["runs"]["queued"] == 0 && h["runs"]["running"] == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let elapsed = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let mut health = sampler.await.unwrap();
    health.sort_by(f64::total_cmp);
    for id in &ids {
        let run = get_json(http, format!("{base}/api/runs/{id}")).await;
        assert_eq!(run["status"], "succeeded", "{run}");
    }
    (n as f64 / elapsed * 60.0, health, ids)
}

/// POST one run, wait for it, then the next, `n` times: runs per minute of a client that
/// waits for each run (one slot busy at a time).
async fn one_at_a_time(http: &reqwest::Client, base: &str, body: &Value, n: usize) -> f64 {
    let started = Instant::now();
    for seed in 0..n {
        let mut body = body.clone();
        body["seed"] = json!(seed);
        let res = http
            .post(format!("{base}/api/runs"))
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(res.status().as_u16(), 202);
        let id = res.json::<Value>().await.unwrap()["id"]
            .as_str()
            .unwrap()
            .to_string();
        loop {
            let run = get_json(http, format!("{base}/api/runs/{id}")).await;
            match run["status"].as_str().unwrap() {
                "queued" | "running" => tokio::time::sleep(Duration::from_millis(5)).await,
                "succeeded" => break,
                other => panic!("{other}: {run}"),
            }
        }
    }
    n as f64 / started.elapsed().as_secs_f64() * 60.0
}

/// A straight two-lane motorway of 12 km, long enough for 600 s at up to 19 m/s, drawn as
/// the built-in networks are (nodes on y = 0, netconvert's defaults); built with the venv's
/// netconvert.
fn long_net(dir: &Path) -> String {
    let netconvert = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/netconvert");
    std::fs::write(
        dir.join("long.nod.xml"),
        r#"<nodes>
    <node id="n0" x="-200.0" y="0.0" type="priority"/>
    <node id="n1" x="5800.0" y="0.0" type="priority"/>
    <node id="n2" x="11800.0" y="0.0" type="priority"/>
</nodes>
"#,
    )
    .unwrap();
    std::fs::write(
        dir.join("long.edg.xml"),
        r#"<edges>
    <edge id="e0" from="n0" to="n1" numLanes="2" speed="33.33" width="3.5"/>
    <edge id="e1" from="n1" to="n2" numLanes="2" speed="33.33" width="3.5"/>
</edges>
"#,
    )
    .unwrap();
    let out = dir.join("long.net.xml");
    let status = Command::new(&netconvert)
        .arg("--node-files")
        .arg(dir.join("long.nod.xml"))
        .arg("--edge-files")
        .arg(dir.join("long.edg.xml"))
        .arg("--output-file")
        .arg(&out)
        .args(["--no-turnarounds", "true"])
        .stdout(Stdio::null())
        .status()
        .unwrap_or_else(|e| panic!("{}: {e} (run `make setup`)", netconvert.display()));
    assert!(status.success(), "netconvert failed");
    std::fs::read_to_string(out).unwrap()
}

/// The ego at 13 m/s in lane 0 and LARGE_VEHICLES - 1 others: half in lane 0 (behind at
/// 12 m/s, ahead at 13 m/s), half in the left lane at 14 m/s, 30-40 m apart.
fn crowded_routes() -> String {
    let mut r = String::from(
        "<routes>\n    <route id=\"motorway\" edges=\"e0 e1\"/>\n    \
         <vType id=\"car\" length=\"4.5\" width=\"1.8\" speedDev=\"0\" sigma=\"0\"/>\n",
    );
    let others = LARGE_VEHICLES - 1;
    let mut vehicles = vec![("ego".to_string(), 0, 202.25, 13.0)];
    let left = others / 2;
    for k in 0..left {
        vehicles.push((format!("left{k}"), 1, 20.0 + 40.0 * k as f64, 14.0));
    }
    let behind = (others - left) / 2;
    for k in 0..behind {
        vehicles.push((format!("behind{k}"), 0, 160.0 - 30.0 * k as f64 / 2.0, 12.0));
    }
    for k in 0..others - left - behind {
        vehicles.push((format!("ahead{k}"), 0, 250.0 + 35.0 * k as f64, 13.0));
    }
    vehicles.sort_by(|a, b| a.2.total_cmp(&b.2));
    for (id, lane, pos, speed) in vehicles {
        r.push_str(&format!(
            "    <vehicle id=\"{id}\" type=\"car\" route=\"motorway\" depart=\"0\" departLane=\"{lane}\" \
             departPos=\"{pos:.2}\" departSpeed=\"{speed:.1}\" insertionChecks=\"none\"/>\n"
        ));
    }
    r.push_str("</routes>\n");
    r
}

/// The 1-minute load average, to judge the figures by (other work on the machine).
fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(String::from))
        .unwrap_or_default()
}

#[tokio::main]
async fn main() {
    let full = flag("--bench");
    let n = if full { arg("--runs", 120) } else { 2 };
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_lcsim"));
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines().find_map(|l| {
                l.strip_prefix("model name")
                    .map(|m| m.trim_start_matches([' ', '\t', ':']).to_string())
            })
        })
        .unwrap_or_default();
    println!(
        "serve_throughput: {} serve --workers 2 (defaults otherwise), {cpus} CPUs ({model}), {n} runs per world{}",
        exe.display(),
        if full { "" } else { " (smoke run; pass --bench)" }
    );
    let http = reqwest::Client::builder()
        .timeout(Duration::from_secs(600))
        .build()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();

    {
        let server = Server::start(&exe, &dir.path().join("load.sqlite"));
        for (world, body) in [
            ("SUMO", json!({"scenario": "paper-medium", "world": "sumo"})),
            (
                "constant-speed",
                json!({"scenario": "paper-medium", "world": "kinematic"}),
            ),
        ] {
            let load_before = loadavg();
            let (per_min, health, _) = load(&http, &server.base, &body, n).await;
            println!(
                "  {world}: {n} paper-medium runs (20 s, 400 steps) at {:.1} runs/min; GET /api/health \
                 during the load p50 {:.2} ms, p99 {:.2} ms ({} samples); load average {load_before} \
                 before, {} after",
                per_min,
                percentile(&health, 0.5),
                percentile(&health, 0.99),
                health.len(),
                loadavg()
            );
        }
        server
            .memory()
            .report(&format!("{} runs (SUMO then constant-speed)", 2 * n));
        let m = (n / 6).max(1);
        for (world, body) in [
            ("SUMO", json!({"scenario": "paper-medium", "world": "sumo"})),
            (
                "constant-speed",
                json!({"scenario": "paper-medium", "world": "kinematic"}),
            ),
        ] {
            println!(
                "  {world}, one at a time (POST, wait for its end, next; polled every 5 ms): {m} runs at {:.1} runs/min",
                one_at_a_time(&http, &server.base, &body, m).await
            );
        }
    }

    if flag("--no-large") {
        return;
    }
    let duration = if full { LARGE_DURATION_S } else { 5.0 };
    let server = Server::start(&exe, &dir.path().join("large.sqlite"));
    let before = server.memory();
    let net = long_net(dir.path());
    let routes = crowded_routes();
    let body = json!({"net": net, "routes": routes, "ego": "ego", "world": "sumo", "duration_s": duration});
    let started = Instant::now();
    let (_, _, ids) = load(&http, &server.base, &body, 1).await;
    let wall = started.elapsed().as_secs_f64();
    let run = get_json(&http, format!("{}/api/runs/{}", server.base, ids[0])).await;
    let after_run = server.memory();
    let trace = http
        .get(format!("{}/api/runs/{}/trace", server.base, ids[0]))
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let parsed: Value = serde_json::from_slice(&trace).expect("the trace is JSON");
    let steps = parsed.as_array().map_or(0, |a| a.len());
    let last_t = parsed[steps.saturating_sub(1)]["t"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let others = parsed[0]["others"].as_array().map_or(0, |a| a.len());
    drop(parsed);
    println!(
        "  large run: {duration} s, {LARGE_VEHICLES} vehicles on a 12 km road ({} + {} bytes of SUMO files): \
         {:.1} s wall, {steps} steps (last at t = {last_t:.2} s, {others} others at the first), \
         {} collisions, trace {:.1} MB of JSON",
        net.len(),
        routes.len(),
        wall,
        run["summary"]["collisions"],
        trace.len() as f64 / 1e6
    );
    println!(
        "  server at rest before it: VmHWM {:.0} MB",
        before.server_hwm_kb as f64 / 1024.0
    );
    after_run.report("the large run");
    server
        .memory()
        .report("the large run, after GET /trace streamed it");
}
