//! Shared helpers of the server tests: an in-process app, a real socket, the real binary,
//! and a gated executor that holds a real run at its first step until the test lets go.
#![allow(dead_code)]

use axum::body::Body;
use axum::http::{header, Method, Request, StatusCode};
use axum::Router;
use lcsim::engine::{LcsimExecutor, RunExecutor, RunFailure, ScenarioInfo};
use lcsim::record::Progress;
use lcsim::run::{Run, RunOutcome};
use lcsim::server::{AppState, ServerConfig};
use lcsim::world::InvalidRun;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;
use tower::ServiceExt;

pub fn config(dir: &tempfile::TempDir, workers: usize, queue_limit: usize) -> ServerConfig {
    let mut c = ServerConfig::new(dir.path().join("lcsim.sqlite"));
    c.workers = workers;
    c.queue_limit = queue_limit;
    c
}

pub fn app_with(executor: Arc<dyn RunExecutor>, config: &ServerConfig) -> (AppState, Router) {
    let state = AppState::new(executor, config).expect("app state");
    let router = lcsim::server::router(state.clone());
    (state, router)
}

/// The server's real executor: SUMO runs on worker processes of this crate's `lcsim`
/// binary with the venv's libsumo, constant-speed runs in-process.
pub fn executor() -> LcsimExecutor {
    let mut pool = lcsim::sumo::PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), 2);
    pool.python = Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"));
    let runs = std::env::temp_dir().join(format!("lcsim-test-runs-{}", std::process::id()));
    LcsimExecutor::new(Some(Arc::new(lcsim::sumo::Pool::new(pool))), runs)
}

pub fn app(config: &ServerConfig) -> (AppState, Router) {
    app_with(Arc::new(executor()), config)
}

/// Send one request in-process; returns status, headers and the body as JSON (or as a
/// JSON string when it is not JSON).
pub async fn call(
    router: &Router,
    method: Method,
    uri: &str,
    body: Option<Value>,
    token: Option<&str>,
) -> (StatusCode, axum::http::HeaderMap, Value) {
    let mut req = Request::builder().method(method).uri(uri);
    if let Some(t) = token {
        req = req.header(header::AUTHORIZATION, format!("Bearer {t}"));
    }
    let req = match body {
        Some(b) => req
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(b.to_string())),
        None => req.body(Body::empty()),
    }
    .unwrap();
    raw(router, req).await
}

pub async fn raw(
    router: &Router,
    req: Request<Body>,
) -> (StatusCode, axum::http::HeaderMap, Value) {
    let res = router.clone().oneshot(req).await.unwrap();
    let status = res.status();
    let headers = res.headers().clone();
    let bytes = axum::body::to_bytes(res.into_body(), usize::MAX)
        .await
        .unwrap();
    let value = serde_json::from_slice(&bytes)
        .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into_owned()));
    (status, headers, value)
}

pub fn is_final(status: &str) -> bool {
    !matches!(status, "queued" | "running")
}

/// Poll `GET /api/runs/{id}` until the run is final (bounded: 20 min of polls).
pub async fn wait_final(router: &Router, id: &str, token: Option<&str>) -> Value {
    for _ in 0..60_000 {
        let (status, _, body) =
            call(router, Method::GET, &format!("/api/runs/{id}"), None, token).await;
        assert_eq!(status, StatusCode::OK, "{body}");
        if is_final(body["status"].as_str().unwrap()) {
            return body;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("run {id} never finished");
}

/// Serve `router` on 127.0.0.1:0; returns the address.
pub async fn serve_on_socket(router: Router) -> SocketAddr {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        axum::serve(listener, router).await.unwrap();
    });
    addr
}

/// A gate a test opens.
#[derive(Clone, Default)]
pub struct Gate(Arc<(Mutex<bool>, Condvar)>);

impl Gate {
    pub fn open(&self) {
        *self.0 .0.lock().unwrap() = true;
        self.0 .1.notify_all();
    }
    /// Wait until open or `cancel` is set (checked every 10 ms).
    fn wait(&self, cancel: &AtomicBool) {
        let mut open = self.0 .0.lock().unwrap();
        while !*open && !cancel.load(Ordering::Relaxed) {
            open = self
                .0
                 .1
                .wait_timeout(open, Duration::from_millis(10))
                .unwrap()
                .0;
        }
    }
}

/// The real executor, held at its first step until the gate opens: lets a
/// test see a run `running` (or fill the queue) without relying on timing.
pub struct GatedExecutor {
    pub inner: LcsimExecutor,
    pub gate: Gate,
}

impl RunExecutor for GatedExecutor {
    fn scenarios(&self) -> Vec<ScenarioInfo> {
        self.inner.scenarios()
    }
    fn validate(&self, spec: &Run) -> Result<(), InvalidRun> {
        self.inner.validate(spec)
    }
    fn execute(
        &self,
        spec: &Run,
        progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure> {
        let mut first = true;
        let gate = self.gate.clone();
        self.inner.execute(
            spec,
            &mut |p| {
                progress(p);
                if first {
                    first = false;
                    gate.wait(cancel);
                }
            },
            cancel,
        )
    }
}

pub fn gated() -> (Arc<GatedExecutor>, Gate) {
    let gate = Gate::default();
    (
        Arc::new(GatedExecutor {
            inner: executor(),
            gate: gate.clone(),
        }),
        gate,
    )
}

/// The real `lcsim serve` binary on a free loopback port.
pub struct ServerProcess {
    pub child: Child,
    pub addr: SocketAddr,
    pub base: String,
}

impl ServerProcess {
    pub fn start(db: &std::path::Path, extra: &[&str]) -> ServerProcess {
        let mut child = Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .args(["serve", "--addr", "127.0.0.1:0", "--db"])
            .arg(db)
            .args(extra)
            .env("RUST_LOG", "warn")
            .env_remove("LCSIM_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start lcsim serve");
        let stdout = child.stdout.take().unwrap();
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).unwrap();
        let url = line
            .trim()
            .strip_prefix("lcsim serving on http://")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"));
        let addr: SocketAddr = url.trim_end_matches("/api").parse().unwrap();
        ServerProcess {
            child,
            addr,
            base: format!("http://{addr}"),
        }
    }

    /// SIGKILL, no chance to clean up.
    pub fn kill9(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// Resident set size of the process (kB), from /proc.
    pub fn rss_kb(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap()
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A blocking-free reqwest client for the socket tests.
pub fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .unwrap()
}

/// Poll a run over HTTP until final (bounded).
pub async fn http_wait_final(client: &reqwest::Client, base: &str, id: &str) -> Value {
    for _ in 0..60_000 {
        let body: Value = client
            .get(format!("{base}/api/runs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if is_final(body["status"].as_str().unwrap()) {
            return body;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("run {id} never finished");
}

/// The built-in two-lane road (edges of 600, 600 and 800 m), for the fleet runs.
pub const TWO_LANE_NET: &str = include_str!("../../sumo_networks/two_lane.net.xml");

/// A route file of two egos on the two-lane road, close enough to be drawn together: ego
/// `a` at 25 m/s in the right lane 40 m behind `a_slow` at 18 m/s, and fleet ego `b` at
/// 25 m/s in the left lane 15 m ahead of `a` (each vehicle its own vType: 4.5 m x 1.8 m,
/// no speed deviation, sigma 0).
pub fn fleet_routes() -> String {
    let vehicles = [
        ("a", 0, 100.0, 25.0),
        ("b", 1, 115.0, 25.0),
        ("a_slow", 0, 140.0, 18.0),
    ];
    let mut out = "<routes>\n    <route id=\"r\" edges=\"e0 e1 e2\"/>\n".to_string();
    for (id, _, _, speed) in &vehicles {
        out += &format!(
            "    <vType id=\"{id}_t\" length=\"4.5\" width=\"1.8\" desiredMaxSpeed=\"{speed}\" speedDev=\"0\" sigma=\"0\"/>\n"
        );
    }
    for (id, lane, pos, speed) in &vehicles {
        out += &format!(
            "    <vehicle id=\"{id}\" type=\"{id}_t\" route=\"r\" depart=\"0\" departLane=\"{lane}\" departPos=\"{pos}\" departSpeed=\"{speed}\" insertionChecks=\"none\"/>\n"
        );
    }
    out + "</routes>\n"
}

/// `POST /api/runs` of the two-ego run on [`fleet_routes`]: main ego `a`, fleet ego `b`.
pub fn fleet_request(duration_s: f64) -> Value {
    serde_json::json!({
        "net": TWO_LANE_NET, "routes": fleet_routes(), "ego": "a", "egos": ["b"],
        "world": "sumo", "duration_s": duration_s,
    })
}
