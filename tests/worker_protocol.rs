#![cfg(feature = "sumo")]
//! The worker process on its own: Python starts from the venv whatever `$PATH` says, and
//! SUMO printing to stdout cannot corrupt the protocol.

mod common;

use common::{spec, venv_python, WorkerProcess};
use lcsim::params::PaperCase;
use lcsim::sumo::protocol::Reply;
use lcsim::sumo::scenario::prepare;
use lcsim::world::{DriverSpec, Scenario};
use std::process::Command;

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
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_lcsim"));
    cmd.arg("worker").env_clear().env("PATH", "/usr/bin:/bin");
    let (mut worker, ready) = WorkerProcess::start(cmd, &stderr_path);
    assert!(
        matches!(&ready, Ok(Reply::Ready { sumo_version, .. }) if sumo_version.contains("1.28.0")),
        "{:?}; stderr: {}",
        ready.err(),
        worker.stderr()
    );
    match worker.run(job) {
        Ok(Reply::Done(r)) => assert_eq!(r.outcome.trace.len(), 20),
        other => panic!(
            "expected Done, got {:?}; stderr: {}",
            other.err(),
            worker.stderr()
        ),
    }
    assert!(worker.shutdown());
    // SUMO's verbose report went to stderr instead.
    let stderr = std::fs::read_to_string(&stderr_path).unwrap();
    assert!(stderr.contains("Loading net-file"), "{stderr}");
}
