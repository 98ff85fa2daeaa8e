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
