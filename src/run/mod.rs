//! What the CLI and the server execute: a [`RunRequest`] (the one description of a run a
//! user writes), validated into a [`Run`], executed in either world by [`execute`].

mod execute;
mod job;
mod request;

pub use execute::{execute, RunError, RunOutcome, ScenarioOutput, SumoPool};
pub use job::{JobLine, RunJob};
pub use request::{
    aggressiveness_schema, fleet_aggressiveness_schema, params_error, params_schema,
    read_params_file, read_scenario_files, run_request_rules, scenario_files_schema,
    scenario_name_schema, scenario_names, seed_schema, AggressivenessChoice, ControllerChoice, Run,
    RunRequest, WorldKind, DEFAULT_DURATION_S, MAX_XML_BYTES,
};
