//! The one description of a run that users write: [`RunRequest`], shared by `lcsim run`
//! (clap), `POST /api/runs` (serde) and the OpenAPI document (utoipa), and its validation
//! into a [`Run`]. Every refusal is an [`InvalidRun`] naming the request's field.

use crate::motion::ControllerKind;
use crate::params::{Params, ParamsError};
use crate::pilot::LaneRule;
pub use crate::record::ControllerChoice;
use crate::world::seeded::SeededTraffic;
use crate::world::{
    check_id, DriverSpec, FleetAggressiveness, InvalidRun, RunSpec, Scenario, ScenarioFiles,
    MAX_ID_LEN, MAX_SEED, SEED_PREFIX,
};
use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

/// Simulated time when a request does not say (s).
pub const DEFAULT_DURATION_S: f64 = 20.0;
/// Largest user SUMO file (net or routes), bytes.
pub const MAX_XML_BYTES: usize = 2 * 1024 * 1024;

/// Where the run happens.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, ValueEnum, ToSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum WorldKind {
    /// Real SUMO through libsumo: the other vehicles react to the ego.
    #[default]
    Sumo,
    /// The paper's assumptions: the other vehicles keep their lane and speed (in process).
    Kinematic,
}

impl WorldKind {
    /// `sumo` or `kinematic`.
    pub fn name(self) -> &'static str {
        match self {
            WorldKind::Sumo => "sumo",
            WorldKind::Kinematic => "kinematic",
        }
    }
}

/// The driver of a validated run: lcsim's pilot with its controller, or SUMO's own model.
fn driver(controller: ControllerChoice, fixed_rho: Option<f64>, lane_rule: LaneRule) -> DriverSpec {
    let pilot = |controller| DriverSpec::Pilot {
        controller,
        fixed_rho,
        lane_rule,
    };
    match controller {
        ControllerChoice::CdtApfMpc => pilot(ControllerKind::CdtApfMpc),
        ControllerChoice::ApfMpc => pilot(ControllerKind::ApfMpc),
        ControllerChoice::Sumo => DriverSpec::Sumo,
        ControllerChoice::SumoSl2015 => DriverSpec::SumoSublane,
    }
}

/// rho_e: estimated by the fuzzy inference (`"auto"`), or fixed in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum AggressivenessChoice {
    /// The fuzzy estimate of Section III-B.
    #[default]
    Auto,
    /// A fixed rho_e.
    Fixed(f64),
}

impl AggressivenessChoice {
    /// The fixed value, if any.
    pub fn fixed(self) -> Option<f64> {
        match self {
            AggressivenessChoice::Auto => None,
            AggressivenessChoice::Fixed(r) => Some(r),
        }
    }
}

impl std::str::FromStr for AggressivenessChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(AggressivenessChoice::Auto),
            _ => s
                .parse::<f64>()
                .map(AggressivenessChoice::Fixed)
                .map_err(|_| format!("expected \"auto\" or a number in [0, 1], got {s:?}")),
        }
    }
}

impl std::fmt::Display for AggressivenessChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AggressivenessChoice::Auto => f.write_str("auto"),
            AggressivenessChoice::Fixed(r) => write!(f, "{r}"),
        }
    }
}

impl Serialize for AggressivenessChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            AggressivenessChoice::Auto => s.serialize_str("auto"),
            AggressivenessChoice::Fixed(r) => s.serialize_f64(*r),
        }
    }
}

impl<'de> Deserialize<'de> for AggressivenessChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Given {
            Number(f64),
            Text(String),
        }
        match Given::deserialize(d)? {
            Given::Number(r) => Ok(AggressivenessChoice::Fixed(r)),
            Given::Text(t) if t == "auto" => Ok(AggressivenessChoice::Auto),
            Given::Text(t) => Err(serde::de::Error::custom(format!(
                "expected \"auto\" or a number in [0, 1], got {t:?}"
            ))),
        }
    }
}

/// The OpenAPI schema of one aggressiveness: `"auto"` or a number in [0, 1], as
/// [`AggressivenessChoice`]'s serde and [`RunRequest::validate`] accept it.
pub fn aggressiveness_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Type};
    OneOfBuilder::new()
        .item(
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some(["auto"])),
        )
        .item(
            ObjectBuilder::new()
                .schema_type(Type::Number)
                .minimum(Some(0.0))
                .maximum(Some(1.0)),
        )
        .description(Some(
            "`\"auto\"` (the fuzzy estimate) or a fixed rho_e in [0, 1]",
        ))
        .build()
        .into()
}

/// The OpenAPI schema of a fleet's aggressiveness, as [`FleetAggressiveness`]'s serde and
/// its `check` accept it: null (as absent), `"auto"`, or an object of exactly one of `fixed` (in [0, 1]),
/// `beta` (`alpha`, `beta` > 0) and `levels` (`low`, `medium`, `high` >= 0), with no other
/// key (serde reads any other as an unknown variant or field).
pub fn fleet_aggressiveness_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{AdditionalProperties, ObjectBuilder, OneOfBuilder, Type};
    let closed = || {
        ObjectBuilder::new()
            .schema_type(Type::Object)
            .additional_properties(Some(AdditionalProperties::FreeForm(false)))
    };
    let number = || ObjectBuilder::new().schema_type(Type::Number);
    let positive = || number().exclusive_minimum(Some(0.0));
    let weight = || number().minimum(Some(0.0));
    OneOfBuilder::new()
        // null: as absent (the field is an `Option`).
        .item(ObjectBuilder::new().schema_type(Type::Null))
        .item(
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some(["auto"])),
        )
        .item(
            closed()
                .property("fixed", number().minimum(Some(0.0)).maximum(Some(1.0)))
                .required("fixed"),
        )
        .item(
            closed()
                .property(
                    "beta",
                    closed()
                        .property("alpha", positive())
                        .property("beta", positive())
                        .required("alpha")
                        .required("beta"),
                )
                .required("beta"),
        )
        .item(
            closed()
                .property(
                    "levels",
                    closed()
                        .property("low", weight())
                        .property("medium", weight())
                        .property("high", weight())
                        .required("low")
                        .required("medium")
                        .required("high")
                        .description(Some("weights of the paper's three rho_e; their sum > 0")),
                )
                .required("levels"),
        )
        .description(Some(
            "`\"auto\"`, `{\"fixed\": RHO}`, `{\"beta\": {\"alpha\": A, \"beta\": B}}` or `{\"levels\": {\"low\": W, \"medium\": W, \"high\": W}}`",
        ))
        .build()
        .into()
}

/// Every built-in scenario name [`Scenario::from_name`] accepts: the Table II cases, alone
/// or with `@two-lane` / `@three-lane`. The OpenAPI document lists them as an enum, so a
/// client (or a fuzzer) knows the only names the server takes.
pub fn scenario_names() -> Vec<String> {
    use crate::params::{Network, PaperCase};
    let mut names = Vec::new();
    for case in PaperCase::ALL {
        names.push(case.name().to_string());
        for net in Network::ALL {
            names.push(format!("{}@{}", case.name(), net.name()));
        }
    }
    names
}

/// The schema of a scenario name: a built-in one (see [`scenario_names`]) or a traffic
/// seed `seed:N`.
pub fn scenario_name_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Type};
    OneOfBuilder::new()
        .item(
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some(scenario_names())),
        )
        .item(
            ObjectBuilder::new()
                .schema_type(Type::String)
                .pattern(Some(SEED_NAME_PATTERN))
                .description(Some(
                    "A traffic seed, seed:N, or a journey seed on the OSM motorway, \
                     seed:merge:N, seed:exit:N or seed:through:N; N of at most 10 digits",
                )),
        )
        .build()
        .into()
}

/// A traffic seed's name as a regular expression: N of at most 10 digits, exactly what
/// [`Scenario::from_name`] accepts.
pub const SEED_NAME_PATTERN: &str = "^seed:((merge|exit|through):)?[0-9]{1,10}$";

/// `scenario` in a [`RunRequest`]: a built-in name, or null when the request gives its own
/// SUMO files (which of the two is required is stated by [`run_request_rules`]).
fn optional_scenario_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{OneOfBuilder, Type};
    OneOfBuilder::new()
        .item(scenario_name_schema())
        .item(utoipa::openapi::schema::ObjectBuilder::new().schema_type(Type::Null))
        .build()
        .into()
}

/// A seed's schema: SUMO's `--seed` is a signed 32-bit integer, so 0..=[`MAX_SEED`].
pub fn seed_schema() -> utoipa::openapi::schema::Object {
    use utoipa::openapi::schema::{KnownFormat, ObjectBuilder, SchemaFormat, Type};
    ObjectBuilder::new()
        .schema_type(Type::Integer)
        .format(Some(SchemaFormat::KnownFormat(KnownFormat::Int64)))
        .minimum(Some(0))
        .maximum(Some(MAX_SEED))
        .build()
}

/// The parameter overrides' schema, derived from the parameters' declarations
/// ([`Params::describe`]): an object of the known sections, each an object of its known
/// keys with its type and its range (`minimum`/`maximum`, exclusive where the range is
/// open), and nothing else (every section is `deny_unknown_fields`). The same ranges are
/// what `Params::validate` checks; its checks across fields (see [`params_cross_field_note`])
/// cannot be stated in a schema.
pub fn params_schema() -> utoipa::openapi::schema::Schema {
    use crate::params::{ParamInfo, ParamKind, ParamRange};
    use utoipa::openapi::schema::{
        AdditionalProperties, ArrayBuilder, ObjectBuilder, OneOfBuilder, Schema, Type,
    };
    fn number(ty: Type, r: &ParamRange, description: String) -> ObjectBuilder {
        let o = ObjectBuilder::new()
            .schema_type(ty)
            .description(Some(description));
        let o = if r.min_open {
            o.exclusive_minimum(Some(r.min))
        } else {
            o.minimum(Some(r.min))
        };
        if r.max_open {
            o.exclusive_maximum(Some(r.max))
        } else {
            o.maximum(Some(r.max))
        }
    }
    fn of(info: &ParamInfo) -> Schema {
        let about = format!("{} [{}]", info.meaning, info.unit);
        match info.kind {
            ParamKind::Boolean => ObjectBuilder::new()
                .schema_type(Type::Boolean)
                .description(Some(about))
                .into(),
            ParamKind::Number => number(Type::Number, &info.range, about).into(),
            ParamKind::Integer => number(Type::Integer, &info.range, about).into(),
            ParamKind::Numbers(n) => ArrayBuilder::new()
                .items(utoipa::openapi::RefOr::T(
                    number(Type::Number, &info.range, String::new())
                        .description(None::<String>)
                        .into(),
                ))
                .min_items(Some(n))
                .max_items(Some(n))
                .description(Some(about))
                .into(),
        }
    }
    let closed = || {
        ObjectBuilder::new()
            .schema_type(Type::Object)
            .additional_properties(Some(AdditionalProperties::FreeForm(false)))
    };
    // Sections in declaration order, each with its keys.
    let mut sections: Vec<(String, Vec<(String, Schema)>)> = Vec::new();
    for info in Params::describe() {
        let (section, key) = info.key.split_once('.').unwrap_or(("", &info.key));
        if sections.last().is_none_or(|(s, _)| s != section) {
            sections.push((section.to_string(), Vec::new()));
        }
        if let Some((_, keys)) = sections.last_mut() {
            keys.push((key.to_string(), of(&info)));
        }
    }
    let mut all = closed();
    for (section, keys) in sections {
        let mut o = closed();
        for (key, schema) in keys {
            o = o.property(key, schema);
        }
        all = all.property(section, o);
    }
    OneOfBuilder::new()
        .item(all)
        .item(ObjectBuilder::new().schema_type(Type::Null))
        .description(Some(format!(
            "partial parameter overrides: known sections and keys only, each value in its \
             range (as `lcsim params` lists them). {}",
            params_cross_field_note()
        )))
        .build()
        .into()
}

/// The checks of `Params::validate` across parameters, which a schema cannot state.
pub fn params_cross_field_note() -> &'static str {
    "Also checked across parameters: aggressiveness.field_centres and velocity_centres \
     strictly increasing; each aggressiveness.output_* triangle left <= peak <= right; \
     mpc.hp >= mpc.hc; mpc.ts >= cosim.step_length; mpc.hp * mpc.ts <= 10 s; \
     corridor.free_lookahead <= corridor.max_length; cosim.progress_interval >= \
     cosim.step_length."
}

/// What a [`RunRequest`] must hold beyond its fields' own schemas, as the request schema's
/// `allOf` (added by the server's OpenAPI document): exactly one of `scenario`,
/// `net` + `routes` + `ego`, or `sumocfg` + `ego`; your own files need the SUMO world; SUMO's own controller
/// needs the SUMO world. These are the cross-field checks of [`RunRequest::validate`], so
/// the document does not call valid what the server refuses.
pub fn run_request_rules() -> Vec<utoipa::openapi::schema::Schema> {
    use utoipa::openapi::schema::{AnyOfBuilder, ObjectBuilder, OneOfBuilder, Type};
    let null = || ObjectBuilder::new().schema_type(Type::Null);
    let none = || utoipa::openapi::schema::ArrayBuilder::new().max_items(Some(0));
    let only_sumo = || {
        ObjectBuilder::new()
            .schema_type(Type::String)
            .enum_values(Some([WorldKind::Sumo.name()]))
    };
    let built_in = ObjectBuilder::new()
        .property("scenario", scenario_name_schema())
        .required("scenario")
        .property("net", null())
        .property("routes", null())
        .property("sumocfg", null())
        .property("random_departures", none())
        .property("egos", none())
        .property("ego", null());
    let ego = || {
        ObjectBuilder::new()
            .schema_type(Type::String)
            .pattern(Some(format!("^[A-Za-z0-9_.-]{{1,{MAX_ID_LEN}}}$")))
    };
    let configuration = ObjectBuilder::new()
        .property("scenario", null())
        .property("net", null())
        .property("routes", null())
        .property("sumocfg", ObjectBuilder::new().schema_type(Type::Object))
        .property("ego", ego())
        .property("world", only_sumo())
        .required("sumocfg")
        .required("ego");
    let own_files = ObjectBuilder::new()
        .property("scenario", null())
        .property("sumocfg", null())
        .property("random_departures", none())
        .property("net", ObjectBuilder::new().schema_type(Type::String))
        .property("routes", ObjectBuilder::new().schema_type(Type::String))
        .property("ego", ego())
        .property("world", only_sumo())
        .required("net")
        .required("routes")
        .required("ego");
    let which = OneOfBuilder::new()
        .item(built_in)
        .item(own_files)
        .item(configuration)
        .build();
    let controller = AnyOfBuilder::new()
        .item(ObjectBuilder::new().property("world", only_sumo()))
        .item(
            ObjectBuilder::new().property(
                "controller",
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some([
                        ControllerChoice::CdtApfMpc.name(),
                        ControllerChoice::ApfMpc.name(),
                    ])),
            ),
        )
        .build();
    vec![which.into(), controller.into()]
}

fn default_duration() -> f64 {
    DEFAULT_DURATION_S
}

/// The contents of a SUMO file named on the command line.
fn read_sumo_file(path: &str) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    if meta.len() > MAX_XML_BYTES as u64 {
        return Err(format!(
            "{path} is {} bytes; the limit is {MAX_XML_BYTES}",
            meta.len()
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))
}

/// A `.sumocfg` named on the command line and every file it names, read relative to it.
pub fn read_scenario_files(path: &str) -> Result<ScenarioFiles, String> {
    let config = read_sumo_file(path)?;
    let names = crate::confine::check_sumocfg(&config).map_err(|e| format!("{path}: {e}"))?;
    let folder = std::path::Path::new(path)
        .parent()
        .unwrap_or(std::path::Path::new(""));
    let mut files = std::collections::BTreeMap::new();
    let all = std::iter::once(&names.net_file)
        .chain(&names.route_files)
        .chain(&names.additional_files);
    for name in all {
        crate::confine::check_scenario_path(name).map_err(|e| format!("{path}: {e}"))?;
        let file = folder.join(name);
        let text = read_sumo_file(&file.to_string_lossy())
            .map_err(|e| format!("{e} (named by {path})"))?;
        files.insert(name.clone(), text);
    }
    Ok(ScenarioFiles { config, files })
}

/// The schema of [`RunRequest::sumocfg`]: the configuration's text and every file it
/// names, or null.
pub fn scenario_files_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{AdditionalProperties, ObjectBuilder, OneOfBuilder, Type};
    let files = ObjectBuilder::new()
        .schema_type(Type::Object)
        .description(Some(
            "A SUMO scenario: the .sumocfg's text (`config`) and every file it names \
             (`files`), keyed by the name the configuration uses",
        ))
        .property("config", ObjectBuilder::new().schema_type(Type::String))
        .property(
            "files",
            ObjectBuilder::new()
                .schema_type(Type::Object)
                .additional_properties(Some(AdditionalProperties::RefOr(
                    utoipa::openapi::RefOr::T(
                        ObjectBuilder::new().schema_type(Type::String).into(),
                    ),
                ))),
        )
        .required("config")
        .required("files")
        .additional_properties(Some(AdditionalProperties::FreeForm(false)));
    OneOfBuilder::new()
        .item(files)
        .item(ObjectBuilder::new().schema_type(Type::Null))
        .build()
        .into()
}

/// A TOML parameter file named on the command line, as the JSON object the API takes.
pub fn read_params_file(path: &str) -> Result<Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    serde_json::to_value(table).map_err(|e| format!("{path}: {e}"))
}

/// One run as a user asks for it: `lcsim run` flags, or the body of `POST /api/runs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema, clap::Args)]
#[serde(deny_unknown_fields)]
pub struct RunRequest {
    /// A built-in scenario: `paper-medium`, `paper-high` or `paper-low` (Table II), with
    /// `@three-lane` for the three-lane network. Or give `net`, `routes` and `ego`.
    #[arg(long, conflicts_with = "net")]
    #[schema(schema_with = optional_scenario_schema, example = "paper-medium")]
    pub scenario: Option<String>,
    /// Your own SUMO network: in the API the contents of the `.net.xml` file (not a path);
    /// on the command line the file. Needs `routes` and `ego`.
    #[arg(long, value_name = "FILE", value_parser = read_sumo_file, requires_all = ["routes", "ego"])]
    pub net: Option<String>,
    /// Your own SUMO route file (`.rou.xml`), as `net`.
    #[arg(long, value_name = "FILE", value_parser = read_sumo_file, requires = "net")]
    pub routes: Option<String>,
    /// A SUMO scenario as a configuration: in the API `{"config": <the .sumocfg's text>,
    /// "files": {<name as the configuration writes it>: <contents>, ...}}` with every net,
    /// route and additional file it names; on the command line the `.sumocfg` (its files
    /// are read relative to it). Needs `ego`. Its `begin` and `end` hold, and the ego is
    /// taken over when it departs.
    #[arg(long, value_name = "FILE", value_parser = read_scenario_files, requires = "ego",
          conflicts_with_all = ["scenario", "net", "routes"])]
    #[schema(schema_with = scenario_files_schema)]
    pub sumocfg: Option<ScenarioFiles>,
    /// The ego vehicle's id in `routes` or in the scenario of `sumocfg` (`[A-Za-z0-9_.-]+`;
    /// a flow's vehicle is `FLOW.N`).
    #[arg(long)]
    pub ego: Option<String>,
    /// Further vehicles of your own route files (`routes` or `sumocfg`'s) that lcsim drives
    /// besides `ego`, each with a driver of its own (the same controller, lane rule and
    /// aggressiveness setting), taken over as it departs.
    #[arg(long, value_delimiter = ',', value_name = "ID,...")]
    #[serde(default)]
    pub egos: Vec<String>,
    /// The share of the scenario's other vehicles that lcsim drives too, in [0, 1], each
    /// with a driver of its own, drawn from the run's seed and each vehicle's id (the same
    /// seed takes the same vehicles); a vehicle or vType with the param `lcsim.controller`
    /// (`cdt-apf-mpc` or `apf-mpc`) is driven by that controller whatever the share.
    #[arg(long, default_value_t = 0.0)]
    #[serde(default)]
    #[schema(minimum = 0.0, maximum = 1.0, default = 0.0)]
    pub penetration: f64,
    /// The fleet's aggressiveness: `"auto"` (each its own estimate), `{"fixed": RHO}`,
    /// `{"beta": {"alpha": A, "beta": B}}` or `{"levels": {"low": W, "medium": W, "high":
    /// W}}` (the paper's three rho_e, drawn with these weights); on the command line
    /// `auto`, `RHO`, `beta:A,B` or `levels:W,W,W`. Each ego's value is drawn from the
    /// run's seed and its id. Absent: the fleet drives as `aggressiveness` says. A
    /// vehicle's own `lcsim.rho_e` param wins.
    #[arg(long, value_name = "DISTRIBUTION")]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(schema_with = fleet_aggressiveness_schema)]
    pub fleet_aggressiveness: Option<FleetAggressiveness>,
    /// Threads the egos' decisions of one step run on (0: one per core). The trace is the
    /// same for any number; only the recorded step times differ.
    #[arg(long, default_value_t = 0)]
    #[serde(default)]
    #[schema(minimum = 0, maximum = 64, default = 0)]
    pub threads: usize,
    /// Keep each fleet ego's summary only, not its trace (a large fleet's traces are
    /// several kB per ego and step): `result.json`'s `fleet` then has empty traces.
    #[arg(long)]
    #[serde(default)]
    pub fleet_summaries_only: bool,
    /// Flows of `sumocfg`'s scenario (by id) whose departures SUMO draws at random, Poisson
    /// at the flow's own rate, instead of evenly spaced: SUMO's seed then varies them.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "FLOW,...",
        requires = "sumocfg"
    )]
    #[serde(default)]
    pub random_departures: Vec<String>,
    /// Where the run happens.
    #[arg(long, value_enum, default_value_t)]
    #[serde(default)]
    pub world: WorldKind,
    /// Who drives the ego.
    #[arg(long, value_enum, default_value_t)]
    #[serde(default)]
    pub controller: ControllerChoice,
    /// `auto` (the fuzzy estimate) or a fixed rho_e in [0, 1].
    #[arg(long, alias = "rho", default_value_t, allow_negative_numbers = true)]
    #[serde(default)]
    #[schema(schema_with = aggressiveness_schema)]
    pub aggressiveness: AggressivenessChoice,
    /// Which adjacent lanes the ego may change into on roads with several lanes:
    /// `keep-right` (overtake on the left, return right when free), `keep-left`, or `free`
    /// (either side, the better gap). Not used by the `sumo` controller.
    #[arg(long, value_enum, default_value_t)]
    #[serde(default)]
    pub lane_rule: LaneRule,
    /// SUMO's random seed, at most 2147483647 (same scenario, parameters and seed give the
    /// same trace).
    #[arg(long, default_value_t = 0)]
    #[serde(default)]
    #[schema(schema_with = seed_schema)]
    pub seed: u64,
    /// Simulated seconds, in (0, 600].
    #[arg(long = "duration", default_value_t = DEFAULT_DURATION_S, allow_negative_numbers = true)]
    #[serde(default = "default_duration")]
    #[schema(exclusive_minimum = 0.0, maximum = 600.0, default = 20.0)]
    pub duration_s: f64,
    /// Parameter overrides over the defaults (see `lcsim params`): in the API a partial
    /// JSON object, on the command line a partial TOML file. Unknown keys are refused.
    #[arg(long, value_name = "FILE", value_parser = read_params_file)]
    #[schema(schema_with = params_schema)]
    pub params: Option<Value>,
}

impl Default for RunRequest {
    fn default() -> Self {
        RunRequest {
            scenario: None,
            net: None,
            routes: None,
            sumocfg: None,
            ego: None,
            egos: Vec::new(),
            penetration: 0.0,
            fleet_aggressiveness: None,
            threads: 0,
            fleet_summaries_only: false,
            random_departures: Vec::new(),
            world: WorldKind::default(),
            controller: ControllerChoice::default(),
            aggressiveness: AggressivenessChoice::Auto,
            lane_rule: LaneRule::default(),
            seed: 0,
            duration_s: DEFAULT_DURATION_S,
            params: None,
        }
    }
}

/// A validated run: where it happens and what it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// Where.
    pub world: WorldKind,
    /// Who drives the ego, as the request named it.
    pub controller: ControllerChoice,
    /// What.
    pub spec: RunSpec,
}

/// A SUMO file's contents: bounded, XML-looking, with the expected root element, and no
/// DTD (no entities to expand, no external references).
fn check_xml(field: &str, text: &str, root: &str) -> Result<(), InvalidRun> {
    let invalid = |m: String| Err(InvalidRun::new(field, m));
    if text.len() > MAX_XML_BYTES {
        return invalid(format!(
            "`{field}` is {} bytes; the limit is {MAX_XML_BYTES}",
            text.len()
        ));
    }
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if !t.starts_with('<') {
        return invalid(format!(
            "`{field}` must be the contents of a SUMO XML file, not a path or other text"
        ));
    }
    if t.contains("<!DOCTYPE") || t.contains("<!ENTITY") {
        return invalid(format!("`{field}` must not contain a DTD"));
    }
    if !t.contains(&format!("<{root}")) {
        return invalid(format!("`{field}` has no <{root}> element"));
    }
    Ok(())
}

/// A parameter error as an [`InvalidRun`] naming `params.<section>.<key>`. A range check
/// names its key; serde's messages name at most the last key (an unknown one) and never
/// the key of a mistyped value, so on a parse error each given value is parsed alone and
/// the first one that fails is the one named.
pub fn params_error(e: ParamsError, given: &Value) -> InvalidRun {
    let text = e.to_string();
    let field = match &e {
        ParamsError::Invalid { key, .. } => format!("params.{key}"),
        _ => first_unparsable(given).unwrap_or_else(|| "params".into()),
    };
    InvalidRun::new(field, text)
}

/// The dotted name (`params.section.key`, or `params.section` when the section itself
/// is unknown or not an object) of the first given override that does not parse alone.
fn first_unparsable(given: &Value) -> Option<String> {
    let parses = |v: Value| serde_json::from_value::<Params>(v).is_ok();
    for (section, body) in given.as_object()? {
        let Some(entries) = body.as_object() else {
            return Some(format!("params.{section}"));
        };
        if entries.is_empty() && !parses(serde_json::json!({ section: {} })) {
            return Some(format!("params.{section}"));
        }
        for (key, value) in entries {
            if !parses(serde_json::json!({ section: { key: value } })) {
                return Some(if parses(serde_json::json!({ section: {} })) {
                    format!("params.{section}.{key}")
                } else {
                    format!("params.{section}")
                });
            }
        }
    }
    None
}

impl RunRequest {
    /// Check every field and build the run.
    pub fn validate(&self) -> Result<Run, InvalidRun> {
        let scenario = self.scenario()?;
        match (self.world, self.controller, &scenario) {
            (
                WorldKind::Kinematic,
                c @ (ControllerChoice::Sumo | ControllerChoice::SumoSl2015),
                _,
            ) => {
                return Err(InvalidRun::new(
                    "controller",
                    format!("the {} controller needs the sumo world", c.name()),
                ))
            }
            (WorldKind::Kinematic, _, Scenario::Seeded { .. } | Scenario::Journey { .. }) => {
                return Err(InvalidRun::new(
                    "world",
                    "a traffic seed has SUMO traffic (flows, driver imperfection): it needs \
                     world = \"sumo\"",
                ))
            }
            (WorldKind::Kinematic, _, Scenario::Config { .. }) => {
                return Err(InvalidRun::new(
                    ScenarioFiles::FIELD,
                    "the kinematic world runs the built-in scenarios only; a SUMO scenario \
                     needs world = \"sumo\"",
                ))
            }
            (WorldKind::Kinematic, _, Scenario::Custom { .. }) => {
                return Err(InvalidRun::new(
                    "net",
                    "the kinematic world runs the built-in scenarios only; your own SUMO \
                     network needs world = \"sumo\"",
                ))
            }
            _ => {}
        }
        if self.world == WorldKind::Kinematic && self.penetration != 0.0 {
            return Err(InvalidRun::new(
                "penetration",
                "the kinematic world has no traffic to drive: `penetration` needs world = \"sumo\"",
            ));
        }
        let fixed_rho = self.aggressiveness.fixed();
        if let Some(r) = fixed_rho {
            if !(0.0..=1.0).contains(&r) {
                return Err(InvalidRun::new(
                    "aggressiveness",
                    format!("`aggressiveness` (a fixed rho_e) must be \"auto\" or lie in [0, 1], got {r}"),
                ));
            }
        }
        let params = match &self.params {
            None => Params::default(),
            Some(v @ Value::Object(_)) => {
                Params::from_json_value(v.clone()).map_err(|e| params_error(e, v))?
            }
            Some(_) => return Err(InvalidRun::new("params", "`params` must be an object")),
        };
        let seed = u32::try_from(self.seed)
            .ok()
            .filter(|s| *s <= MAX_SEED)
            .ok_or_else(|| {
                InvalidRun::new(
                    "seed",
                    format!(
                        "`seed` must be at most {MAX_SEED} (SUMO's --seed is a signed 32-bit integer), got {}",
                        self.seed
                    ),
                )
            })?;
        // A traffic seed also seeds SUMO, unless the request names SUMO's seed itself.
        let seed = match scenario {
            Scenario::Seeded { seed: n } | Scenario::Journey { seed: n, .. } if seed == 0 => {
                SeededTraffic::sumo_seed_of(n)
            }
            _ => seed,
        };
        let spec = RunSpec {
            scenario,
            driver: driver(self.controller, fixed_rho, self.lane_rule),
            seed,
            duration_s: self.duration_s,
            params,
            fleet: self.egos.clone(),
            penetration: self.penetration,
            fleet_aggressiveness: self.fleet_aggressiveness,
            threads: self.threads,
            fleet_summaries_only: self.fleet_summaries_only,
            fcd_export: crate::world::FcdExport::Full,
        };
        spec.check()?;
        Ok(Run {
            world: self.world,
            controller: self.controller,
            spec,
        })
    }

    fn scenario(&self) -> Result<Scenario, InvalidRun> {
        if let Some(files) = &self.sumocfg {
            if self.scenario.is_some() || self.net.is_some() || self.routes.is_some() {
                return Err(InvalidRun::new(
                    ScenarioFiles::FIELD,
                    "give `sumocfg` alone: not with `scenario`, `net` or `routes`",
                ));
            }
            let Some(ego) = &self.ego else {
                return Err(InvalidRun::new("ego", "`sumocfg` needs `ego`"));
            };
            for id in &self.random_departures {
                check_id("random_departures", id)?;
            }
            // The step length is checked against the run's parameters in RunSpec::check.
            return Ok(Scenario::Config {
                files: files.clone(),
                ego: ego.clone(),
                random_departures: self.random_departures.clone(),
            });
        }
        if !self.random_departures.is_empty() {
            return Err(InvalidRun::new(
                "random_departures",
                "`random_departures` names flows of a `sumocfg` scenario",
            ));
        }
        match (&self.scenario, &self.net, &self.routes, &self.ego) {
            (Some(name), None, None, None) if name.starts_with(SEED_PREFIX) => {
                Scenario::from_name(name)
            }
            (Some(name), None, None, None) => {
                check_id("scenario", name.split('@').next().unwrap_or(""))?;
                Scenario::from_name(name)
            }
            (None, Some(net), Some(routes), Some(ego)) => {
                check_xml("net", net, "net")?;
                check_xml("routes", routes, "routes")?;
                check_id("ego", ego)?;
                if !routes.contains(&format!("\"{ego}\"")) {
                    return Err(InvalidRun::new(
                        "ego",
                        format!("no vehicle with id \"{ego}\" in `routes`"),
                    ));
                }
                Ok(Scenario::Custom {
                    net: net.clone(),
                    routes: routes.clone(),
                    ego: ego.clone(),
                })
            }
            (Some(_), _, _, _) => Err(InvalidRun::new(
                "scenario",
                "give either `scenario` or `net` + `routes` + `ego`, not both",
            )),
            (None, None, _, _) => Err(InvalidRun::new(
                "scenario",
                "`scenario` is required (or `net` + `routes` + `ego`, or `sumocfg` + `ego`)",
            )),
            (None, Some(_), None, _) => {
                Err(InvalidRun::new("routes", "`net` needs `routes` and `ego`"))
            }
            (None, Some(_), Some(_), None) => {
                Err(InvalidRun::new("ego", "`net` and `routes` need `ego`"))
            }
        }
    }

    /// The request as stored: what the client asked for, with the SUMO files replaced by
    /// their size (they can be large).
    pub fn stored(&self) -> Value {
        let mut v = serde_json::to_value(self).unwrap_or(Value::Null);
        if let Value::Object(m) = &mut v {
            for key in ["net", "routes"] {
                if let Some(Value::String(s)) = m.get(key) {
                    let len = s.len();
                    m.insert(key.to_string(), Value::String(format!("<{len} bytes>")));
                }
            }
            if let (Some(files), Some(slot)) = (&self.sumocfg, m.get_mut(ScenarioFiles::FIELD)) {
                *slot = files.sizes();
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn req(v: Value) -> RunRequest {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn defaults_and_fixed_aggressiveness() {
        let run = req(json!({"scenario": "paper-medium"})).validate().unwrap();
        assert_eq!(run.world, WorldKind::Sumo);
        assert_eq!(run.spec.duration_s, DEFAULT_DURATION_S);
        assert_eq!(run.spec.scenario.name(), "paper-medium");
        let run = req(json!({"scenario": "paper-low@three-lane", "aggressiveness": 0.3}))
            .validate()
            .unwrap();
        assert_eq!(
            run.spec.driver,
            DriverSpec::Pilot {
                controller: ControllerKind::CdtApfMpc,
                fixed_rho: Some(0.3),
                lane_rule: Default::default(),
            }
        );
        assert_eq!(run.spec.scenario.name(), "paper-low@three-lane");
    }

    #[test]
    fn each_bad_field_is_named() {
        let field = |v: Value| req(v).validate().unwrap_err().field;
        assert_eq!(field(json!({})), "scenario");
        assert_eq!(field(json!({"scenario": "nope"})), "scenario");
        assert_eq!(
            field(json!({"scenario": "paper-medium", "aggressiveness": 1.5})),
            "aggressiveness"
        );
        assert_eq!(
            field(json!({"scenario": "paper-medium", "seed": 3_000_000_000u64})),
            "seed"
        );
        assert_eq!(
            field(json!({"scenario": "paper-medium", "duration_s": 0.0})),
            "duration_s"
        );
        assert_eq!(
            field(json!({"scenario": "paper-medium", "params": {"mpc": {"ts": -1.0}}})),
            "params.mpc.ts"
        );
        assert_eq!(
            field(json!({"scenario": "paper-medium", "params": {"mpc": {"tss": 1.0}}})),
            "params.mpc.tss"
        );
        assert_eq!(
            field(json!({"scenario": "paper-medium", "world": "kinematic", "controller": "sumo"})),
            "controller"
        );
        assert_eq!(field(json!({"net": "<net/>"})), "routes");
        assert_eq!(
            field(json!({"net": "<net/>", "routes": "<routes/>", "ego": "ego"})),
            "ego"
        );
        assert_eq!(
            field(json!({"net": "/etc/passwd", "routes": "<routes/>", "ego": "ego"})),
            "net"
        );
        let err = serde_json::from_value::<RunRequest>(json!({"aggressiveness": "wild"}));
        assert!(err.unwrap_err().to_string().contains("auto"));
    }

    /// The overrides' schema states every parameter's declared range, and a value just
    /// outside it (either end) is refused naming that parameter: one declaration, two uses.
    #[test]
    fn the_params_schema_states_the_ranges_the_validator_checks() {
        use crate::params::{ParamKind, Params};
        let schema = serde_json::to_value(params_schema()).unwrap();
        let sections = &schema["oneOf"][0]["properties"];
        for info in Params::describe() {
            let (section, key) = info.key.split_once('.').unwrap();
            let prop = &sections[section]["properties"][key];
            let r = info.range;
            let (number, value_of): (&Value, fn(f64) -> Value) = match info.kind {
                ParamKind::Boolean => {
                    assert_eq!(prop["type"], "boolean", "{}", info.key);
                    continue;
                }
                ParamKind::Number => (prop, |v| json!(v)),
                ParamKind::Integer => (prop, |v| json!(v as i64)),
                ParamKind::Numbers(n) => {
                    assert_eq!(
                        (prop["minItems"].as_u64(), prop["maxItems"].as_u64()),
                        (Some(n as u64), Some(n as u64))
                    );
                    (&prop["items"], |v| json!([v]))
                }
            };
            let (lo, hi) = if r.min_open {
                ("exclusiveMinimum", "minimum")
            } else {
                ("minimum", "exclusiveMinimum")
            };
            assert_eq!(number[lo].as_f64(), Some(r.min), "{}: {prop}", info.key);
            assert!(number[hi].is_null(), "{}", info.key);
            let (lo, hi) = if r.max_open {
                ("exclusiveMaximum", "maximum")
            } else {
                ("maximum", "exclusiveMaximum")
            };
            assert_eq!(number[lo].as_f64(), Some(r.max), "{}: {prop}", info.key);
            assert!(number[hi].is_null(), "{}", info.key);
            let integer = info.kind == ParamKind::Integer;
            let step = |v: f64| {
                if integer {
                    1.0
                } else {
                    (v.abs() * 1e-3).max(1e-3)
                }
            };
            for outside in [r.min - step(r.min), r.max + step(r.max)] {
                let mut value = value_of(outside);
                if let ParamKind::Numbers(n) = info.kind {
                    // The first element outside, the others at the defaults.
                    let mut d =
                        serde_json::to_value(Params::default()).unwrap()[section][key].clone();
                    d[0] = value[0].take();
                    assert_eq!(d.as_array().unwrap().len(), n);
                    value = d;
                }
                let run =
                    req(json!({"scenario": "paper-medium", "params": {section: {key: value}}}));
                let err = run
                    .validate()
                    .expect_err(&format!("{} = {outside}", info.key));
                assert_eq!(err.field, format!("params.{}", info.key), "{}", err.message);
            }
        }
    }

    #[test]
    fn stored_request_replaces_files_by_their_size() {
        let r = req(json!({"net": "<net/>", "routes": "<routes/>", "ego": "e"}));
        let v = r.stored();
        assert_eq!(v["net"], "<6 bytes>");
        assert_eq!(v["aggressiveness"], "auto");
    }
}
