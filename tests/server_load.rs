#![cfg(feature = "sumo")]
//! Load on the real binary: 200 runs submitted at once, with a queue that takes them all
//! and with one that refuses the excess. No run is lost or stuck, the queue never grows
//! past its limit, and the process's memory stays bounded.

mod server_support;
use server_support as common;

use common::*;
use futures_util::future::join_all;
use serde_json::{json, Value};

const RUNS: usize = 200;

/// Submit RUNS paper-medium runs concurrently; returns (accepted ids, rejected count).
async fn submit_all(http: &reqwest::Client, base: &str, duration_s: f64) -> (Vec<String>, usize) {
    let posts = (0..RUNS).map(|seed| {
        let http = http.clone();
        let url = format!("{base}/api/runs");
        async move {
            let res = http
                .post(url)
                .json(&json!({"world": "kinematic", "scenario": "paper-medium", "seed": seed, "duration_s": duration_s}))
                .send()
                .await
                .unwrap();
            let status = res.status().as_u16();
            let retry = res.headers().get("retry-after").is_some();
            let body: Value = res.json().await.unwrap();
            (status, retry, body)
        }
    });
    let mut accepted = Vec::new();
    let mut rejected = 0;
    for (status, retry, body) in join_all(posts).await {
        match status {
            202 => accepted.push(body["id"].as_str().unwrap().to_string()),
            429 => {
                assert!(retry, "429 carries Retry-After");
                assert_eq!(body["error"]["code"], "queue_full");
                rejected += 1;
            }
            other => panic!("unexpected {other}: {body}"),
        }
    }
    (accepted, rejected)
}

async fn check_all_finished(http: &reqwest::Client, base: &str, accepted: &[String]) {
    for id in accepted {
        let run = http_wait_final(http, base, id).await;
        assert_eq!(run["status"], "succeeded", "{run}");
    }
    let all: Value = http
        .get(format!("{base}/api/runs?limit=1"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(
        all["total"],
        accepted.len(),
        "every accepted run is stored, no other"
    );
    for status in ["queued", "running"] {
        let page: Value = http
            .get(format!("{base}/api/runs?status={status}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert_eq!(page["total"], 0, "none stuck {status}");
    }
}

async fn health(http: &reqwest::Client, base: &str) -> Value {
    http.get(format!("{base}/api/health"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

#[tokio::test]
async fn two_hundred_runs_fit_a_queue_of_two_hundred() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(
        &dir.path().join("l.sqlite"),
        &["--workers", "2", "--queue-limit", "200"],
    );
    let http = client();
    let rss_before = server.rss_kb();
    let (accepted, rejected) = submit_all(&http, &server.base, 20.0).await;
    assert_eq!((accepted.len(), rejected), (RUNS, 0));
    check_all_finished(&http, &server.base, &accepted).await;
    let h = health(&http, &server.base).await;
    assert!(h["runs"]["queue_high_water"].as_u64().unwrap() <= 200);
    assert_eq!(h["runs"]["queued"], 0);
    let rss_after = server.rss_kb();
    // Generous: 200 finished runs must not be held in memory (each trace is ~0.5 MB).
    assert!(
        rss_after < rss_before + 150 * 1024,
        "RSS {rss_before} kB -> {rss_after} kB"
    );
}

#[tokio::test]
async fn a_small_queue_refuses_the_excess_and_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(
        &dir.path().join("l.sqlite"),
        &["--workers", "1", "--queue-limit", "20"],
    );
    let http = client();
    // Runs of 2 simulated minutes: far longer than it takes to submit 200.
    let (accepted, rejected) = submit_all(&http, &server.base, 120.0).await;
    assert_eq!(accepted.len() + rejected, RUNS);
    assert!(rejected > 0, "a queue of 20 cannot take 200 at once");
    assert!(accepted.len() >= 20);
    check_all_finished(&http, &server.base, &accepted).await;
    let h = health(&http, &server.base).await;
    assert!(h["runs"]["queue_high_water"].as_u64().unwrap() <= 20, "{h}");
    assert_eq!(h["runs"]["rejected"], rejected);
}
