//! What a cluster node executes (`lcsim batch`): a list of [`RunJob`]s on the node's own
//! worker pool, each finished run handed to `emit` as one JSON line at once, in the order
//! the runs finish. Two answers, for the two modes of the Ray driver:
//! - [`BatchAnswer::SeedRuns`]: one [`SeedRun`] per job (a seed matrix: the summary the
//!   report needs), the runs executed as the local engine of [`super::matrix`] executes them;
//! - [`BatchAnswer::Outcomes`]: one [`JobLine`] per job (a server's sweep: the whole
//!   outcome, its trace only when the job keeps it), each run executed by the server's
//!   own [`LcsimExecutor`], so a sweep's run on a node gives the row it would give on the
//!   server itself.

use super::matrix::run_locally;
use super::{
    for_each_on_threads, validate_jobs, worker_pool, EngineError, LcsimExecutor, RunExecutor,
    RunFailure,
};
use crate::run::{JobLine, Run, RunJob};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// What a batch sends back per job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchAnswer {
    /// A `record::SeedRun` per job.
    SeedRuns,
    /// A `run::JobLine` per job.
    Outcomes,
}

/// The most jobs one batch takes (a task is meant to be a small slice of a matrix).
pub const MAX_BATCH_JOBS: usize = 100_000;

/// The batch's jobs from their JSON array, each validated: the caller's mistake (a bad
/// array, too many jobs, a job that does not validate) before any run starts.
pub fn parse_jobs(text: &[u8]) -> Result<(Vec<RunJob>, Vec<Run>), EngineError> {
    let jobs: Vec<RunJob> =
        serde_json::from_slice(text).map_err(|e| EngineError::Usage(e.to_string()))?;
    if jobs.len() > MAX_BATCH_JOBS {
        return Err(EngineError::Usage(format!(
            "at most {MAX_BATCH_JOBS} jobs per batch"
        )));
    }
    let runs = validate_jobs(&jobs)
        .map_err(|(i, e)| EngineError::Usage(format!("job {i}: {}: {}", e.field, e.message)))?;
    Ok((jobs, runs))
}

/// Execute `jobs` (validated into `runs`) on `workers` worker processes writing beneath
/// `scratch`, and hand each finished run's JSON line to `emit`.
pub fn run_batch(
    jobs: &[RunJob],
    runs: &[Run],
    answer: BatchAnswer,
    workers: usize,
    scratch: &Path,
    emit: &(dyn Fn(String) + Sync),
) -> Result<(), EngineError> {
    let workers = workers.min(jobs.len().max(1));
    match answer {
        BatchAnswer::SeedRuns => run_locally(jobs, runs, workers, scratch, false, &|run| {
            if let Ok(line) = serde_json::to_string(&run) {
                emit(line);
            }
        }),
        BatchAnswer::Outcomes => {
            let executor = LcsimExecutor::new(
                Some(Arc::new(worker_pool(workers, scratch)?)),
                scratch.to_path_buf(),
            );
            let never = AtomicBool::new(false);
            for_each_on_threads(jobs.len(), workers, |index| {
                let line = job_line(&executor, index, &jobs[index], &runs[index], &never);
                emit(serde_json::to_string(&line).unwrap_or_else(|e| {
                    serde_json::json!({"index": index, "error": format!("cannot serialise the run: {e}")})
                        .to_string()
                }));
            });
            Ok(())
        }
    }
}

/// One job executed by `executor`, as the line that reports it.
fn job_line(
    executor: &LcsimExecutor,
    index: usize,
    job: &RunJob,
    run: &Run,
    never: &AtomicBool,
) -> JobLine {
    match executor.execute(run, &mut |_| {}, never) {
        Ok(mut outcome) => {
            if !job.keep_trace {
                // The caller keeps the summary only: do not ship the rest.
                outcome.result.trace.clear();
                outcome.fcd_xml = None;
            }
            JobLine {
                index,
                outcome: Some(outcome),
                error: None,
                worker_lost: false,
            }
        }
        Err(failure) => JobLine {
            index,
            outcome: None,
            worker_lost: matches!(failure, RunFailure::WorkerLost(_)),
            error: Some(failure.to_string()),
        },
    }
}
