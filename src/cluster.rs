//! Reaching a Ray cluster: the driver `ray/lcsim_ray.py` (embedded, so the binary alone is
//! enough on the submitting machine), the Python that runs it, and the lcsim binary the
//! nodes run. The driver is run as `python -c` with its spec on stdin, so nothing is
//! written to disk for it and nothing is left behind when lcsim is killed.
//!
//! Two callers, two modes of the same driver: `lcsim report|regress --engine ray` (matrix
//! mode: a fixed list of tasks, `engine::matrix`) and the server's sweeps (serve mode: tasks
//! submitted as they come, `engine::ray`). Jobs and results are JSON here; this
//! module knows nothing of runs.

use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

/// The driver's source.
pub const DRIVER: &str = include_str!("../ray/lcsim_ray.py");

/// The driver's exit codes (see its docstring).
pub mod exit {
    /// A task failed for good.
    pub const FAILED: i32 = 1;
    /// lcsim sent a spec the driver cannot read.
    pub const USAGE: i32 = 2;
    /// Ray is not installed for the driver's Python.
    pub const NO_RAY: i32 = 3;
    /// The cluster cannot be reached, or has no node large enough for a task.
    pub const NO_CLUSTER: i32 = 4;
}

/// Environment variable naming the lcsim binary as the nodes see it (default: this
/// executable's path, right for one machine, a shared filesystem or the same image).
pub const BINARY_ENV: &str = "LCSIM_RAY_BINARY";
/// Set to `1` to upload this binary with the job (Ray's runtime_env `working_dir`)
/// instead of expecting it on the nodes.
pub const SHIP_ENV: &str = "LCSIM_RAY_SHIP";

/// Why the driver could not be started.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ClusterError {
    /// No Python with Ray is known, or it is missing: the user's set-up.
    #[error("{0}")]
    Setup(String),
    /// Starting or talking to the driver failed.
    #[error("{0}")]
    Io(String),
}

/// The driver's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A fixed list of tasks, one line per run back, exit when all are in.
    Matrix,
    /// Tasks submitted one line at a time, one line per task back, until stdin closes.
    Serve,
}

/// A running driver: write its spec and commands to `stdin`, read its answers from
/// `stdout`. Closing `stdin` cancels its tasks and ends it.
pub struct Driver {
    /// The process (its stderr is lcsim's).
    pub child: Child,
    /// Its stdin: the spec line, then (serve mode) commands.
    pub stdin: ChildStdin,
    /// Its answers, one JSON line each.
    pub stdout: ChildStdout,
}

/// The Python that runs the driver: `$LCSIM_PYTHON`, else the venv's lcsim was built with.
fn python() -> Result<PathBuf, ClusterError> {
    let exe = crate::sumo::python::python_executable().ok_or_else(|| {
        ClusterError::Setup(
            "Ray: no Python with Ray known: run `make setup` (or set LCSIM_PYTHON)".into(),
        )
    })?;
    if !exe.exists() {
        return Err(ClusterError::Setup(format!(
            "Ray: {} does not exist: run `make setup` (or set LCSIM_PYTHON)",
            exe.display()
        )));
    }
    Ok(exe)
}

/// The lcsim binary the nodes run: `$LCSIM_RAY_BINARY`, else this executable.
pub fn node_binary() -> Result<PathBuf, ClusterError> {
    match std::env::var_os(BINARY_ENV).filter(|p| !p.is_empty()) {
        Some(p) => Ok(PathBuf::from(p)),
        None => std::env::current_exe().map_err(|e| ClusterError::Io(e.to_string())),
    }
}

/// Whether the binary is to be uploaded with the job (`LCSIM_RAY_SHIP=1`).
pub fn ship_binary() -> bool {
    std::env::var(SHIP_ENV).is_ok_and(|v| v == "1")
}

/// Start the driver against `address` and write its first line, `spec` (the node binary,
/// workers per task, and in matrix mode the tasks).
pub fn start(address: &str, mode: Mode, spec: &serde_json::Value) -> Result<Driver, ClusterError> {
    use std::io::Write;
    let python = python()?;
    let mut command = Command::new(&python);
    command.arg("-c").arg(DRIVER).arg("--address").arg(address);
    if mode == Mode::Serve {
        command.arg("--serve");
    }
    let mut child = command
        .env("RAY_USAGE_STATS_ENABLED", "0")
        // The driver's stdin stays open as long as lcsim wants its results.
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| ClusterError::Setup(format!("cannot start {}: {e}", python.display())))?;
    let (Some(mut stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
        let _ = child.kill();
        return Err(ClusterError::Io(
            "the driver's pipes were not set up".into(),
        ));
    };
    let mut line = spec.to_string();
    line.push('\n');
    if let Err(e) = stdin.write_all(line.as_bytes()).and_then(|_| stdin.flush()) {
        // The driver may already have ended (no Ray): its exit code says why.
        let _ = child.kill();
        return Err(ClusterError::Io(format!("writing to the Ray driver: {e}")));
    }
    Ok(Driver {
        child,
        stdin,
        stdout,
    })
}

/// What the driver's exit code means for the user.
pub fn exit_reason(code: Option<i32>, address: &str) -> Option<String> {
    match code {
        Some(exit::NO_RAY) => Some("Ray is not installed for lcsim's Python: run `make setup`".into()),
        Some(exit::NO_CLUSTER) => Some(format!(
            "the Ray cluster at {address} cannot be reached or cannot run a task (see the message above)"
        )),
        _ => None,
    }
}
