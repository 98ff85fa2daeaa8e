//! The engine: executes runs, one or many, on this machine or on a Ray cluster, and hands
//! each outcome to the caller as it finishes. `lcsim report`, `regress`, `sweep`, `batch`
//! and the server's sweeps are its users; the command line parses arguments and prints,
//! the server queues and stores, and neither executes a run itself.
//!
//! - [`executor`]: the seam for one run ([`RunExecutor`]): what the server's slots and a
//!   sweep's threads call;
//! - [`local`]: [`LcsimExecutor`], one run in SUMO (the worker pool) or the constant-speed
//!   world, exactly as `lcsim run` executes it;
//! - `ray` (feature `sumo`): [`ray::RayExecutor`], a sweep's runs batched into Ray tasks;
//! - `matrix` (feature `sumo`): [`matrix::SeedMatrix`], the traffic seeds x controllers of
//!   `lcsim report` and `lcsim regress`, on the local pool or Ray, as one [`SeedReport`];
//! - `penetration` (feature `sumo`): [`penetration::PenetrationStudy`], a scenario's
//!   seeds with a growing share of lcsim-driven vehicles against SUMO's own models
//!   (`lcsim report --penetration`), through the sweep's one-run seam;
//! - `sweep` (feature `sumo`): [`sweep::run_jobs`], a sweep's runs through the one-run
//!   seam, on the local executor or the Ray executor;
//! - `journeys` (feature `sumo`): [`journeys::run_journeys`], the journey seeds under
//!   lcsim's controller and LC2013 (`lcsim journeys`);
//! - `batch` (feature `sumo`): what a cluster node executes (`lcsim batch`): a list of
//!   [`RunJob`]s, one JSON line per finished run.
//!
//! Every run of every path is described by one [`RunJob`] (a full [`RunRequest`] and
//! whether its trace travels back): whatever a single run takes, a matrix or a sweep run
//! takes too.
//!
//! [`SeedReport`]: crate::record::SeedReport
//! [`RunJob`]: crate::run::RunJob
//! [`RunRequest`]: crate::run::RunRequest

#[cfg(feature = "sumo")]
pub mod batch;
pub mod executor;
#[cfg(feature = "sumo")]
pub mod journeys;
pub mod local;
#[cfg(feature = "sumo")]
pub mod matrix;
#[cfg(feature = "sumo")]
pub mod penetration;
#[cfg(feature = "sumo")]
pub mod ray;
#[cfg(feature = "sumo")]
pub mod sweep;

pub use executor::{RunExecutor, RunFailure, ScenarioInfo};
pub use local::LcsimExecutor;

use crate::record::RunResult;
use crate::run::{Run, RunError, RunJob, RunOutcome};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Why a set of runs could not be executed (a single run's own failure is part of its
/// outcome, not this).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The caller's request cannot be executed as given (a run that does not validate,
    /// a Ray address that answers nothing, an unwritable output directory).
    #[error("{0}")]
    Usage(String),
    /// lcsim's own fault (a worker pool that cannot start, a cluster that lost runs).
    #[error("{0}")]
    Internal(String),
}

/// Where a set of runs executes.
#[derive(Debug, Clone, PartialEq)]
pub enum Engine {
    /// This machine's SUMO worker pool.
    Local {
        /// Worker processes (simulations at once).
        workers: usize,
    },
    /// A Ray cluster: each task runs `lcsim batch` on some node.
    Ray(RayTarget),
}

/// A Ray cluster and how work is cut up for it.
#[derive(Debug, Clone, PartialEq)]
pub struct RayTarget {
    /// `HOST:PORT` of the head's GCS, `ray://HOST:PORT`, or `auto`.
    pub address: String,
    /// Runs per Ray task.
    pub runs_per_task: usize,
    /// Worker processes per task (each task reserves as many CPUs on its node).
    pub workers: usize,
}

impl Engine {
    /// How the engine runs, for a closing line.
    pub fn describe(&self) -> String {
        match self {
            Engine::Local { workers } => format!("{workers} workers"),
            Engine::Ray(t) => format!(
                "Ray, {} runs x {} workers per task",
                t.runs_per_task, t.workers
            ),
        }
    }
}

/// Every job validated, in order; the first refusal with the job's place in the list.
/// A job that does not keep its trace does not keep its FCD either: its SUMO writes only
/// what the traffic measures read.
pub fn validate_jobs(jobs: &[RunJob]) -> Result<Vec<Run>, (usize, crate::world::InvalidRun)> {
    jobs.iter()
        .enumerate()
        .map(|(i, job)| {
            let mut run = job.request.validate().map_err(|e| (i, e))?;
            run.spec.fcd_export = crate::world::FcdExport::kept_if(job.keep_trace);
            Ok(run)
        })
        .collect()
}

/// The record a run left: a finished run's, or that of a run that failed at a step (its
/// record up to the failure); `None` when it never ran.
pub fn recorded_result(outcome: &Result<RunOutcome, RunError>) -> Option<&RunResult> {
    match outcome {
        Ok(o) => Some(&o.result),
        Err(RunError::Failed(o)) => Some(&o.result),
        Err(_) => None,
    }
}

/// After a run in `dir`: keep its `result.json` there (`keep`), or remove the directory.
pub fn keep_or_remove(dir: &std::path::Path, result: Option<&RunResult>, keep: bool) {
    if keep {
        if let Some(text) = result.and_then(|r| serde_json::to_vec(r).ok()) {
            let _ = std::fs::write(dir.join("result.json"), text);
        }
    } else {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Call `f` once for each index below `count`, on `threads` threads that each take the
/// next index as they finish one (so the slow runs do not hold the rest up); returns
/// when every call has.
pub fn for_each_on_threads(count: usize, threads: usize, f: impl Fn(usize) + Sync) {
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, count.max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= count {
                    break;
                }
                f(i);
            });
        }
    });
}

/// A pool of `workers` SUMO worker processes of this binary, writing beneath `write_dir`.
#[cfg(feature = "sumo")]
pub fn worker_pool(
    workers: usize,
    write_dir: &std::path::Path,
) -> Result<crate::sumo::Pool, EngineError> {
    let mut config = crate::sumo::PoolConfig::from_current_exe()
        .map_err(|e| EngineError::Internal(e.to_string()))?;
    config.size = workers;
    config.write_dir = Some(write_dir.to_path_buf());
    Ok(crate::sumo::Pool::new(config))
}
