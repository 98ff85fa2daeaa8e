//! Seed-matrix runs as stateless jobs, and `lcsim batch`: the unit of work a cluster node
//! executes.
//!
//! A [`MatrixJob`] is everything one run of a seed matrix depends on (traffic seed,
//! controller, duration, parameter overrides); [`MatrixJob::request`] turns it into the
//! same `RunRequest` on every machine, so a job's result does not depend on where it runs
//! (the traffic seeds are reproducible, see `world::seeded`). [`run_jobs`] executes a list
//! of jobs on this machine's worker pool; the local engine of `lcsim report`/`regress`
//! calls it directly, and `lcsim batch` calls it on a cluster node (a Ray task, see
//! `ray.rs`) and prints each finished run as one JSON line (a `record::SeedRun`).

use super::common::{read_input, CliError};
use lcsim::record::SeedRun;
use lcsim::run::{
    execute, ControllerChoice, JobLine, Run, RunError, RunJob, RunRequest, WorldKind,
};
use lcsim::server::{LcsimExecutor, RunExecutor, RunFailure};
use lcsim::sumo::{Pool, PoolConfig};
use serde::{Deserialize, Serialize};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// One run of a seed matrix, fully described: no store, no server, no file of the caller's
/// is needed to execute it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatrixJob {
    /// The traffic seed (`seed:N`).
    pub seed: u64,
    /// Who drives the ego.
    pub controller: ControllerChoice,
    /// Simulated seconds.
    pub duration_s: f64,
    /// Parameter overrides over the defaults (the complete parameter set the caller
    /// loaded, as JSON), or none for the defaults.
    #[serde(default)]
    pub params: Option<serde_json::Value>,
}

impl MatrixJob {
    /// The run request of this job: the one place a seed-matrix run is described, for the
    /// local engine and every cluster node alike.
    pub fn request(&self) -> RunRequest {
        RunRequest {
            scenario: Some(format!("seed:{}", self.seed)),
            world: WorldKind::Sumo,
            controller: self.controller,
            duration_s: self.duration_s,
            params: self.params.clone(),
            ..RunRequest::default()
        }
    }

    /// The validated run, or the user's mistake.
    pub fn validate(&self) -> Result<Run, CliError> {
        self.request()
            .validate()
            .map_err(|e| CliError::Usage(format!("{}: {}", e.field, e.message)))
    }
}

/// Execute `jobs` (already validated into `runs`, in the same order) on a pool of
/// `workers` worker processes, the run directories beneath `run_root` (kept as
/// `run_root/CONTROLLER/seed-N` with `keep_runs`, else removed after each run). Calls
/// `on_done` once per finished run, from the pool's threads, in completion order.
pub fn run_jobs(
    jobs: &[MatrixJob],
    runs: &[Run],
    workers: usize,
    run_root: &Path,
    keep_runs: bool,
    on_done: &(dyn Fn(SeedRun) + Sync),
) -> Result<(), CliError> {
    let pool = worker_pool(workers, run_root)?;
    let never = AtomicBool::new(false);
    for_each_on_threads(jobs.len().min(runs.len()), workers, |i| {
        let (job, run) = (&jobs[i], &runs[i]);
        let dir = if keep_runs {
            run_root
                .join(job.controller.name())
                .join(format!("seed-{}", job.seed))
        } else {
            run_root.join(format!("{i}"))
        };
        let t0 = Instant::now();
        let outcome = execute(run, Some(&pool), &dir, &mut |_| {}, &never);
        if keep_runs {
            // A run that failed at a step keeps its record too.
            let kept = match &outcome {
                Ok(o) => Some(o),
                Err(RunError::Failed(o)) => Some(&**o),
                Err(_) => None,
            };
            if let Some(o) = kept {
                if let Ok(text) = serde_json::to_vec(&o.result) {
                    let _ = std::fs::write(dir.join("result.json"), text);
                }
            }
        } else {
            let _ = std::fs::remove_dir_all(&dir);
        }
        let (summary, error) = match outcome {
            Ok(o) => (Some(o.result.summary), None),
            Err(e) => (None, Some(e.to_string())),
        };
        on_done(SeedRun {
            seed: job.seed,
            controller: job.controller.name().to_string(),
            summary,
            error,
            wall_s: t0.elapsed().as_secs_f64(),
        });
    });
    Ok(())
}

/// A pool of `workers` SUMO worker processes of this binary, writing beneath `write_dir`.
pub fn worker_pool(workers: usize, write_dir: &Path) -> Result<Pool, CliError> {
    let mut config =
        PoolConfig::from_current_exe().map_err(|e| CliError::Internal(e.to_string()))?;
    config.size = workers;
    config.write_dir = Some(write_dir.to_path_buf());
    Ok(Pool::new(config))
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

/// The progress and ETA lines of a seed matrix on stderr, whichever engine runs it: one
/// line rewritten in place on a terminal, else a line every 50 runs and at the end.
pub struct MatrixProgress {
    total: usize,
    done: AtomicUsize,
    started: Instant,
    terminal: bool,
}

impl MatrixProgress {
    /// Progress over `total` runs, starting now.
    pub fn new(total: usize) -> Self {
        MatrixProgress {
            total,
            done: AtomicUsize::new(0),
            started: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
        }
    }

    /// One more run finished.
    pub fn tick(&self) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let eta = elapsed / n as f64 * self.total.saturating_sub(n) as f64;
        if self.terminal {
            eprint!(
                "\r  {n}/{} runs, {elapsed:.0} s, about {eta:.0} s left   ",
                self.total
            );
            let _ = std::io::stderr().flush();
        } else if n % 50 == 0 || n == self.total {
            eprintln!(
                "  {n}/{} runs, {elapsed:.0} s, about {eta:.0} s left",
                self.total
            );
        }
    }

    /// End the in-place line; the wall time since the start (s).
    pub fn finish(&self) -> f64 {
        if self.terminal {
            eprintln!();
        }
        self.started.elapsed().as_secs_f64()
    }
}

/// `lcsim batch`'s flags.
#[derive(Debug, clap::Args)]
pub struct BatchArgs {
    /// A JSON array of jobs (`{"seed", "controller", "duration_s", "params"}`); `-` (the
    /// default) reads it from stdin.
    #[arg(long, value_name = "FILE", default_value = "-")]
    pub jobs: PathBuf,
    /// Worker processes (SUMO simulations at once) on this node.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// The jobs are whole runs (`run::RunJob`: `{"request", "keep_trace"}`, the server's
    /// sweeps on Ray), executed as the server's own executor executes them; one
    /// `run::JobLine` per job is printed.
    #[arg(long)]
    pub runs: bool,
}

/// The most jobs one batch takes (a task is meant to be a small slice of a matrix).
const MAX_BATCH_JOBS: usize = 100_000;

/// `lcsim batch`: run the jobs on this node's worker pool, in a scratch directory of its
/// own, and print each finished run as one JSON line on stdout (flushed at once, so the
/// caller sees progress). The runs' order is the order they finish in.
pub fn run(args: BatchArgs) -> Result<(), CliError> {
    if args.workers == 0 || args.workers > 64 {
        return Err(CliError::Usage("--workers must be in 1..=64".into()));
    }
    let text = read_input(&args.jobs, "--jobs ")?;
    if args.runs {
        return run_run_jobs(&text, &args);
    }
    let jobs: Vec<MatrixJob> = parse_jobs(&text, &args)?;
    let runs = jobs
        .iter()
        .map(MatrixJob::validate)
        .collect::<Result<Vec<_>, _>>()?;
    die_with_parent();
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let stdout = Mutex::new(std::io::stdout());
    run_jobs(
        &jobs,
        &runs,
        args.workers.min(jobs.len().max(1)),
        scratch.path(),
        false,
        &|run| {
            if let Ok(line) = serde_json::to_string(&run) {
                print_line(&stdout, &line);
            }
        },
    )?;
    Ok(())
}

/// The batch's jobs (of either kind) from their JSON array, at most [`MAX_BATCH_JOBS`].
fn parse_jobs<T: serde::de::DeserializeOwned>(
    text: &[u8],
    args: &BatchArgs,
) -> Result<Vec<T>, CliError> {
    let jobs: Vec<T> = serde_json::from_slice(text)
        .map_err(|e| CliError::Usage(format!("--jobs {}: {e}", args.jobs.display())))?;
    if jobs.len() > MAX_BATCH_JOBS {
        return Err(CliError::Usage(format!(
            "at most {MAX_BATCH_JOBS} jobs per batch"
        )));
    }
    Ok(jobs)
}

/// Print one JSON line on stdout at once; a closed stdout means the caller is gone (its
/// task was cancelled): the remaining runs are of no use, so stop as soon as possible.
fn print_line(stdout: &Mutex<std::io::Stdout>, line: &str) {
    let mut out = stdout.lock().unwrap_or_else(|e| e.into_inner());
    if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
        std::process::exit(1);
    }
}

/// `lcsim batch --runs`: whole runs, each executed by the server's [`LcsimExecutor`] (so
/// a sweep's run on a Ray node gives the row it would give on the server itself), on
/// `--workers` threads over one worker pool.
fn run_run_jobs(text: &[u8], args: &BatchArgs) -> Result<(), CliError> {
    let jobs: Vec<RunJob> = parse_jobs(text, args)?;
    let runs = jobs
        .iter()
        .enumerate()
        .map(|(i, job)| {
            job.request
                .validate()
                .map_err(|e| CliError::Usage(format!("job {i}: {}: {}", e.field, e.message)))
        })
        .collect::<Result<Vec<Run>, _>>()?;
    die_with_parent();
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let workers = args.workers.min(jobs.len().max(1));
    let executor = LcsimExecutor::new(
        Some(std::sync::Arc::new(worker_pool(workers, scratch.path())?)),
        scratch.path().to_path_buf(),
    );
    let stdout = Mutex::new(std::io::stdout());
    let never = AtomicBool::new(false);
    for_each_on_threads(jobs.len(), workers, |index| {
        let (job, run) = (&jobs[index], &runs[index]);
        let line = match executor.execute(run, &mut |_| {}, &never) {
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
        };
        match serde_json::to_string(&line) {
                    Ok(text) => print_line(&stdout, &text),
                    Err(e) => print_line(
                        &stdout,
                        &serde_json::json!({"index": index, "error": format!("cannot serialise the run: {e}")})
                            .to_string(),
                    ),
                }
    });
    Ok(())
}

/// A batch started by a Ray task ends when that task's worker process does (a lost node,
/// `ray.cancel(force=True)`): otherwise an orphaned batch would keep a node's cores busy
/// with runs nobody reads. Its pool's workers then see their stdin close and exit after
/// their current run.
fn die_with_parent() {
    #[cfg(target_os = "linux")]
    // SAFETY: prctl(PR_SET_PDEATHSIG) only sets a flag of this process; getppid has no
    // preconditions.
    unsafe {
        let parent = libc::getppid();
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
        // The parent may have gone before the flag was set.
        if libc::getppid() != parent {
            std::process::exit(1);
        }
    }
}
