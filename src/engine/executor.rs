//! The seam for one run: the [`RunExecutor`] trait, between its callers (the server's
//! slots, a sweep's threads) and whatever really runs a lane change. The server knows
//! nothing of SUMO or the MPC; an executor knows nothing of HTTP or the store.
//! [`super::LcsimExecutor`] is the one `lcsim serve` uses (the same [`crate::run::execute`]
//! as `lcsim run`); tests plug in their own to exercise the server's queue.

use crate::record::Progress;
use crate::run::{Run, RunOutcome, RunRequest, WorldKind};
use crate::world::InvalidRun;
use serde::Serialize;
use std::sync::atomic::AtomicBool;

/// A scenario an executor can run.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct ScenarioInfo {
    /// The name to put in a request's `scenario`.
    pub name: String,
    /// What happens in it.
    pub description: String,
    /// The road network it runs on.
    pub network: String,
    /// Lanes of the road.
    pub lanes: u32,
    /// The worlds that can run it.
    pub worlds: Vec<WorldKind>,
}

/// Why a run did not produce an output.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunFailure {
    /// The cancel flag was set (by the client, or by the server's time limit).
    #[error("cancelled")]
    Cancelled,
    /// The run itself failed (SUMO refused the network, the ego left the road, ...):
    /// recorded as `failed` with this reason; not a fault of the server.
    #[error("{0}")]
    Failed(String),
    /// The process doing the work died or stopped answering (a SUMO worker killed, say).
    /// Recorded as `failed` with the reason; the server goes on with the next run.
    #[error("worker lost: {0}")]
    WorkerLost(String),
}

/// Runs lane-change experiments. Implementations must be cheap to share (`Arc`) and
/// thread-safe: `execute` is called on a blocking thread, one call per executor slot.
pub trait RunExecutor: Send + Sync + 'static {
    /// The named scenarios this executor can run.
    fn scenarios(&self) -> Vec<ScenarioInfo>;

    /// Refuse what this executor cannot run, before the run is queued (e.g. the sumo
    /// world on a server without SUMO). Called on the async executor: keep it cheap.
    fn validate(&self, run: &Run) -> Result<(), InvalidRun>;

    /// Blocking; called on a blocking thread. Reports progress; returns early with
    /// `Err(RunFailure::Cancelled)` once `cancel` is set.
    fn execute(
        &self,
        run: &Run,
        progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure>;

    /// Execute one run of a sweep: `request` is what it was validated from (a sweep's
    /// runs carry no files), `keep_trace` false when only its summary will be stored.
    /// By default as any other run; the Ray executor sends it to the cluster instead.
    fn execute_sweep_run(
        &self,
        run: &Run,
        request: &RunRequest,
        keep_trace: bool,
        progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure> {
        let _ = (request, keep_trace);
        self.execute(run, progress, cancel)
    }
}
