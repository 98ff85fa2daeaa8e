//! `lcsim worker`: one process that owns one libsumo simulation at a time.
//!
//! Started by [`super::pool`], never by users. Before Python starts, the protocol's output
//! is moved to a duplicate of fd 1 and fd 1 is pointed at stderr, so SUMO's (and Python's)
//! prints land in the stderr the pool keeps for error reports. Then it loads the bridge,
//! says `Ready`, and serves `Run` requests until `Shutdown` or end of input.

use super::bridge::Bridge;
use super::protocol::{read_message, write_message, ReadError, Reply, Request};
use super::scenario::PreparedRun;
use super::sumo_world::SumoWorld;
use super::{CosimError, FailureKind, SumoOutcome};
use crate::record::Progress;
use crate::world::LoopError;
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::ops::ControlFlow;
use std::os::fd::FromRawFd;
use std::process::ExitCode;
use std::time::Instant;

fn failure(e: &CosimError) -> Reply {
    match e {
        CosimError::Run { kind, message, .. } => Reply::Failed {
            kind: *kind,
            message: message.clone(),
        },
        other => Reply::Failed {
            kind: FailureKind::Python,
            message: other.to_string(),
        },
    }
}

/// The environment variable through which the pool names the only directory a worker may
/// write beneath.
pub const WRITE_DIR_ENV: &str = "LCSIM_WORKER_WRITE_DIR";

/// Move the protocol off fd 1: returns the protocol's output.
fn protocol_output() -> std::io::Result<File> {
    // SAFETY: plain descriptor calls on this process's own fds 1 and 2; the duplicate is
    // owned by the returned File and nothing else.
    unsafe {
        let fd = libc::dup(1);
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        if libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) < 0 || libc::dup2(2, 1) < 0 {
            let e = std::io::Error::last_os_error();
            libc::close(fd);
            return Err(e);
        }
        Ok(File::from_raw_fd(fd))
    }
}

/// Entry point of `lcsim worker`.
pub fn worker_main() -> ExitCode {
    // First, before Python or SUMO exist: if the pool names a write directory, this process
    // may create or change files only beneath it (Landlock), whatever a run's files ask
    // SUMO to write. The pool checks that every run directory lies inside it.
    if let Some(dir) = std::env::var_os(WRITE_DIR_ENV).filter(|d| !d.is_empty()) {
        match crate::confine::restrict_writes_to(std::path::Path::new(&dir)) {
            Ok(()) => {}
            Err(crate::confine::ConfineError::Unsupported { reason }) => eprintln!(
                "lcsim worker: warning: this kernel cannot confine the worker's writes \
                 ({reason:?}); only the input checks protect the file system"
            ),
            Err(e) => {
                eprintln!("lcsim worker: cannot confine writes to {dir:?}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let out = match protocol_output() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("lcsim worker: cannot set up the protocol descriptor: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut out = BufWriter::new(out);
    let mut send = move |reply: &Reply| {
        write_message(&mut out, reply).map_err(|e| {
            eprintln!("lcsim worker: cannot write to the pool ({e}); exiting");
        })
    };
    let mut bridge = match Bridge::load() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("lcsim worker: {e}");
            let _ = send(&failure(&e));
            return ExitCode::FAILURE;
        }
    };
    let version = match bridge.version() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("lcsim worker: {e}");
            let _ = send(&failure(&e));
            return ExitCode::FAILURE;
        }
    };
    if send(&Reply::Ready {
        pid: std::process::id(),
        sumo_version: version.clone(),
    })
    .is_err()
    {
        return ExitCode::FAILURE;
    }
    let mut input = BufReader::new(std::io::stdin().lock());
    let mut line = String::new();
    loop {
        let request = match read_message::<_, Request>(&mut input, &mut line) {
            Ok(r) => r,
            Err(ReadError::Closed(_)) => return ExitCode::SUCCESS,
            Err(e @ (ReadError::Malformed(_) | ReadError::TooLong(_))) => {
                eprintln!("lcsim worker: bad request: {e}");
                return ExitCode::FAILURE;
            }
        };
        match request {
            Request::Shutdown => return ExitCode::SUCCESS,
            Request::Run(job) => {
                // Context for the pool's error report, should SUMO crash this process.
                eprintln!(
                    "lcsim worker {}: run {} (seed {}, driver {:?}): starting SUMO on {}",
                    std::process::id(),
                    job.spec.scenario.name(),
                    job.spec.seed,
                    job.spec.driver,
                    job.sim.sumocfg.display()
                );
                let _ = std::io::stderr().flush();
                let mut progress_ok = true;
                let result = run(&mut bridge, &job, &version, &mut |p| {
                    progress_ok &= send(&Reply::Progress(p.clone())).is_ok();
                });
                let _ = std::io::stderr().flush();
                let reply = match result {
                    Ok(mut r) => {
                        for ego in std::mem::take(&mut r.outcome.fleet) {
                            let ego = if job.spec.fleet_summaries_only {
                                ego.into_summary_only()
                            } else {
                                ego
                            };
                            progress_ok &= send(&Reply::FleetEgo(Box::new(ego))).is_ok();
                        }
                        Reply::Done(Box::new(r))
                    }
                    Err(e) => failure(&e),
                };
                if !progress_ok || send(&reply).is_err() {
                    return ExitCode::FAILURE;
                }
            }
        }
    }
}

/// One run on the worker's bridge: the loop over [`SumoWorld`], with a progress report every
/// `cosim.progress_interval` of simulated time.
fn run(
    bridge: &mut Bridge,
    job: &PreparedRun,
    sumo_version: &str,
    on_progress: &mut dyn FnMut(&Progress),
) -> Result<SumoOutcome, CosimError> {
    let started = Instant::now();
    let interval = job.spec.params.cosim.progress_interval;
    let mut next_report = interval;
    let mut world = SumoWorld::new(bridge, job.sim.clone());
    let outcome = job
        .spec
        .run_in(&mut world, &mut |progress| {
            // Steps done so far, in simulated time.
            let elapsed = progress.t + job.spec.params.cosim.step_length;
            if elapsed + 1e-9 >= next_report {
                on_progress(progress);
                next_report += interval;
            }
            ControlFlow::Continue(())
        })
        .map_err(|e| match e {
            LoopError::World(e) => e,
            other => CosimError::run(FailureKind::Driver, other.to_string()),
        })?;
    let mut outcome = outcome;
    // A run that failed because numbers stopped being finite may hold NaN in its trace,
    // which JSON cannot carry (serde writes null, which no f64 reads back): its record then
    // keeps the failure without the trace rather than losing both to a protocol error.
    if outcome.end == crate::record::EndReason::Failed {
        let readable = serde_json::to_string(&outcome)
            .ok()
            .is_some_and(|text| serde_json::from_str::<crate::world::Outcome>(&text).is_ok());
        if !readable {
            outcome.trace.clear();
            if let Some(f) = outcome.failure.as_mut() {
                f.message
                    .push_str(" (its trace held non-finite values and was not kept)");
            }
        }
    }
    Ok(SumoOutcome {
        outcome,
        sumo_version: sumo_version.to_string(),
        wall_time_s: started.elapsed().as_secs_f64(),
        fcd_path: job.fcd_path.clone(),
        run_dir: job.run_dir.clone(),
        stderr_tail: String::new(),
    })
}
