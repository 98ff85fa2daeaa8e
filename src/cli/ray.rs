//! The Ray engine of `lcsim report`/`regress` (`--engine ray --address ADDR`): the seed
//! matrix split into tasks of `--runs-per-task` jobs, run on a Ray cluster by the driver
//! `ray/lcsim_ray.py` (embedded in `lcsim::cluster`, run with the venv's Python), each task `lcsim batch`
//! on some node. The driver streams each finished run back as a JSON line; this side counts
//! progress, refuses a run it did not ask for or gets twice, and fails when one is missing.
//! The caller builds the report from these runs exactly as from the local engine's.
//!
//! Cancelling: lcsim holds the driver's stdin; when lcsim ends (Ctrl-C, SIGTERM) it closes
//! and the driver cancels the cluster's tasks (see the driver's docstring). Nothing is
//! written to disk for the driver (`lcsim::cluster`), so a killed lcsim leaves nothing.

use super::batch::{MatrixJob, MatrixProgress};
use super::common::CliError;
use lcsim::cluster::{self, ClusterError, Mode};
use lcsim::record::SeedRun;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};

/// How a matrix is cut up and where it goes.
pub struct RayOptions<'a> {
    /// The cluster's address (`HOST:PORT` of the head's GCS, `ray://HOST:PORT`, or `auto`).
    pub address: &'a str,
    /// Jobs per Ray task.
    pub runs_per_task: usize,
    /// Worker processes per task (each task reserves as many CPUs on its node).
    pub workers: usize,
}

impl From<ClusterError> for CliError {
    fn from(e: ClusterError) -> Self {
        match e {
            ClusterError::Setup(m) => CliError::Usage(format!("--engine ray: {m}")),
            ClusterError::Io(m) => CliError::Internal(m),
        }
    }
}

/// Run `jobs` on the cluster; one `SeedRun` per job, in no particular order.
pub fn run_on_ray(
    jobs: &[MatrixJob],
    options: &RayOptions,
    progress: &MatrixProgress,
) -> Result<Vec<SeedRun>, CliError> {
    let tasks: Vec<&[MatrixJob]> = jobs.chunks(options.runs_per_task.max(1)).collect();
    let spec = serde_json::json!({
        "lcsim": cluster::node_binary()?,
        "workers": options.workers,
        "ship": cluster::ship_binary(),
        "tasks": tasks,
    });
    let cluster::Driver {
        mut child,
        stdin,
        stdout,
    } = cluster::start(options.address, Mode::Matrix, &spec)?;

    // Each job's key, and whether its run has arrived.
    let mut expected: HashMap<(u64, String), bool> = jobs
        .iter()
        .map(|j| ((j.seed, j.controller.name().to_string()), false))
        .collect();
    let mut runs = Vec::with_capacity(jobs.len());
    let mut problem = None;
    for line in BufReader::new(stdout).lines() {
        let line = line.map_err(|e| CliError::Internal(format!("reading the Ray driver: {e}")))?;
        let run: SeedRun = match serde_json::from_str(&line) {
            Ok(run) => run,
            Err(e) => {
                problem.get_or_insert(format!("the Ray driver sent `{line}`: {e}"));
                continue;
            }
        };
        match expected.get_mut(&(run.seed, run.controller.clone())) {
            Some(seen @ false) => *seen = true,
            // The driver deduplicates; a second copy here would count a run twice.
            Some(true) => {
                problem.get_or_insert(format!(
                    "seed {} under {} came back twice",
                    run.seed, run.controller
                ));
                continue;
            }
            None => {
                problem.get_or_insert(format!(
                    "seed {} under {} was not asked for",
                    run.seed, run.controller
                ));
                continue;
            }
        }
        runs.push(run);
        progress.tick();
    }
    drop(stdin);
    let status = child
        .wait()
        .map_err(|e| CliError::Internal(format!("waiting for the Ray driver: {e}")))?;
    match status.code() {
        Some(0) => {}
        code if cluster::exit_reason(code, options.address).is_some() => {
            let reason = cluster::exit_reason(code, options.address).unwrap_or_default();
            return Err(CliError::Usage(format!("--engine ray: {reason}")));
        }
        _ => {
            return Err(CliError::Internal(format!(
                "the Ray driver failed ({status}) after {} of {} runs",
                runs.len(),
                jobs.len()
            )))
        }
    }
    if let Some(problem) = problem {
        return Err(CliError::Internal(problem));
    }
    if runs.len() != jobs.len() {
        return Err(CliError::Internal(format!(
            "the Ray cluster returned {} of {} runs",
            runs.len(),
            jobs.len()
        )));
    }
    Ok(runs)
}
