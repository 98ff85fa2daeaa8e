#![cfg(feature = "sumo")]
//! What the web page fetches instead of the whole trace, in-process against real runs of
//! the constant-speed world: `GET /api/runs/{id}/series` (downsampled, first and last step
//! kept, values as in the trace), `GET /api/runs/{id}/frames` (a time window), the sweep
//! list, the page's own files at `/`, and 4xx JSON errors for bad query parameters.

mod server_support;
use server_support as common;

use axum::http::{header, Method, Request, StatusCode};
use common::*;
use serde_json::{json, Value};

async fn finished_run(router: &axum::Router) -> (String, Vec<Value>) {
    let (status, _, body) = call(
        router,
        Method::POST,
        "/api/runs",
        Some(json!({"scenario": "paper-medium", "world": "kinematic"})),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}");
    let id = body["id"].as_str().unwrap().to_string();
    assert_eq!(wait_final(router, &id, None).await["status"], "succeeded");
    let (status, _, trace) = call(
        router,
        Method::GET,
        &format!("/api/runs/{id}/trace"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    (id, trace.as_array().unwrap().clone())
}

#[tokio::test]
async fn series_are_downsampled_keeping_the_ends_and_the_trace_values() {
    let dir = tempfile::tempdir().unwrap();
    let (_state, router) = app(&config(&dir, 1, 8));
    let (id, trace) = finished_run(&router).await;
    let n = trace.len();
    assert_eq!(n, 400);

    for max in [2, 7, 399, 400, 2000] {
        let (status, _, s) = call(
            &router,
            Method::GET,
            &format!(
                "/api/runs/{id}/series?fields=t,x,lc_intention,p_lc,v_preceding&max_points={max}"
            ),
            None,
            None,
        )
        .await;
        assert_eq!(status, StatusCode::OK, "{s}");
        assert_eq!(s["steps"], json!(n));
        let idx: Vec<usize> = s["indices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(idx.len(), max.min(n), "max_points {max}");
        assert_eq!(idx[0], 0);
        assert_eq!(*idx.last().unwrap(), n - 1);
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        for (k, &i) in idx.iter().enumerate() {
            let step = &trace[i];
            assert_eq!(s["fields"]["t"][k], step["t"]);
            assert_eq!(s["fields"]["x"][k], step["ego"]["x"]);
            let flag = if step["decision"]["lc_intention"].as_bool().unwrap() {
                1.0
            } else {
                0.0
            };
            assert_eq!(s["fields"]["lc_intention"][k].as_f64(), Some(flag));
            assert_eq!(
                s["fields"]["p_lc"][k],
                step["decision"]["gap_acceptance"]["p_lc"]
            );
            assert_eq!(s["fields"]["v_preceding"][k], step["preceding"]["speed"]);
        }
        assert_eq!(s["fields"].as_object().unwrap().len(), 5);
    }
    // No `fields`: every quantity; no `max_points`: up to 2000, so all 400 steps.
    let (status, _, s) = call(
        &router,
        Method::GET,
        &format!("/api/runs/{id}/series"),
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(s["indices"].as_array().unwrap().len(), n);
    assert_eq!(
        s["fields"].as_object().unwrap().len(),
        lcsim::record::SERIES_FIELDS.len()
    );
    // Eq. (10) at the ego, as the trace records it (null where a step has no field).
    for (name, key) in [
        ("field_value", "value"),
        ("force_x", "force_x"),
        ("force_y", "force_y"),
    ] {
        let values = s["fields"][name].as_array().unwrap();
        for (v, step) in values.iter().zip(&trace) {
            let recorded = step["field"].get(key).cloned().unwrap_or(Value::Null);
            assert_eq!(v, &recorded, "{name} at t = {}", step["t"]);
        }
        assert!(values.iter().any(Value::is_number), "{name}: some field");
    }

    // Bad query parameters: 422 naming the parameter, for any run.
    for (query, field) in [
        ("fields=x,nonsense", "fields"),
        ("fields=", "fields"),
        ("max_points=1", "max_points"),
        ("max_points=600001", "max_points"),
        ("max_points=-3", "max_points"),
        ("max_points=many", "max_points"),
        ("colour=red", "query"),
    ] {
        for run in [id.as_str(), "rnosuchrun"] {
            let (status, _, body) = call(
                &router,
                Method::GET,
                &format!("/api/runs/{run}/series?{query}"),
                None,
                None,
            )
            .await;
            assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{query}: {body}");
            assert_eq!(body["error"]["code"], "invalid_field", "{query}");
            if field != "query" {
                assert_eq!(body["error"]["field"], field, "{query}: {body}");
            }
        }
    }
    let (status, _, body) = call(
        &router,
        Method::GET,
        "/api/runs/rnosuchrun/series",
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
}

#[tokio::test]
async fn frames_are_the_steps_of_a_time_window() {
    let dir = tempfile::tempdir().unwrap();
    let (_state, router) = app(&config(&dir, 1, 8));
    let (id, trace) = finished_run(&router).await;
    let get = |q: String| {
        let router = router.clone();
        let id = id.clone();
        async move {
            call(
                &router,
                Method::GET,
                &format!("/api/runs/{id}/frames?{q}"),
                None,
                None,
            )
            .await
        }
    };

    let (status, _, f) = get("from=1.0&to=2.0".into()).await;
    assert_eq!(status, StatusCode::OK, "{f}");
    let expected: Vec<&Value> = trace
        .iter()
        .filter(|s| (1.0..=2.0).contains(&s["t"].as_f64().unwrap()))
        .collect();
    assert!(expected.len() >= 20);
    let frames = f["frames"].as_array().unwrap();
    assert_eq!(frames.len(), expected.len());
    // The run's road: in its view (not in the list), with its lanes.
    let (_, _, view) = call(&router, Method::GET, &format!("/api/runs/{id}"), None, None).await;
    let road: lcsim::road::RoadLayout = serde_json::from_value(view["road"].clone()).unwrap();
    assert_eq!(road.lanes.len(), 2, "paper-medium's two lanes");
    let (_, _, list) = call(&router, Method::GET, "/api/runs", None, None).await;
    assert!(list["runs"][0].get("road").is_none(), "{list}");
    let (mut corridors, mut plans) = (0, 0);
    for (a, b) in frames.iter().zip(expected) {
        // A frame is the trace's step, plus its corridor and its planned horizon in
        // network coordinates.
        let mut step = a.clone();
        let drawn = step.as_object_mut().unwrap().remove("corridor_network");
        let plan = step.as_object_mut().unwrap().remove("plan_network");
        assert_eq!(&step, b, "a frame is the trace's step");
        match plan {
            None => assert!(b.get("plan").is_none(), "{a}"),
            Some(plan) => {
                plans += 1;
                let recorded = b["plan"].as_array().unwrap();
                assert!(recorded.len() > 1, "{b}");
                let plan = plan.as_array().unwrap();
                assert_eq!(plan.len(), recorded.len());
                for (p, q) in plan.iter().zip(recorded) {
                    let (s, d) = (q[0].as_f64().unwrap(), q[1].as_f64().unwrap());
                    assert_eq!(p, &json!(road.reference.to_network(s, d).0));
                }
            }
        }
        let Some(drawn) = drawn else {
            assert!(b["corridor"].is_null(), "{a}");
            continue;
        };
        corridors += 1;
        let c = &b["corridor"];
        for bound in ["lower", "upper"] {
            let points = drawn[bound].as_array().unwrap();
            assert_eq!(points.len(), c["x"].as_array().unwrap().len());
            for (k, p) in points.iter().enumerate() {
                let (s, d) = (c["x"][k].as_f64().unwrap(), c[bound][k].as_f64().unwrap());
                let (q, _) = road.reference.to_network(s, d);
                assert_eq!(p, &json!(q), "{bound} {k}");
                // paper-medium's straight road along +x is its own frame.
                assert!((q[0] - s).abs() < 1e-9 && (q[1] - d).abs() < 1e-9);
            }
        }
    }
    assert!(
        corridors > 0,
        "the lane change between 1 s and 2 s has corridors"
    );
    assert_eq!(plans, frames.len(), "every step of the pilot has its plan");
    assert_eq!(f["more"], false);
    let first = f["first_index"].as_u64().unwrap() as usize;
    assert_eq!(trace[first]["t"], frames[0]["t"]);

    // `limit` caps the window from its start; `more` says there is more.
    let (_, _, f) = get("from=1.0&to=2.0&limit=5".into()).await;
    assert_eq!(f["frames"].as_array().unwrap().len(), 5);
    assert_eq!(f["more"], true);
    assert_eq!(f["first_index"].as_u64().unwrap() as usize, first);
    // The whole run by default, capped at 400; a window that ends before it starts is empty.
    let (_, _, f) = get(String::new()).await;
    assert_eq!(f["frames"].as_array().unwrap().len(), 400);
    assert_eq!(f["first_index"], 0);
    let (status, _, f) = get("from=5&to=4".into()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(f["frames"], json!([]));
    let (_, _, f) = get("from=1000".into()).await;
    assert_eq!(f["frames"], json!([]));
    assert_eq!(f["first_index"], json!(trace.len()));

    for (query, field) in [
        ("from=NaN", "from"),
        ("to=inf", "to"),
        ("from=soon", "from"),
        ("limit=0", "limit"),
        ("limit=2001", "limit"),
    ] {
        let (status, _, body) = get(query.into()).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{query}: {body}");
        assert_eq!(body["error"]["field"], field, "{query}: {body}");
    }
    let (status, _, _) = call(
        &router,
        Method::GET,
        "/api/runs/rnosuchrun/frames",
        None,
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn sweeps_are_listed_newest_first() {
    let dir = tempfile::tempdir().unwrap();
    let (_state, router) = app(&config(&dir, 1, 16));
    let mut ids = Vec::new();
    for seeds in [json!([0]), json!([1, 2])] {
        let (status, _, body) = call(
            &router,
            Method::POST,
            "/api/sweeps",
            Some(json!({"scenarios": ["paper-medium"], "seeds": seeds, "world": "kinematic"})),
            None,
        )
        .await;
        assert_eq!(status, StatusCode::ACCEPTED, "{body}");
        for run in body["runs"].as_array().unwrap() {
            wait_final(&router, run.as_str().unwrap(), None).await;
        }
        ids.push(body["id"].as_str().unwrap().to_string());
    }
    let (status, _, list) = call(&router, Method::GET, "/api/sweeps", None, None).await;
    assert_eq!(status, StatusCode::OK, "{list}");
    assert_eq!(list["total"], 2);
    assert_eq!(list["sweeps"][0]["id"], ids[1].as_str());
    assert_eq!(list["sweeps"][0]["total"], 2);
    assert_eq!(list["sweeps"][0]["finished"], 2);
    assert_eq!(list["sweeps"][1]["id"], ids[0].as_str());
    assert_eq!(list["sweeps"][1]["request"]["seeds"], json!([0]));
    let (_, _, page) = call(
        &router,
        Method::GET,
        "/api/sweeps?limit=1&offset=1",
        None,
        None,
    )
    .await;
    assert_eq!(page["sweeps"].as_array().unwrap().len(), 1);
    assert_eq!(page["sweeps"][0]["id"], ids[0].as_str());
    for q in ["limit=0", "limit=501", "offset=-1"] {
        let (status, _, _) = call(
            &router,
            Method::GET,
            &format!("/api/sweeps?{q}"),
            None,
            None,
        )
        .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{q}");
    }
}

#[tokio::test]
async fn the_page_is_served_at_the_root() {
    let dir = tempfile::tempdir().unwrap();
    let (_state, router) = app(&config(&dir, 1, 8));
    for (path, kind, needle) in [
        ("/", "text/html", "id=\"launch-form\""),
        ("/index.html", "text/html", "<script src=\"/app.js\">"),
        ("/app.js", "text/javascript", "/api/runs"),
        ("/style.css", "text/css", "@media"),
    ] {
        let req = Request::builder()
            .uri(path)
            .body(axum::body::Body::empty())
            .unwrap();
        let res = tower::ServiceExt::oneshot(router.clone(), req)
            .await
            .unwrap();
        assert_eq!(res.status(), StatusCode::OK, "{path}");
        let ct = res.headers()[header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .to_string();
        assert!(ct.starts_with(kind), "{path}: {ct}");
        let body = axum::body::to_bytes(res.into_body(), usize::MAX)
            .await
            .unwrap();
        assert!(String::from_utf8_lossy(&body).contains(needle), "{path}");
    }
    // The page's files are the ones in web/ (embedded at build time).
    let disk = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/web/app.js")).unwrap();
    assert_eq!(lcsim::server::page::APP_JS, disk);
    // Elsewhere the API's JSON 404 still answers.
    let (status, _, body) = call(&router, Method::GET, "/nothing-here", None, None).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body["error"]["code"], "route_not_found");
}
