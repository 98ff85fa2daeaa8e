//! [`LcsimExecutor`]: runs over HTTP execute exactly what `lcsim run` executes
//! ([`crate::run::execute`]): SUMO through the worker pool, or the constant-speed world
//! in-process.

use super::executor::{RunExecutor, RunFailure, ScenarioInfo};
use crate::params::{Network, PaperCase, Params};
use crate::record::{fcd_export, Progress};
use crate::run::{self, Run, RunError, RunOutcome, SumoPool, WorldKind};
#[cfg(feature = "sumo")]
use crate::sumo::CosimError;
use crate::world::{InvalidRun, Scenario};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// The executor of `lcsim serve`: SUMO runs go to `pool` (one simulation per worker
/// process), constant-speed runs execute on the calling (blocking) thread.
pub struct LcsimExecutor {
    pool: Option<Arc<SumoPool>>,
    /// Where each SUMO run's files (net, routes, .sumocfg, fcd.xml) are written; a run's
    /// directory is removed once its FCD output has been read into the store.
    runs_dir: PathBuf,
}

/// Numbers the run directories; process-wide, so executors sharing a `runs_dir` never
/// hand two runs the same directory.
static RUN_DIRS: AtomicU64 = AtomicU64::new(0);

impl LcsimExecutor {
    /// `pool` None: only the constant-speed world is served (SUMO runs answer 422).
    pub fn new(pool: Option<Arc<SumoPool>>, runs_dir: PathBuf) -> Self {
        LcsimExecutor { pool, runs_dir }
    }
}

impl RunExecutor for LcsimExecutor {
    fn scenarios(&self) -> Vec<ScenarioInfo> {
        let worlds = if self.pool.is_some() {
            vec![WorldKind::Sumo, WorldKind::Kinematic]
        } else {
            vec![WorldKind::Kinematic]
        };
        let p = Params::default().scenario;
        let mut out = Vec::new();
        for network in Network::ALL {
            for case in PaperCase::ALL {
                out.push(ScenarioInfo {
                    name: Scenario::Paper { case, network }.name(),
                    description: format!(
                        "Table II: ego at {} m/s behind a {} m/s car {} m ahead; leader {} m/s {} m \
                         ahead and follower {} m/s {} m behind in the lane to its left (gaps \
                         bumper to bumper)",
                        case.ego_speed(&p),
                        p.preceding_speed,
                        p.preceding_gap,
                        p.leader_speed,
                        p.leader_gap,
                        p.follower_speed,
                        p.follower_gap,
                    ),
                    network: format!(
                        "{}: straight motorway, {} m lanes, 2 km",
                        network.name(),
                        network.lane_width()
                    ),
                    lanes: network.lane_count() as u32,
                    worlds: worlds.clone(),
                });
            }
        }
        out
    }

    fn validate(&self, run: &Run) -> Result<(), InvalidRun> {
        if run.world == WorldKind::Sumo && self.pool.is_none() {
            return Err(InvalidRun::new(
                "world",
                "the sumo world is not available on this server",
            ));
        }
        Ok(())
    }

    fn execute(
        &self,
        run: &Run,
        progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure> {
        let n = RUN_DIRS.fetch_add(1, Ordering::Relaxed);
        let run_dir = self
            .runs_dir
            .join(format!("run-{}-{n}", std::process::id()));
        let outcome = run::execute(run, self.pool.as_deref(), &run_dir, progress, cancel);
        let _ = std::fs::remove_dir_all(&run_dir);
        // A run that failed at a step is an output too: its record up to the failure, with
        // `result.failure` (the server stores it as `failed`, trace and all).
        let outcome = match outcome {
            Err(RunError::Failed(o)) => Ok(*o),
            other => other,
        };
        match outcome {
            Ok(mut o) => {
                if o.fcd_xml.is_none() && run.world == WorldKind::Kinematic {
                    o.fcd_xml = Some(fcd_export(&o.result.trace));
                }
                Ok(o)
            }
            Err(RunError::Cancelled) => Err(RunFailure::Cancelled),
            #[cfg(feature = "sumo")]
            Err(RunError::Sumo(e @ CosimError::WorkerDied { .. })) => {
                Err(RunFailure::WorkerLost(e.to_string()))
            }
            Err(e) => Err(RunFailure::Failed(e.to_string())),
        }
    }
}
