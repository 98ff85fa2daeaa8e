#![cfg(feature = "sumo")]
//! Failures of one run, in real SUMO and real worker processes: each gives a clear error
//! for that run only, and the next run on the same pool works.

mod common;

use common::{manifest_dir, pool, spec};
use lcsim::params::PaperCase;
use lcsim::record::{EndReason, FailedPart};
use lcsim::sumo::{CosimError, FailureKind, Pool, PoolConfig, RunEvent};
use lcsim::world::{DriverSpec, RunSpec, Scenario};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn run_with_events(
    pool: &Pool,
    spec: &RunSpec,
    dir: &Path,
    on_event: &mut dyn FnMut(&RunEvent),
) -> Result<lcsim::sumo::SumoOutcome, CosimError> {
    pool.run_cancellable(spec, dir, on_event, &AtomicBool::new(false))
}

fn lane_keeping() -> DriverSpec {
    DriverSpec::LaneKeeping { speed: None }
}

/// A short good run on `pool`; returns the pid of the worker that ran it.
fn good_run(pool: &Pool, dir: &Path) -> u32 {
    let mut pid = 0;
    let r = run_with_events(
        pool,
        &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 1.0),
        dir,
        &mut |e| {
            if let RunEvent::Started { pid: p } = e {
                pid = *p;
            }
        },
    )
    .expect("a good run after a failure works");
    assert_eq!(r.outcome.trace.len(), 20);
    assert_eq!(r.outcome.sync_violations, 0);
    pid
}

fn files(net: &Path, routes: &Path, ego: &str) -> Scenario {
    Scenario::Custom {
        net: std::fs::read_to_string(net).unwrap(),
        routes: std::fs::read_to_string(routes).unwrap(),
        ego: ego.to_string(),
    }
}

fn paper_routes() -> std::path::PathBuf {
    manifest_dir().join("sumo_networks/paper-medium.rou.xml")
}

fn two_lane_net() -> std::path::PathBuf {
    manifest_dir().join("sumo_networks/two_lane.net.xml")
}

#[test]
fn user_files_run_like_the_built_in_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let r = pool
        .run(
            &spec(
                files(&two_lane_net(), &paper_routes(), "ego"),
                lane_keeping(),
                2.0,
            ),
            dir.path(),
        )
        .unwrap();
    assert_eq!(r.outcome.trace.len(), 40);
    assert!((common::gap_to(&r.outcome.trace[0], "preceding") - 35.0).abs() < 1e-6);
}

#[test]
fn malformed_route_file_fails_its_run_and_the_worker_is_reused() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let first = good_run(&pool, &dir.path().join("warm"));
    let cases = [
        // not well-formed XML: lcsim's own input check refuses it, naming the line
        (
            "<routes>\n  <vehicle id=\"ego\" depart=\"0\" route=\"nowhere\">\n</routes>\n",
            FailureKind::Config,
            "line 3: the file is refused: it is not well-formed XML",
        ),
        // well-formed, but the route uses an edge the net does not have: SUMO's reason
        (
            "<routes>\n  <route id=\"r\" edges=\"nowhere\"/>\n  <vehicle id=\"ego\" depart=\"0\" route=\"r\"/>\n</routes>\n",
            FailureKind::Sumo,
            "The edge 'nowhere' within the route 'r' is not known",
        ),
    ];
    for (k, (xml, expected, reason)) in cases.into_iter().enumerate() {
        let routes = dir.path().join(format!("bad{k}.rou.xml"));
        std::fs::write(&routes, xml).unwrap();
        let err = pool
            .run(
                &spec(files(&two_lane_net(), &routes, "ego"), lane_keeping(), 1.0),
                &dir.path().join(format!("run{k}")),
            )
            .unwrap_err();
        let text = err.to_string();
        assert!(
            matches!(err, CosimError::Run { kind, .. } if kind == expected),
            "expected a {expected} error, got {text}"
        );
        assert!(text.contains(reason), "{text}");
        // the worker survived and serves the next run
        assert_eq!(good_run(&pool, &dir.path().join(format!("good{k}"))), first);
    }
}

#[test]
fn unknown_ego_id_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let err = pool
        .run(
            &spec(
                files(&two_lane_net(), &paper_routes(), "no_such_ego"),
                lane_keeping(),
                1.0,
            ),
            &dir.path().join("a"),
        )
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("unknown ego id") && text.contains("no_such_ego"),
        "{text}"
    );
    assert!(
        text.contains("preceding"),
        "the error lists the vehicles present: {text}"
    );
    good_run(&pool, &dir.path().join("b"));
}

#[test]
fn worker_killed_mid_run_fails_only_that_run_and_is_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let mut victim = None;
    let mut last_progress = 0.0;
    let err = run_with_events(
        &pool,
        &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 600.0),
        &dir.path().join("a"),
        &mut |e| match e {
            RunEvent::Started { pid } => victim = Some(*pid),
            RunEvent::Progress { pid, progress } => {
                let time = &progress.t;
                last_progress = *time;
                if *time >= 2.0 && Some(*pid) == victim {
                    // SAFETY: sending SIGKILL to the worker process this run started.
                    unsafe { libc::kill(*pid as i32, libc::SIGKILL) };
                }
            }
        },
    )
    .unwrap_err();
    let victim = victim.unwrap();
    match &err {
        CosimError::WorkerDied { pid, status, .. } => {
            assert_eq!(*pid, victim);
            assert!(status.contains("signal 9"), "{status}");
        }
        other => panic!("expected WorkerDied, got {other}"),
    }
    assert!((2.0..600.0).contains(&last_progress));
    assert_eq!(pool.live_workers(), 0, "the dead worker is dropped");
    let next = good_run(&pool, &dir.path().join("b"));
    assert_ne!(next, victim, "a new worker replaced the killed one");
}

#[test]
fn sumo_segfault_on_a_malformed_net_fails_only_that_run() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let first = good_run(&pool, &dir.path().join("warm"));
    let net = dir.path().join("empty.net.xml");
    std::fs::write(&net, "<net></net>\n").unwrap();
    let err = pool
        .run(
            &spec(files(&net, &paper_routes(), "ego"), lane_keeping(), 1.0),
            &dir.path().join("a"),
        )
        .unwrap_err();
    let text = err.to_string();
    match &err {
        CosimError::WorkerDied { pid, status, .. } => {
            assert_eq!(*pid, first);
            assert!(status.contains("signal"), "{text}");
            // the report says what the worker was doing when it died
            assert!(
                text.contains("starting SUMO on") && text.contains("run.sumocfg"),
                "{text}"
            );
        }
        // Should SUMO ever catch this itself, a clear SUMO error is just as good.
        CosimError::Run {
            kind: FailureKind::Sumo,
            ..
        } => {}
        other => panic!("expected the worker to die, got {other}"),
    }
    let next = good_run(&pool, &dir.path().join("b"));
    if matches!(err, CosimError::WorkerDied { .. }) {
        assert_ne!(next, first);
    }
}

#[test]
fn a_worker_that_cannot_start_python_is_a_clear_spawn_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), 1);
    cfg.python = Some(dir.path().join("no-venv/bin/python"));
    let pool = Pool::new(cfg);
    let err = pool
        .run(
            &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 1.0),
            &dir.path().join("a"),
        )
        .unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, CosimError::Spawn { .. }), "{text}");
    assert!(
        text.contains("no-venv/bin/python") && text.contains("make setup"),
        "{text}"
    );
    assert_eq!(pool.live_workers(), 0);
}

#[test]
fn driving_past_the_end_of_the_route_ends_the_run_as_arrived() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    // 13 m/s for 150 s: past the end of the 1.8 km of road ahead of the ego
    let r = pool
        .run(
            &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 150.0),
            &dir.path().join("a"),
        )
        .unwrap();
    let o = &r.outcome;
    assert_eq!(o.end, EndReason::Arrived);
    let t = o.t_arrived.expect("t_arrived");
    // 1800 m less the ego's half length at 13 m/s: about 138 s.
    assert!((t - 1797.75 / 13.0).abs() < 1.5, "t_arrived {t}");
    assert!(o.failure.is_none());
    good_run(&pool, &dir.path().join("b"));
}

/// The OSM motorway with an ego routed out by the exit, in the left lane of the
/// deceleration lane's edge 35 m before the diverge at 30 m/s: two lane changes in 1.2 s
/// are more than any driver makes (lane keeping makes none), so it drives on past the
/// diverge, off its route.
fn missed_exit() -> Scenario {
    let net =
        std::fs::read_to_string(manifest_dir().join("sumo_networks/osm_motorway.net.xml")).unwrap();
    let routes = r#"<routes>
    <vType id="ego_t" length="4.5" width="1.8" speedDev="0" sigma="0"/>
    <vehicle id="ego" type="ego_t" depart="0" departLane="2" departPos="60" departSpeed="30" insertionChecks="none">
        <route edges="101-AddedOffRampEdge 201"/>
    </vehicle>
</routes>
"#;
    Scenario::Custom {
        net,
        routes: routes.into(),
        ego: "ego".into(),
    }
}

#[test]
fn a_run_that_fails_at_a_step_keeps_its_trace_and_says_what_failed_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let r = pool
        .run(
            &spec(missed_exit(), lane_keeping(), 60.0),
            &dir.path().join("a"),
        )
        .unwrap();
    let o = &r.outcome;
    assert_eq!(o.end, EndReason::Failed);
    let f = o.failure.as_ref().expect("the failure is recorded");
    assert_eq!(f.part, FailedPart::World);
    assert!(
        f.message.contains("left its route") && f.message.contains("102"),
        "{f}"
    );
    // 35 m to the diverge at 30 m/s: the trace holds every step up to it.
    assert_eq!(o.trace.len(), f.step + 1);
    assert!(f.t > 0.5 && f.t < 4.0, "{f}");
    assert!((f.x - o.trace[f.step].ego.state.x).abs() < 1e-9);
    assert!(
        f.sumo_lane
            .as_deref()
            .is_some_and(|l| l.starts_with(':') || l.starts_with("101-AddedOffRampEdge")),
        "{f}"
    );
    good_run(&pool, &dir.path().join("b"));
}

#[test]
fn lcsim_run_writes_the_record_of_a_failed_run_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let Scenario::Custom { net, routes, .. } = missed_exit() else {
        unreachable!()
    };
    std::fs::write(dir.path().join("m.net.xml"), net).unwrap();
    std::fs::write(dir.path().join("m.rou.xml"), routes).unwrap();
    // The paper's pilot cannot make the two changes in time either: it misses the exit.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .arg("run")
        .arg("--net")
        .arg(dir.path().join("m.net.xml"))
        .arg("--routes")
        .arg(dir.path().join("m.rou.xml"))
        .args([
            "--ego",
            "ego",
            "--duration",
            "60",
            "--lane-rule",
            "keep-left",
            "--out",
        ])
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let result: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("run/result.json")).unwrap())
            .unwrap();
    assert_eq!(result["end"], "failed", "{stderr}");
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("the run failed at step"), "{stderr}");
    assert!(stderr.contains("left its route"), "{stderr}");
    let step = result["failure"]["step"].as_u64().unwrap() as usize;
    assert_eq!(result["trace"].as_array().unwrap().len(), step + 1);
    assert_eq!(result["summary"]["end"], "failed");
}

/// Start a long run, SIGSTOP its worker at the first progress event, then `stop` it
/// (cancel or time limit); returns the error and how long after the stop the run ended.
fn stopped_worker_run(
    pool: &Pool,
    dir: &Path,
    cancel: &AtomicBool,
    set_cancel: bool,
) -> (CosimError, std::time::Duration) {
    let mut stopped_at = None;
    let err = pool
        .run_cancellable(
            &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 600.0),
            dir,
            &mut |e| {
                if let RunEvent::Progress { pid, .. } = e {
                    if stopped_at.is_none() {
                        // SAFETY: stopping the worker process this run started.
                        unsafe { libc::kill(*pid as i32, libc::SIGSTOP) };
                        stopped_at = Some(std::time::Instant::now());
                        if set_cancel {
                            cancel.store(true, std::sync::atomic::Ordering::SeqCst);
                        }
                    }
                }
            },
            cancel,
        )
        .unwrap_err();
    (err, stopped_at.expect("the run made progress").elapsed())
}

#[test]
fn cancelling_a_run_whose_worker_hangs_ends_it_within_two_seconds() {
    let dir = tempfile::tempdir().unwrap();
    let pool = pool(1);
    let cancel = AtomicBool::new(false);
    let (err, took) = stopped_worker_run(&pool, &dir.path().join("a"), &cancel, true);
    assert!(matches!(err, CosimError::Cancelled { .. }), "{err}");
    assert!(took < std::time::Duration::from_secs(2), "{took:?}");
    assert_eq!(pool.live_workers(), 0, "the stopped worker is gone");
    good_run(&pool, &dir.path().join("b"));
}

/// A run over its time limit is killed and the pool recovers. The worker is stopped mid-run
/// so that the run cannot finish early on a fast machine (a standing ego's steps get very
/// cheap once the traffic has left), and the limit must hold although it never answers.
#[test]
fn the_time_limit_holds_when_the_worker_hangs_mid_step() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), 1);
    cfg.python = Some(common::venv_python());
    cfg.run_timeout = Some(std::time::Duration::from_secs(3));
    let pool = Pool::new(cfg);
    good_run(&pool, &dir.path().join("warm"));
    let started = std::time::Instant::now();
    let (err, _) = stopped_worker_run(&pool, &dir.path().join("a"), &AtomicBool::new(false), false);
    let took = started.elapsed();
    assert!(
        matches!(&err, CosimError::WorkerDied { status, .. } if status.contains("run timeout of 3.0 s")),
        "{err}"
    );
    assert!(
        took < std::time::Duration::from_secs(5),
        "limit 3 s + 2 s: {took:?}"
    );
    good_run(&pool, &dir.path().join("b"));
}

/// A reply above the protocol's size limit (here lowered to 200 KiB, so a 20 s run's reply
/// of about 1 MB exceeds it while a 1 s run's does not): the run fails with a clear error,
/// the worker is ended and its slot freed, and the next run works on a new worker.
#[test]
fn a_reply_over_the_size_limit_fails_its_run_and_frees_the_slot() {
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), 1);
    cfg.python = Some(common::venv_python());
    cfg.max_reply_bytes = 200 * 1024;
    let pool = Pool::new(cfg);
    let dir = tempfile::tempdir().unwrap();
    let mut pid = 0;
    let err = run_with_events(
        &pool,
        &spec(Scenario::paper(PaperCase::Medium), lane_keeping(), 20.0),
        &dir.path().join("big"),
        &mut |e| {
            if let RunEvent::Started { pid: p } = e {
                pid = *p;
            }
        },
    )
    .expect_err("a 1 MB reply over a 200 KiB limit is refused");
    assert!(
        matches!(&err, CosimError::Protocol { pid: p, .. } if *p == pid),
        "{err}"
    );
    assert!(
        err.to_string().contains("limit of 204800 bytes"),
        "the error names the limit: {err}"
    );
    assert_eq!(pool.live_workers(), 0, "the worker is gone, its slot free");
    assert!(
        !Path::new(&format!("/proc/{pid}")).exists()
            || std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .is_ok_and(|s| s.contains(") Z ")),
        "worker {pid} was ended"
    );
    let next = good_run(&pool, &dir.path().join("small"));
    assert_ne!(next, pid, "a new worker ran the next run");
}
