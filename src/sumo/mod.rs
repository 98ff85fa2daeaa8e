//! SUMO as a world: the ego's driver moves one vehicle of a real SUMO simulation.
//!
//! Layers, each depending only on those above it:
//! - [`frames`]: lcsim's centre/heading frame <-> SUMO's front-bumper/navigational frame.
//! - [`sim`]: SUMO-frame data (what one step returns).
//! - [`bridge`] + [`python`]: the only code that touches Python/libsumo (`bridge/lcsim_bridge.py`).
//! - [`sumo_world`]: SUMO behind [`crate::world::World`], so the one loop drives it.
//! - [`scenario`]: the built-in networks, the Table II route files, the `.sumocfg` lcsim
//!   writes, the run directory.
//! - [`protocol`], [`worker`], [`pool`]: one simulation per process, over pipes, pooled.
//!
//! Entry point for callers: [`Pool::run`] with a [`crate::world::RunSpec`], giving a
//! [`SumoOutcome`].

pub mod bridge;
pub mod frames;
pub mod pool;
pub mod protocol;
pub mod python;
pub mod scenario;
pub mod sim;
pub mod sumo_world;
pub mod worker;

pub use pool::{Pool, PoolConfig, RunEvent};

use crate::world::Outcome;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A SUMO run that finished: the loop's outcome and what only SUMO knows.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SumoOutcome {
    /// The trace and the end of the loop.
    pub outcome: Outcome,
    /// SUMO's version string.
    pub sumo_version: String,
    /// Wall time of the loop from SUMO's start to its close, in the worker (s).
    pub wall_time_s: f64,
    /// SUMO's FCD output of the run (complete once the simulation closed), if enabled.
    pub fcd_path: Option<PathBuf>,
    /// The run directory lcsim wrote SUMO's files into.
    pub run_dir: PathBuf,
    /// The end of what the worker and SUMO printed during the run (SUMO's warnings, e.g.
    /// collisions), filled in by the pool.
    #[serde(default)]
    pub stderr_tail: String,
}

/// Which part of a run failed, for errors that cross the worker protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FailureKind {
    /// The run's configuration was refused before SUMO started.
    Config,
    /// SUMO (libsumo) refused or failed, e.g. a malformed route file.
    Sumo,
    /// The embedded Python or the bridge module failed.
    Python,
    /// Reading or writing the run's files failed.
    Io,
    /// The ego driver returned an unusable command.
    Driver,
}

impl std::fmt::Display for FailureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            FailureKind::Config => "configuration",
            FailureKind::Sumo => "SUMO",
            FailureKind::Python => "Python",
            FailureKind::Io => "I/O",
            FailureKind::Driver => "driver",
        };
        f.write_str(s)
    }
}

/// Everything that can go wrong in the co-simulation layer. No variant panics or hides
/// the reason; those that come from a worker carry the tail of its stderr (SUMO's messages).
#[derive(Debug, thiserror::Error)]
pub enum CosimError {
    /// A run failed for a reason of the given kind; the worker that ran it is still usable.
    #[error("{kind} error: {message}{}", fmt_tail(stderr_tail))]
    Run {
        /// What kind of failure it was.
        kind: FailureKind,
        /// What went wrong.
        message: String,
        /// The end of what the worker (SUMO) printed during this run, possibly empty.
        stderr_tail: String,
    },
    /// The worker process died during the run (e.g. SUMO crashed on a malformed net, or
    /// it was killed); the pool replaces it.
    #[error(
        "worker process {pid} died during the run ({status}){}",
        fmt_tail(stderr_tail)
    )]
    WorkerDied {
        /// The dead worker's process id.
        pid: u32,
        /// How it ended (exit status or signal, and whether the pool killed it for the run timeout).
        status: String,
        /// The end of what the worker printed, possibly empty.
        stderr_tail: String,
    },
    /// A worker process could not be started or did not come up.
    #[error(
        "cannot start a co-simulation worker: {message}{}",
        fmt_tail(stderr_tail)
    )]
    Spawn {
        /// Why the worker could not be started.
        message: String,
        /// The end of what the worker printed, possibly empty.
        stderr_tail: String,
    },
    /// The caller cancelled the run; its worker was ended and is replaced.
    #[error("the run was cancelled (worker process {pid} ended)")]
    Cancelled {
        /// The ended worker's process id.
        pid: u32,
    },
    /// The worker sent something that is not the protocol.
    #[error("protocol error with worker process {pid}: {message}")]
    Protocol {
        /// The worker's process id.
        pid: u32,
        /// What was wrong with what it sent.
        message: String,
    },
}

impl CosimError {
    /// An error of the given kind without any stderr.
    pub fn run(kind: FailureKind, message: impl Into<String>) -> Self {
        CosimError::Run {
            kind,
            message: message.into(),
            stderr_tail: String::new(),
        }
    }

    /// The stderr tail attached to this error, if any.
    pub fn stderr_tail(&self) -> &str {
        match self {
            CosimError::Run { stderr_tail, .. }
            | CosimError::WorkerDied { stderr_tail, .. }
            | CosimError::Spawn { stderr_tail, .. } => stderr_tail,
            CosimError::Protocol { .. } | CosimError::Cancelled { .. } => "",
        }
    }
}

fn fmt_tail(tail: &str) -> String {
    let tail = tail.trim_end();
    if tail.is_empty() {
        String::new()
    } else {
        format!("; worker stderr ends with:\n{tail}")
    }
}
