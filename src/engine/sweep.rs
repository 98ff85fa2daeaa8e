//! A list of runs (a sweep's expansion) executed through the one-run seam: on this
//! machine with the server's own [`LcsimExecutor`], or on Ray with the [`RayExecutor`]
//! a server with `--ray-address` uses. Either way each run gives the outcome the server
//! would store for it.

use super::ray::{RayConfig, RayExecutor};
use super::{
    for_each_on_threads, worker_pool, Engine, EngineError, LcsimExecutor, RunExecutor, RunFailure,
};
use crate::run::{Run, RunJob, RunOutcome};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::SystemTime;

/// Execute every job (validated into `runs`, in the same order) on `engine`, the local
/// run files beneath `scratch`; `on_done(i, started, outcome)` once per run (`started`:
/// when it began), from the engine's threads, in completion order.
pub fn run_jobs(
    engine: &Engine,
    jobs: &[RunJob],
    runs: &[Run],
    scratch: &Path,
    on_done: &(dyn Fn(usize, SystemTime, Result<RunOutcome, RunFailure>) + Sync),
) -> Result<(), EngineError> {
    let (executor, threads): (Arc<dyn RunExecutor>, usize) = match engine {
        Engine::Local { workers } => {
            let pool = Arc::new(worker_pool(*workers, scratch)?);
            let local = LcsimExecutor::new(Some(pool), scratch.to_path_buf());
            (Arc::new(local), *workers)
        }
        Engine::Ray(target) => {
            let mut config = RayConfig::new(target.address.clone());
            config.runs_per_task = target.runs_per_task;
            config.workers_per_task = target.workers;
            // Every run goes to the cluster; this machine's pool is not used.
            let local = LcsimExecutor::new(None, scratch.to_path_buf());
            let ray = RayExecutor::connect(config.clone(), local)?;
            let threads = ray.cluster_size().runs_in_flight(&config);
            (Arc::new(ray), threads)
        }
    };
    let never = AtomicBool::new(false);
    for_each_on_threads(runs.len().min(jobs.len()), threads, |i| {
        let job = &jobs[i];
        let started = SystemTime::now();
        let outcome =
            executor.execute_sweep_run(&runs[i], &job.request, job.keep_trace, &mut |_| {}, &never);
        on_done(i, started, outcome);
    });
    Ok(())
}
