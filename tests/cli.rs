//! The `lcsim` binary as a user runs it: real process, real files, exit codes.

use std::path::PathBuf;
use std::process::{Command, Output};

fn lcsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("run lcsim")
}

fn repo_file(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn estimate_json(ego: &str) -> serde_json::Value {
    let out = lcsim(&[
        "estimate",
        "--ego-speed",
        ego,
        "--preceding-speed",
        "10",
        "--gap",
        "35",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON")
}

#[test]
fn estimate_reproduces_the_papers_three_cases() {
    for (ego, rho, level) in [
        ("13", 0.5139, "medium"),
        ("15", 0.7163, "high"),
        ("9", 0.2969, "low"),
    ] {
        let v = estimate_json(ego);
        let got = v["rho_e"].as_f64().unwrap();
        assert!((got - rho).abs() < 0.01, "ego {ego}: rho_e {got} vs {rho}");
        assert_eq!(v["level"], level, "ego {ego}");
        for key in ["u0", "d_s", "u_b", "u_c"] {
            assert!(
                v[key].as_f64().is_some_and(f64::is_finite),
                "ego {ego}: {key} = {}",
                v[key]
            );
        }
    }
}

#[test]
fn estimate_human_output_names_the_level() {
    let out = lcsim(&[
        "estimate",
        "--ego-speed",
        "15",
        "--preceding-speed",
        "10",
        "--gap",
        "35",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("(high)") && text.contains("d_B"), "{text}");
}

fn assert_user_error(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in: {stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
}

#[test]
fn bad_quantities_exit_2_with_a_clear_message() {
    let base = |ego: &str, pre: &str, gap: &str| {
        lcsim(&[
            "estimate",
            "--ego-speed",
            ego,
            "--preceding-speed",
            pre,
            "--gap",
            gap,
        ])
    };
    assert_user_error(
        &base("-3", "10", "35"),
        "--ego-speed must be a finite number >= 0",
    );
    assert_user_error(&base("NaN", "10", "35"), "--ego-speed");
    assert_user_error(&base("13", "inf", "35"), "--preceding-speed");
    assert_user_error(&base("13", "10", "0"), "--gap must be a finite number > 0");
    assert_user_error(&base("13", "10", "-1"), "--gap");
    assert_user_error(&base("13", "ten", "35"), "invalid value 'ten'");
    assert_user_error(
        &lcsim(&[
            "estimate",
            "--ego-speed",
            "13",
            "--preceding-speed",
            "10",
            "--gap",
            "35",
            "--rho",
            "1.5",
        ]),
        "--rho must lie in [0, 1]",
    );
}

#[test]
fn bad_parameter_files_exit_2_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("lcsim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |name: &str, body: &str| {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        lcsim(&[
            "estimate",
            "--ego-speed",
            "13",
            "--preceding-speed",
            "10",
            "--gap",
            "35",
            "--params",
            path.to_str().unwrap(),
        ])
    };
    assert_user_error(&run("unknown.toml", "[dpf]\nsigma_q = 3.0\n"), "sigma_q");
    assert_user_error(
        &run("type.toml", "[thresholds]\na_max = \"hard\"\n"),
        "a_max",
    );
    assert_user_error(
        &run("range.toml", "[thresholds]\na_max = 0.0\n"),
        "thresholds.a_max",
    );
    assert_user_error(&run("syntax.toml", "[dpf\n"), "invalid parameters");
    let missing = lcsim(&[
        "estimate",
        "--ego-speed",
        "13",
        "--preceding-speed",
        "10",
        "--gap",
        "35",
        "--params",
        "/nonexistent/p.toml",
    ]);
    assert_user_error(&missing, "cannot read parameter file");
    // A valid override changes the result.
    let out = run("ok.toml", "[thresholds]\nbeta_i = 0.5\n");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shipped_parameter_files_match_the_code() {
    let toml = lcsim(&["params"]);
    assert!(toml.status.success());
    let shipped = std::fs::read_to_string(repo_file("params/default.toml")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&toml.stdout),
        shipped,
        "params/default.toml is stale: regenerate with `lcsim params > params/default.toml`"
    );
    let md = lcsim(&["params", "--format", "markdown"]);
    let shipped = std::fs::read_to_string(repo_file("docs/parameters.md")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&md.stdout),
        shipped,
        "docs/parameters.md is stale: regenerate with `lcsim params --format markdown > docs/parameters.md`"
    );
}

#[test]
fn the_shipped_default_file_loads_as_a_parameter_file() {
    let path = repo_file("params/default.toml");
    let out = lcsim(&[
        "params",
        "--format",
        "json",
        "--params",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let defaults = lcsim(&["params", "--format", "json"]);
    assert_eq!(out.stdout, defaults.stdout);
}

#[test]
fn calibrate_prints_breakpoints_that_reproduce_the_paper() {
    let out = lcsim(&["calibrate", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["max_error"].as_f64().unwrap() < 1e-4, "{v}");
    assert_eq!(v["field_centres"].as_array().unwrap().len(), 5);
}

#[test]
fn out_of_range_server_settings_exit_2_without_a_panic() {
    for (args, needle) in [
        (&["--run-timeout", "1e20"][..], "--run-timeout"),
        (&["--run-timeout", "NaN"][..], "--run-timeout"),
        (&["--run-timeout", "-1"][..], "--run-timeout"),
        (&["--queue-limit", "0"][..], "--queue-limit"),
        (&["--workers", "0"][..], "--workers"),
    ] {
        let mut all = vec![
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--db",
            "/nonexistent/x.sqlite",
        ];
        all.extend_from_slice(args);
        let out = lcsim(&all);
        assert_user_error(&out, needle);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// `lcsim profile`: a real batch through the server's executor, SUMO workers and a SQLite
/// store; its stages add up to the run, and the README's table is this command's, stage
/// for stage (the timings themselves are this machine's and are not compared).
#[cfg(feature = "sumo")]
#[test]
fn profile_splits_a_batch_of_pooled_runs_into_stages_that_add_up() {
    let out = lcsim(&[
        "profile",
        "--runs",
        "3",
        "--workers",
        "1",
        "--duration",
        "2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["runs"], 3);
    assert_eq!(p["steps_per_run"], 40.0);
    assert!(p["record_bytes"].as_f64().unwrap() > 10_000.0, "{p}");
    let stages = p["stages"].as_array().unwrap();
    let (parts, whole) = stages.split_at(stages.len() - 1);
    assert_eq!(whole[0]["stage"], "run");
    let sum: f64 = parts.iter().map(|s| s["mean_ms"].as_f64().unwrap()).sum();
    let run = whole[0]["mean_ms"].as_f64().unwrap();
    assert!((sum - run).abs() < 1e-6 * run.max(1.0), "{sum} vs {run}");
    for s in parts {
        let name = s["stage"].as_str().unwrap();
        assert!(s["mean_ms"].as_f64().unwrap() >= 0.0, "{name}");
    }
    // SUMO's steps and the drivers are there: 40 steps cost something.
    let mean = |name: &str| {
        parts
            .iter()
            .find(|s| s["stage"].as_str().unwrap().starts_with(name))
            .map(|s| s["mean_ms"].as_f64().unwrap())
            .unwrap()
    };
    assert!(mean("SUMO steps") > 0.0 && mean("drivers") > 0.0, "{p}");

    // The README's table: this command's header and stage names, in this order.
    let readme = std::fs::read_to_string(repo_file("README.md")).unwrap();
    let table = readme
        .split("<!-- lcsim profile --runs 120 --workers 2 -->")
        .nth(1)
        .and_then(|s| s.split("<!-- end of profile -->").next())
        .expect("README has the profile table");
    let names: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| stage") && !l.starts_with("| ---"))
        .map(|l| l.trim_start_matches("| ").split(" | ").next().unwrap())
        .collect();
    let ours: Vec<&str> = stages
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(names, ours);
    assert!(table.contains("runs of paper-medium (sumo world, 400 steps each) on 2 workers"));

    // A world it does not know: a usage error naming the flag.
    assert_user_error(&lcsim(&["profile", "--world", "moon"]), "--world");
}
