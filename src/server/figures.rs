//! What the web page draws, without the whole trace: downsampled series of named
//! quantities (`GET /api/runs/{id}/series`), the trace steps of a time window
//! (`GET /api/runs/{id}/frames`), and the list of sweeps (`GET /api/sweeps`).

use super::error::ApiError;
use super::store::SweepCounts;
use crate::record::series::{
    corridor_in_network, downsample_indices, plan_in_network, series, SERIES_FIELDS,
};
use crate::record::TraceStep;
use crate::road::RoadLayout;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// Default of `max_points`.
pub const DEFAULT_MAX_POINTS: u32 = 2000;
/// Largest `max_points`: 600 s at 1 ms steps.
pub const MAX_MAX_POINTS: u32 = 600_000;
/// Default of a frames request's `limit`.
pub const DEFAULT_FRAME_LIMIT: u32 = 400;
/// Largest `limit` of a frames request.
pub const MAX_FRAME_LIMIT: u32 = 2000;

/// `GET /api/runs/{id}/series` query.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SeriesQuery {
    /// Comma-separated names of the quantities (default: every one): t, x, y, psi, vx, vy,
    /// r, delta_f, a_x, lane, lc_intention, lc_safety, lk_safety (1 or 0), rho_e, u, u_b,
    /// u_c, d_pe, g_l, g_f, gap_lead, gap_lag, p_lead, p_lag, p_lc, v_preceding, v_leader,
    /// v_follower, field_value, force_x, force_y (Eq. (10) at the ego: P^r and its
    /// repulsive force -dP^r/dx, -dP^r/dy in the road frame, positive y to the left; null
    /// where the controller recorded no field), step_time_us.
    #[param(schema_with = fields_schema)]
    pub fields: Option<String>,
    /// At most this many samples per series, evenly spread over the run, always with the
    /// first and the last step (default 2000).
    #[param(minimum = 2, maximum = 600000)]
    pub max_points: Option<u32>,
}

fn fields_schema() -> utoipa::openapi::schema::Object {
    let name = format!("({})", SERIES_FIELDS.join("|"));
    utoipa::openapi::schema::ObjectBuilder::new()
        .schema_type(utoipa::openapi::schema::Type::String)
        .pattern(Some(format!("^{name}(,{name})*$")))
        .build()
}

/// `GET /api/runs/{id}/series`: the sampled steps and each requested quantity at them
/// (null where a step does not have it, e.g. no decision core or no preceding car).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SeriesView {
    /// The run's id.
    pub id: String,
    /// The ego whose trace it is, for `GET /api/runs/{id}/egos/{ego}/series` (absent: the
    /// run's own trace, its main ego's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego: Option<String>,
    /// Steps of the whole trace.
    pub steps: usize,
    /// The indices of the sampled steps into the trace, increasing.
    pub indices: Vec<usize>,
    /// Each requested quantity at the sampled steps.
    pub fields: BTreeMap<String, Vec<Option<f64>>>,
}

impl SeriesQuery {
    /// The requested field names, each known, in the order given, without repeats.
    pub fn field_names(&self) -> Result<Vec<&'static str>, ApiError> {
        let Some(list) = &self.fields else {
            return Ok(SERIES_FIELDS.to_vec());
        };
        let mut out: Vec<&'static str> = Vec::new();
        for name in list.split(',') {
            let known = SERIES_FIELDS.iter().find(|f| **f == name).ok_or_else(|| {
                ApiError::invalid(
                    "fields",
                    format!(
                        "unknown field `{name}`; one of: {}",
                        SERIES_FIELDS.join(", ")
                    ),
                )
            })?;
            if !out.contains(known) {
                out.push(known);
            }
        }
        Ok(out)
    }

    /// `max_points`, checked.
    pub fn max_points(&self) -> Result<usize, ApiError> {
        let m = self.max_points.unwrap_or(DEFAULT_MAX_POINTS);
        if !(2..=MAX_MAX_POINTS).contains(&m) {
            return Err(ApiError::invalid(
                "max_points",
                format!("`max_points` must be in 2..={MAX_MAX_POINTS}"),
            ));
        }
        Ok(m as usize)
    }

    /// The view of `trace` this query asks for.
    pub fn view(&self, id: String, trace: &[TraceStep]) -> Result<SeriesView, ApiError> {
        let names = self.field_names()?;
        let indices = downsample_indices(trace.len(), self.max_points()?);
        let fields = names
            .into_iter()
            .map(|n| (n.to_string(), series(trace, &indices, n)))
            .collect();
        Ok(SeriesView {
            id,
            ego: None,
            steps: trace.len(),
            indices,
            fields,
        })
    }
}

/// `GET /api/runs/{id}/frames` query: the steps with `from <= t <= to`.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct FramesQuery {
    /// Start of the window (s); default: the run's start.
    pub from: Option<f64>,
    /// End of the window (s); default: the run's end. A window that ends before it starts
    /// holds no step.
    pub to: Option<f64>,
    /// At most this many steps, the first ones of the window (default 400); `more` says
    /// whether the window holds more.
    #[param(minimum = 1, maximum = 2000)]
    pub limit: Option<u32>,
}

/// `GET /api/runs/{id}/frames`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct FramesView {
    /// The run's id.
    pub id: String,
    /// The ego whose trace it is, for `GET /api/runs/{id}/egos/{ego}/frames` (absent: the
    /// run's own trace, its main ego's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ego: Option<String>,
    /// Steps of the whole trace.
    pub steps: usize,
    /// Index into the trace of the first step returned (the window's first step; equal
    /// to `steps` when the window holds none).
    pub first_index: usize,
    /// The steps, each a `lcsim::record::TraceStep` as in `GET /api/runs/{id}/trace`;
    /// a step with a corridor also has `corridor_network`: that corridor (recorded in the
    /// road frame, s along the road and the bounds in d) in network coordinates, where the
    /// road and the vehicles are, `{lower: [[x, y], ...], upper: [[x, y], ...]}` (one point
    /// per corridor sample), when the run has its road stored; likewise a step with a
    /// planned horizon (`plan`, the MPC's predicted positions in the road frame) also has
    /// `plan_network`, `[[x, y], ...]`, those positions in network coordinates.
    #[schema(value_type = Vec<Object>)]
    pub frames: Vec<Value>,
    /// True when the window holds more steps than were returned.
    pub more: bool,
}

impl FramesQuery {
    /// The view of `trace` (on `road`, if the run has it stored) this query asks for.
    pub fn view(
        &self,
        id: String,
        trace: &[TraceStep],
        road: Option<&RoadLayout>,
    ) -> Result<FramesView, ApiError> {
        for (name, v) in [("from", self.from), ("to", self.to)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(ApiError::invalid(
                    name,
                    format!("`{name}` must be a finite number of seconds"),
                ));
            }
        }
        let limit = self.limit.unwrap_or(DEFAULT_FRAME_LIMIT);
        if !(1..=MAX_FRAME_LIMIT).contains(&limit) {
            return Err(ApiError::invalid(
                "limit",
                format!("`limit` must be in 1..={MAX_FRAME_LIMIT}"),
            ));
        }
        let from = self.from.unwrap_or(f64::NEG_INFINITY);
        let to = self.to.unwrap_or(f64::INFINITY);
        // The trace is in time order.
        let first = trace.partition_point(|s| s.t < from);
        let end = trace.partition_point(|s| s.t <= to).max(first);
        let take = (end - first).min(limit as usize);
        let frame = |step: &TraceStep| -> Result<Value, serde_json::Error> {
            let mut value = serde_json::to_value(step)?;
            if let (Some(road), Value::Object(o)) = (road, &mut value) {
                if let Some(c) = &step.corridor {
                    let drawn = serde_json::to_value(corridor_in_network(c, road))?;
                    o.insert("corridor_network".into(), drawn);
                }
                if !step.plan.is_empty() {
                    let drawn = serde_json::to_value(plan_in_network(&step.plan, road))?;
                    o.insert("plan_network".into(), drawn);
                }
            }
            Ok(value)
        };
        let frames = trace[first..first + take]
            .iter()
            .map(frame)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ApiError::internal("serialising trace steps", e))?;
        Ok(FramesView {
            id,
            ego: None,
            steps: trace.len(),
            first_index: first,
            frames,
            more: end - first > take,
        })
    }
}

/// `GET /api/sweeps` query.
#[derive(Debug, Clone, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SweepListQuery {
    /// Page size, 1..=500 (default 50).
    #[param(minimum = 1, maximum = 500)]
    pub limit: Option<u32>,
    /// Sweeps to skip (default 0), at most 4294967295.
    #[param(value_type = Option<i64>, minimum = 0, maximum = 4294967295_i64)]
    pub offset: Option<u32>,
}

/// One sweep in `GET /api/sweeps`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepItem {
    /// The sweep's id.
    pub id: String,
    /// The sweep request as it was submitted.
    #[schema(value_type = Object)]
    pub request: Value,
    /// When the sweep was accepted (ms since the Unix epoch).
    pub created_at_ms: i64,
    /// Runs in the sweep.
    pub total: u64,
    /// Runs in a final state.
    pub finished: u64,
}

impl SweepItem {
    /// The list entry of a stored sweep with its counts.
    pub fn of((sweep, total, finished): SweepCounts) -> Self {
        SweepItem {
            id: sweep.id,
            request: sweep.request,
            created_at_ms: sweep.created_ms,
            total,
            finished,
        }
    }
}

/// `GET /api/sweeps`.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SweepList {
    /// The sweeps of this page, newest first.
    pub sweeps: Vec<SweepItem>,
    /// Sweeps over all pages.
    pub total: u64,
    /// The page size used.
    pub limit: u32,
    /// The sweeps skipped before this page.
    #[schema(value_type = i64, minimum = 0, maximum = 4294967295_i64)]
    pub offset: u32,
}
