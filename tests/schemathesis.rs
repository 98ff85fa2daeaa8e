#![cfg(feature = "sumo")]
//! The OpenAPI document against the real server: schemathesis (pinned in mk/sumo.mk, in
//! the project's venv) generates requests from `/api/openapi.json` in every phase
//! (examples, coverage, fuzzing, stateful) and checks that the server never answers 5xx,
//! that every status and body is the documented one, and that what the schema allows
//! the server accepts (and what it refuses, the server refuses). So the document states
//! what the server enforces, and a drift between them fails here.
//!
//! Bounded: a fixed seed, derandomised generation, a fixed number of examples per
//! operation, one executor slot, a short queue (the fuzzer's runs beyond it get 429) and
//! a short wall-clock limit per run, so SUMO runs the fuzzer queues cannot make it slow.
//! Loopback only.

mod common;
mod server_support;

use server_support::ServerProcess;
use std::process::Command;
use std::time::Instant;

/// Test cases per operation and phase: enough to reach every documented constraint,
/// few enough for the whole run to stay well under three minutes on two cores.
const MAX_EXAMPLES: &str = "40";

/// Schemathesis's own configuration: every warning is displayed, and the ones that mean
/// the document and the server disagree (most generated bodies refused, data refused
/// that the schema allows) fail the run.
///
/// `positive_data_acceptance` (what the schema allows is accepted) is on everywhere but
/// the two operations that take a run's description. Every parameter's own range is in
/// the document now (declared once in `param_section!`, checked by `Params::validate`),
/// and so are the request's enums, the seed's and duration's bounds and the cross-field
/// rules between `scenario`, `net`/`routes`/`ego`, `world` and `controller`. What is left
/// cannot be written as JSON Schema, and schemathesis's coverage phase finds it at once
/// (it tries every bound and repeated values):
/// - both: the parameters' checks across values (`run::params_cross_field_note`): the
///   fuzzy breakpoints `aggressiveness.field_centres` and `velocity_centres` strictly
///   increasing (a schema cannot order an array's items; `[0, 0, 0, 0, 0]` is in range and
///   refused), each `aggressiveness.output_*` triangle ordered, `mpc.hp >= mpc.hc`,
///   `mpc.ts >= cosim.step_length`, `mpc.hp * mpc.ts <= 10 s`, `corridor.free_lookahead
///   <= corridor.max_length`, `cosim.progress_interval >= cosim.step_length` (a schema
///   cannot compare two values);
/// - `POST /api/runs`: a user's `net` and `routes` must be SUMO XML that the allowlist of
///   `src/confine` accepts, with a vehicle whose id is `ego` (a string schema cannot
///   parse XML; `""` is a string and refused);
/// - `POST /api/sweeps`: the product of its lists is at most 1000 runs, and SUMO's models
///   among `controllers` need the share 0 in `penetrations` (a schema here cannot say
///   "contains").
///
/// `use_after_free` is off: `DELETE /api/runs/{id}` cancels a run, whose record stays
/// (status `cancelled`), and `DELETE /api/sweeps/{id}` cancels a sweep's runs, which stays
/// with them. `ensure_resource_availability` is off for a run's trace (and its
/// series and frames), its egos' traces (and theirs) and FCD export, which exist only
/// once the run has ended (404 until then, as documented).
const CONFIG: &str = r#"
[warnings]
display = ["missing_auth", "validation_mismatch", "missing_deserializer", "unused_openapi_auth",
           "unsupported_regex", "method_not_allowed", "unresolvable_reference"]
fail-on = ["missing_auth", "validation_mismatch", "missing_deserializer", "unused_openapi_auth",
           "unsupported_regex", "unresolvable_reference"]

[checks.use_after_free]
enabled = false

[[operations]]
include-operation-id-regex = "^get_(ego_)?(trace|series|frames|fcd)$"
checks.ensure_resource_availability.enabled = false

[[operations]]
include-operation-id = "create_run"
checks.positive_data_acceptance.enabled = false

[[operations]]
include-operation-id = "create_sweep"
checks.positive_data_acceptance.enabled = false

"#;

/// The server's bearer token: with one, every operation but `/api/health` answers 401
/// without it, so schemathesis's authentication checks have something to check.
const TOKEN: &str = "schemathesis-test-token";

#[test]
fn the_openapi_document_states_what_the_server_enforces() {
    let schemathesis = common::venv_tool("schemathesis");
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("schemathesis.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let server = ServerProcess::start(
        &dir.path().join("s.sqlite"),
        &[
            "--workers",
            "1",
            // Room for every sweep schemathesis sends: a full queue answers 429, which
            // schemathesis counts as generated data refused, and how soon a queue of 8
            // filled depended on the machine's speed and load, not on the schema (seen:
            // "validation_mismatch" on POST /api/sweeps in CI and here under load).
            "--queue-limit",
            "100000",
            "--run-timeout",
            "5",
            "--token",
            TOKEN,
        ],
    );
    let started = Instant::now();
    let output = Command::new(&schemathesis)
        .arg("--config-file")
        .arg(&config)
        .arg("--no-color")
        .args(["run", &format!("{}/api/openapi.json", server.base)])
        .args(["--phases", "examples,coverage,fuzzing,stateful"])
        // Every check (the default; naming them here would override CONFIG's per-operation
        // choices): not_a_server_error, status_code_conformance, response_schema_conformance,
        // content types, headers, negative and positive data, authentication.
        .args(["-H", &format!("Authorization: Bearer {TOKEN}")])
        .args(["--max-examples", MAX_EXAMPLES])
        // Reproducible: derandomised generation (schemathesis then uses no seed and no
        // example database).
        .arg("--generation-deterministic")
        .args(["--workers", "1"])
        .args(["--request-timeout", "20"])
        .current_dir(dir.path())
        // No hidden state from the user's machine: schemathesis's own settings, proxies.
        .env_remove("SCHEMATHESIS_HOOKS")
        .env("NO_PROXY", "127.0.0.1")
        .output()
        .expect("run schemathesis");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    eprintln!(
        "schemathesis took {:.0} s:\n{text}",
        started.elapsed().as_secs_f64()
    );
    assert!(output.status.success(), "schemathesis failed:\n{text}");
    // The closing line: "=== No issues found in 42.97s ===" or "=== 3 failures in ... ===".
    let summary = text
        .lines()
        .rev()
        .find(|l| l.starts_with("===") && l.contains(" in "))
        .unwrap_or_else(|| panic!("no summary line in:\n{text}"));
    assert!(summary.contains("No issues found"), "{summary}");
    for bad in [
        "FAILURES",
        "Schema validation mismatch",
        "mostly rejected generated data",
    ] {
        assert!(!text.contains(bad), "`{bad}` in the output:\n{text}");
    }
}
