//! The record of a run: the trace (one step per period), its summary, and `result.json`.
//! Pure data and arithmetic: every world produces the same trace type, the summary is
//! computed from the trace alone, the CLI and the server store it.

mod controller;
pub mod driver_fit;
mod fcd;
pub mod highd;
pub mod manoeuvres;
pub mod ngsim;
pub mod penetration;
pub mod recorded_decisions;
pub mod regress;
pub mod report;
mod result;
pub mod series;
pub mod summary;
pub mod trace;
pub mod traffic;

pub use controller::ControllerChoice;
pub use fcd::fcd_export;
pub use manoeuvres::{lane_changes, LaneChangeOutcome, LaneChangeRecord};
pub use report::{html_page, ControllerReport, LaneChangeMeasure, SeedReport, SeedRun, Spread};
pub use result::{FleetRecord, RunResult, StageTimes};
pub use series::{
    corridor_in_network, downsample_indices, field_value, plan_in_network, NetworkCorridor,
    SERIES_FIELDS,
};
pub use summary::{percentile, summarise, StepTimes, Summary};
pub use trace::{
    edge_of_lane, CommandedPose, CorridorSample, EgoSample, EndReason, FailedPart, FieldSample,
    Progress, StepFailure, SumoLane, TraceStep,
};
pub use traffic::{measure_traffic, GroupMeasures, Section, TrafficMeasures, TrafficThresholds};
