//! The API's bodies: runs are requested with [`crate::run::RunRequest`] (shared with the
//! CLI); sweeps, views and aggregates are defined here.

use super::error::ApiError;
use super::store::{EgoRole, EgoRow, RunRow, RunStatus};
use crate::pilot::LaneRule;
use crate::record::penetration::{
    PenetrationReport, PenetrationRow, PenetrationRun, TrafficMeasure,
};
use crate::record::{Progress, TrafficMeasures};
use crate::run::{
    aggressiveness_schema, params_schema, scenario_name_schema, seed_schema, AggressivenessChoice,
    ControllerChoice, RunRequest, WorldKind, DEFAULT_DURATION_S, MAX_XML_BYTES,
};
use crate::world::InvalidRun;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Largest request body, bytes (room for both SUMO files).
pub const MAX_BODY_BYTES: usize = 2 * MAX_XML_BYTES + 64 * 1024;
/// Most runs in one sweep.
pub const MAX_SWEEP_RUNS: usize = 1000;

impl From<InvalidRun> for ApiError {
    fn from(e: InvalidRun) -> Self {
        ApiError::invalid(e.field, e.message)
    }
}

fn default_duration() -> f64 {
    DEFAULT_DURATION_S
}

/// `POST /api/sweeps`: every combination of the lists, run with the shared settings.
#[derive(Debug, Clone, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepRequest {
    /// Named scenarios (see `GET /api/scenarios`), at least one; or none with `sumocfg`.
    #[serde(default)]
    #[schema(schema_with = scenarios_schema, example = json!(["paper-medium", "paper-high"]))]
    pub scenarios: Vec<String>,
    /// A SUMO scenario (as a run's `sumocfg`) every run of the sweep runs, instead of
    /// `scenarios`; needs `ego`.
    #[serde(default)]
    #[schema(schema_with = crate::run::scenario_files_schema)]
    pub sumocfg: Option<crate::world::ScenarioFiles>,
    /// The ego's id in `sumocfg`'s scenario.
    #[serde(default)]
    pub ego: Option<String>,
    /// Flows of `sumocfg`'s scenario departing at random in every run (as a run's
    /// `random_departures`).
    #[serde(default)]
    pub random_departures: Vec<String>,
    /// Further vehicles of `sumocfg`'s scenario lcsim drives in every run (as a run's
    /// `egos`).
    #[serde(default)]
    pub egos: Vec<String>,
    /// Default `["cdt-apf-mpc"]`.
    #[serde(default)]
    pub controllers: Vec<ControllerChoice>,
    /// Each `"auto"` or a number in [0, 1]; default `["auto"]`.
    #[serde(default)]
    #[schema(schema_with = aggressiveness_list_schema)]
    pub aggressiveness: Vec<AggressivenessChoice>,
    /// Each at most 2147483647; default `[0]`.
    #[serde(default)]
    #[schema(schema_with = seeds_schema)]
    pub seeds: Vec<u64>,
    /// Shares of the other vehicles lcsim drives too (a run's `penetration`), each in
    /// [0, 1]; default `[0]`. SUMO's models (`sumo`, `sumo-sl2015` in `controllers`) run
    /// at 0 only, the sweep's 0 % rows (they drive every vehicle themselves), and need 0
    /// in the list.
    #[serde(default)]
    #[schema(schema_with = penetrations_schema)]
    pub penetrations: Vec<f64>,
    /// The fleet's aggressiveness in every run (as a run's `fleet_aggressiveness`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(schema_with = crate::run::fleet_aggressiveness_schema)]
    pub fleet_aggressiveness: Option<crate::world::FleetAggressiveness>,
    /// Threads each run's egos decide on (as a run's `threads`; 0: one per core).
    #[serde(default)]
    #[schema(minimum = 0, maximum = 64, default = 0)]
    pub threads: usize,
    /// Keep each run's fleet egos' summaries only (as a run's `fleet_summaries_only`;
    /// always so without `keep_traces`).
    #[serde(default)]
    pub fleet_summaries_only: bool,
    /// Where every run happens.
    #[serde(default)]
    pub world: WorldKind,
    /// Which adjacent lanes the ego may change into, in every run (as a run's
    /// `lane_rule`).
    #[serde(default)]
    pub lane_rule: LaneRule,
    /// Simulated seconds of every run, in (0, 600]; default 20.
    #[serde(default = "default_duration")]
    #[schema(exclusive_minimum = 0.0, maximum = 600.0, default = 20.0)]
    pub duration_s: f64,
    /// Parameter overrides shared by every run.
    #[schema(schema_with = params_schema)]
    pub params: Option<Value>,
    /// Store every run's trace and FCD export (`GET /api/runs/{id}/trace`, `/fcd`).
    /// Default false: a sweep's runs keep their summary, traffic measures, parameters and
    /// request (what the sweep's table and aggregates use), about 30x less than with their
    /// traces; their trace and FCD answer 404 with code `trace_not_kept`. False by default
    /// because a sweep is where stored bytes add up (up to 1000 runs a request) and its own
    /// view needs only summaries; ask for the traces when they are wanted.
    #[serde(default)]
    #[schema(default = false)]
    pub keep_traces: bool,
}

/// `scenarios`: built-in names or traffic seeds, at least one (what
/// [`SweepRequest::expand`] and each run's validation accept).
fn scenarios_schema() -> utoipa::openapi::schema::Array {
    utoipa::openapi::schema::ArrayBuilder::new()
        .items(utoipa::openapi::RefOr::T(scenario_name_schema()))
        .min_items(Some(1))
        .build()
}

fn aggressiveness_list_schema() -> utoipa::openapi::schema::Array {
    utoipa::openapi::schema::ArrayBuilder::new()
        .items(utoipa::openapi::RefOr::T(aggressiveness_schema()))
        .build()
}

fn penetrations_schema() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ObjectBuilder, Type};
    utoipa::openapi::schema::ArrayBuilder::new()
        .items(
            ObjectBuilder::new()
                .schema_type(Type::Number)
                .minimum(Some(0.0))
                .maximum(Some(1.0)),
        )
        .build()
}

fn seeds_schema() -> utoipa::openapi::schema::Array {
    utoipa::openapi::schema::ArrayBuilder::new()
        .items(seed_schema())
        .build()
}

/// What a [`SweepRequest`] must hold beyond its fields' own schemas, as its schema's
/// `allOf`: `scenarios` or `sumocfg` + `ego` (a SUMO scenario, in the SUMO world), not
/// both; SUMO's own controller needs the SUMO world (the check every run of the sweep
/// gets). The product of the lists is bounded by [`MAX_SWEEP_RUNS`], which a schema
/// cannot state; the server answers 422.
pub fn sweep_request_rules() -> Vec<utoipa::openapi::schema::Schema> {
    use utoipa::openapi::schema::{AnyOfBuilder, ArrayBuilder, ObjectBuilder, OneOfBuilder, Type};
    let only_sumo = || {
        ObjectBuilder::new()
            .schema_type(Type::String)
            .enum_values(Some([WorldKind::Sumo.name()]))
    };
    let pilots =
        ArrayBuilder::new().items(ObjectBuilder::new().schema_type(Type::String).enum_values(
            Some([
                ControllerChoice::CdtApfMpc.name(),
                ControllerChoice::ApfMpc.name(),
            ]),
        ));
    let null = || ObjectBuilder::new().schema_type(Type::Null);
    let which = OneOfBuilder::new()
        .item(
            ObjectBuilder::new()
                .property("sumocfg", null())
                .property("ego", null())
                .property("random_departures", ArrayBuilder::new().max_items(Some(0)))
                .property("egos", ArrayBuilder::new().max_items(Some(0)))
                .required("scenarios"),
        )
        .item(
            ObjectBuilder::new()
                .property("scenarios", ArrayBuilder::new().max_items(Some(0)))
                .property("sumocfg", ObjectBuilder::new().schema_type(Type::Object))
                .property("world", only_sumo())
                .required("sumocfg")
                .required("ego"),
        )
        .build();
    vec![
        which.into(),
        AnyOfBuilder::new()
            .item(ObjectBuilder::new().property("world", only_sumo()))
            .item(ObjectBuilder::new().property("controllers", pilots))
            .build()
            .into(),
    ]
}

impl SweepRequest {
    /// What every run of the sweep shares: a run request with the lists' fields left at
    /// their defaults (a sweep's runs name built-in scenarios or traffic seeds, or share
    /// one SUMO scenario; they carry no net and route file of their own).
    fn shared(&self) -> RunRequest {
        RunRequest {
            world: self.world,
            lane_rule: self.lane_rule,
            fleet_aggressiveness: self.fleet_aggressiveness,
            threads: self.threads,
            // A sweep that keeps no traces has no use for its fleets' either.
            fleet_summaries_only: self.fleet_summaries_only || !self.keep_traces,
            duration_s: self.duration_s,
            params: self.params.clone(),
            ..RunRequest::default()
        }
    }

    /// The runs of the sweep (each still to be validated).
    pub fn expand(&self) -> Result<Vec<RunRequest>, ApiError> {
        let or = |v: &[ControllerChoice]| {
            if v.is_empty() {
                vec![ControllerChoice::default()]
            } else {
                v.to_vec()
            }
        };
        let controllers = or(&self.controllers);
        let aggressiveness = if self.aggressiveness.is_empty() {
            vec![AggressivenessChoice::Auto]
        } else {
            self.aggressiveness.clone()
        };
        let seeds = if self.seeds.is_empty() {
            vec![0]
        } else {
            self.seeds.clone()
        };
        let penetrations = if self.penetrations.is_empty() {
            vec![0.0]
        } else {
            self.penetrations.clone()
        };
        let scenarios: Vec<Option<String>> =
            match (&self.sumocfg, self.scenarios.is_empty()) {
                (None, true) => {
                    return Err(ApiError::invalid(
                        "scenarios",
                        "`scenarios` must not be empty (or give `sumocfg` and `ego`)",
                    ))
                }
                (None, false) if self.ego.is_some() => return Err(ApiError::invalid(
                    "ego",
                    "`ego` names the ego of `sumocfg`'s scenario; the named scenarios have theirs",
                )),
                (None, false) => self.scenarios.iter().cloned().map(Some).collect(),
                (Some(_), true) => vec![None],
                (Some(_), false) => {
                    return Err(ApiError::invalid(
                        "scenarios",
                        "give `scenarios` or `sumocfg`, not both",
                    ))
                }
            };
        // SUMO's own models drive every vehicle themselves: in a sweep over shares they
        // are its 0 % rows, as in `lcsim report --penetration`, not one run per share.
        let shares_of = |c: &ControllerChoice| -> &[f64] {
            if c.is_sumo() {
                &[0.0]
            } else {
                &penetrations
            }
        };
        if controllers.iter().any(|c| c.is_sumo()) && !penetrations.contains(&0.0) {
            return Err(ApiError::invalid(
                "penetrations",
                "SUMO's models (sumo, sumo-sl2015) are a penetration sweep's 0 % rows: list 0 \
                 in `penetrations`, or leave them out of `controllers`",
            ));
        }
        let n = scenarios.len()
            * aggressiveness.len()
            * seeds.len()
            * controllers
                .iter()
                .map(|c| shares_of(c).len())
                .sum::<usize>();
        if n > MAX_SWEEP_RUNS {
            return Err(ApiError::invalid(
                "scenarios",
                format!("the sweep has {n} runs; the limit is {MAX_SWEEP_RUNS}"),
            ));
        }
        let mut runs = Vec::with_capacity(n);
        for scenario in &scenarios {
            for controller in &controllers {
                for rho in &aggressiveness {
                    for (seed, penetration) in seeds
                        .iter()
                        .flat_map(|s| shares_of(controller).iter().map(move |p| (s, p)))
                    {
                        runs.push(RunRequest {
                            penetration: *penetration,
                            scenario: scenario.clone(),
                            sumocfg: self.sumocfg.clone(),
                            ego: self.ego.clone(),
                            random_departures: self.random_departures.clone(),
                            egos: self.egos.clone(),
                            controller: *controller,
                            aggressiveness: *rho,
                            seed: *seed,
                            ..self.shared()
                        });
                    }
                }
            }
        }
        Ok(runs)
    }
}

/// Map a run field's error to the sweep's field of the same meaning.
pub fn sweep_field(mut e: ApiError) -> ApiError {
    e.field = e.field.map(|f| match f.as_str() {
        "scenario" => "scenarios".into(),
        "controller" => "controllers".into(),
        "seed" => "seeds".into(),
        "penetration" => "penetrations".into(),
        _ => f,
    });
    e
}

/// `202 Accepted` for a new run or sweep.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Accepted {
    /// Id of the new run (`r...`) or sweep (`s...`).
    pub id: String,
    /// Status of what was accepted: always `queued`.
    #[schema(example = "queued")]
    pub status: String,
    /// The runs of a sweep.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs: Option<Vec<String>>,
}

/// A run as the API shows it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunView {
    /// The run's id.
    pub id: String,
    /// Where the run is in its life.
    pub status: RunStatus,
    /// The sweep the run belongs to, if any.
    pub sweep_id: Option<String>,
    /// The request, defaults filled in.
    #[schema(value_type = Object)]
    pub request: Value,
    /// The exact parameter set used (omitted in lists).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Object)]
    pub params: Option<Value>,
    /// `lcsim::run::Summary`, once the run succeeded, or failed at a step (then of the
    /// trace up to the failure); null before, or otherwise. Its `end` says how the run
    /// ended (`duration`, `arrived` with `t_arrived`, `failed`).
    #[schema(value_type = Option<Object>)]
    pub summary: Option<Value>,
    /// Why the run did not succeed, once it ended otherwise.
    pub error: Option<String>,
    /// When the run was accepted (ms since the Unix epoch).
    pub created_at_ms: i64,
    /// When a slot started the run (ms since the Unix epoch).
    pub started_at_ms: Option<i64>,
    /// When the run reached a final state (ms since the Unix epoch).
    pub finished_at_ms: Option<i64>,
    /// Whether the run's trace and FCD export are stored (false for a sweep's run that
    /// keeps its summary only, see `SweepRequest.keep_traces`).
    pub keep_trace: bool,
    /// The latest progress while running.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub progress: Option<Progress>,
    /// The road the run drove on (`lcsim::road::RoadLayout`, as in `result.json`): its
    /// reference line, lane sections and every lane's centre line (`lanes[].shape`,
    /// network coordinates), what the page draws the road with. Only in the view of one
    /// run, and only once a run that keeps its trace has succeeded (omitted otherwise, and
    /// for runs stored by an lcsim before it kept the road).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub road: Option<Value>,
    /// What the run did to traffic (`lcsim::record::TrafficMeasures`, as in
    /// `result.json`): Edie's flow, density and speed over the road's section, travel
    /// time, lane changes, harsh braking and TTC conflicts, for the vehicles lcsim drove,
    /// SUMO's and all. Only in the view of one run, once a SUMO run with FCD output has
    /// finished (a sweep's summaries-only runs included); omitted otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub traffic: Option<Value>,
}

impl RunView {
    /// The view of a stored run: `with_params` includes its parameter set (lists leave it
    /// out), `progress` is its live progress while it runs.
    pub fn from_row(row: RunRow, with_params: bool, progress: Option<Progress>) -> Self {
        RunView {
            id: row.id,
            status: row.status,
            sweep_id: row.sweep_id,
            request: row.request,
            params: with_params.then_some(row.params),
            summary: row.summary,
            error: row.error,
            created_at_ms: row.created_ms,
            started_at_ms: row.started_ms,
            finished_at_ms: row.finished_ms,
            keep_trace: row.keep_trace,
            progress,
            road: None,
            traffic: row.traffic.filter(|_| with_params),
        }
    }
}

/// `GET /api/runs` query.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Only runs of this status.
    #[param(value_type = Option<RunStatus>)]
    pub status: Option<String>,
    /// Page size, 1..=500 (default 50).
    #[param(minimum = 1, maximum = 500)]
    pub limit: Option<u32>,
    /// Runs to skip (default 0), at most 4294967295.
    #[param(value_type = Option<i64>, minimum = 0, maximum = 4294967295_i64)]
    pub offset: Option<u32>,
}

/// `GET /api/runs`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunList {
    /// The runs of this page, newest first.
    pub runs: Vec<RunView>,
    /// Runs matching the filter, over all pages.
    pub total: u64,
    /// The page size used.
    pub limit: u32,
    /// The runs skipped before this page.
    #[schema(value_type = i64, minimum = 0, maximum = 4294967295_i64)]
    pub offset: u32,
}

/// Mean, min, max of a summary figure over the runs that have it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema, PartialEq)]
pub struct Stats {
    /// Number of values the figures are over.
    pub n: usize,
    /// Arithmetic mean; None without values.
    pub mean: Option<f64>,
    /// Smallest value; None without values.
    pub min: Option<f64>,
    /// Largest value; None without values.
    pub max: Option<f64>,
}

impl Stats {
    /// The figures of `values` (all None, `n` = 0, when it is empty).
    pub fn of(values: &[f64]) -> Stats {
        let n = values.len();
        let (min, max) = values
            .iter()
            .fold((None::<f64>, None::<f64>), |(lo, hi), &v| {
                (
                    Some(lo.map_or(v, |l| l.min(v))),
                    Some(hi.map_or(v, |h| h.max(v))),
                )
            });
        Stats {
            n,
            mean: (n > 0).then(|| values.iter().sum::<f64>() / n as f64),
            min,
            max,
        }
    }
}

/// Aggregates over a sweep's succeeded runs.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepAggregates {
    /// Runs that succeeded (the ones the other figures are over).
    pub succeeded: usize,
    /// Runs that decided a lane change.
    pub lane_changes: usize,
    /// Collision onsets, summed.
    pub collisions: u64,
    /// Runs with at least one collision.
    pub runs_with_collisions: usize,
    /// Time the lane change was completed (s), over the runs that completed one.
    pub t_lane_change_done: Stats,
    /// Smallest bumper-to-bumper gap of each run (m).
    pub min_gap_m: Stats,
    /// Largest absolute yaw acceleration of each run (rad/s^2).
    pub max_abs_yaw_accel: Stats,
}

/// One row of a sweep's table.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepRow {
    /// The run's id.
    pub id: String,
    /// Where the run is in its life.
    pub status: RunStatus,
    /// The run's scenario name, as requested.
    pub scenario: Option<String>,
    /// The run's controller, as requested.
    pub controller: Option<String>,
    /// The run's aggressiveness as requested: `"auto"` or a number in [0, 1].
    #[schema(schema_with = aggressiveness_schema)]
    pub aggressiveness: Value,
    /// The run's seed, as requested.
    pub seed: Option<u64>,
    /// The share of the other vehicles lcsim drives in the run, as requested.
    pub penetration: f64,
    /// `lcsim::run::Summary`, once the run succeeded (null before, or otherwise).
    #[schema(value_type = Option<Object>)]
    pub summary: Option<Value>,
    /// Why the run did not succeed, if it ended otherwise.
    pub error: Option<String>,
    /// With the `ego` query parameter: the run's record of that ego (its summary is then
    /// `summary`), or that the run has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego: Option<SweepRowEgo>,
}

/// Whether a sweep's run has a record of the ego asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum EgoPresence {
    /// The run drove it: `summary` is its summary.
    Found,
    /// The run has finished without a record of it (it was not among the run's egos, or
    /// the run ended before any record): `summary` is null.
    Missing,
    /// The run has not finished yet.
    Pending,
}

/// A sweep row's ego, with the `ego` query parameter.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepRowEgo {
    /// The ego's vehicle id, as asked for.
    pub id: String,
    /// Whether the run has a record of it.
    pub presence: EgoPresence,
    /// Main ego or fleet, when found.
    pub role: Option<EgoRole>,
    /// Who drove it, when found.
    pub driver: Option<String>,
    /// The last rho_e its decision core reported, when found.
    pub rho_e: Option<f64>,
}

/// `GET /api/sweeps/{id}` query.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SweepQuery {
    /// A vehicle id (`[A-Za-z0-9_.-]+`): each run's row shows that ego's record (its
    /// summary, and the aggregates over those) instead of the main ego's; a run without
    /// it shows it as missing.
    #[param(pattern = "^[A-Za-z0-9_.-]{1,128}$")]
    pub ego: Option<String>,
}

/// A run's ego as the API shows it.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct EgoView {
    /// Its vehicle id (`GET /api/runs/{id}/egos/{ego}/trace`).
    pub id: String,
    /// `ego` for the run's main ego, `fleet` for a further vehicle lcsim drove.
    pub role: EgoRole,
    /// Who drove it (`cdt-apf-mpc`, `apf-mpc`, `sumo`, ...).
    pub driver: String,
    /// Why its record ended (`duration`, `arrived`, `failed`).
    pub end: Option<String>,
    /// What failed, when its record ended in a failure.
    pub failure: Option<String>,
    /// `lcsim::run::Summary` of its own record (for the main ego, the run's summary).
    #[schema(value_type = Object)]
    pub summary: Value,
    /// The last rho_e its decision core reported (the estimate it decided by last, or the
    /// run's fixed aggressiveness); null when it reported none (SUMO drove it, or it met
    /// no one).
    pub rho_e: Option<f64>,
    /// Whether its trace is stored (false for a sweep's run that keeps its summary only).
    pub trace_stored: bool,
}

impl From<EgoRow> for EgoView {
    fn from(e: EgoRow) -> Self {
        EgoView {
            id: e.id,
            role: e.role,
            driver: e.driver,
            end: e.end,
            failure: e.failure,
            summary: e.summary,
            rho_e: e.rho_e,
            trace_stored: e.has_trace,
        }
    }
}

/// `GET /api/runs/{id}/egos`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct EgoList {
    /// The run's id.
    pub id: String,
    /// Where the run is in its life: egos are listed once it has finished.
    pub status: RunStatus,
    /// The main ego first, then the fleet in the order they were taken over; empty
    /// before the run has finished, or when it ended without a record.
    pub egos: Vec<EgoView>,
}

/// `GET /api/sweeps/{id}`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepView {
    /// The sweep's id.
    pub id: String,
    /// The sweep request as it was submitted.
    #[schema(value_type = Object)]
    pub request: Value,
    /// When the sweep was accepted (ms since the Unix epoch).
    pub created_at_ms: i64,
    /// Runs in the sweep.
    pub total: usize,
    /// Runs in a final state.
    pub finished: usize,
    /// Runs per status.
    pub counts: std::collections::BTreeMap<String, usize>,
    /// The ego the rows show, with the `ego` query parameter.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego: Option<String>,
    /// One row per run of the sweep.
    pub runs: Vec<SweepRow>,
    /// Figures over the sweep's succeeded runs.
    pub aggregates: SweepAggregates,
    /// A sweep over `penetrations`: its traffic measures against the share (always of
    /// the whole run, whatever `ego` is); omitted for a sweep without that axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub penetration: Option<SweepPenetration>,
}

/// A penetration sweep's figures, as `lcsim report --penetration` makes them: one row per
/// (controller, share) over the sweep's finished runs of that cell (its seeds, and any
/// other axis of the sweep pooled), each traffic measure as its mean over those runs with
/// a 95 % interval (1.96 standard errors). A run that failed or left no measures counts
/// in the row's `failed`; unfinished runs are not counted yet.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepPenetration {
    /// The measures, in the order of each row's `all`, `egos_only` and `sumo_only`.
    pub measures: Vec<MeasureName>,
    /// SUMO's models first, then lcsim's controllers, each by share.
    pub rows: Vec<PenetrationRow>,
}

/// A traffic measure's key and its label with its unit.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct MeasureName {
    /// Its key.
    pub key: TrafficMeasure,
    /// What a figure calls it, with its unit.
    pub label: &'static str,
}

/// A stored run request's `penetration` (0 when absent: requests stored before it).
fn requested_share(request: &Value) -> f64 {
    request
        .get("penetration")
        .and_then(Value::as_f64)
        .unwrap_or(0.0)
}

impl SweepPenetration {
    /// Of a sweep's runs (their requests and stored measures); `None` unless the sweep
    /// request has a `penetrations` axis.
    fn of(request: &Value, runs: &[RunRow]) -> Option<SweepPenetration> {
        let axis = request.get("penetrations").and_then(Value::as_array)?;
        if axis.is_empty() {
            return None;
        }
        let runs: Vec<PenetrationRun> = runs
            .iter()
            .filter(|r| r.status.is_final())
            .filter_map(|r| {
                // Read in place: `&Value` is a deserializer.
                let controller =
                    ControllerChoice::deserialize(r.request.get("controller")?).ok()?;
                let traffic = r
                    .traffic
                    .as_ref()
                    .and_then(|t| TrafficMeasures::deserialize(t).ok());
                Some(PenetrationRun {
                    seed: r.request.get("seed").and_then(Value::as_u64).unwrap_or(0),
                    controller,
                    share: requested_share(&r.request),
                    error: traffic.is_none().then(|| {
                        r.error
                            .clone()
                            .unwrap_or_else(|| "the run left no traffic measures".into())
                    }),
                    traffic,
                    wall_s: 0.0,
                })
            })
            .collect();
        let report = PenetrationReport::new(Vec::new(), 0.0, String::new(), runs);
        Some(SweepPenetration {
            measures: TrafficMeasure::ALL
                .iter()
                .map(|&key| MeasureName {
                    key,
                    label: key.names().1,
                })
                .collect(),
            rows: report.rows,
        })
    }
}

impl SweepView {
    /// The view of a stored sweep and its runs: counts per status, table and aggregates.
    /// With `ego` (a vehicle id and each run's record of it, by run id), each row and the
    /// aggregates are of that ego's record instead of the main ego's.
    pub fn build(
        sweep: super::store::SweepRecord,
        mut runs: Vec<RunRow>,
        ego: Option<(String, std::collections::HashMap<String, EgoRow>)>,
    ) -> Self {
        // Of the whole runs: `ego` swaps their summaries only.
        let penetration = SweepPenetration::of(&sweep.request, &runs);
        let mut ego_cells = Vec::new();
        if let Some((wanted, found)) = &ego {
            for run in &mut runs {
                let row = found.get(&run.id);
                let presence = match (row, run.status.is_final()) {
                    (Some(_), _) => EgoPresence::Found,
                    (None, true) => EgoPresence::Missing,
                    (None, false) => EgoPresence::Pending,
                };
                run.summary = row.map(|e| e.summary.clone());
                ego_cells.push(Some(SweepRowEgo {
                    id: wanted.clone(),
                    presence,
                    role: row.map(|e| e.role),
                    driver: row.map(|e| e.driver.clone()),
                    rho_e: row.and_then(|e| e.rho_e),
                }));
            }
        }
        ego_cells.resize(runs.len(), None);
        let mut counts = std::collections::BTreeMap::new();
        for s in RunStatus::ALL {
            counts.insert(s.as_str().to_string(), 0);
        }
        let figure = |s: &Value, key: &str| s.get(key).and_then(Value::as_f64);
        let (mut t_done, mut gaps, mut yaw) = (Vec::new(), Vec::new(), Vec::new());
        let (mut succeeded, mut lane_changes, mut collisions, mut with_collisions) = (0, 0, 0, 0);
        for run in &runs {
            *counts.entry(run.status.as_str().to_string()).or_insert(0) += 1;
            if let (RunStatus::Succeeded, Some(s)) = (run.status, &run.summary) {
                succeeded += 1;
                if s.get("decision").and_then(Value::as_str) == Some("lane_change") {
                    lane_changes += 1;
                }
                let c = s.get("collisions").and_then(Value::as_u64).unwrap_or(0);
                collisions += c;
                with_collisions += usize::from(c > 0);
                t_done.extend(figure(s, "t_lane_change_done"));
                gaps.extend(figure(s, "min_gap_m"));
                yaw.extend(figure(s, "max_abs_yaw_accel"));
            }
        }
        let rows = runs
            .into_iter()
            .zip(ego_cells)
            .map(|(r, ego)| SweepRow {
                ego,
                scenario: r
                    .request
                    .get("scenario")
                    .and_then(Value::as_str)
                    .map(String::from),
                controller: r
                    .request
                    .get("controller")
                    .and_then(Value::as_str)
                    .map(String::from),
                aggressiveness: r
                    .request
                    .get("aggressiveness")
                    .cloned()
                    .unwrap_or(Value::Null),
                seed: r.request.get("seed").and_then(Value::as_u64),
                penetration: requested_share(&r.request),
                id: r.id,
                status: r.status,
                summary: r.summary,
                error: r.error,
            })
            .collect::<Vec<_>>();
        SweepView {
            penetration,
            id: sweep.id,
            request: sweep.request,
            created_at_ms: sweep.created_ms,
            ego: ego.map(|(id, _)| id),
            total: rows.len(),
            finished: rows.iter().filter(|r| r.status.is_final()).count(),
            counts,
            runs: rows,
            aggregates: SweepAggregates {
                succeeded,
                lane_changes,
                collisions,
                runs_with_collisions: with_collisions,
                t_lane_change_done: Stats::of(&t_done),
                min_gap_m: Stats::of(&gaps),
                max_abs_yaw_accel: Stats::of(&yaw),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_expands_to_the_product() {
        let s: SweepRequest = serde_json::from_value(serde_json::json!({
            "scenarios": ["paper-medium", "paper-low"],
            "controllers": ["cdt-apf-mpc", "apf-mpc"],
            "aggressiveness": ["auto", 0.2, 0.9],
            "seeds": [1, 2]
        }))
        .unwrap();
        assert_eq!(s.expand().unwrap().len(), 24);
    }

    #[test]
    fn sumos_models_are_a_penetration_sweeps_zero_rows_only() {
        let sweep = |penetrations: serde_json::Value| -> Result<Vec<(String, f64)>, ApiError> {
            let s: SweepRequest = serde_json::from_value(serde_json::json!({
                "scenarios": ["seed:3"],
                "controllers": ["sumo", "cdt-apf-mpc", "sumo-sl2015"],
                "penetrations": penetrations,
                "seeds": [1, 2]
            }))
            .unwrap();
            Ok(s.expand()?
                .iter()
                .map(|r| (r.controller.name().to_string(), r.penetration))
                .collect())
        };
        let cells = sweep(serde_json::json!([0.0, 0.5, 1.0])).unwrap();
        let count = |c: &str, p: f64| cells.iter().filter(|x| **x == (c.into(), p)).count();
        assert_eq!(cells.len(), 2 * (1 + 3 + 1));
        assert_eq!((count("sumo", 0.0), count("sumo-sl2015", 0.0)), (2, 2));
        assert_eq!(count("sumo", 0.5) + count("sumo-sl2015", 1.0), 0);
        assert_eq!(
            (count("cdt-apf-mpc", 0.0), count("cdt-apf-mpc", 0.5)),
            (2, 2)
        );
        // Without the share 0 there is no row for SUMO's models: refused, naming the field.
        let refused = sweep(serde_json::json!([0.3, 1.0])).unwrap_err();
        assert_eq!(refused.field.as_deref(), Some("penetrations"));
        // No axis: every controller at 0, as before.
        assert_eq!(sweep(serde_json::json!([])).unwrap().len(), 6);
    }

    #[test]
    fn stats_by_hand() {
        assert_eq!(
            Stats::of(&[1.0, 3.0, 2.0]),
            Stats {
                n: 3,
                mean: Some(2.0),
                min: Some(1.0),
                max: Some(3.0)
            }
        );
        assert_eq!(Stats::of(&[]).mean, None);
    }
}
