#![cfg(feature = "sumo")]
//! The API over a real TCP socket (127.0.0.1:0) with reqwest: runs, live server-sent
//! events, and error paths as a remote client sees them.

mod server_support;
use server_support as common;

use common::*;
use serde_json::{json, Value};

#[tokio::test]
async fn a_run_over_the_socket_with_live_events() {
    let dir = tempfile::tempdir().unwrap();
    let (executor, gate) = gated();
    let (_, router) = app_with(executor, &config(&dir, 1, 8));
    let base = format!("http://{}", serve_on_socket(router).await);
    let http = client();

    let res = http
        .post(format!("{base}/api/runs"))
        .json(&json!({"world": "kinematic", "scenario": "paper-medium"}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 202);
    let id = res.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();

    // Follow it: the run is held at its first step, so a progress event comes first.
    let mut events = http
        .get(format!("{base}/api/runs/{id}/events"))
        .send()
        .await
        .unwrap();
    assert_eq!(events.status(), 200);
    assert_eq!(events.headers()["content-type"], "text/event-stream");
    let mut text = String::new();
    while !text.contains("event: progress") {
        let chunk = events
            .chunk()
            .await
            .unwrap()
            .expect("the stream goes on while the run does");
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    let data = text
        .split("event: progress\ndata: ")
        .nth(1)
        .unwrap()
        .lines()
        .next()
        .unwrap();
    let progress: Value = serde_json::from_str(data).unwrap();
    assert_eq!(progress["step"], 0);
    for key in ["t", "lc_intention", "lc_safety", "decision"] {
        assert!(progress.get(key).is_some(), "{key} in {progress}");
    }
    gate.open();
    while let Some(chunk) = events.chunk().await.unwrap() {
        text.push_str(&String::from_utf8_lossy(&chunk));
    }
    let last = text.rsplit("event: ").next().unwrap();
    assert!(
        last.starts_with("status\n"),
        "the stream ends with the status event: {text}"
    );
    assert!(last.contains("\"status\":\"succeeded\""));
    let progress_events = text.matches("event: progress").count();
    // 400 steps, but throttled: far fewer events than steps.
    assert!(progress_events < 400, "{progress_events} progress events");

    let run = http_wait_final(&http, &base, &id).await;
    assert_eq!(run["summary"]["decision"], "lane_change");
    let trace: Vec<Value> = http
        .get(format!("{base}/api/runs/{id}/trace"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(trace.len(), 400);
    let fcd = http
        .get(format!("{base}/api/runs/{id}/fcd"))
        .send()
        .await
        .unwrap();
    assert_eq!(fcd.headers()["content-type"], "application/xml");
    assert!(fcd.text().await.unwrap().ends_with("</fcd-export>\n"));
}

#[tokio::test]
async fn errors_over_the_socket() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(&dir, 1, 8);
    cfg.token = Some("tok".into());
    let (_, router) = app(&cfg);
    let base = format!("http://{}", serve_on_socket(router).await);
    let http = client();

    let res = http.get(format!("{base}/api/health")).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let res = http.get(format!("{base}/api/runs")).send().await.unwrap();
    assert_eq!(res.status(), 401);
    assert_eq!(
        res.json::<Value>().await.unwrap()["error"]["code"],
        "unauthorized"
    );

    let auth = |r: reqwest::RequestBuilder| r.bearer_auth("tok");
    let res = auth(http.post(format!("{base}/api/runs")))
        .header("content-type", "application/json")
        .body("x".repeat(6 * 1024 * 1024))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 413);
    assert_eq!(
        res.json::<Value>().await.unwrap()["error"]["code"],
        "body_too_large"
    );

    let res = auth(http.post(format!("{base}/api/runs")))
        .body("{}")
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 415);

    let res = auth(http.post(format!("{base}/api/runs")))
        .json(&json!({"world": "kinematic", "scenario": "paper-medium", "colour": "red"}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 422);
    assert_eq!(
        res.json::<Value>().await.unwrap()["error"]["field"],
        "colour"
    );

    let res = auth(http.get(format!("{base}/api/runs/unknown/fcd")))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 404);
    assert_eq!(res.headers()["content-type"], "application/json");

    let res = auth(http.post(format!("{base}/api/runs")))
        .json(&json!({"world": "kinematic", "scenario": "paper-low", "duration_s": 1}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 202);
    let id = res.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let mut run = Value::Null;
    for _ in 0..10_000 {
        run = auth(http.get(format!("{base}/api/runs/{id}")))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if is_final(run["status"].as_str().unwrap()) {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    assert_eq!(run["status"], "succeeded");
    assert_eq!(
        run["summary"]["decision"], "lane_keep",
        "the low case keeps its lane"
    );
    let res = auth(http.delete(format!("{base}/api/runs/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 409);
}
