#![cfg(feature = "sumo")]
//! A run's fleet of egos through the HTTP API: the real `lcsim serve` binary on a loopback
//! port with a real SQLite file, real SUMO through the real worker. A two-ego run lists both
//! egos with the drivers and summaries `lcsim run` writes into result.json for the same
//! request, each ego's trace, series and frames are its own record, an unknown ego is a
//! 404 naming it, and a sweep's table can be read for one ego.

mod server_support;

use serde_json::{json, Value};
use server_support::{client, fleet_request, fleet_routes, http_wait_final, ServerProcess};
use std::process::Command;

const DURATION_S: f64 = 10.0;

async fn get(http: &reqwest::Client, url: String) -> (u16, Value) {
    let r = http.get(&url).send().await.unwrap();
    let status = r.status().as_u16();
    let text = r.text().await.unwrap();
    let body = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{url}: {e}: {text}"));
    (status, body)
}

/// A summary without its per-step compute times (wall-clock figures, never equal twice).
fn figures(summary: &Value) -> Value {
    let mut s = summary.clone();
    s.as_object_mut()
        .unwrap_or_else(|| panic!("not a summary: {summary}"))
        .remove("step_time_us");
    s
}

/// A 404 error body naming `what` in its message.
fn assert_not_found(status: u16, body: &Value, code: &str, what: &str) {
    assert_eq!(status, 404, "{body}");
    assert_eq!(body["error"]["code"], code, "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains(what), "{message}");
}

#[test]
fn a_runs_egos_are_listed_each_with_its_own_record() {
    let dir = tempfile::tempdir().unwrap();
    // The same request through `lcsim run`, for result.json's records.
    let files = dir.path().join("files");
    std::fs::create_dir_all(&files).unwrap();
    std::fs::write(files.join("two_lane.net.xml"), server_support::TWO_LANE_NET).unwrap();
    std::fs::write(files.join("fleet.rou.xml"), fleet_routes()).unwrap();
    let out = dir.path().join("cli-run");
    let cli = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args([
            "run", "--world", "sumo", "--ego", "a", "--egos", "b", "--net",
        ])
        .arg(files.join("two_lane.net.xml"))
        .arg("--routes")
        .arg(files.join("fleet.rou.xml"))
        .args(["--duration", &DURATION_S.to_string(), "--out"])
        .arg(&out)
        .env_remove("LCSIM_TOKEN")
        .output()
        .unwrap();
    assert!(
        cli.status.success(),
        "lcsim run: {}",
        String::from_utf8_lossy(&cli.stderr)
    );
    let result: Value =
        serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(
        result["fleet"].as_array().unwrap().len(),
        1,
        "one fleet ego"
    );

    let server = ServerProcess::start(&dir.path().join("fleet.sqlite"), &["--workers", "1"]);
    let base = server.base.clone();
    let http = client();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let accepted: Value = http
            .post(format!("{base}/api/runs"))
            .json(&fleet_request(DURATION_S))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let id = accepted["id"]
            .as_str()
            .unwrap_or_else(|| panic!("{accepted}"));
        let run = http_wait_final(&http, &base, id).await;
        assert_eq!(run["status"], "succeeded", "{run}");

        // Both egos, the main one first, with result.json's drivers and summaries.
        let (status, list) = get(&http, format!("{base}/api/runs/{id}/egos")).await;
        assert_eq!(status, 200, "{list}");
        assert_eq!(list["id"], id);
        assert_eq!(list["status"], "succeeded");
        let egos = list["egos"].as_array().unwrap();
        let ids: Vec<&str> = egos.iter().map(|e| e["id"].as_str().unwrap()).collect();
        assert_eq!(ids, ["a", "b"], "{list}");
        let (main, fleet) = (&egos[0], &egos[1]);
        let recorded = &result["fleet"][0];
        assert_eq!(recorded["id"], "b");
        assert_eq!(main["role"], "ego");
        assert_eq!(fleet["role"], "fleet");
        assert_eq!(main["driver"], "cdt-apf-mpc");
        assert_eq!(fleet["driver"], recorded["driver"]);
        assert_eq!(main["end"], result["end"]);
        assert_eq!(fleet["end"], recorded["end"]);
        assert_eq!(
            main["summary"], run["summary"],
            "the main ego's is the run's"
        );
        assert_eq!(figures(&main["summary"]), figures(&result["summary"]));
        assert_eq!(figures(&fleet["summary"]), figures(&recorded["summary"]));
        assert_ne!(
            figures(&main["summary"]),
            figures(&fleet["summary"]),
            "two records"
        );
        for ego in egos {
            assert_eq!(ego["trace_stored"], true);
            assert!(ego["failure"].is_null(), "{ego}");
        }

        // Each ego's trace is its own record: result.json's steps (times and positions),
        // and the other ego is among the vehicles it saw, where that one's own record has it.
        let (_, trace_a) = get(&http, format!("{base}/api/runs/{id}/egos/a/trace")).await;
        let (_, trace_b) = get(&http, format!("{base}/api/runs/{id}/egos/b/trace")).await;
        let (_, run_trace) = get(&http, format!("{base}/api/runs/{id}/trace")).await;
        assert_eq!(trace_a, run_trace, "the main ego's trace is the run's");
        let (trace_a, trace_b) = (trace_a.as_array().unwrap(), trace_b.as_array().unwrap());
        for (name, served, recorded) in [
            ("a", trace_a, result["trace"].as_array().unwrap()),
            ("b", trace_b, recorded["trace"].as_array().unwrap()),
        ] {
            assert_eq!(served.len(), recorded.len(), "{name}");
            assert_eq!(served.len(), (DURATION_S / 0.05) as usize, "{name}");
            for (s, r) in served.iter().zip(recorded) {
                assert_eq!(s["t"], r["t"], "{name}");
                assert_eq!(s["ego"]["x"], r["ego"]["x"], "{name} at t = {}", s["t"]);
                assert_eq!(s["ego"]["y"], r["ego"]["y"], "{name} at t = {}", s["t"]);
            }
        }
        let mut seen = 0;
        for (sa, sb) in trace_a.iter().zip(trace_b) {
            assert_eq!(sa["t"], sb["t"], "one clock");
            let others = |s: &Value| -> Vec<String> {
                s["others"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|o| o["id"].as_str().unwrap().to_string())
                    .collect()
            };
            assert!(!others(sa).contains(&"a".to_string()), "a sees itself");
            assert!(!others(sb).contains(&"b".to_string()), "b sees itself");
            if let Some(b) = sa["others"]
                .as_array()
                .unwrap()
                .iter()
                .find(|o| o["id"] == "b")
            {
                seen += 1;
                let moved = (b["x"].as_f64().unwrap() - sb["ego"]["x"].as_f64().unwrap())
                    .hypot(b["y"].as_f64().unwrap() - sb["ego"]["y"].as_f64().unwrap());
                assert!(
                    moved < 0.05,
                    "t = {}: b is {moved} m from its record",
                    sa["t"]
                );
            }
        }
        assert!(seen > 0, "a never saw b");
        let ahead =
            trace_b[0]["ego"]["x"].as_f64().unwrap() - trace_a[0]["ego"]["x"].as_f64().unwrap();
        assert!(
            (ahead - 15.0).abs() < 0.5,
            "b starts 15 m ahead of a: {ahead}"
        );

        // Its series and frames, with the shapes of the run's own.
        let (status, series) = get(
            &http,
            format!("{base}/api/runs/{id}/egos/b/series?fields=t,x,y&max_points=100000"),
        )
        .await;
        assert_eq!(status, 200, "{series}");
        assert_eq!(series["ego"], "b");
        assert_eq!(series["steps"], trace_b.len());
        for (k, step) in trace_b.iter().enumerate() {
            assert_eq!(series["fields"]["x"][k], step["ego"]["x"]);
            assert_eq!(series["fields"]["t"][k], step["t"]);
        }
        let (_, own) = get(
            &http,
            format!("{base}/api/runs/{id}/series?fields=t,x,y&max_points=100000"),
        )
        .await;
        let (_, main_series) = get(
            &http,
            format!("{base}/api/runs/{id}/egos/a/series?fields=t,x,y&max_points=100000"),
        )
        .await;
        assert_eq!(main_series["fields"], own["fields"]);
        assert!(
            own.get("ego").is_none(),
            "the run's own series is as it was: {}",
            own["ego"]
        );
        let (status, frames) = get(
            &http,
            format!("{base}/api/runs/{id}/egos/b/frames?from=1&to=2&limit=5"),
        )
        .await;
        assert_eq!(status, 200, "{frames}");
        assert_eq!(frames["ego"], "b");
        assert_eq!(frames["more"], true);
        let first = frames["first_index"].as_u64().unwrap() as usize;
        assert_eq!(frames["frames"].as_array().unwrap().len(), 5);
        for (k, f) in frames["frames"].as_array().unwrap().iter().enumerate() {
            assert_eq!(f["t"], trace_b[first + k]["t"]);
            assert_eq!(f["ego"], trace_b[first + k]["ego"]);
        }

        // An unknown ego, or run: a 404 naming it, on every route of an ego.
        for route in ["trace", "series", "frames"] {
            let (status, body) =
                get(&http, format!("{base}/api/runs/{id}/egos/nobody/{route}")).await;
            assert_not_found(status, &body, "not_found", "`nobody`");
            let message = body["error"]["message"].as_str().unwrap();
            assert!(
                message.contains("a, b"),
                "the run's egos are named: {message}"
            );
            let (status, body) = get(&http, format!("{base}/api/runs/r0/egos/a/{route}")).await;
            assert_not_found(status, &body, "not_found", "`r0`");
        }
        let (status, body) = get(&http, format!("{base}/api/runs/r0/egos")).await;
        assert_not_found(status, &body, "not_found", "`r0`");
        let (status, body) = get(
            &http,
            format!("{base}/api/runs/{id}/egos/b/series?fields=nope"),
        )
        .await;
        assert_eq!(status, 422, "{body}");
        assert_eq!(body["error"]["field"], "fields");
    });
}

/// The SUMO scenario of [`fleet_routes`] as a `.sumocfg` with its files, as a sweep takes it.
fn fleet_sumocfg() -> Value {
    let config = r#"<configuration>
    <input>
        <net-file value="two_lane.net.xml"/>
        <route-files value="fleet.rou.xml"/>
    </input>
    <time>
        <step-length value="0.05"/>
    </time>
</configuration>
"#;
    json!({"config": config, "files": {
        "two_lane.net.xml": server_support::TWO_LANE_NET,
        "fleet.rou.xml": fleet_routes(),
    }})
}

#[test]
fn a_sweeps_table_is_read_for_one_ego() {
    let dir = tempfile::tempdir().unwrap();
    let server = ServerProcess::start(&dir.path().join("sweep.sqlite"), &["--workers", "2"]);
    let base = server.base.clone();
    let http = client();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let accepted: Value = http
            .post(format!("{base}/api/sweeps"))
            .json(
                &json!({"sumocfg": fleet_sumocfg(), "ego": "a", "egos": ["b"],
                          "seeds": [1, 2], "duration_s": 6}),
            )
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let sweep = accepted["id"]
            .as_str()
            .unwrap_or_else(|| panic!("{accepted}"));
        let runs: Vec<String> = accepted["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap().to_string())
            .collect();
        for id in &runs {
            let run = http_wait_final(&http, &base, id).await;
            assert_eq!(run["status"], "succeeded", "{run}");
        }
        let (_, plain) = get(&http, format!("{base}/api/sweeps/{sweep}")).await;
        assert!(plain.get("ego").is_none(), "{plain}");
        assert!(
            plain["runs"][0].get("ego").is_none(),
            "unchanged without `ego`"
        );

        // `ego=b`: each run's row is its fleet ego's record.
        let (status, by_b) = get(&http, format!("{base}/api/sweeps/{sweep}?ego=b")).await;
        assert_eq!(status, 200, "{by_b}");
        assert_eq!(by_b["ego"], "b");
        assert_eq!(by_b["total"], 2);
        assert_eq!(by_b["aggregates"]["succeeded"], 2);
        for row in by_b["runs"].as_array().unwrap() {
            let id = row["id"].as_str().unwrap();
            let (_, egos) = get(&http, format!("{base}/api/runs/{id}/egos")).await;
            let b = &egos["egos"][1];
            assert_eq!(b["id"], "b");
            assert_eq!(row["ego"]["presence"], "found", "{row}");
            assert_eq!(row["ego"]["role"], "fleet");
            assert_eq!(row["ego"]["driver"], b["driver"]);
            assert_eq!(row["ego"]["rho_e"], b["rho_e"]);
            assert_eq!(row["summary"], b["summary"]);
            let main = plain["runs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["id"] == id)
                .unwrap();
            assert_ne!(row["summary"], main["summary"], "not the main ego's");
            // A summaries-only sweep keeps no fleet trace either.
            let (status, body) = get(&http, format!("{base}/api/runs/{id}/egos/b/trace")).await;
            assert_not_found(status, &body, "trace_not_kept", "`b`");
        }
        // `ego=a`: the main ego's rows, as without the parameter.
        let (_, by_a) = get(&http, format!("{base}/api/sweeps/{sweep}?ego=a")).await;
        for (row, main) in by_a["runs"]
            .as_array()
            .unwrap()
            .iter()
            .zip(plain["runs"].as_array().unwrap())
        {
            assert_eq!(row["ego"]["role"], "ego");
            assert_eq!(row["summary"], main["summary"]);
        }
        assert_eq!(by_a["aggregates"], plain["aggregates"]);
        // A vehicle no run drove: missing in every row, not the main ego's row.
        let (_, by_slow) = get(&http, format!("{base}/api/sweeps/{sweep}?ego=a_slow")).await;
        for row in by_slow["runs"].as_array().unwrap() {
            assert_eq!(row["ego"]["presence"], "missing", "{row}");
            assert!(row["summary"].is_null(), "{row}");
            assert!(row["ego"]["role"].is_null());
            assert_eq!(row["status"], "succeeded", "the run itself succeeded");
        }
        assert_eq!(by_slow["aggregates"]["succeeded"], 0);
        // Not an id: 422 naming the parameter.
        let (status, body) = get(&http, format!("{base}/api/sweeps/{sweep}?ego=a%20b")).await;
        assert_eq!(status, 422, "{body}");
        assert_eq!(body["error"]["field"], "ego");
        let (status, body) = get(&http, format!("{base}/api/sweeps/s0?ego=b")).await;
        assert_not_found(status, &body, "not_found", "`s0`");
    });
}
