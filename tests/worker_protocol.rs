#![cfg(feature = "sumo")]
//! The worker process on its own: Python starts from the venv whatever `$PATH` says, and
//! SUMO printing to stdout cannot corrupt the protocol.

mod common;

use common::{spec, venv_python};
use lcsim::params::PaperCase;
use lcsim::sumo::protocol::{read_message, write_message, Reply, Request};
use lcsim::sumo::scenario::prepare;
use lcsim::world::{DriverSpec, Scenario};
use std::io::{BufReader, BufWriter};
use std::process::{Command, Stdio};

#[test]
fn worker_starts_without_path_and_keeps_sumo_stdout_off_the_protocol() {
    // No LCSIM_PYTHON either: the worker uses the venv interpreter recorded at build time
    // (build.rs), which is this checkout's.
    assert!(venv_python().exists(), "run `make setup` first");
    let dir = tempfile::tempdir().unwrap();
    let job = prepare(
        &spec(
            Scenario::paper(PaperCase::Medium),
            DriverSpec::LaneKeeping { speed: None },
            1.0,
        ),
        dir.path(),
    )
    .unwrap();
    // Make SUMO chatty on stdout.
    let cfg = std::fs::read_to_string(&job.sim.sumocfg).unwrap();
    let cfg = cfg.replace("<report>", "<report>\n        <verbose value=\"true\"/>");
    std::fs::write(&job.sim.sumocfg, cfg).unwrap();

    let stderr_path = dir.path().join("worker.stderr");
    let mut child = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .arg("worker")
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&stderr_path).unwrap())
        .spawn()
        .unwrap();
    let mut input = BufWriter::new(child.stdin.take().unwrap());
    let mut output = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    let ready = read_message::<_, Reply>(&mut output, &mut line);
    assert!(
        matches!(&ready, Ok(Reply::Ready { sumo_version, .. }) if sumo_version.contains("1.28.0")),
        "{:?}; stderr: {}",
        ready.err(),
        std::fs::read_to_string(&stderr_path).unwrap_or_default()
    );
    write_message(&mut input, &Request::Run(Box::new(job))).unwrap();
    let done = loop {
        match read_message::<_, Reply>(&mut output, &mut line) {
            Ok(Reply::Progress(_)) => continue,
            other => break other,
        }
    };
    match done {
        Ok(Reply::Done(r)) => assert_eq!(r.outcome.trace.len(), 20),
        other => panic!(
            "expected Done, got {:?}; stderr: {}",
            other.err(),
            std::fs::read_to_string(&stderr_path).unwrap_or_default()
        ),
    }
    write_message(&mut input, &Request::Shutdown).unwrap();
    assert!(child.wait().unwrap().success());
    // SUMO's verbose report went to stderr instead.
    let stderr = std::fs::read_to_string(&stderr_path).unwrap();
    assert!(stderr.contains("Loading net-file"), "{stderr}");
}
