//! A user's SUMO scenario as SUMO users keep one: a `.sumocfg` and the files it names (a
//! network, route files, additional files), given by their contents under the names the
//! configuration uses. [`ScenarioFiles::check`] is every check such a scenario passes
//! before it runs: the configuration and each file against [`crate::confine`]'s
//! allowlists, each name inside the configuration's folder, every named file given and
//! nothing else, the sizes, the step length, and the ego's id.

use super::spec::{check_id, InvalidRun};
use crate::confine::{self, OutputAttr, ScenarioConfig};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Largest single file of a scenario (bytes): the limit of a user's net or route file.
pub const MAX_FILE_BYTES: usize = 2 * 1024 * 1024;
/// Largest scenario, every file and the configuration together (bytes): what a request
/// with a net and a route file could already carry.
pub const MAX_SCENARIO_BYTES: usize = 2 * MAX_FILE_BYTES;
/// Most files a configuration may name.
pub const MAX_SCENARIO_FILES: usize = 32;

/// A `.sumocfg` and the files it names, by content.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFiles {
    /// The configuration's text.
    pub config: String,
    /// Every file the configuration names, keyed by the name it uses (relative to the
    /// configuration's folder, e.g. `demand/cars.rou.xml`).
    pub files: BTreeMap<String, String>,
}

/// A scenario that passed [`ScenarioFiles::check`]: what its configuration says, and the
/// output attributes of each additional file (which lcsim redirects into the run
/// directory).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedScenario {
    /// The configuration as read.
    pub config: ScenarioConfig,
    /// Per additional file (by name), the attributes naming files SUMO writes.
    pub outputs: BTreeMap<String, Vec<OutputAttr>>,
}

impl CheckedScenario {
    /// Every file the configuration names, with its role, in the order SUMO loads them.
    pub fn named_files(&self) -> Vec<(&str, FileRole)> {
        named(&self.config)
    }
}

/// What a file of a scenario is to SUMO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileRole {
    /// `net-file`.
    Net,
    /// One of `route-files`.
    Routes,
    /// One of `additional-files`.
    Additional,
}

fn named(config: &ScenarioConfig) -> Vec<(&str, FileRole)> {
    std::iter::once((config.net_file.as_str(), FileRole::Net))
        .chain(
            config
                .route_files
                .iter()
                .map(|f| (f.as_str(), FileRole::Routes)),
        )
        .chain(
            config
                .additional_files
                .iter()
                .map(|f| (f.as_str(), FileRole::Additional)),
        )
        .collect()
}

impl ScenarioFiles {
    /// The field of a request these files are given in (named in every refusal).
    pub const FIELD: &'static str = "sumocfg";

    /// The files as a stored request keeps them: each replaced by its size (they can be
    /// large, and the run directory keeps them).
    pub fn sizes(&self) -> serde_json::Value {
        let size = |text: &String| serde_json::Value::String(format!("<{} bytes>", text.len()));
        let files: serde_json::Map<String, serde_json::Value> = self
            .files
            .iter()
            .map(|(name, text)| (name.clone(), size(text)))
            .collect();
        serde_json::json!({ "config": size(&self.config), "files": files })
    }

    /// Every check of a scenario, naming the file at fault: `ego` must be a vehicle (or a
    /// flow's vehicle `FLOW.N`) of its route or additional files, and a `step-length` in
    /// the configuration must be lcsim's co-simulation step `step_length` (s).
    pub fn check(&self, ego: &str, step_length: f64) -> Result<CheckedScenario, InvalidRun> {
        let field = Self::FIELD;
        let invalid = |m: String| InvalidRun::new(field, m);
        let total: usize = self.config.len() + self.files.values().map(String::len).sum::<usize>();
        if total > MAX_SCENARIO_BYTES {
            return Err(invalid(format!(
                "the scenario's files are {total} bytes together; the limit is {MAX_SCENARIO_BYTES}"
            )));
        }
        let config = confine::check_sumocfg(&self.config).map_err(|e| invalid(e.to_string()))?;
        let names = named(&config);
        if names.len() > MAX_SCENARIO_FILES {
            return Err(invalid(format!(
                "the configuration names {} files; the limit is {MAX_SCENARIO_FILES}",
                names.len()
            )));
        }
        for (name, _) in &names {
            confine::check_scenario_path(name).map_err(invalid)?;
        }
        if let Some(extra) = self
            .files
            .keys()
            .find(|k| !names.iter().any(|(n, _)| n == k))
        {
            return Err(invalid(format!(
                "`{extra}` was given but the configuration does not name it (it names {})",
                names
                    .iter()
                    .map(|(n, _)| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let mut outputs = BTreeMap::new();
        let mut has_ego = false;
        for (name, role) in &names {
            let text = self.files.get(*name).ok_or_else(|| {
                invalid(format!(
                    "the configuration names `{name}`, but no file of that name was given"
                ))
            })?;
            if text.len() > MAX_FILE_BYTES {
                return Err(invalid(format!(
                    "`{name}` is {} bytes; the limit for one file is {MAX_FILE_BYTES}",
                    text.len()
                )));
            }
            let at = |e: confine::InputRejected| invalid(format!("`{name}`: {e}"));
            match role {
                FileRole::Net => confine::check_net(text).map_err(at)?,
                FileRole::Routes => confine::check_routes(text).map_err(at)?,
                FileRole::Additional => {
                    outputs.insert(
                        name.to_string(),
                        confine::check_additional(text).map_err(at)?,
                    );
                }
            }
            if *role != FileRole::Net {
                has_ego |= names_vehicle(text, ego);
            }
        }
        check_id("ego", ego)?;
        if !has_ego {
            return Err(InvalidRun::new(
                "ego",
                format!(
                    "no vehicle \"{ego}\" (nor a flow whose vehicles are named \"{ego}\") in \
                     the scenario's route or additional files"
                ),
            ));
        }
        if let Some(step) = config.step_length_s {
            if (step - step_length).abs() > 1e-9 {
                return Err(invalid(format!(
                    "the configuration's step-length is {step} s, lcsim's co-simulation step \
                     (params.cosim.step_length) is {step_length} s: SUMO must step with the \
                     controller; set params.cosim.step_length to {step} or remove step-length"
                )));
            }
        }
        if let (Some(begin), Some(end)) = (config.begin_s, config.end_s) {
            if end <= begin {
                return Err(invalid(format!(
                    "the configuration ends (end = {end} s) before it begins (begin = {begin} s)"
                )));
            }
        }
        Ok(CheckedScenario { config, outputs })
    }
}

/// Whether `xml` (already checked) defines a vehicle `id`, or a flow whose vehicles SUMO
/// names `id` (`FLOW.N`).
fn names_vehicle(xml: &str, id: &str) -> bool {
    let quoted =
        |s: &str| xml.contains(&format!("id=\"{s}\"")) || xml.contains(&format!("id='{s}'"));
    if quoted(id) {
        return true;
    }
    match id.rsplit_once('.') {
        Some((flow, n)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => quoted(flow),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flow_vehicle_counts_as_named() {
        let xml = r#"<routes><flow id="main" begin="0" number="5"/><vehicle id="ego"/></routes>"#;
        assert!(names_vehicle(xml, "ego"));
        assert!(names_vehicle(xml, "main.3"));
        assert!(!names_vehicle(xml, "main."));
        assert!(!names_vehicle(xml, "other"));
    }
}
