#![cfg(feature = "sumo")]
//! Random parameter overrides, inside and outside their declared ranges, never crash
//! anything: `RunRequest::validate` accepts a value in its range (or refuses it by a
//! check across fields, naming a parameter), refuses one outside it naming exactly that
//! parameter, and an accepted run ends with a result or a typed error, never a panic.
//! The second test sends such overrides to a real `lcsim serve` over its socket: every
//! answer is 202 or 422, never a 5xx, no accepted run fails with a panic, and the server
//! keeps serving.
//!
//! The values come from each parameter's declaration (`Params::describe`: kind and
//! range), so a parameter added later is covered without touching this file.

mod server_support;

use lcsim::params::{ParamInfo, ParamKind, ParamRange, Params};
use lcsim::run::{execute, RunRequest, WorldKind};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Value};
use std::sync::atomic::AtomicBool;

/// What a generated override is meant to be.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Expect {
    /// Inside the declared range: only a check across fields may refuse it.
    InRange,
    /// Outside the range or of the wrong type: must be refused, naming the key.
    Refused,
}

/// Simulated time of every run here: long enough for the decision and the MPC to act
/// on every parameter, short enough for hundreds of cases.
const DURATION_S: f64 = 0.5;

/// A finite number in `r`, drawn from `u` in [0, 1] (open ends nudged inside).
fn inside(r: &ParamRange, u: f64, integer: bool) -> f64 {
    let (lo, hi) = (r.min, r.max);
    let mut v = lo + u * (hi - lo);
    if integer {
        v = v.round();
    }
    let nudge = |v: f64, toward: f64| {
        if integer {
            toward.signum() + v
        } else {
            v + toward.signum() * (hi - lo).abs().max(1e-12) * 1e-6
        }
    };
    if r.min_open && v <= lo {
        v = nudge(lo, 1.0);
    }
    if r.max_open && v >= hi {
        v = nudge(hi, -1.0);
    }
    v.clamp(lo, hi)
}

/// A value outside the declared range or of the wrong JSON type.
fn outside(info: &ParamInfo, pick: u8, u: f64) -> Value {
    let r = info.range;
    let width = (r.max - r.min).abs().max(1.0);
    match (info.kind, pick % 6) {
        (ParamKind::Boolean, 0..=2) => json!("yes"),
        (ParamKind::Boolean, _) => json!(1),
        (_, 0) => json!(r.min - width * (0.001 + u)),
        (_, 1) => json!(r.max + width * (0.001 + u)),
        (_, 2) => json!(if r.min_open { r.min } else { -1e308 }),
        (_, 3) => json!(if r.max_open { r.max } else { 1e308 }),
        (_, 4) => json!("NaN"),
        (ParamKind::Numbers(n), _) => json!(vec![r.min; n + 1]),
        (_, _) => json!([r.min]),
    }
}

/// The JSON value of an in-range override.
fn in_range_value(info: &ParamInfo, u: f64, flag: bool) -> Value {
    let r = info.range;
    match info.kind {
        ParamKind::Boolean => json!(flag),
        ParamKind::Integer => json!(inside(&r, u, true) as u64),
        ParamKind::Number => json!(inside(&r, u, false)),
        ParamKind::Numbers(n) => Value::Array(
            (0..n)
                .map(|i| json!(inside(&r, (u + 0.37 * i as f64) % 1.0, false)))
                .collect(),
        ),
    }
}

/// One case: a parameter, a value, what it should do, and where the run happens.
fn case() -> impl Strategy<Value = (String, Value, Expect)> {
    let infos = Params::describe();
    let n = infos.len();
    (
        0..n,
        any::<bool>(),
        0.0..=1.0f64,
        any::<u8>(),
        any::<bool>(),
    )
        .prop_map(move |(i, in_range, u, pick, flag)| {
            let info = &infos[i];
            if in_range {
                (
                    info.key.clone(),
                    in_range_value(info, u, flag),
                    Expect::InRange,
                )
            } else {
                (info.key.clone(), outside(info, pick, u), Expect::Refused)
            }
        })
}

/// `{"section": {"name": value}}` for the dotted key `section.name`.
fn nested(key: &str, value: Value) -> Value {
    let (section, name) = key.split_once('.').expect("dotted key");
    json!({ section: { name: value } })
}

fn request(key: &str, value: Value, world: WorldKind) -> RunRequest {
    RunRequest {
        scenario: Some("paper-medium".into()),
        world,
        duration_s: DURATION_S,
        params: Some(nested(key, value)),
        ..RunRequest::default()
    }
}

proptest! {
    #![proptest_config(Config { cases: 160, failure_persistence: None, ..Config::default() })]

    /// In-process, constant-speed world: validation never panics, refuses exactly the
    /// values outside their range (naming the key), and an accepted run returns.
    #[test]
    fn overrides_are_refused_by_key_or_run_to_an_end((key, value, expect) in case()) {
        let req = request(&key, value.clone(), WorldKind::Kinematic);
        let validated = std::panic::catch_unwind(|| req.validate());
        let validated = validated.map_err(|_| TestCaseError::fail(format!("validate panicked on {key} = {value}")))?;
        match (expect, validated) {
            (Expect::Refused, Ok(_)) => {
                return Err(TestCaseError::fail(format!("{key} = {value} is outside its range but was accepted")));
            }
            (Expect::Refused, Err(e)) => {
                prop_assert_eq!(e.field.clone(), format!("params.{key}"), "{}", e);
            }
            (Expect::InRange, Err(e)) => {
                // Only a check across fields may refuse an in-range value, and it names
                // a parameter.
                prop_assert!(e.field.starts_with("params."), "{key} = {value}: {e}");
            }
            (Expect::InRange, Ok(run)) => {
                // The run records the exact parameters it was given.
                let (section, name) = key.split_once('.').unwrap();
                let recorded = serde_json::to_value(&run.spec.params).unwrap();
                prop_assert_eq!(&recorded[section][name], &value);
                let dir = tempfile::tempdir().unwrap();
                let cancel = AtomicBool::new(false);
                let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    execute(&run, None, dir.path(), &mut |_| {}, &cancel)
                }));
                prop_assert!(outcome.is_ok(), "the run panicked with {} = {}", key, value);
            }
        }
    }
}

/// The same overrides against a real `lcsim serve`, half of them in SUMO.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_server_answers_every_override_and_keeps_serving() {
    let dir = tempfile::tempdir().unwrap();
    let mut server =
        server_support::ServerProcess::start(&dir.path().join("store.sqlite"), &["--workers", "2"]);
    let http = server_support::client();
    let mut runner = TestRunner::deterministic();
    let strategy = (case(), any::<bool>());

    let mut accepted = Vec::new();
    let mut refused = 0;
    for _ in 0..60 {
        let ((key, value, expect), in_sumo) = strategy.new_tree(&mut runner).unwrap().current();
        let world = if in_sumo { "sumo" } else { "kinematic" };
        let body = json!({
            "scenario": "paper-medium",
            "world": world,
            "duration_s": DURATION_S,
            "params": nested(&key, value.clone()),
        });
        let res = http
            .post(format!("{}/api/runs", server.base))
            .json(&body)
            .send()
            .await
            .unwrap_or_else(|e| panic!("{key} = {value}: the server did not answer: {e}"));
        let status = res.status().as_u16();
        let answer: Value = res.json().await.unwrap();
        match status {
            202 => {
                assert_eq!(
                    expect,
                    Expect::InRange,
                    "{key} = {value} accepted: {answer}"
                );
                accepted.push((key, value, answer["id"].as_str().unwrap().to_string()));
            }
            422 => {
                refused += 1;
                let field = answer["error"]["field"].as_str().unwrap_or_default();
                assert!(field.starts_with("params."), "{key} = {value}: {answer}");
                if expect == Expect::Refused {
                    assert_eq!(field, format!("params.{key}"), "{answer}");
                }
            }
            other => panic!("{key} = {value} ({world}): status {other}: {answer}"),
        }
    }
    assert!(
        refused > 0 && !accepted.is_empty(),
        "the cases cover both outcomes"
    );

    for (key, value, id) in &accepted {
        let view = server_support::http_wait_final(&http, &server.base, id).await;
        let error = view["error"].as_str().unwrap_or_default();
        assert!(
            !error.contains("panick"),
            "{key} = {value}: run {id} ended with {error}"
        );
    }
    let health = http
        .get(format!("{}/api/health", server.base))
        .send()
        .await
        .unwrap();
    assert_eq!(health.status(), 200);
    assert!(
        server.child.try_wait().unwrap().is_none(),
        "the server process is still running"
    );
}
