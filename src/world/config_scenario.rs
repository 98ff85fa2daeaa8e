//! A user's SUMO scenario as SUMO users keep one: a `.sumocfg` and the files it names (a
//! network, route files, additional files), given by their contents under the names the
//! configuration uses. [`ScenarioFiles::check`] is every check such a scenario passes
//! before it runs: the configuration and each file against [`crate::confine`]'s
//! allowlists, each name inside the configuration's folder, every named file given and
//! nothing else, the sizes, the step length, and the ego's id.

use super::invalid::{check_id, InvalidRun};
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

impl ScenarioFiles {
    /// The dense mixed three-lane motorway shipped in `sumo_networks/` (3570 cars and 630
    /// trucks per hour on 6 km, the ego `ego` departing at 200 s when the road is full):
    /// the scenario of penetration studies unless the user brings their own.
    pub fn dense_three_lane() -> ScenarioFiles {
        let files = [
            (
                "motorway_6km.net.xml",
                include_str!("../../sumo_networks/motorway_6km.net.xml"),
            ),
            (
                "dense_three_lane.rou.xml",
                include_str!("../../sumo_networks/dense_three_lane.rou.xml"),
            ),
        ];
        ScenarioFiles {
            config: include_str!("../../sumo_networks/dense_three_lane.sumocfg").to_string(),
            files: files
                .iter()
                .map(|(name, text)| (name.to_string(), text.to_string()))
                .collect(),
        }
    }
}

/// The ego of [`ScenarioFiles::dense_three_lane`], and its flows whose departures each
/// seed draws at random.
pub const DENSE_THREE_LANE_EGO: &str = "ego";
/// See [`DENSE_THREE_LANE_EGO`].
pub const DENSE_THREE_LANE_FLOWS: [&str; 2] = ["cars", "trucks"];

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
    /// the configuration must be lcsim's co-simulation step `step_length` (s), and each of
    /// `random_departures` a flow of the route or additional files whose rate is known.
    pub fn check(
        &self,
        ego: &str,
        step_length: f64,
        random_departures: &[String],
    ) -> Result<CheckedScenario, InvalidRun> {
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
        let mut random_found: Vec<String> = Vec::new();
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
                if !random_departures.is_empty() {
                    let (_, found) =
                        with_random_departures(text, random_departures).map_err(|m| {
                            InvalidRun::new("random_departures", format!("`{name}`: {m}"))
                        })?;
                    random_found.extend(found);
                }
            }
        }
        check_id("ego", ego)?;
        if let Some(missing) = random_departures
            .iter()
            .find(|id| !random_found.contains(id))
        {
            return Err(InvalidRun::new(
                "random_departures",
                format!("no flow \"{missing}\" in the scenario's route or additional files"),
            ));
        }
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

/// `xml` (already checked) with every flow named in `ids` departing at random: its
/// evenly spaced departures (`vehsPerHour`, a numeric `period`, or `number` between
/// `begin` and `end`) replaced by SUMO's Poisson departures at the same rate,
/// `period="exp(RATE)"` (RATE in vehicles per second), so that SUMO's seed varies them.
/// Returns the text and the ids of the flows it changed. A flow whose departures are
/// random already (`probability`, `period="exp(...)"`) is counted as changed and left
/// as it is; one whose rate cannot be told (`number` without `end`) is an error.
pub fn with_random_departures(xml: &str, ids: &[String]) -> Result<(String, Vec<String>), String> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(xml, options).map_err(|e| e.to_string())?;
    let mut edits: Vec<(std::ops::Range<usize>, String)> = Vec::new();
    let mut found = Vec::new();
    for flow in doc
        .descendants()
        .filter(|n| n.has_tag_name("flow"))
        .filter(|n| {
            n.attribute("id")
                .is_some_and(|id| ids.iter().any(|i| i == id))
        })
    {
        let id = flow.attribute("id").unwrap_or_default().to_string();
        let attr = |name: &str| flow.attributes().find(|a| a.name() == name);
        let number = |name: &str| -> Result<Option<f64>, String> {
            attr(name)
                .map(|a| {
                    crate::confine::parse_sumo_time(a.value()).map_err(|e| {
                        format!(
                            "flow \"{id}\": {name}=\"{}\" is not a number ({e})",
                            a.value()
                        )
                    })
                })
                .transpose()
        };
        let random_already = attr("probability").is_some()
            || attr("period").is_some_and(|a| a.value().trim_start().starts_with("exp("));
        if !random_already {
            let (replaced, rate) = if let Some(a) = attr("vehsPerHour") {
                (a.range(), number("vehsPerHour")?.unwrap_or(0.0) / 3600.0)
            } else if let Some(a) = attr("period") {
                let period = number("period")?.unwrap_or(0.0);
                (a.range(), if period > 0.0 { 1.0 / period } else { 0.0 })
            } else if let Some(a) = attr("number") {
                let (begin, end) = (number("begin")?.unwrap_or(0.0), number("end")?);
                let Some(end) = end.filter(|e| *e > begin) else {
                    return Err(format!(
                        "flow \"{id}\" gives `number` without an `end` after its `begin`: \
                         its rate is not known, so its departures cannot be drawn at random"
                    ));
                };
                (a.range(), number("number")?.unwrap_or(0.0) / (end - begin))
            } else {
                return Err(format!(
                    "flow \"{id}\" has no vehsPerHour, period, number or probability"
                ));
            };
            if !(rate.is_finite() && rate > 0.0) {
                return Err(format!("flow \"{id}\" has no positive rate"));
            }
            edits.push((replaced, format!("period=\"exp({rate:.9})\"")));
        }
        found.push(id);
    }
    let mut out = xml.to_string();
    edits.sort_by_key(|(r, _)| std::cmp::Reverse(r.start));
    for (range, text) in edits {
        out.replace_range(range, &text);
    }
    Ok((out, found))
}

/// Whether `xml` (already checked) defines a vehicle `id`, or a flow whose vehicles SUMO
/// names `id` (`FLOW.N`).
pub(crate) fn names_vehicle(xml: &str, id: &str) -> bool {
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

#[cfg(test)]
mod random_departure_tests {
    use super::*;

    #[test]
    fn even_departures_become_poisson_ones_at_the_same_rate() {
        let xml = r#"<routes>
    <flow id="a" route="r" begin="0" end="100" vehsPerHour="1800"/>
    <flow id="b" route="r" begin="10" end="60" number="25" departLane="random"/>
    <flow id="c" route="r" begin="0" end="100" period="4"/>
    <flow id="d" route="r" begin="0" end="100" probability="0.2"/>
    <flow id="e" route="r" begin="0" end="100" vehsPerHour="900"/>
</routes>"#;
        let ids: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
        let (out, found) = with_random_departures(xml, &ids).unwrap();
        assert_eq!(found, ids);
        assert!(
            out.contains(
                r#"<flow id="a" route="r" begin="0" end="100" period="exp(0.500000000)"/>"#
            ),
            "{out}"
        );
        assert!(
            out.contains(r#"begin="10" end="60" period="exp(0.500000000)" departLane="random""#),
            "{out}"
        );
        assert!(out.contains(r#"period="exp(0.250000000)""#), "{out}");
        assert!(out.contains(r#"probability="0.2""#), "{out}");
        // A flow not named keeps its even departures.
        assert!(out.contains(r#"vehsPerHour="900""#), "{out}");
        let err = with_random_departures(
            r#"<routes><flow id="n" route="r" begin="0" number="5"/></routes>"#,
            &["n".to_string()],
        )
        .unwrap_err();
        assert!(err.contains("end"), "{err}");
    }
}
