//! What the CLI and the server execute: a [`RunRequest`] (the one description of a run a
//! user writes), validated into a [`Run`], executed in either world by [`execute`].

mod execute;
mod request;

pub use execute::{execute, RunError, RunOutcome, SumoPool};
pub use request::{
    params_error, AggressivenessChoice, ControllerChoice, Run, RunRequest, WorldKind,
    DEFAULT_DURATION_S, MAX_XML_BYTES,
};
