#![cfg(feature = "sumo")]
//! The API in-process (`tower::ServiceExt::oneshot`) with real runs of the decision core
//! behind it: each endpoint's success and error paths.

mod server_support;
use server_support as common;

use axum::body::Body;
use axum::http::{header, Method, Request, StatusCode};
use common::*;
use serde_json::{json, Value};
use std::collections::BTreeSet;
use utoipa::OpenApi;

fn error_field(body: &Value) -> Option<&str> {
    body["error"]["field"].as_str()
}

/// Every route of the router is in the OpenAPI document and vice versa, and each
/// documented operation is really served (not the router's fallback).
#[tokio::test]
async fn openapi_lists_exactly_the_routes() {
    let spec = serde_json::to_value(lcsim::server::ApiDoc::openapi()).unwrap();
    let mut documented = BTreeSet::new();
    for (path, item) in spec["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            if ["get", "post", "put", "delete", "patch"].contains(&method.as_str()) {
                documented.insert((method.to_uppercase(), path.clone()));
            }
        }
    }
    let routed: BTreeSet<(String, String)> = lcsim::server::route_table()
        .into_iter()
        .map(|(m, p, _)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(documented, routed);

    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    let (status, _, served) = call(&router, Method::GET, "/api/openapi.json", None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(served, spec, "the served document is the generated one");
    assert!(served["openapi"].as_str().unwrap().starts_with("3."));
    for (method, path) in &routed {
        let uri = path.replace("{id}", "no-such-id");
        let method = Method::from_bytes(method.as_bytes()).unwrap();
        let body = (method == Method::POST).then(|| json!({}));
        let (status, _, body) = call(&router, method.clone(), &uri, body, None).await;
        assert_ne!(body["error"]["code"], "route_not_found", "{method} {uri}");
        assert_ne!(status, StatusCode::METHOD_NOT_ALLOWED, "{method} {uri}");
    }
}

#[tokio::test]
async fn health_and_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 2, 16));
    let (status, _, body) = call(&router, Method::GET, "/api/health", None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["status"], "ok");
    assert_eq!(body["runs"]["workers"], 2);
    assert_eq!(body["runs"]["queue_limit"], 16);
    let (status, _, body) = call(&router, Method::GET, "/api/scenarios", None, None).await;
    assert_eq!(status, StatusCode::OK);
    let names: Vec<&str> = body
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "paper-medium",
            "paper-high",
            "paper-low",
            "paper-medium@three-lane",
            "paper-high@three-lane",
            "paper-low@three-lane"
        ]
    );
    assert_eq!(body[0]["lanes"], 2);
}

/// A real run: 202, then `succeeded` with the exact parameters, a summary that shows the
/// paper's medium case (a lane change, no collision), its trace and its FCD export.
#[tokio::test]
async fn a_run_succeeds_with_params_summary_trace_and_fcd() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    let (status, headers, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(
            json!({"world": "kinematic", "scenario": "paper-medium", "controller": "apf-mpc", "seed": 7,
                    "duration_s": 12.5, "params": {"thresholds": {"a_max": 6.0}}}),
        ),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}");
    assert_eq!(body["status"], "queued");
    let id = body["id"].as_str().unwrap().to_string();
    assert_eq!(
        headers[header::LOCATION],
        format!("/api/runs/{id}").as_str()
    );

    let run = wait_final(&router, &id, None).await;
    assert_eq!(run["status"], "succeeded", "{run}");
    assert_eq!(run["params"]["thresholds"]["a_max"], 6.0);
    let defaults = serde_json::to_value(lcsim::params::Params::default()).unwrap();
    assert_eq!(
        run["params"]["dpf"], defaults["dpf"],
        "the rest are the defaults"
    );
    assert_eq!(run["request"]["controller"], "apf-mpc");
    assert_eq!(run["request"]["seed"], 7);
    assert_eq!(run["request"]["aggressiveness"], "auto");
    let summary = &run["summary"];
    assert_eq!(summary["steps"], 250);
    assert_eq!(summary["decision"], "lane_change");
    assert_eq!(summary["collisions"], 0);
    assert!(
        (summary["rho_e"].as_f64().unwrap() - 0.5139).abs() < 1e-3,
        "{summary}"
    );
    let x = summary["x_intention"].as_f64().unwrap();
    assert!((30.0..=40.0).contains(&x), "intention at x = {x}");
    assert!(run["started_at_ms"].as_i64().unwrap() <= run["finished_at_ms"].as_i64().unwrap());

    let (status, headers, trace) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/trace"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers[header::CONTENT_TYPE], "application/json");
    let trace = trace.as_array().unwrap();
    assert_eq!(trace.len(), 250);
    assert_eq!(trace[0]["ego"]["vx"], 13.0);
    assert_eq!(
        trace.last().unwrap()["ego"]["lane"],
        1,
        "ends in the left lane"
    );

    let (status, headers, fcd) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/fcd"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers[header::CONTENT_TYPE], "application/xml");
    let fcd = fcd.as_str().unwrap();
    assert!(fcd.contains("<fcd-export>") && fcd.contains("<vehicle id=\"ego\""));
    assert_eq!(fcd.matches("<timestep ").count(), 250);

    // Finished: the event stream gives the final status at once and ends.
    let (status, headers, events) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/events"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(headers[header::CONTENT_TYPE], "text/event-stream");
    let events = events.as_str().unwrap();
    assert!(events.starts_with("event: status\n"), "{events}");
    assert!(events.contains("\"status\":\"succeeded\""));
    assert!(!events.contains("event: progress"));

    // Finished runs cannot be cancelled.
    let (status, _, body) = call(
        &router,
        Method::DELETE,
        &format!("/api/runs/{id}"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::CONFLICT);
    assert_eq!(body["error"]["code"], "conflict");
}

#[tokio::test]
async fn fixed_aggressiveness_changes_the_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 2, 16));
    let mut ids = Vec::new();
    for rho in [json!(0.95), json!("auto")] {
        let (status, _, body) = call(
            &router,
            Method::POST,
            "/api/runs",
            Some(json!({"world": "kinematic", "scenario": "paper-medium", "aggressiveness": rho})),
            None,
        )
        .await;
        assert_eq!(status, StatusCode::ACCEPTED);
        ids.push(body["id"].as_str().unwrap().to_string());
    }
    let high = wait_final(&router, &ids[0], None).await;
    let auto = wait_final(&router, &ids[1], None).await;
    assert_eq!(high["summary"]["rho_e"], 0.95);
    assert!(
        high["summary"]["t_intention"].as_f64().unwrap()
            < auto["summary"]["t_intention"].as_f64().unwrap(),
        "a more aggressive driver intends earlier"
    );
}

#[tokio::test]
async fn requests_that_used_to_abort_or_fail_late_are_refused_up_front() {
    // Measured: a step length of 1 ns for 600 s reserved 360 TB and aborted the server; a
    // seed beyond SUMO's 32 bits was queued and failed later; a progress interval of 1e9 s
    // held a slot with nobody able to cancel it.
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    for (body, field) in [
        (
            json!({"scenario": "paper-medium", "world": "kinematic", "params": {"mpc": {"ts": 1e-9}}, "duration_s": 600}),
            "params.mpc.ts",
        ),
        (
            json!({"scenario": "paper-medium", "world": "kinematic", "params": {"cosim": {"step_length": 1e-9}}, "duration_s": 600}),
            "params.cosim.step_length",
        ),
        (
            json!({"scenario": "paper-medium", "world": "kinematic", "seed": 3_000_000_000u64}),
            "seed",
        ),
        (
            json!({"scenario": "paper-medium", "params": {"cosim": {"progress_interval": 1e9}}}),
            "params.cosim.progress_interval",
        ),
        (
            json!({"scenario": "paper-medium", "params": {"mpc": {"hp": 200, "ts": 0.5}}}),
            "params.mpc.hp",
        ),
    ] {
        let (status, _, reply) =
            call(&router, Method::POST, "/api/runs", Some(body.clone()), None).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}: {reply}");
        assert_eq!(error_field(&reply), Some(field), "{body}: {reply}");
    }
    // The server is still there and nothing was queued.
    let (status, _, list) = call(&router, Method::GET, "/api/runs", None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(list["runs"].as_array().map(Vec::len), Some(0), "{list}");
}

#[tokio::test]
async fn a_route_file_that_would_make_sumo_write_elsewhere_is_refused_naming_the_param() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    let outside = dir.path().join("owned.sqlite");
    let net = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo_networks/two_lane.net.xml"),
    )
    .unwrap();
    let routes = format!(
        r#"<routes>
    <route id="r" edges="e0 e1 e2"/>
    <vehicle id="ego" route="r" depart="0">
        <param key="has.ssm.device" value="true"/>
        <param key="device.ssm.file" value="{}"/>
    </vehicle>
</routes>"#,
        outside.display()
    );
    let (status, _, reply) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"world": "sumo", "net": net, "routes": routes, "ego": "ego"})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{reply}");
    assert_eq!(error_field(&reply), Some("routes"), "{reply}");
    assert!(
        reply["error"]["message"]
            .as_str()
            .unwrap()
            .contains("has.ssm.device"),
        "{reply}"
    );
    assert!(!outside.exists());
}

#[tokio::test]
async fn bad_requests_get_our_json_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    let post = |body: Body, content_type: Option<&str>| {
        let mut r = Request::builder().method(Method::POST).uri("/api/runs");
        if let Some(ct) = content_type {
            r = r.header(header::CONTENT_TYPE, ct);
        }
        r.body(body).unwrap()
    };

    let (status, _, body) = raw(
        &router,
        post(Body::from("{not json"), Some("application/json")),
    )
    .await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(body["error"]["code"], "invalid_json");

    let (status, _, body) = raw(&router, post(Body::from("{}"), None)).await;
    assert_eq!(status, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_eq!(body["error"]["code"], "unsupported_media_type");

    let big = format!(
        "{{\"scenario\": \"paper-medium\", \"net\": \"{}\"}}",
        "x".repeat(5 * 1024 * 1024)
    );
    let (status, _, body) = raw(&router, post(Body::from(big), Some("application/json"))).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(body["error"]["code"], "body_too_large");

    let cases = [
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "sed": 1}),
            "sed",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "seed": -1}),
            "seed",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "seed": "one"}),
            "seed",
        ),
        (
            json!({"world": "kinematic", "scenario": "nowhere"}),
            "scenario",
        ),
        (
            json!({"scenario": "paper-medium", "world": "kinematic", "controller": "sumo"}),
            "controller",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium@four-lane"}),
            "scenario",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "controller": "pid"}),
            "controller",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "aggressiveness": 2}),
            "aggressiveness",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "duration_s": 1e9}),
            "duration_s",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "params": {"dpf": {"sigma_x": 0}}}),
            "params.dpf.sigma_x",
        ),
        (
            json!({"world": "kinematic", "scenario": "paper-medium", "params": {"nonsense": {}}}),
            "params.nonsense",
        ),
        (
            json!({"net": "/etc/passwd", "routes": "<routes/>", "ego": "e"}),
            "net",
        ),
        (
            json!({"world": "kinematic", "net": "<net/>", "routes": "<routes><vehicle id=\"e\"/></routes>", "ego": "e"}),
            "net",
        ),
    ];
    for (req, field) in cases {
        let (status, _, body) =
            call(&router, Method::POST, "/api/runs", Some(req.clone()), None).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{req}: {body}");
        assert_eq!(error_field(&body), Some(field), "{req}: {body}");
        assert!(body["error"]["message"].as_str().unwrap().len() > 5);
    }

    // Nothing of that was queued.
    let (_, _, list) = call(&router, Method::GET, "/api/runs", None, None).await;
    assert_eq!(list["total"], 0);
}

#[tokio::test]
async fn unknown_ids_routes_and_methods_are_json_404_and_405() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 1, 16));
    for uri in [
        "/api/runs/nope",
        "/api/runs/nope/trace",
        "/api/runs/nope/fcd",
        "/api/runs/nope/events",
        "/api/sweeps/nope",
    ] {
        let (status, _, body) = call(&router, Method::GET, uri, None, None).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{uri}");
        assert_eq!(body["error"]["code"], "not_found", "{uri}");
    }
    let (status, _, body) = call(&router, Method::DELETE, "/api/runs/nope", None, None).await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (StatusCode::NOT_FOUND, Some("not_found"))
    );
    let (status, _, body) = call(&router, Method::GET, "/api/nothing-here", None, None).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body["error"]["code"], "route_not_found");
    let (status, _, body) = call(&router, Method::PUT, "/api/runs", None, None).await;
    assert_eq!(status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(body["error"]["code"], "method_not_allowed");
}

#[tokio::test]
async fn listing_is_paginated_and_filtered() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 2, 16));
    let mut ids = Vec::new();
    for scenario in [
        "paper-medium",
        "paper-high",
        "paper-low",
        "paper-medium",
        "paper-low",
    ] {
        let (_, _, body) = call(
            &router,
            Method::POST,
            "/api/runs",
            Some(json!({"world": "kinematic", "scenario": scenario, "duration_s": 2.0})),
            None,
        )
        .await;
        ids.push(body["id"].as_str().unwrap().to_string());
    }
    for id in &ids {
        wait_final(&router, id, None).await;
    }
    let (status, _, page) = call(
        &router,
        Method::GET,
        "/api/runs?limit=2&offset=1",
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(page["total"], 5);
    let got: Vec<&str> = page["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        got,
        [ids[3].as_str(), ids[2].as_str()],
        "newest first, offset 1"
    );
    assert!(page["runs"][0].get("params").is_none(), "lists omit params");
    let (_, _, ok) = call(
        &router,
        Method::GET,
        "/api/runs?status=succeeded",
        None,
        None,
    )
    .await;
    assert_eq!(ok["total"], 5);
    let (_, _, none) = call(
        &router,
        Method::GET,
        "/api/runs?status=cancelled",
        None,
        None,
    )
    .await;
    assert_eq!(none["total"], 0);
    for (q, field) in [
        ("status=done", "status"),
        ("limit=0", "limit"),
        ("limit=x", "limit"),
        ("page=2", "page"),
    ] {
        let (status, _, body) =
            call(&router, Method::GET, &format!("/api/runs?{q}"), None, None).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{q}: {body}");
        assert_eq!(error_field(&body), Some(field), "{q}: {body}");
    }
}

/// Cancel a queued run (200, `cancelled` at once) and a running one (202, it stops at
/// its next step); neither leaves a trace or an FCD export (404 with our JSON body).
#[tokio::test]
async fn cancel_queued_and_running_runs() {
    let dir = tempfile::tempdir().unwrap();
    let (executor, gate) = gated();
    let (_, router) = app_with(executor, &config(&dir, 1, 16));
    let submit = || {
        call(
            &router,
            Method::POST,
            "/api/runs",
            Some(json!({"world": "kinematic", "scenario": "paper-high"})),
            None,
        )
    };
    let (_, _, a) = submit().await;
    let (_, _, b) = submit().await;
    let (a, b) = (
        a["id"].as_str().unwrap().to_string(),
        b["id"].as_str().unwrap().to_string(),
    );
    // `a` holds the only slot at its first step; `b` waits in the queue.
    let mut held = false;
    for _ in 0..20_000 {
        let (_, _, run) = call(&router, Method::GET, &format!("/api/runs/{a}"), None, None).await;
        if run["status"] == "running" && run.get("progress").is_some() {
            assert_eq!(run["progress"]["step"], 0);
            held = true;
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
    assert!(held, "run {a} never reached its first step");
    let (status, _, body) = call(
        &router,
        Method::DELETE,
        &format!("/api/runs/{b}"),
        None,
        None,
    )
    .await;
    assert_eq!(
        (status, body["status"].as_str()),
        (StatusCode::OK, Some("cancelled"))
    );
    let (status, _, body) = call(
        &router,
        Method::DELETE,
        &format!("/api/runs/{a}"),
        None,
        None,
    )
    .await;
    assert_eq!(
        (status, body["status"].as_str()),
        (StatusCode::ACCEPTED, Some("cancelling"))
    );
    let run_a = wait_final(&router, &a, None).await;
    assert_eq!(run_a["status"], "cancelled");
    let run_b = wait_final(&router, &b, None).await;
    assert_eq!(run_b["status"], "cancelled");
    assert!(run_b["error"].as_str().unwrap().contains("queued"));
    for what in ["trace", "fcd"] {
        let (status, _, body) = call(
            &router,
            Method::GET,
            &format!("/api/runs/{a}/{what}"),
            None,
            None,
        )
        .await;
        assert_eq!(status, StatusCode::NOT_FOUND);
        assert!(
            body["error"]["message"]
                .as_str()
                .unwrap()
                .contains("cancelled"),
            "{body}"
        );
    }
    gate.open();
    let (_, _, health) = call(&router, Method::GET, "/api/health", None, None).await;
    assert_eq!(health["runs"]["queued"], 0);
}

#[tokio::test]
async fn a_full_queue_answers_429_with_retry_after() {
    let dir = tempfile::tempdir().unwrap();
    let (executor, gate) = gated();
    let (_, router) = app_with(executor, &config(&dir, 1, 2));
    let mut accepted = Vec::new();
    let mut rejected = 0;
    for _ in 0..6 {
        let (status, headers, body) = call(
            &router,
            Method::POST,
            "/api/runs",
            Some(json!({"world": "kinematic", "scenario": "paper-low", "duration_s": 1.0})),
            None,
        )
        .await;
        match status {
            StatusCode::ACCEPTED => accepted.push(body["id"].as_str().unwrap().to_string()),
            StatusCode::TOO_MANY_REQUESTS => {
                rejected += 1;
                assert_eq!(body["error"]["code"], "queue_full");
                assert!(
                    headers[header::RETRY_AFTER]
                        .to_str()
                        .unwrap()
                        .parse::<u64>()
                        .unwrap()
                        >= 1
                );
            }
            other => panic!("unexpected {other}: {body}"),
        }
    }
    // At most one running (held at the gate) and two queued.
    assert!(accepted.len() <= 3 && accepted.len() >= 2, "{accepted:?}");
    assert_eq!(accepted.len() + rejected, 6);
    // A sweep that does not fit is refused whole.
    let (status, _, _) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic", "scenarios": ["paper-low", "paper-high"]})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS);
    let (_, _, list) = call(&router, Method::GET, "/api/runs", None, None).await;
    assert_eq!(
        list["total"],
        accepted.len(),
        "nothing of the sweep was stored"
    );
    gate.open();
    for id in &accepted {
        assert_eq!(wait_final(&router, id, None).await["status"], "succeeded");
    }
    let (_, _, health) = call(&router, Method::GET, "/api/health", None, None).await;
    assert!(health["runs"]["queue_high_water"].as_u64().unwrap() <= 2);
}

#[tokio::test]
async fn a_run_over_the_time_limit_is_timed_out() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(&dir, 1, 4);
    cfg.run_timeout = Some(std::time::Duration::from_millis(50));
    let (executor, _gate) = gated(); // never opened: the run would wait for ever
    let (_, router) = app_with(executor, &cfg);
    let (_, _, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"world": "kinematic", "scenario": "paper-medium"})),
        None,
    )
    .await;
    let run = wait_final(&router, body["id"].as_str().unwrap(), None).await;
    assert_eq!(run["status"], "timed_out");
    assert!(run["error"].as_str().unwrap().contains("time limit"));
}

#[tokio::test]
async fn a_token_guards_every_route_but_health() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = config(&dir, 1, 4);
    cfg.token = Some("s3cret".into());
    let (_, router) = app(&cfg);
    let (status, _, _) = call(&router, Method::GET, "/api/health", None, None).await;
    assert_eq!(status, StatusCode::OK);
    for (method, uri) in [
        (Method::GET, "/api/runs"),
        (Method::GET, "/api/scenarios"),
        (Method::GET, "/api/openapi.json"),
        (Method::POST, "/api/runs"),
        (Method::GET, "/api/runs/x"),
    ] {
        let (status, headers, body) = call(&router, method.clone(), uri, None, None).await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {uri}");
        assert_eq!(body["error"]["code"], "unauthorized");
        assert_eq!(headers[header::WWW_AUTHENTICATE], "Bearer");
        let (status, _, _) = call(&router, method.clone(), uri, None, Some("wrong")).await;
        assert_eq!(status, StatusCode::UNAUTHORIZED);
    }
    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/runs",
        Some(json!({"world": "kinematic", "scenario": "paper-low", "duration_s": 1.0})),
        Some("s3cret"),
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED);
    let run = wait_final(&router, body["id"].as_str().unwrap(), Some("s3cret")).await;
    assert_eq!(run["status"], "succeeded");
}

#[test]
fn a_public_address_needs_a_token() {
    let mut cfg = lcsim::server::ServerConfig::new("x.sqlite".into());
    cfg.addr = "0.0.0.0:8080".parse().unwrap();
    assert!(lcsim::server::check_exposure(&cfg).is_err());
    cfg.token = Some("t".into());
    assert!(lcsim::server::check_exposure(&cfg).is_ok());
    cfg.token = None;
    cfg.addr = "[::1]:8080".parse().unwrap();
    assert!(lcsim::server::check_exposure(&cfg).is_ok());
}

/// A sweep: the product of its lists, progress counts, per-run rows and aggregates.
#[tokio::test]
async fn a_sweep_runs_the_product_and_aggregates() {
    let dir = tempfile::tempdir().unwrap();
    let (_, router) = app(&config(&dir, 2, 64));
    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic",
            "scenarios": ["paper-medium", "paper-low"],
            "controllers": ["cdt-apf-mpc", "apf-mpc"],
            "aggressiveness": ["auto", 0.9],
            "seeds": [1],
            "duration_s": 15.0
        })),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}");
    let sweep = body["id"].as_str().unwrap().to_string();
    let runs: Vec<String> = body["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().into())
        .collect();
    assert_eq!(runs.len(), 8);
    for id in &runs {
        wait_final(&router, id, None).await;
    }
    let (status, _, view) = call(
        &router,
        Method::GET,
        &format!("/api/sweeps/{sweep}"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(view["total"], 8);
    assert_eq!(view["finished"], 8);
    assert_eq!(view["counts"]["succeeded"], 8);
    assert_eq!(view["runs"].as_array().unwrap().len(), 8);
    assert_eq!(view["runs"][0]["seed"], 1);
    let agg = &view["aggregates"];
    assert_eq!(agg["succeeded"], 8);
    assert_eq!(agg["collisions"], 0);
    // The low ego is slower than the car ahead: it keeps its lane whatever its rho_e.
    let lane_changes = view["runs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["summary"]["decision"] == "lane_change")
        .count();
    assert_eq!(agg["lane_changes"], lane_changes);
    assert!(lane_changes >= 2, "the medium ego changes lanes");
    assert!(view["runs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["scenario"] == "paper-low")
        .all(|r| r["summary"]["decision"] == "lane_keep"));
    let t = &agg["t_lane_change_done"];
    assert_eq!(t["n"], lane_changes);
    assert!(t["min"].as_f64().unwrap() <= t["mean"].as_f64().unwrap());
    assert!(t["mean"].as_f64().unwrap() <= t["max"].as_f64().unwrap());
    assert_eq!(agg["min_gap_m"]["n"], 8);

    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic", "scenarios": ["paper-medium", "atlantis"]})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(error_field(&body), Some("scenarios"));
    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic", "scenarios": ["paper-medium"], "seeds": (0..2000).collect::<Vec<u64>>()})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "too large");
    assert!(body["error"]["message"].as_str().unwrap().contains("limit"));
    let (status, _, body) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic", "scenarios": ["paper-medium"], "controlers": ["sumo"]})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(error_field(&body), Some("controlers"));
}

/// Posts a sweep of paper-medium SUMO runs (seeds 0 and 1) and waits for them; their ids.
async fn sumo_sweep(router: &axum::Router, keep_traces: Option<bool>) -> Vec<String> {
    let mut body = json!({"scenarios": ["paper-medium"], "seeds": [0, 1], "world": "sumo"});
    if let Some(keep) = keep_traces {
        body["keep_traces"] = json!(keep);
    }
    let (status, _, body) = call(router, Method::POST, "/api/sweeps", Some(body), None).await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}");
    let runs: Vec<String> = body["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    for id in &runs {
        let run = wait_final(router, id, None).await;
        assert_eq!(run["status"], "succeeded", "{run}");
    }
    runs
}

/// A sweep keeps its runs' summaries only unless asked for their traces: the same runs
/// in real SUMO then take less than a tenth of the bytes in the SQLite file, their summary
/// is there, and their trace and FCD answer 404 `trace_not_kept` (a run with its traces
/// answers 200).
#[tokio::test]
async fn a_summaries_only_sweep_stores_a_tenth_of_the_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(&dir, 2, 64);
    let (_, router) = app(&cfg);
    let full = sumo_sweep(&router, Some(true)).await;
    let lean = sumo_sweep(&router, None).await;
    // Measured in the file, through a connection of its own.
    let store = lcsim::server::Store::open(&cfg.db).unwrap();
    let bytes =
        |ids: &[String]| -> u64 { ids.iter().map(|id| store.stored_bytes(id).unwrap()).sum() };
    let (full_bytes, lean_bytes) = (bytes(&full), bytes(&lean));
    eprintln!(
        "paper-medium SUMO run, 20 s: {} bytes stored per run with its trace and FCD, {} \
         with its summary only ({:.1}x less)",
        full_bytes / 2,
        lean_bytes / 2,
        full_bytes as f64 / lean_bytes as f64
    );
    assert!(lean_bytes > 0, "the summary and parameters are stored");
    assert!(
        lean_bytes * 10 < full_bytes,
        "summaries only: {lean_bytes} bytes, with traces: {full_bytes} bytes"
    );
    for (id, kept) in [(&full[0], true), (&lean[0], false)] {
        let (status, _, run) =
            call(&router, Method::GET, &format!("/api/runs/{id}"), None, None).await;
        assert_eq!(status, StatusCode::OK);
        assert_eq!(run["keep_trace"], kept);
        assert_eq!(run["summary"]["decision"], "lane_change", "{run}");
        for what in ["trace", "fcd"] {
            let (status, _, body) = call(
                &router,
                Method::GET,
                &format!("/api/runs/{id}/{what}"),
                None,
                None,
            )
            .await;
            if kept {
                assert_eq!(status, StatusCode::OK, "{what}: {body}");
            } else {
                assert_eq!(status, StatusCode::NOT_FOUND, "{what}: {body}");
                assert_eq!(body["error"]["code"], "trace_not_kept");
                assert!(body["error"]["message"]
                    .as_str()
                    .unwrap()
                    .contains("keep_traces"));
            }
        }
    }
}

/// `DELETE /api/sweeps/{id}`: the queued runs are cancelled at once, the running one stops
/// at its next step; a second cancel finds nothing left to stop; an unknown sweep is 404.
#[tokio::test]
async fn cancel_a_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let (executor, _gate) = gated();
    let (_, router) = app_with(executor, &config(&dir, 1, 16));
    let (status, _, accepted) = call(
        &router,
        Method::POST,
        "/api/sweeps",
        Some(json!({"world": "kinematic", "scenarios": ["paper-high"], "seeds": [1, 2, 3]})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{accepted}");
    let sweep = accepted["id"].as_str().unwrap().to_string();
    let first = accepted["runs"][0].as_str().unwrap().to_string();
    // The first run holds the only slot at its first step (the gate stays shut).
    let mut held = false;
    for _ in 0..20_000 {
        let (_, _, run) = call(
            &router,
            Method::GET,
            &format!("/api/runs/{first}"),
            None,
            None,
        )
        .await;
        if run["status"] == "running" && run.get("progress").is_some() {
            held = true;
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
    assert!(held, "run {first} never reached its first step");
    let path = format!("/api/sweeps/{sweep}");
    let (status, _, body) = call(&router, Method::DELETE, &path, None, None).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(
        (&body["cancelled"], &body["cancelling"], &body["finished"]),
        (&json!(2), &json!(1), &json!(0)),
        "{body}"
    );
    for id in accepted["runs"].as_array().unwrap() {
        let run = wait_final(&router, id.as_str().unwrap(), None).await;
        assert_eq!(run["status"], "cancelled", "{run}");
    }
    let (_, _, view) = call(&router, Method::GET, &path, None, None).await;
    assert_eq!(view["counts"]["cancelled"], 3, "{view}");
    let (status, _, body) = call(&router, Method::DELETE, &path, None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        (&body["cancelled"], &body["finished"]),
        (&json!(0), &json!(3))
    );
    let (status, _, body) = call(
        &router,
        Method::DELETE,
        "/api/sweeps/s0000000000000000",
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
}
