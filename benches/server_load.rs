//! Server benchmark: runs per minute for `paper-medium` (20 simulated seconds, 400
//! steps) through the whole server (HTTP, queue, executor, SQLite), and the p50/p99
//! latency of GET endpoints while those runs execute.
//!
//! `cargo bench --bench server_load` (add `-- --runs N --workers N` to change the load).
//! Under `cargo test --all-targets` (no `--bench` argument) it does a quick smoke run.

mod support;
use lcsim::server::{AppState, ServerConfig};
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use support::{arg, percentile};

/// The server's executor with SUMO workers of this crate's `lcsim` binary.
fn executor(workers: usize) -> std::sync::Arc<dyn lcsim::engine::RunExecutor> {
    let mut pool = lcsim::sumo::PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), workers.max(1));
    pool.python = Some(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"));
    let runs = std::env::temp_dir().join(format!("lcsim-bench-runs-{}", std::process::id()));
    std::sync::Arc::new(lcsim::engine::LcsimExecutor::new(
        Some(std::sync::Arc::new(lcsim::sumo::Pool::new(pool))),
        runs,
    ))
}

/// The executor alone, no server: what one slot can do.
fn executor_only(runs: usize) -> f64 {
    let executor = executor(1);
    let request: lcsim::run::RunRequest =
        serde_json::from_value(json!({"scenario": "paper-medium", "world": world()})).unwrap();
    let spec = request.validate().unwrap();
    let cancel = AtomicBool::new(false);
    let started = Instant::now();
    for _ in 0..runs {
        let out = executor.execute(&spec, &mut |_| {}, &cancel).unwrap();
        assert_eq!(out.result.trace.len(), 400);
    }
    runs as f64 / started.elapsed().as_secs_f64() * 60.0
}

/// `--sumo`: the runs go to real SUMO (worker processes); otherwise the constant-speed world.
fn world() -> &'static str {
    if std::env::args().any(|a| a == "--sumo") {
        "sumo"
    } else {
        "kinematic"
    }
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let runs = arg("--runs", if full { 600 } else { 20 });
    let workers = arg("--workers", 2);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(bench(runs, workers, full));
}

async fn bench(runs: usize, workers: usize, full: bool) {
    let dir = tempfile::tempdir().unwrap();
    let mut config = ServerConfig::new(dir.path().join("bench.sqlite"));
    config.workers = workers;
    config.queue_limit = runs.max(1);
    let state = AppState::new(executor(workers), &config).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    tokio::spawn(async move {
        axum::serve(listener, lcsim::server::router(state))
            .await
            .unwrap();
    });
    let http = reqwest::Client::new();

    // A finished run for the GET /api/runs/{id} probes.
    let first: Value = http
        .post(format!("{base}/api/runs"))
        .json(&json!({"scenario": "paper-medium", "world": world()}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let probe_id = first["id"].as_str().unwrap().to_string();
    loop {
        let run: Value = http
            .get(format!("{base}/api/runs/{probe_id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if run["status"] == "succeeded" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }

    // Latency probes, in a loop until the runs are done.
    let stop = Arc::new(AtomicBool::new(false));
    let probes = {
        let (http, base, stop) = (http.clone(), base.clone(), Arc::clone(&stop));
        tokio::spawn(async move {
            let urls = [
                ("GET /api/health", format!("{base}/api/health")),
                ("GET /api/runs/{id}", format!("{base}/api/runs/{probe_id}")),
                (
                    "GET /api/runs?limit=20",
                    format!("{base}/api/runs?limit=20"),
                ),
            ];
            let mut samples: Vec<Vec<f64>> = vec![Vec::new(); urls.len()];
            while !stop.load(Ordering::Relaxed) {
                for (i, (_, url)) in urls.iter().enumerate() {
                    let t = Instant::now();
                    let res = http.get(url).send().await.unwrap();
                    assert!(res.status().is_success());
                    let _ = res.bytes().await.unwrap();
                    samples[i].push(t.elapsed().as_secs_f64() * 1e3);
                }
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            urls.iter()
                .map(|(name, _)| name.to_string())
                .zip(samples)
                .collect::<Vec<_>>()
        })
    };

    let started = Instant::now();
    let mut ids = Vec::with_capacity(runs);
    for seed in 0..runs {
        let res = http
            .post(format!("{base}/api/runs"))
            .json(&json!({"scenario": "paper-medium", "seed": seed, "world": world()}))
            .send()
            .await
            .unwrap();
        assert_eq!(res.status(), 202);
        ids.push(
            res.json::<Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string(),
        );
    }
    let submitted = started.elapsed();
    loop {
        let h: Value = http
            .get(format!("{base}/api/health"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if h["runs"]["queued"] == 0 && h["runs"]["running"] == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let elapsed = started.elapsed();
    stop.store(true, Ordering::Relaxed);
    let latencies = probes.await.unwrap();
    let page: Value = http
        .get(format!("{base}/api/runs?status=succeeded&limit=1"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(page["total"], runs + 1, "every run succeeded");

    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("lcsim server benchmark ({cores} cores, {workers} executor slots)");
    println!(
        "  {runs} paper-medium runs (400 steps each) submitted in {:.2} s, all finished in {:.2} s",
        submitted.as_secs_f64(),
        elapsed.as_secs_f64()
    );
    println!(
        "  throughput through the server: {:.0} runs/min",
        runs as f64 / elapsed.as_secs_f64() * 60.0
    );
    println!(
        "  executor alone, one thread: {:.0} runs/min",
        executor_only(if full { 100 } else { 5 })
    );
    println!("  GET latency while the runs execute (ms):");
    for (name, mut s) in latencies {
        s.sort_by(f64::total_cmp);
        println!(
            "    {name:<24} n = {:>5}  p50 = {:>7.2}  p99 = {:>7.2}  max = {:>7.2}",
            s.len(),
            percentile(&s, 0.50),
            percentile(&s, 0.99),
            s.last().copied().unwrap_or(f64::NAN)
        );
    }
    if !full {
        // The smoke run under `cargo test` checked that every run succeeded.
        println!("server_load smoke: 1 passed, 0 failed");
    }
}
