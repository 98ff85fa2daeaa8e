//! The allowlist for users' SUMO configurations (`.sumocfg`).

use super::check::InputRejected;

/// What lcsim takes from a user's `.sumocfg`: the files it names (relative to it) and its
/// time settings. Everything else in an accepted configuration is either passed to SUMO
/// unchanged (`passed`) or set by lcsim itself (`replaced`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScenarioConfig {
    /// `net-file`, as written (a relative path, checked by [`check_scenario_path`]).
    pub net_file: String,
    /// `route-files`, in order.
    pub route_files: Vec<String>,
    /// `additional-files`, in order.
    pub additional_files: Vec<String>,
    /// `begin` (s).
    pub begin_s: Option<f64>,
    /// `end` (s).
    pub end_s: Option<f64>,
    /// `step-length` (s).
    pub step_length_s: Option<f64>,
    /// `seed`.
    pub seed: Option<u32>,
    /// Accepted options lcsim passes to SUMO unchanged: (option name, value).
    pub passed: Vec<(String, String)>,
    /// Accepted options lcsim sets itself, so the configuration's value is not used.
    pub replaced: Vec<String>,
}

/// Checks a user's `.sumocfg` against the allowlist and reads what lcsim needs from it.
pub fn check_sumocfg(_xml: &str) -> Result<ScenarioConfig, InputRejected> {
    unimplemented!("filled in by the confine work")
}

/// Checks a file name as a configuration names it: relative, inside the configuration's
/// folder.
pub fn check_scenario_path(_name: &str) -> Result<(), String> {
    unimplemented!("filled in by the confine work")
}
