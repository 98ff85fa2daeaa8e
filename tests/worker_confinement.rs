#![cfg(feature = "sumo")]
//! The second defence of users' files: a worker started with a write directory cannot write
//! outside it even when it is handed a route file the input checks would have refused
//! (here written into the run directory by hand, bypassing `prepare`).

mod common;

use common::{manifest_dir, spec, venv_python, WorkerProcess};
use lcsim::params::PaperCase;
use lcsim::sumo::protocol::Reply;
use lcsim::sumo::scenario::{
    sumocfg_xml, PreparedRun, FCD_FILE, NET_FILE, ROUTE_FILE, SUMOCFG_FILE,
};
use lcsim::sumo::sim::SimStart;
use lcsim::sumo::worker::WRITE_DIR_ENV;
use lcsim::world::{DriverSpec, Scenario};
use std::process::Command;

#[test]
fn a_confined_worker_cannot_write_outside_its_directory_whatever_the_route_file_says() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("runs/one").canonicalize_or_create();
    let outside = dir.path().join("outside/ssm.xml");
    std::fs::create_dir_all(outside.parent().unwrap()).unwrap();

    std::fs::copy(
        manifest_dir().join("sumo_networks/two_lane.net.xml"),
        run_dir.join(NET_FILE),
    )
    .unwrap();
    let routes = format!(
        r#"<routes>
    <route id="r" edges="e0 e1 e2"/>
    <vehicle id="ego" route="r" depart="0" departSpeed="13">
        <param key="has.ssm.device" value="true"/>
        <param key="device.ssm.file" value="{}"/>
    </vehicle>
    <vehicle id="other" route="r" depart="0" departPos="60" departSpeed="10"/>
</routes>
"#,
        outside.display()
    );
    assert!(
        lcsim::confine::check_routes(&routes).is_err(),
        "the check alone refuses it"
    );
    std::fs::write(run_dir.join(ROUTE_FILE), &routes).unwrap();
    let sumocfg = run_dir.join(SUMOCFG_FILE);
    std::fs::write(
        &sumocfg,
        sumocfg_xml(1, 0.05, Some(lcsim::world::FcdExport::Full), None),
    )
    .unwrap();
    let job = PreparedRun {
        spec: spec(
            Scenario::paper(PaperCase::Medium),
            DriverSpec::LaneKeeping { speed: None },
            2.0,
        ),
        sim: SimStart {
            sumocfg,
            ego_id: "ego".into(),
            ego_external: true,
            hold_traffic_speed: false,
            traffic_lane_changes: false,
            max_warmup: 0.0,
            end: None,
            fleet: Vec::new(),
            penetration: 0.0,
            penetration_seed: 0,
        },
        run_dir: run_dir.clone(),
        fcd_path: Some(run_dir.join(FCD_FILE)),
    };

    let stderr_path = dir.path().join("worker.stderr");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_lcsim"));
    cmd.arg("worker")
        .env("LCSIM_PYTHON", venv_python())
        .env(WRITE_DIR_ENV, &run_dir);
    let (mut worker, ready) = WorkerProcess::start(cmd, &stderr_path);
    assert!(
        matches!(ready, Ok(Reply::Ready { .. })),
        "{:?}: {}",
        ready.err(),
        worker.stderr()
    );
    let done = worker.run(job);
    let stderr = worker.stderr();
    worker.shutdown();
    // SUMO could not open the device's output outside the run directory...
    assert!(
        !outside.exists(),
        "the confined worker wrote {}",
        outside.display()
    );
    match done {
        Ok(Reply::Failed { message, .. }) => assert!(
            message.contains("ssm.xml") || stderr.contains("Permission denied"),
            "{message}: {stderr}"
        ),
        other => panic!(
            "expected SUMO to fail on the output file, got {:?}: {stderr}",
            other.map(|_| ())
        ),
    }
}

/// `create_dir_all` and then the canonical path (Landlock rules name real paths).
trait CreateDir {
    fn canonicalize_or_create(self) -> std::path::PathBuf;
}

impl CreateDir for std::path::PathBuf {
    fn canonicalize_or_create(self) -> std::path::PathBuf {
        std::fs::create_dir_all(&self).unwrap();
        self.canonicalize().unwrap()
    }
}
