//! The Ray engine of `lcsim report`/`regress` (`--engine ray --address ADDR`): the seed
//! matrix split into tasks of `--runs-per-task` jobs, run on a Ray cluster by the driver
//! `ray/lcsim_ray.py` (embedded here, run with the venv's Python), each task `lcsim batch`
//! on some node. The driver streams each finished run back as a JSON line; this side counts
//! progress, refuses a run it did not ask for or gets twice, and fails when one is missing.
//! The caller builds the report from these runs exactly as from the local engine's.
//!
//! Cancelling: lcsim holds the driver's stdin; when lcsim ends (Ctrl-C, SIGTERM) it closes
//! and the driver cancels the cluster's tasks (see the driver's docstring).

use super::batch::{MatrixJob, MatrixProgress};
use super::common::CliError;
use lcsim::record::SeedRun;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// The driver, embedded so that the binary alone is enough on the submitting machine.
const DRIVER: &str = include_str!("../../ray/lcsim_ray.py");

/// The driver's exit codes that are the user's to fix (see the driver).
const DRIVER_NO_RAY: i32 = 3;
const DRIVER_NO_CLUSTER: i32 = 4;

/// Environment variable naming the lcsim binary as the nodes see it (default: this
/// executable's path, right for one machine, a shared filesystem or the same image).
pub const BINARY_ENV: &str = "LCSIM_RAY_BINARY";
/// Set to `1` to upload this binary with the job (Ray's runtime_env `working_dir`)
/// instead of expecting it on the nodes.
pub const SHIP_ENV: &str = "LCSIM_RAY_SHIP";

/// How a matrix is cut up and where it goes.
pub struct RayOptions<'a> {
    /// The cluster's address (`HOST:PORT` of the head's GCS, or `auto`).
    pub address: &'a str,
    /// Jobs per Ray task.
    pub runs_per_task: usize,
    /// Worker processes per task (each task reserves as many CPUs on its node).
    pub workers: usize,
}

/// The Python that runs the driver: `$LCSIM_PYTHON`, else the venv's lcsim was built with.
fn python() -> Result<PathBuf, CliError> {
    let exe = lcsim::sumo::python::python_executable().ok_or_else(|| {
        CliError::Usage(
            "--engine ray: no Python with Ray known: run `make setup` (or set LCSIM_PYTHON)".into(),
        )
    })?;
    if !exe.exists() {
        return Err(CliError::Usage(format!(
            "--engine ray: {} does not exist: run `make setup` (or set LCSIM_PYTHON)",
            exe.display()
        )));
    }
    Ok(exe)
}

/// Run `jobs` on the cluster; one `SeedRun` per job, in no particular order.
pub fn run_on_ray(
    jobs: &[MatrixJob],
    options: &RayOptions,
    progress: &MatrixProgress,
) -> Result<Vec<SeedRun>, CliError> {
    let python = python()?;
    let binary = match std::env::var_os(BINARY_ENV).filter(|p| !p.is_empty()) {
        Some(p) => PathBuf::from(p),
        None => std::env::current_exe().map_err(|e| CliError::Internal(e.to_string()))?,
    };
    let ship = std::env::var(SHIP_ENV).is_ok_and(|v| v == "1");
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let driver = scratch.path().join("lcsim_ray.py");
    let tasks_file = scratch.path().join("tasks.json");
    let tasks: Vec<&[MatrixJob]> = jobs.chunks(options.runs_per_task.max(1)).collect();
    let spec = serde_json::json!({
        "lcsim": binary,
        "workers": options.workers,
        "ship": ship,
        "tasks": tasks,
    });
    let write = |path: &std::path::Path, bytes: &[u8]| {
        std::fs::write(path, bytes).map_err(|e| CliError::Internal(format!("{e}")))
    };
    write(&driver, DRIVER.as_bytes())?;
    write(&tasks_file, spec.to_string().as_bytes())?;

    let mut child = Command::new(&python)
        .arg(&driver)
        .arg("--address")
        .arg(options.address)
        .arg("--tasks")
        .arg(&tasks_file)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        // The driver's stdin stays open as long as this process wants the results.
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| CliError::Usage(format!("cannot start {}: {e}", python.display())))?;
    let stdin = child.stdin.take();
    let stdout = child.stdout.take().expect("stdout was piped");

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
        Some(DRIVER_NO_RAY) | Some(DRIVER_NO_CLUSTER) => {
            return Err(CliError::Usage(format!(
                "--engine ray --address {}: see the message above",
                options.address
            )))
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
