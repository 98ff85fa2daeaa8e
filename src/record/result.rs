//! The [`RunResult`] that `result.json` holds: what the run was, its summary and its trace.

use super::summary::Summary;
use super::trace::{EndReason, StepFailure, TraceStep};
use crate::params::Params;
use serde::{Deserialize, Serialize};

/// What `result.json` holds, and what the server stores of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// lcsim's version, so a result can be traced to the code that made it.
    pub lcsim_version: String,
    /// The scenario's name (`paper-medium`, `custom`, ...).
    pub scenario: String,
    /// Who drove the ego.
    pub controller: super::ControllerChoice,
    /// `sumo` or `kinematic`.
    pub world: String,
    /// The run's seed (SUMO's `--seed`).
    pub seed: u32,
    /// rho_e fixed by the run instead of estimated, if any.
    pub fixed_rho_e: Option<f64>,
    /// The lane rule the pilot drove by (`None` for SUMO's own controller).
    #[serde(default)]
    pub lane_rule: Option<crate::pilot::LaneRule>,
    /// SUMO's version, for SUMO runs.
    pub sumo_version: Option<String>,
    /// Why the run stopped.
    pub end: EndReason,
    /// What failed, at which step and where, for a run that ended as `failed`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<StepFailure>,
    /// SUMO's time when lcsim took the ego over, at its departure (s): the trace's `t`
    /// counts from here. Absent where the run's clock is the world's own (it begins at 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub takeover_time_s: Option<f64>,
    /// The files SUMO wrote for the scenario's additional files (detectors, edge data),
    /// by name; kept with the run (`outputs/` of its directory, the API's
    /// `/api/runs/{id}/outputs/{name}`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<String>,
    /// The other egos lcsim drove (the run's `egos`), each with its own record from its
    /// departure, in the order they were taken over.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fleet: Vec<FleetRecord>,
    /// What the run did to traffic, from SUMO's FCD output (SUMO runs with
    /// `cosim.fcd_output` and a road): the egos' measures and SUMO's vehicles' apart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traffic: Option<super::TrafficMeasures>,
    /// Where the run's wall time went, by stage (this machine's, not the scenario's: two
    /// runs of one seed differ here and nowhere else).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<StageTimes>,
    /// The exact parameter set the run used.
    pub params: Params,
    /// The road the run drove on: its frame, lane layout and every lane's shape (network
    /// coordinates), so a bend can be drawn as a bend.
    #[serde(default)]
    pub road: Option<crate::road::RoadLayout>,
    /// The figures the run is judged by, computed from `trace`.
    pub summary: Summary,
    /// One entry per step.
    pub trace: Vec<TraceStep>,
}

/// One fleet ego's record: its summary and trace from its takeover, as the ego's.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FleetRecord {
    /// Its vehicle id.
    pub id: String,
    /// Who drove it (`cdt-apf-mpc`, `apf-mpc`, `sumo`, ...).
    #[serde(default)]
    pub driver: String,
    /// The rho_e it drove with, when fixed (its files' `lcsim.rho_e`, the fleet's
    /// distribution, or the run's `aggressiveness`); absent: its own estimate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixed_rho_e: Option<f64>,
    /// The lane rule it drove by (the pilot's only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_rule: Option<crate::pilot::LaneRule>,
    /// Why its record ended.
    pub end: EndReason,
    /// What its driver refused, when it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// Its figures, as the ego's summary.
    pub summary: Summary,
    /// One record per step it was driven.
    pub trace: Vec<TraceStep>,
}

/// Where a run's wall time went (s): starting the world (SUMO's load, and its warm-up to
/// the takeover), then the steps, and of these the drivers' decisions and controls (the
/// ego's and the fleet's, on however many threads) and the world's steps (SUMO's step and
/// the bridge's reads and writes); the rest of a step is recording it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct StageTimes {
    /// Starting the world, the warm-up included (s).
    pub start_s: f64,
    /// Every step, from the first to the last (s).
    pub steps_s: f64,
    /// Of the steps: the drivers (s).
    pub drivers_s: f64,
    /// Of the steps: the world's steps (s).
    pub world_s: f64,
    /// Steps taken.
    pub steps: usize,
}

impl StageTimes {
    /// These times with the steps' total taken now, for a run that began at `started`.
    pub fn finished(mut self, started: std::time::Instant) -> Self {
        self.steps_s = (started.elapsed().as_secs_f64() - self.start_s).max(0.0);
        self
    }

    /// Mean wall time of a step (s); none before the first.
    pub fn per_step_s(&self) -> Option<f64> {
        (self.steps > 0).then(|| self.steps_s / self.steps as f64)
    }
}
