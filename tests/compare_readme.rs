//! The README's Fig. 10 tables are `lcsim compare`'s output: every block
//!
//! ```text
//! <!-- lcsim compare ARGS -->
//! ...the Markdown compare.md holds...
//! <!-- /lcsim compare -->
//! ```
//!
//! is re-made by the real binary with those arguments (run from the repository's root, so
//! `--params scenarios/...` resolves) and must match, so the tables follow the code.
//! Blocks in the SUMO world need the `sumo` feature. `lcsim compare` itself: it writes
//! compare.json with one row per controller and each run's result.json.

use std::path::Path;
use std::process::Command;

const OPEN: &str = "<!-- lcsim compare ";
const CLOSE: &str = "<!-- /lcsim compare -->";

/// (arguments, block text) of every compare block in `text`.
fn blocks(text: &str) -> Vec<(Vec<String>, String)> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find(OPEN) {
        let after = &rest[i + OPEN.len()..];
        let end_args = after.find("-->").expect("an opening marker ends with -->");
        let args = after[..end_args]
            .split_whitespace()
            .map(str::to_string)
            .collect();
        let body = &after[end_args + 3..];
        let close = body.find(CLOSE).expect("a compare block is closed");
        out.push((args, body[..close].trim().to_string()));
        rest = &body[close + CLOSE.len()..];
    }
    out
}

fn compare(args: &[String], out: &Path) -> (String, serde_json::Value) {
    let o = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("compare")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run lcsim compare");
    assert!(
        o.status.success(),
        "lcsim compare {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        md,
        "stdout is compare.md"
    );
    let json =
        serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap();
    (md, json)
}

#[test]
fn readme_fig10_tables_are_what_lcsim_compare_makes() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let found = blocks(&readme);
    assert!(
        found.len() >= 5,
        "the README holds the compare blocks ({})",
        found.len()
    );
    let mut checked = 0;
    for (k, (args, block)) in found.iter().enumerate() {
        let sumo = args.windows(2).any(|w| w[0] == "--world" && w[1] == "sumo");
        if sumo && !cfg!(feature = "sumo") {
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        let (md, json) = compare(args, dir.path());
        assert_eq!(
            md.trim(),
            block,
            "README block {k} (lcsim compare {}) is not what the code makes: re-run it",
            args.join(" ")
        );
        // One row per controller, each with its run's result.json.
        let rows = json["rows"].as_array().unwrap();
        assert!(rows.len() >= 2);
        for row in rows {
            let name = row["controller"].as_str().unwrap();
            assert!(dir.path().join(name).join("result.json").is_file());
            assert_eq!(row["collisions"], row["summary"]["collisions"]);
        }
        checked += 1;
    }
    assert!(checked >= 4, "{checked} blocks checked");
}

#[test]
fn compare_refuses_an_unknown_controller_and_scenario() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec![
            "--scenario",
            "paper-medium",
            "--controllers",
            "cdt-apf-mpc,nope",
        ],
        vec!["--scenario", "nowhere", "--world", "kinematic"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_lcsim"))
            .arg("compare")
            .args(&args)
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
    }
}
