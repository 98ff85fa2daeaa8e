#![cfg(feature = "sumo")]
//! Fault tests on the real `lcsim serve` binary: `kill -9` during runs, then a restart on
//! the same SQLite file. (Killing a SUMO worker belongs to the co-simulation's worker
//! pool: its executor reports it as `RunFailure::WorkerLost`, which
//! `a_lost_worker_fails_the_run_and_the_server_goes_on` below exercises in-process.)

mod server_support;
use server_support as common;

use axum::http::Method;
use common::*;
use lcsim::engine::{RunExecutor, RunFailure, ScenarioInfo};
use lcsim::record::Progress;
use lcsim::run::{Run, RunOutcome};
use lcsim::world::InvalidRun;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

async fn get(http: &reqwest::Client, url: String) -> Value {
    http.get(url).send().await.unwrap().json().await.unwrap()
}

#[tokio::test]
async fn kill_9_during_runs_then_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("lcsim.sqlite");
    let http = client();
    let mut server = ServerProcess::start(&db, &["--workers", "1"]);
    let base = server.base.clone();

    // One run that finishes before the crash.
    let done: Value = http
        .post(format!("{base}/api/runs"))
        .json(&json!({"world": "kinematic", "scenario": "paper-medium"}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let done_id = done["id"].as_str().unwrap().to_string();
    let finished = http_wait_final(&http, &base, &done_id).await;
    assert_eq!(finished["status"], "succeeded");
    let trace_before = http
        .get(format!("{base}/api/runs/{done_id}/trace"))
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let fcd_before = http
        .get(format!("{base}/api/runs/{done_id}/fcd"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();

    // Long runs on the one slot; kill the server as soon as one of them runs.
    let mut long = Vec::new();
    for seed in 0..20 {
        let body: Value = http
            .post(format!("{base}/api/runs"))
            .json(&json!({"world": "kinematic", "scenario": "paper-high", "duration_s": 600, "seed": seed}))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        long.push(body["id"].as_str().unwrap().to_string());
    }
    let mut running = None;
    for _ in 0..50_000 {
        let page = get(&http, format!("{base}/api/runs?status=running")).await;
        if let Some(r) = page["runs"].as_array().unwrap().first() {
            running = Some(r["id"].as_str().unwrap().to_string());
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(2)).await;
    }
    server.kill9();
    let running = running.expect("a run was running");

    let server = ServerProcess::start(&db, &["--workers", "1"]);
    let base = server.base.clone();
    let after = get(&http, format!("{base}/api/runs/{done_id}")).await;
    assert_eq!(after["status"], "succeeded");
    assert_eq!(
        after["summary"], finished["summary"],
        "the summary is intact"
    );
    assert_eq!(after["params"], finished["params"]);
    let trace_after = http
        .get(format!("{base}/api/runs/{done_id}/trace"))
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    assert_eq!(trace_after, trace_before, "the trace is intact");
    let fcd_after = http
        .get(format!("{base}/api/runs/{done_id}/fcd"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(fcd_after, fcd_before);

    let mut interrupted = 0;
    for id in &long {
        let run = get(&http, format!("{base}/api/runs/{id}")).await;
        let status = run["status"].as_str().unwrap();
        match status {
            "succeeded" => {
                let trace = http
                    .get(format!("{base}/api/runs/{id}/trace"))
                    .send()
                    .await
                    .unwrap();
                assert_eq!(trace.status(), 200, "a finished run keeps its trace");
            }
            "interrupted" => {
                interrupted += 1;
                let error = run["error"].as_str().unwrap();
                assert!(error.contains("server stopped"), "{error}");
                assert!(
                    error.contains("queued") || error.contains("running"),
                    "{error}"
                );
            }
            other => panic!("run {id} is {other} after the restart"),
        }
    }
    assert!(interrupted >= 1, "the runs killed mid-way say so");
    let seen_running = get(&http, format!("{base}/api/runs/{running}")).await;
    assert!(matches!(
        seen_running["status"].as_str(),
        Some("interrupted" | "succeeded")
    ));
    // Nothing is left queued or running, and the events of an interrupted run end at once.
    for status in ["queued", "running"] {
        assert_eq!(
            get(&http, format!("{base}/api/runs?status={status}")).await["total"],
            0
        );
    }
    let events = http
        .get(format!("{base}/api/runs/{}/events", long.last().unwrap()))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(events.contains("\"status\":\"interrupted\""), "{events}");

    // The restarted server works.
    let body: Value = http
        .post(format!("{base}/api/runs"))
        .json(&json!({"world": "kinematic", "scenario": "paper-low", "duration_s": 2}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let run = http_wait_final(&http, &base, body["id"].as_str().unwrap()).await;
    assert_eq!(run["status"], "succeeded");
}

/// Stands for an executor whose worker process dies on the first run it gets.
struct LosesOneWorker {
    inner: lcsim::engine::LcsimExecutor,
    calls: AtomicUsize,
}

impl RunExecutor for LosesOneWorker {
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
        match self.calls.fetch_add(1, Ordering::SeqCst) {
            0 => Err(RunFailure::WorkerLost(
                "sumo worker 0 exited with signal 9".into(),
            )),
            1 => panic!("an executor bug"),
            _ => self.inner.execute(spec, progress, cancel),
        }
    }
}

#[tokio::test]
async fn a_lost_worker_fails_the_run_and_the_server_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let executor = Arc::new(LosesOneWorker {
        inner: common::executor(),
        calls: AtomicUsize::new(0),
    });
    let (_, router) = app_with(executor, &config(&dir, 1, 8));
    let mut ids = Vec::new();
    for _ in 0..3 {
        let (_, _, body) = call(
            &router,
            Method::POST,
            "/api/runs",
            Some(json!({"world": "kinematic", "scenario": "paper-medium"})),
            None,
        )
        .await;
        ids.push(body["id"].as_str().unwrap().to_string());
    }
    let lost = wait_final(&router, &ids[0], None).await;
    assert_eq!(lost["status"], "failed");
    assert!(lost["error"]
        .as_str()
        .unwrap()
        .contains("worker lost: sumo worker 0"));
    let panicked = wait_final(&router, &ids[1], None).await;
    assert_eq!(panicked["status"], "failed");
    assert_eq!(panicked["error"], "internal error: the executor panicked");
    assert_eq!(
        wait_final(&router, &ids[2], None).await["status"],
        "succeeded"
    );
}

/// SIGTERM: the server stops taking requests, stops its runs and marks them
/// `interrupted` (shut down) before it exits with 0.
#[tokio::test]
async fn sigterm_shuts_down_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("lcsim.sqlite");
    let http = client();
    let mut server = ServerProcess::start(&db, &["--workers", "1"]);
    let base = server.base.clone();
    let mut ids = Vec::new();
    for seed in 0..5 {
        let body: Value = http
            .post(format!("{base}/api/runs"))
            .json(&json!({"world": "kinematic", "scenario": "paper-high", "duration_s": 600, "seed": seed}))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        ids.push(body["id"].as_str().unwrap().to_string());
    }
    let status = std::process::Command::new("kill")
        .args(["-TERM", &server.child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = server.child.wait().unwrap();
    assert!(exit.success(), "exit status {exit:?}");

    let server = ServerProcess::start(&db, &["--workers", "1"]);
    let mut shut_down = 0;
    for id in &ids {
        let run = get(&http, format!("{}/api/runs/{id}", server.base)).await;
        match run["status"].as_str().unwrap() {
            "succeeded" => {}
            "interrupted" => {
                shut_down += 1;
                assert!(
                    run["error"].as_str().unwrap().contains("shut down"),
                    "{run}"
                );
            }
            other => panic!("{id} is {other}"),
        }
    }
    assert!(shut_down >= 1);
}

/// `lcsim serve` refuses a non-loopback address without a token (exit code 2).
#[test]
fn serve_refuses_a_public_address_without_a_token() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(["serve", "--addr", "0.0.0.0:0", "--db"])
        .arg(dir.path().join("x.sqlite"))
        .env_remove("LCSIM_TOKEN")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("without a token"), "{stderr}");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(["serve", "--workers", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
