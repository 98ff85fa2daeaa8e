//! One run as a stateless job: what a cluster node needs to execute a run (its request,
//! nothing of the server's store), and the one line it sends back. The server's sweeps on
//! Ray (`engine::ray`) send [`RunJob`]s; `lcsim batch --runs` on a node executes
//! them exactly as the server's local executor does and prints one [`JobLine`] each.

use super::execute::RunOutcome;
use super::request::RunRequest;
use serde::{Deserialize, Serialize};

/// A run to execute anywhere: the request it was validated from (a sweep's runs name
/// built-in scenarios or traffic seeds, so the request is small and self-contained).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunJob {
    /// The run.
    pub request: RunRequest,
    /// Send the trace and FCD export back (false: the summary is all the caller keeps,
    /// so the trace is emptied before it travels).
    pub keep_trace: bool,
}

/// What became of one [`RunJob`] of a batch.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobLine {
    /// The job's place in its batch.
    pub index: usize,
    /// The finished run (its trace empty and no FCD unless the job kept them).
    pub outcome: Option<RunOutcome>,
    /// Why the run did not finish.
    pub error: Option<String>,
    /// The run failed because a SUMO worker process died, not because of the run itself.
    #[serde(default)]
    pub worker_lost: bool,
}
