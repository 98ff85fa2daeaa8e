#![cfg(feature = "sumo")]
//! The API with real SUMO behind it: runs on worker processes of the real binary, and a
//! worker killed with SIGKILL in the middle of a run.

mod server_support;
use server_support as common;

use axum::http::{Method, StatusCode};
use common::{app, call, config, wait_final};
use serde_json::json;
use std::time::Duration;

/// One test function on purpose: the worker kill below looks for this process's worker
/// children, which another test running at the same time would also have.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sumo_runs_over_the_api_and_a_killed_worker() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 8));
    a_sumo_run_over_the_api(&router).await;
    a_killed_worker_fails_its_run_and_the_server_goes_on(&router).await;
    a_running_sumo_run_can_be_cancelled(&router).await;
}

async fn a_running_sumo_run_can_be_cancelled(router: &axum::Router) {
    let (_, _, body) = call(
        router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-medium", "world": "sumo", "duration_s": 100})),
        None,
    )
    .await;
    let id = body["id"].as_str().unwrap().to_string();
    let mut cancelled = false;
    for _ in 0..500 {
        let (_, _, run) = call(router, Method::GET, &format!("/api/runs/{id}"), None, None).await;
        if run["status"] == "running" {
            let (status, _, _) = call(
                router,
                Method::DELETE,
                &format!("/api/runs/{id}"),
                None,
                None,
            )
            .await;
            assert_eq!(
                status,
                StatusCode::ACCEPTED,
                "a running run is being cancelled"
            );
            cancelled = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    assert!(cancelled, "the run was never seen running");
    let run = wait_final(router, &id, None).await;
    assert_eq!(run["status"], "cancelled", "{}", run["error"]);
    // The pool replaced the ended worker: the next SUMO run works.
    let (_, _, body) = call(
        router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-low", "world": "sumo", "duration_s": 3})),
        None,
    )
    .await;
    let next = wait_final(router, body["id"].as_str().unwrap(), None).await;
    assert_eq!(next["status"], "succeeded", "{next}");
}

async fn a_sumo_run_over_the_api(router: &axum::Router) {
    let router = router.clone();
    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-high", "world": "sumo", "controller": "cdt-apf-mpc", "seed": 3, "duration_s": 12})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}");
    let id = body["id"].as_str().unwrap().to_string();
    let run = wait_final(&router, &id, None).await;
    assert_eq!(run["status"], "succeeded", "{run}");
    let s = &run["summary"];
    assert_eq!(s["decision"], "lane_change", "{s}");
    assert_eq!(s["collisions"], 0);
    assert!(s["max_sync_error_m"].as_f64().unwrap() < 0.01, "{s}");
    let (status, headers, fcd) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/fcd"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert!(headers["content-type"].to_str().unwrap().contains("xml"));
    let fcd = fcd.as_str().unwrap();
    assert!(
        fcd.contains("<fcd-export") && fcd.contains("id=\"ego\""),
        "not SUMO FCD"
    );
    let (status, _, trace) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/trace"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(trace.as_array().unwrap().len(), 240);
}

/// Worker processes of this test process running `lcsim worker`.
fn worker_pids() -> Vec<u32> {
    let me = std::process::id();
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let ppid: u32 = stat
            .rsplit(')')
            .next()
            .unwrap()
            .split_whitespace()
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        if ppid == me && cmd.split(|b| *b == 0).any(|a| a == b"worker") {
            pids.push(pid);
        }
    }
    pids
}

async fn a_killed_worker_fails_its_run_and_the_server_goes_on(router: &axum::Router) {
    let router = router.clone();
    // The longest run the 2 km network allows, killed as soon as it is running.
    let (_, _, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-medium", "world": "sumo", "duration_s": 100})),
        None,
    )
    .await;
    let long = body["id"].as_str().unwrap().to_string();
    let mut killed = false;
    for _ in 0..500 {
        let (_, _, run) = call(
            &router,
            Method::GET,
            &format!("/api/runs/{long}"),
            None,
            None,
        )
        .await;
        if run["status"] == "running" {
            if let Some(pid) = worker_pids().first() {
                unsafe { libc::kill(*pid as i32, libc::SIGKILL) };
                killed = true;
                break;
            }
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(killed, "no worker process to kill");
    let run = wait_final(&router, &long, None).await;
    assert_eq!(run["status"], "failed", "{run}");
    let error = run["error"].to_string();
    assert!(
        error.contains("died") || error.contains("signal"),
        "the reason is given: {error}"
    );

    // The next run gets a fresh worker and succeeds; the server is healthy.
    let (_, _, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-low", "world": "sumo", "duration_s": 5})),
        None,
    )
    .await;
    let next = wait_final(&router, body["id"].as_str().unwrap(), None).await;
    assert_eq!(next["status"], "succeeded", "{next}");
    let (status, _, health) = call(&router, Method::GET, "/api/health", None, None).await;
    assert_eq!(status, StatusCode::OK, "{health}");
}
