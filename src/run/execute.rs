//! One run, end to end, in either world: what `lcsim run` and the server execute.

use super::request::{Run, WorldKind};
use crate::record::{summarise, EndReason, Progress, RunResult};
#[cfg(feature = "sumo")]
use crate::sumo::CosimError;
use crate::world::constant_speed::{ConstantSpeedWorld, Scene};
use crate::world::{InvalidRun, LoopError, Outcome, Scenario};
use std::ops::ControlFlow;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// The SUMO worker pool that runs SUMO runs.
#[cfg(feature = "sumo")]
pub use crate::sumo::Pool as SumoPool;

/// Without the `sumo` feature there is no SUMO pool: a type with no values, so that
/// `Option<&SumoPool>` is always `None`.
#[cfg(not(feature = "sumo"))]
#[derive(Debug)]
pub enum SumoPool {}

/// A finished run (JSON both ways: a cluster node's `lcsim batch --runs` sends it back).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunOutcome {
    /// What `result.json` holds.
    pub result: RunResult,
    /// SUMO's FCD output (SUMO world with `cosim.fcd_output`).
    pub fcd_xml: Option<String>,
    /// What SUMO wrote for the scenario's additional files (detectors, edge data), by
    /// name, in name order.
    #[serde(default)]
    pub outputs: Vec<ScenarioOutput>,
}

/// One file SUMO wrote for a scenario's additional files (a detector's or an edge data's
/// output), read from the run directory's `outputs/`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ScenarioOutput {
    /// Its file name.
    pub name: String,
    /// Its text (SUMO's XML).
    pub xml: String,
}

/// Why a run did not finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run itself is wrong (the user's mistake).
    #[error(transparent)]
    Invalid(#[from] InvalidRun),
    /// The run stopped because the caller asked it to.
    #[error("cancelled")]
    Cancelled,
    /// The co-simulation failed (SUMO refused a file, a worker died, ...).
    #[cfg(feature = "sumo")]
    #[error(transparent)]
    Sumo(#[from] CosimError),
    /// The run started and then failed at a step (the driver or the world): its record up
    /// to the failure, `result.failure` saying what, when and where.
    #[error("{}", .0.result.failure.as_ref().map_or_else(|| "the run failed".to_string(), |f| f.to_string()))]
    Failed(Box<RunOutcome>),
    /// The world failed to start (the kinematic world's scene cannot be driven, ...).
    #[error("{0}")]
    Driver(String),
    /// This process has no SUMO workers.
    #[error("the sumo world is not available here")]
    NoSumo,
    /// Reading SUMO's FCD output failed.
    #[error("cannot read SUMO's FCD output {path}: {message}")]
    Fcd {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}

/// Run `run`. SUMO runs use `pool` and write their files into `run_dir`. `progress` sees
/// the run's progress (every step in the constant-speed world, every
/// `cosim.progress_interval` in SUMO); setting `cancel` ends the run with
/// [`RunError::Cancelled`] (at the next step, or the next progress event of a SUMO run).
/// A run that fails after its start ends with [`RunError::Failed`], which holds its record.
pub fn execute(
    run: &Run,
    pool: Option<&SumoPool>,
    run_dir: &Path,
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<RunOutcome, RunError> {
    let spec = &run.spec;
    spec.check()?;
    let (outcome, sumo_version, fcd_xml, outputs): (
        Outcome,
        Option<String>,
        Option<String>,
        Vec<ScenarioOutput>,
    ) = match run.world {
        WorldKind::Kinematic => {
            let Scenario::Paper { case, network } = spec.scenario else {
                return Err(InvalidRun::new(
                    "net",
                    "the kinematic world runs the built-in scenarios only",
                )
                .into());
            };
            let scene = Scene::paper(case, network, &spec.params);
            let mut world = ConstantSpeedWorld::new(scene, spec.params.cosim.step_length);
            let outcome = spec
                .run_in(&mut world, &mut |p| {
                    progress(p);
                    if cancel.load(Ordering::Relaxed) {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                })
                .map_err(|e| match e {
                    LoopError::Stopped => RunError::Cancelled,
                    LoopError::World(e) => RunError::Driver(e.to_string()),
                })?;
            (outcome, None, None, Vec::new())
        }
        #[cfg(not(feature = "sumo"))]
        WorldKind::Sumo => {
            let _ = (pool, run_dir);
            return Err(RunError::NoSumo);
        }
        #[cfg(feature = "sumo")]
        WorldKind::Sumo => {
            let pool = pool.ok_or(RunError::NoSumo)?;
            let result = pool
                .run_cancellable(
                    spec,
                    run_dir,
                    &mut |event| {
                        if let crate::sumo::RunEvent::Progress { progress: p, .. } = event {
                            progress(p);
                        }
                    },
                    cancel,
                )
                .map_err(|e| match e {
                    CosimError::Cancelled { .. } => RunError::Cancelled,
                    other => RunError::Sumo(other),
                })?;
            let fcd_xml = match &result.fcd_path {
                Some(path) => Some(std::fs::read_to_string(path).map_err(|e| RunError::Fcd {
                    path: path.display().to_string(),
                    message: e.to_string(),
                })?),
                None => None,
            };
            let outputs = crate::sumo::scenario::read_outputs(&result.run_dir)
                .map_err(RunError::Sumo)?
                .into_iter()
                .map(|(name, xml)| ScenarioOutput { name, xml })
                .collect();
            (result.outcome, Some(result.sumo_version), fcd_xml, outputs)
        }
    };
    let traffic = match (fcd_xml.as_deref(), &outcome.road) {
        (Some(fcd), Some(road)) => traffic_of(run, fcd, road, &outcome),
        _ => None,
    };
    let mut summary = summarise(&outcome.trace);
    summary.t_arrived = outcome.t_arrived;
    summary.end = Some(outcome.end);
    let failed = outcome.end == EndReason::Failed;
    let out = RunOutcome {
        result: RunResult {
            lcsim_version: env!("CARGO_PKG_VERSION").to_string(),
            scenario: spec.scenario.name(),
            controller: run.controller,
            world: run.world.name().to_string(),
            seed: spec.seed,
            fixed_rho_e: spec.driver.fixed_rho(),
            lane_rule: spec.driver.lane_rule(),
            sumo_version,
            end: outcome.end,
            failure: outcome.failure,
            takeover_time_s: outcome.takeover_time,
            times: Some(outcome.times),
            outputs: outputs.iter().map(|o| o.name.clone()).collect(),
            fleet: outcome
                .fleet
                .into_iter()
                .map(|f| {
                    let summary = f.summarised();
                    crate::record::FleetRecord {
                        id: f.id,
                        driver: f.driver,
                        fixed_rho_e: f.fixed_rho_e,
                        lane_rule: f.lane_rule,
                        end: f.end,
                        failure: f.failure,
                        summary,
                        trace: f.trace,
                    }
                })
                .collect(),
            traffic,
            params: spec.params.clone(),
            summary,
            road: outcome.road,
            trace: outcome.trace,
        },
        fcd_xml,
        outputs,
    };
    if failed {
        Err(RunError::Failed(Box::new(out)))
    } else {
        Ok(out)
    }
}

/// The run's traffic measures on its ego's route from the takeover on; none (and a
/// warning) if SUMO's FCD cannot be read, which leaves the run's own record whole.
fn traffic_of(
    run: &Run,
    fcd: &str,
    road: &crate::road::RoadLayout,
    outcome: &Outcome,
) -> Option<crate::record::TrafficMeasures> {
    let mut egos: std::collections::HashSet<String> =
        outcome.fleet.iter().map(|f| f.id.clone()).collect();
    if !run.controller.is_sumo() {
        egos.insert(run.spec.scenario.ego_id().to_string());
    }
    let measured = crate::record::measure_traffic(
        fcd,
        &crate::record::Section::of_road(road),
        &egos,
        outcome.takeover_time.unwrap_or(0.0),
        run.spec.params.cosim.step_length,
        crate::record::TrafficThresholds::default(),
    );
    match measured {
        Ok(m) => Some(m),
        Err(e) => {
            tracing::warn!("no traffic measures: {e}");
            None
        }
    }
}
