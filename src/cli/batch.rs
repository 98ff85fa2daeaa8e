//! `lcsim batch`: what a Ray task runs on a cluster node (see `lcsim::engine::batch`): a
//! JSON array of jobs in, one JSON line out per finished run, flushed at once so the
//! caller sees progress.

use super::common::{read_input, CliError};
use lcsim::engine::batch::{parse_jobs, run_batch, BatchAnswer};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Mutex;

/// `lcsim batch`'s flags.
#[derive(Debug, clap::Args)]
pub struct BatchArgs {
    /// A JSON array of jobs (`run::RunJob`: `{"request", "keep_trace"}`); `-` (the
    /// default) reads it from stdin.
    #[arg(long, value_name = "FILE", default_value = "-")]
    pub jobs: PathBuf,
    /// Worker processes (SUMO simulations at once) on this node.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Answer each job with its whole outcome (`run::JobLine`, the server's sweeps on
    /// Ray) instead of the seed matrix's `record::SeedRun`.
    #[arg(long)]
    pub runs: bool,
}

/// `lcsim batch`: run the jobs on this node's worker pool, in a scratch directory of its
/// own, and print each finished run as one JSON line on stdout. The runs' order is the
/// order they finish in.
pub fn run(args: BatchArgs) -> Result<(), CliError> {
    if args.workers == 0 || args.workers > 64 {
        return Err(CliError::Usage("--workers must be in 1..=64".into()));
    }
    let text = read_input(&args.jobs, "--jobs ")?;
    let (jobs, runs) = parse_jobs(&text)
        .map_err(|e| CliError::Usage(format!("--jobs {}: {e}", args.jobs.display())))?;
    die_with_parent();
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let answer = if args.runs {
        BatchAnswer::Outcomes
    } else {
        BatchAnswer::SeedRuns
    };
    let stdout = Mutex::new(std::io::stdout());
    run_batch(
        &jobs,
        &runs,
        answer,
        args.workers,
        scratch.path(),
        &|line| print_line(&stdout, &line),
    )?;
    Ok(())
}

/// Print one JSON line on stdout at once; a closed stdout means the caller is gone (its
/// task was cancelled): the remaining runs are of no use, so stop as soon as possible.
fn print_line(stdout: &Mutex<std::io::Stdout>, line: &str) {
    let mut out = stdout.lock().unwrap_or_else(|e| e.into_inner());
    if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
        std::process::exit(1);
    }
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
