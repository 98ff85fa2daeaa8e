//! The HTTP handlers, the route table, the router and the OpenAPI document.
//!
//! Every route is declared once in [`route_table`]; the router is built from it, and a
//! test checks that the OpenAPI document lists exactly these (method, path) pairs.

use super::api::{
    sweep_field, Accepted, EgoList, EgoView, ListQuery, RunList, RunView, SweepQuery, SweepRequest,
    SweepView,
};
use super::error::{ApiError, ApiJson, ApiQuery, ErrorBody};
use super::figures::{
    FramesQuery, FramesView, SeriesQuery, SeriesView, SweepItem, SweepList, SweepListQuery,
};
use super::manager::{Cancel, FinalEvent, ManagerStats, Submission};
use super::store::{NewRun, RunRow, RunStatus, SweepRecord, TRACE_CHUNK_BYTES};
use super::AppState;
use crate::engine::ScenarioInfo;
use crate::record::TraceStep;
use crate::road::RoadLayout;
use crate::run::RunRequest;
use axum::extract::{Path, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post, MethodRouter};
use axum::{Json, Router};
use futures_util::stream::{self, Stream};
use serde::Serialize;
use std::convert::Infallible;
use std::time::{Duration, Instant};
use utoipa::OpenApi;

/// Most progress events per second on one event stream.
const EVENTS_MIN_INTERVAL: Duration = Duration::from_millis(100);

/// Every route of the API: (method, path, handler). The router and the drift test use it.
pub fn route_table() -> Vec<(Method, &'static str, MethodRouter<AppState>)> {
    vec![
        (Method::GET, "/api/health", get(health)),
        (Method::GET, "/api/openapi.json", get(openapi_json)),
        (Method::GET, "/api/scenarios", get(list_scenarios)),
        (Method::POST, "/api/runs", post(create_run)),
        (Method::GET, "/api/runs", get(list_runs)),
        (Method::GET, "/api/runs/{id}", get(get_run)),
        (Method::DELETE, "/api/runs/{id}", delete(cancel_run)),
        (Method::GET, "/api/runs/{id}/trace", get(get_trace)),
        (Method::GET, "/api/runs/{id}/series", get(get_series)),
        (Method::GET, "/api/runs/{id}/frames", get(get_frames)),
        (Method::GET, "/api/runs/{id}/egos", get(list_egos)),
        (
            Method::GET,
            "/api/runs/{id}/egos/{ego}/trace",
            get(get_ego_trace),
        ),
        (
            Method::GET,
            "/api/runs/{id}/egos/{ego}/series",
            get(get_ego_series),
        ),
        (
            Method::GET,
            "/api/runs/{id}/egos/{ego}/frames",
            get(get_ego_frames),
        ),
        (Method::GET, "/api/runs/{id}/fcd", get(get_fcd)),
        (Method::GET, "/api/runs/{id}/outputs", get(list_outputs)),
        (
            Method::GET,
            "/api/runs/{id}/outputs/{name}",
            get(get_output),
        ),
        (Method::GET, "/api/runs/{id}/events", get(run_events)),
        (Method::POST, "/api/sweeps", post(create_sweep)),
        (Method::GET, "/api/sweeps", get(list_sweeps)),
        (Method::GET, "/api/sweeps/{id}", get(get_sweep)),
        (Method::DELETE, "/api/sweeps/{id}", delete(cancel_sweep)),
    ]
}

/// The router over `state`: the route table, the web page at `/`, JSON 404/405
/// fallbacks, the body limit, the access checks (`Host`, `Origin`, bearer token), the
/// security headers on every response, and request tracing.
pub fn router(state: AppState) -> Router {
    let mut r = Router::new();
    for (_, path, handler) in route_table() {
        r = r.route(path, handler);
    }
    for (path, handler) in super::page::page_routes() {
        r = r.route(path, handler);
    }
    r.fallback(route_not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::extract::DefaultBodyLimit::max(
            super::api::MAX_BODY_BYTES,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.access().clone(),
            super::guard::check_access,
        ))
        .layer(axum::middleware::from_fn(super::guard::security_headers))
        .layer(
            tower_http::trace::TraceLayer::new_for_http()
                .make_span_with(
                    tower_http::trace::DefaultMakeSpan::new().level(tracing::Level::INFO),
                )
                .on_response(
                    tower_http::trace::DefaultOnResponse::new().level(tracing::Level::INFO),
                ),
        )
        .with_state(state)
}

async fn route_not_found(method: Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "route_not_found",
        format!("no route {method} {}", uri.path()),
    )
}

async fn method_not_allowed(method: Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        format!("{method} is not allowed on {}", uri.path()),
    )
}

/// A new random id (16 hex digits) with a prefix.
fn new_id(prefix: &str) -> String {
    use std::hash::{BuildHasher, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    h.write_u32(std::process::id());
    format!("{prefix}{:016x}", h.finish())
}

/// `GET /api/health`.
#[derive(Serialize, utoipa::ToSchema)]
pub struct Health {
    /// Always `ok`.
    #[schema(example = "ok")]
    pub status: &'static str,
    /// lcsim's version.
    pub version: &'static str,
    /// The run manager's counters.
    pub runs: ManagerStats,
}

/// Liveness and the run manager's counters (never needs the token).
#[utoipa::path(get, path = "/api/health", tag = "server", security(()),
    responses((status = 200, description = "the server is up", body = Health)))]
async fn health(State(state): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
        runs: state.manager().stats(),
    })
}

/// This document.
#[utoipa::path(get, path = "/api/openapi.json", tag = "server",
    responses((status = 200, description = "the OpenAPI 3 document", body = Object)))]
async fn openapi_json() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}

/// The named scenarios and the worlds that can run them.
#[utoipa::path(get, path = "/api/scenarios", tag = "runs",
    responses((status = 200, description = "the scenarios", body = [ScenarioInfo])))]
async fn list_scenarios(State(state): State<AppState>) -> Json<Vec<ScenarioInfo>> {
    Json(state.manager().executor().scenarios())
}

/// Queue a run.
#[utoipa::path(post, path = "/api/runs", tag = "runs", request_body = RunRequest,
    responses(
        (status = 202, description = "queued", body = Accepted),
        (status = 400, description = "not JSON", body = ErrorBody),
        (status = 413, description = "body too large", body = ErrorBody),
        (status = 415, description = "not `application/json`", body = ErrorBody),
        (status = 422, description = "a field is wrong (named in `error.field`)", body = ErrorBody),
        (status = 429, description = "the queue is full; see `Retry-After`", body = ErrorBody)))]
async fn create_run(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<RunRequest>,
) -> Result<Response, ApiError> {
    let run = request.validate()?;
    state.manager().executor().validate(&run)?;
    let id = new_id("r");
    let row = NewRun {
        id: id.clone(),
        request: request.stored(),
        params: serde_json::to_value(&run.spec.params)
            .map_err(|e| ApiError::internal("serialising params", e))?,
        keep_trace: true,
    };
    state
        .manager()
        .submit(
            vec![Submission {
                row,
                run,
                sweep_request: None,
            }],
            None,
        )
        .await?;
    let mut response = (
        StatusCode::ACCEPTED,
        Json(Accepted {
            id: id.clone(),
            status: RunStatus::Queued.as_str().into(),
            runs: None,
        }),
    )
        .into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/api/runs/{id}")) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    Ok(response)
}

/// Runs, newest first.
#[utoipa::path(get, path = "/api/runs", tag = "runs", params(ListQuery),
    responses(
        (status = 200, description = "a page of runs", body = RunList),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn list_runs(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<ListQuery>,
) -> Result<Json<RunList>, ApiError> {
    let status = q
        .status
        .as_deref()
        .map(|s| {
            RunStatus::parse(s).ok_or_else(|| {
                ApiError::invalid(
                    "status",
                    format!(
                        "unknown status `{s}`; one of: {}",
                        RunStatus::ALL.map(RunStatus::as_str).join(", ")
                    ),
                )
            })
        })
        .transpose()?;
    let limit = q.limit.unwrap_or(50);
    if !(1..=500).contains(&limit) {
        return Err(ApiError::invalid("limit", "`limit` must be in 1..=500"));
    }
    let offset = q.offset.unwrap_or(0);
    let (rows, total) = state
        .store()
        .call(move |s| s.list_runs(status, limit, offset))
        .await
        .map_err(|e| ApiError::internal("listing runs", e))?;
    let runs = rows
        .into_iter()
        .map(|r| {
            let progress = state.manager().progress(&r.id);
            RunView::from_row(r, false, progress)
        })
        .collect();
    Ok(Json(RunList {
        runs,
        total,
        limit,
        offset,
    }))
}

/// The run's stored road (JSON), if it has one.
async fn load_road(state: &AppState, id: &str) -> Result<Option<serde_json::Value>, ApiError> {
    let lookup = id.to_string();
    state
        .store()
        .call(move |s| s.road(&lookup))
        .await
        .map_err(|e| ApiError::internal("reading a run's road", e))
}

async fn load_run(state: &AppState, id: String) -> Result<RunRow, ApiError> {
    let lookup = id.clone();
    state
        .store()
        .call(move |s| s.get_run(&lookup))
        .await
        .map_err(|e| ApiError::internal("reading a run", e))?
        .ok_or_else(|| ApiError::not_found(format!("no run `{id}`")))
}

/// A run: status, request, exact parameters, summary, error, progress.
#[utoipa::path(get, path = "/api/runs/{id}", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "the run", body = RunView),
        (status = 404, description = "no such run", body = ErrorBody)))]
async fn get_run(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<RunView>, ApiError> {
    let row = load_run(&state, id).await?;
    let progress = state.manager().progress(&row.id);
    let mut view = RunView::from_row(row, true, progress);
    view.road = load_road(&state, &view.id).await?;
    Ok(Json(view))
}

/// `DELETE /api/runs/{id}`.
#[derive(Serialize, utoipa::ToSchema)]
pub struct CancelView {
    /// The run's id.
    pub id: String,
    /// `cancelled` (it was queued) or `cancelling` (it stops at its next step).
    pub status: &'static str,
}

/// Cancel a queued or running run.
#[utoipa::path(delete, path = "/api/runs/{id}", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "the queued run is cancelled", body = CancelView),
        (status = 202, description = "the running run will stop at its next step", body = CancelView),
        (status = 404, description = "no such run", body = ErrorBody),
        (status = 409, description = "the run has already finished", body = ErrorBody)))]
async fn cancel_run(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    match state.manager().cancel(&id).await? {
        Some(Cancel::Cancelled) => Ok((
            StatusCode::OK,
            Json(CancelView {
                id,
                status: "cancelled",
            }),
        )
            .into_response()),
        Some(Cancel::Requested) => Ok((
            StatusCode::ACCEPTED,
            Json(CancelView {
                id,
                status: "cancelling",
            }),
        )
            .into_response()),
        None => {
            let row = load_run(&state, id).await?;
            Err(ApiError::conflict(format!(
                "run `{}` has already finished ({})",
                row.id,
                row.status.as_str()
            )))
        }
    }
}

/// Why a run has no trace or FCD export to give, as a 404: `trace_not_kept` when it is
/// never to be stored (a sweep's run that keeps its summary only), `not_found` otherwise
/// (no such run, or not yet). A 404 rather than a 410: there is no such resource, and
/// never was; the code tells the two apart.
async fn not_stored(state: &AppState, id: String, what: &str) -> ApiError {
    match load_run(state, id).await {
        Err(e) => e,
        Ok(row) if !row.keep_trace => ApiError::new(
            StatusCode::NOT_FOUND,
            "trace_not_kept",
            format!(
                "run `{}` keeps its summary only (its sweep has `keep_traces: false`): \
                 its {what} is not stored",
                row.id
            ),
        ),
        Ok(row) => ApiError::not_found(format!(
            "run `{}` has no {what} ({})",
            row.id,
            row.status.as_str()
        )),
    }
}

/// A stored body as a stream of chunks: a blocking thread decompresses it
/// [`TRACE_CHUNK_BYTES`] at a time into a channel of two chunks, so the server never holds
/// the whole decoded body, and no lock is held while it is sent (the store's reader lock
/// was released once the compressed blob was read). A client that goes away ends it.
fn chunked(
    mut reader: Box<dyn std::io::Read + Send>,
) -> impl Stream<Item = Result<axum::body::Bytes, std::io::Error>> {
    let (tx, rx) = tokio::sync::mpsc::channel(2);
    tokio::task::spawn_blocking(move || loop {
        let mut chunk = vec![0; TRACE_CHUNK_BYTES];
        let mut filled = 0;
        while filled < chunk.len() {
            match reader.read(&mut chunk[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    tracing::error!(error = %e, "decompressing a stored body");
                    let _ = tx.blocking_send(Err(e));
                    return;
                }
            }
        }
        if filled == 0 {
            return;
        }
        chunk.truncate(filled);
        if tx
            .blocking_send(Ok(axum::body::Bytes::from(chunk)))
            .is_err()
        {
            return;
        }
    });
    stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|c| (c, rx)) })
}

/// A run's trace: one record per 0.05 s step (`lcsim::run::TraceStep`), streamed.
#[utoipa::path(get, path = "/api/runs/{id}/trace", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "a JSON array of trace steps", content_type = "application/json", body = [Object]),
        (status = 404, description = "no such run, or it has no trace (yet): `not_found`; or the run keeps its summary only (a sweep without `keep_traces`) and its trace is not stored: `trace_not_kept`", body = ErrorBody)))]
async fn get_trace(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    stream_trace(&state, id, None).await
}

/// The stored trace of a run's ego (`None`: the run's own, its main ego's), streamed.
async fn stream_trace(
    state: &AppState,
    id: String,
    ego: Option<String>,
) -> Result<Response, ApiError> {
    let (lookup, wanted) = (id.clone(), ego.clone());
    let body = state
        .store()
        .call(move |s| match &wanted {
            None => s.trace_body(&lookup),
            Some(ego) => s.ego_trace_body(&lookup, ego),
        })
        .await
        .map_err(|e| ApiError::internal("reading a trace", e))?;
    let Some(body) = body else {
        return Err(match ego {
            None => not_stored(state, id, "trace").await,
            Some(ego) => ego_not_stored(state, id, &ego).await,
        });
    };
    let reader = body
        .reader()
        .map_err(|e| ApiError::internal("reading a trace", e))?;
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        axum::body::Body::from_stream(chunked(reader)),
    )
        .into_response())
}

/// A run's egos, or 404 when there is no such run.
async fn load_egos(state: &AppState, id: String) -> Result<(RunRow, Vec<EgoView>), ApiError> {
    let row = load_run(state, id).await?;
    let lookup = row.id.clone();
    let egos = state
        .store()
        .call(move |s| s.egos(&lookup))
        .await
        .map_err(|e| ApiError::internal("reading a run's egos", e))?;
    Ok((row, egos.into_iter().map(EgoView::from).collect()))
}

/// Why an ego of a run has no trace to give, as a 404 that names what is missing: the run
/// (`not_found`), the ego among the run's egos (`not_found`, listing them), or its trace
/// (`trace_not_kept` for a summaries-only run, `not_found` otherwise).
async fn ego_not_stored(state: &AppState, id: String, ego: &str) -> ApiError {
    let (row, egos) = match load_egos(state, id).await {
        Ok(found) => found,
        Err(e) => return e,
    };
    if !egos.iter().any(|e| e.id == ego) {
        let known: Vec<&str> = egos.iter().map(|e| e.id.as_str()).collect();
        let known = if known.is_empty() {
            format!("it has none ({})", row.status.as_str())
        } else {
            format!("its egos: {}", known.join(", "))
        };
        return ApiError::not_found(format!("run `{}` has no ego `{ego}`; {known}", row.id));
    }
    if !row.keep_trace {
        return ApiError::new(
            StatusCode::NOT_FOUND,
            "trace_not_kept",
            format!(
                "run `{}` keeps its summary only (its sweep has `keep_traces: false`): \
                 the trace of its ego `{ego}` is not stored",
                row.id
            ),
        );
    }
    ApiError::not_found(format!(
        "run `{}` has no trace of its ego `{ego}` ({})",
        row.id,
        row.status.as_str()
    ))
}

/// The trace of a run's ego (`None`: the run's own), parsed; 404 when the run, the ego or
/// its trace is not there.
async fn load_trace(
    state: &AppState,
    id: &str,
    ego: Option<&str>,
) -> Result<Vec<TraceStep>, ApiError> {
    let (lookup, wanted) = (id.to_string(), ego.map(String::from));
    let trace = state
        .store()
        .call(move |s| {
            let bytes = match &wanted {
                None => s.trace(&lookup)?,
                Some(ego) => s.ego_trace(&lookup, ego)?,
            };
            bytes
                .map(|bytes| serde_json::from_slice::<Vec<TraceStep>>(&bytes))
                .transpose()
                .map_err(Into::into)
        })
        .await
        .map_err(|e| ApiError::internal("reading a trace", e))?;
    match (trace, ego) {
        (Some(t), _) => Ok(t),
        (None, Some(ego)) => Err(ego_not_stored(state, id.to_string(), ego).await),
        (None, None) => {
            let row = load_run(state, id.to_string()).await?;
            Err(ApiError::not_found(format!(
                "run `{}` has no trace ({})",
                row.id,
                row.status.as_str()
            )))
        }
    }
}

/// Named quantities of a run's trace as time series, downsampled to at most `max_points`
/// samples (the first and last step always among them): what a plot draws.
#[utoipa::path(get, path = "/api/runs/{id}/series", tag = "runs",
    params(("id" = String, Path, description = "run id"), SeriesQuery),
    responses(
        (status = 200, description = "the series", body = SeriesView),
        (status = 404, description = "no such run, or it has no trace (yet)", body = ErrorBody),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn get_series(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<SeriesQuery>,
) -> Result<Json<SeriesView>, ApiError> {
    series_of(&state, id, None, q).await
}

/// The series of a run's ego (`None`: the run's own).
async fn series_of(
    state: &AppState,
    id: String,
    ego: Option<String>,
    q: SeriesQuery,
) -> Result<Json<SeriesView>, ApiError> {
    // Check the query before reading the trace: a bad query is 422 for any run.
    q.field_names()?;
    q.max_points()?;
    let trace = load_trace(state, &id, ego.as_deref()).await?;
    let mut view = q.view(id, &trace)?;
    view.ego = ego;
    Ok(Json(view))
}

/// The trace steps of a time window (`from <= t <= to`), at most `limit` of them: what the
/// replay shows around its time slider.
#[utoipa::path(get, path = "/api/runs/{id}/frames", tag = "runs",
    params(("id" = String, Path, description = "run id"), FramesQuery),
    responses(
        (status = 200, description = "the window's steps", body = FramesView),
        (status = 404, description = "no such run, or it has no trace (yet)", body = ErrorBody),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn get_frames(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<FramesQuery>,
) -> Result<Json<FramesView>, ApiError> {
    frames_of(&state, id, None, q).await
}

/// The frames of a run's ego (`None`: the run's own), on the run's road.
async fn frames_of(
    state: &AppState,
    id: String,
    ego: Option<String>,
    q: FramesQuery,
) -> Result<Json<FramesView>, ApiError> {
    q.view(id.clone(), &[], None)?;
    let trace = load_trace(state, &id, ego.as_deref()).await?;
    let road = load_road(state, &id)
        .await?
        .map(serde_json::from_value::<RoadLayout>)
        .transpose()
        .map_err(|e| ApiError::internal("reading a run's road", e))?;
    let mut view = q.view(id, &trace, road.as_ref())?;
    view.ego = ego;
    Ok(Json(view))
}

/// The egos of a run: its main ego and every fleet ego lcsim drove besides it, each with
/// its driver, how its record ended, its summary and the last rho_e it reported.
#[utoipa::path(get, path = "/api/runs/{id}/egos", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "the run's egos (none before it has finished)", body = EgoList),
        (status = 404, description = "no such run: `not_found`", body = ErrorBody)))]
async fn list_egos(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<EgoList>, ApiError> {
    let (row, egos) = load_egos(&state, id).await?;
    Ok(Json(EgoList {
        id: row.id,
        status: row.status,
        egos,
    }))
}

/// The trace of one of a run's egos, as `GET /api/runs/{id}/trace` gives the run's own
/// (for its main ego, the same trace), streamed.
#[utoipa::path(get, path = "/api/runs/{id}/egos/{ego}/trace", tag = "runs",
    params(("id" = String, Path, description = "run id"),
           ("ego" = String, Path, description = "the ego's vehicle id, as `/egos` lists it")),
    responses(
        (status = 200, description = "a JSON array of the ego's trace steps", content_type = "application/json", body = [Object]),
        (status = 404, description = "no such run, no such ego of the run, or no trace of it (yet): `not_found`; or the run keeps its summary only: `trace_not_kept`", body = ErrorBody)))]
async fn get_ego_trace(
    State(state): State<AppState>,
    Path((id, ego)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    stream_trace(&state, id, Some(ego)).await
}

/// An ego's quantities as time series, as `GET /api/runs/{id}/series` gives the run's own.
#[utoipa::path(get, path = "/api/runs/{id}/egos/{ego}/series", tag = "runs",
    params(("id" = String, Path, description = "run id"),
           ("ego" = String, Path, description = "the ego's vehicle id, as `/egos` lists it"),
           SeriesQuery),
    responses(
        (status = 200, description = "the ego's series", body = SeriesView),
        (status = 404, description = "no such run, no such ego of the run, or no trace of it (yet): `not_found`; or the run keeps its summary only: `trace_not_kept`", body = ErrorBody),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn get_ego_series(
    State(state): State<AppState>,
    Path((id, ego)): Path<(String, String)>,
    ApiQuery(q): ApiQuery<SeriesQuery>,
) -> Result<Json<SeriesView>, ApiError> {
    series_of(&state, id, Some(ego), q).await
}

/// An ego's trace steps of a time window, as `GET /api/runs/{id}/frames` gives the run's
/// own (on the run's road).
#[utoipa::path(get, path = "/api/runs/{id}/egos/{ego}/frames", tag = "runs",
    params(("id" = String, Path, description = "run id"),
           ("ego" = String, Path, description = "the ego's vehicle id, as `/egos` lists it"),
           FramesQuery),
    responses(
        (status = 200, description = "the window's steps of the ego", body = FramesView),
        (status = 404, description = "no such run, no such ego of the run, or no trace of it (yet): `not_found`; or the run keeps its summary only: `trace_not_kept`", body = ErrorBody),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn get_ego_frames(
    State(state): State<AppState>,
    Path((id, ego)): Path<(String, String)>,
    ApiQuery(q): ApiQuery<FramesQuery>,
) -> Result<Json<FramesView>, ApiError> {
    frames_of(&state, id, Some(ego), q).await
}

/// One file SUMO wrote for a run's scenario (a detector's or an edge data's output).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct OutputEntry {
    /// Its name (`GET /api/runs/{id}/outputs/{name}`).
    pub name: String,
    /// Its size (bytes).
    pub bytes: u64,
}

/// The outputs a run's scenario asked SUMO for.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct OutputList {
    /// By name; empty when the scenario's additional files ask for none.
    pub outputs: Vec<OutputEntry>,
}

/// The files SUMO wrote for a run's scenario (detectors, edge data), redirected by lcsim
/// into the run's own directory and kept with the run.
#[utoipa::path(get, path = "/api/runs/{id}/outputs", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "the run's scenario outputs", body = OutputList),
        (status = 404, description = "no such run: `not_found`", body = ErrorBody)))]
async fn list_outputs(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<OutputList>, ApiError> {
    let row = load_run(&state, id).await?;
    let lookup = row.id.clone();
    let outputs = state
        .store()
        .call(move |s| s.outputs(&lookup))
        .await
        .map_err(|e| ApiError::internal("listing a run's outputs", e))?;
    Ok(Json(OutputList {
        outputs: outputs
            .into_iter()
            .map(|(name, bytes)| OutputEntry { name, bytes })
            .collect(),
    }))
}

/// One file SUMO wrote for a run's scenario, as SUMO wrote it.
#[utoipa::path(get, path = "/api/runs/{id}/outputs/{name}", tag = "runs",
    params(("id" = String, Path, description = "run id"),
           ("name" = String, Path, description = "the output's name, as `/outputs` lists it")),
    responses(
        (status = 200, description = "SUMO's XML output", content_type = "application/xml", body = String),
        (status = 404, description = "no such run, or no output of that name: `not_found`", body = ErrorBody)))]
async fn get_output(
    State(state): State<AppState>,
    Path((id, name)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let row = load_run(&state, id).await?;
    let (lookup, wanted) = (row.id.clone(), name.clone());
    let xml = state
        .store()
        .call(move |s| s.output(&lookup, &wanted))
        .await
        .map_err(|e| ApiError::internal("reading a run's output", e))?;
    match xml {
        Some(xml) => Ok((
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/xml"),
            )],
            xml,
        )
            .into_response()),
        None => Err(ApiError::not_found(format!(
            "run `{}` has no output `{name}`",
            row.id
        ))),
    }
}

/// A run's SUMO floating-car data (FCD) export.
#[utoipa::path(get, path = "/api/runs/{id}/fcd", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "SUMO FCD XML", content_type = "application/xml", body = String),
        (status = 404, description = "no such run, or it has no FCD: `not_found`; or the run keeps its summary only (a sweep without `keep_traces`) and its FCD is not stored: `trace_not_kept`", body = ErrorBody)))]
async fn get_fcd(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let lookup = id.clone();
    let xml = state
        .store()
        .call(move |s| s.fcd(&lookup))
        .await
        .map_err(|e| ApiError::internal("reading an FCD export", e))?;
    match xml {
        Some(xml) => Ok((
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/xml"),
            )],
            xml,
        )
            .into_response()),
        None => Err(not_stored(&state, id, "FCD export").await),
    }
}

fn final_of(row: &RunRow) -> FinalEvent {
    FinalEvent {
        id: row.id.clone(),
        status: row.status,
        summary: row.summary.clone(),
        error: row.error.clone(),
    }
}

fn status_event(f: &FinalEvent) -> Event {
    Event::default()
        .event("status")
        .json_data(f)
        .unwrap_or_else(|_| Event::default().event("status").data("{}"))
}

/// Server-sent events: `progress` events ({step, t, lc_intention, lc_safety, decision},
/// at most 10 a second), then one `status` event with the final state. A client that
/// connects after the end gets the `status` event at once.
#[utoipa::path(get, path = "/api/runs/{id}/events", tag = "runs",
    params(("id" = String, Path, description = "run id")),
    responses(
        (status = 200, description = "an event stream; each event as `EventStreamEvent`", content_type = "text/event-stream", body = EventStreamEvent),
        (status = 404, description = "no such run", body = ErrorBody)))]
async fn run_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, ApiError> {
    enum Follow {
        Live(tokio::sync::watch::Receiver<super::manager::LiveState>),
        Done(FinalEvent),
    }
    let follow = match state.manager().subscribe(&id) {
        Some(rx) => Follow::Live(rx),
        None => {
            let row = load_run(&state, id.clone()).await?;
            if row.status.is_final() {
                Follow::Done(final_of(&row))
            } else {
                // Between the store's update and the live state's removal: look again.
                match state.manager().subscribe(&id) {
                    Some(rx) => Follow::Live(rx),
                    None => Follow::Done(final_of(&load_run(&state, id.clone()).await?)),
                }
            }
        }
    };
    struct Cursor {
        follow: Option<Follow>,
        last_step: Option<usize>,
        last_emit: Option<Instant>,
        state: AppState,
        id: String,
    }
    let cursor = Cursor {
        follow: Some(follow),
        last_step: None,
        last_emit: None,
        state,
        id,
    };
    let events = stream::unfold(cursor, |mut c| async move {
        loop {
            match c.follow.take()? {
                Follow::Done(f) => return Some((Ok(status_event(&f)), c)),
                Follow::Live(mut rx) => {
                    let (progress, done) = {
                        let s = rx.borrow_and_update();
                        (s.progress.clone(), s.done.clone())
                    };
                    if let Some(f) = done {
                        return Some((Ok(status_event(&f)), c));
                    }
                    if let Some(p) = progress.filter(|p| Some(p.step) != c.last_step) {
                        if let Some(wait) = c
                            .last_emit
                            .map(|t| EVENTS_MIN_INTERVAL.saturating_sub(t.elapsed()))
                            .filter(|w| !w.is_zero())
                        {
                            // Too soon: wait, then send the latest progress instead.
                            tokio::time::sleep(wait).await;
                            c.follow = Some(Follow::Live(rx));
                            c.last_emit = None;
                            continue;
                        }
                        c.last_step = Some(p.step);
                        c.last_emit = Some(Instant::now());
                        c.follow = Some(Follow::Live(rx));
                        let event = Event::default()
                            .event("progress")
                            .json_data(&p)
                            .unwrap_or_else(|_| Event::default().event("progress").data("{}"));
                        return Some((Ok(event), c));
                    }
                    if rx.changed().await.is_ok() {
                        c.follow = Some(Follow::Live(rx));
                    } else {
                        // The run ended without a word here: the store has the last one.
                        let lookup = c.id.clone();
                        let row = c.state.store().call(move |s| s.get_run(&lookup)).await;
                        let f = match row {
                            Ok(Some(row)) => final_of(&row),
                            _ => FinalEvent {
                                id: c.id.clone(),
                                status: RunStatus::Failed,
                                summary: None,
                                error: Some("the run's state was lost".into()),
                            },
                        };
                        c.follow = Some(Follow::Done(f));
                    }
                }
            }
        }
    });
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}

/// Queue every combination of scenarios x controllers x aggressiveness x seeds, all or
/// none.
#[utoipa::path(post, path = "/api/sweeps", tag = "sweeps", request_body = SweepRequest,
    responses(
        (status = 202, description = "queued", body = Accepted),
        (status = 400, description = "not JSON", body = ErrorBody),
        (status = 415, description = "not `application/json`", body = ErrorBody),
        (status = 422, description = "a field is wrong, or the sweep is too large", body = ErrorBody),
        (status = 429, description = "the sweep does not fit in the queue; nothing was queued", body = ErrorBody)))]
async fn create_sweep(
    State(state): State<AppState>,
    ApiJson(request): ApiJson<SweepRequest>,
) -> Result<Response, ApiError> {
    let mut runs = Vec::new();
    for run in request.expand()? {
        let valid = run.validate().map_err(|e| sweep_field(e.into()))?;
        state
            .manager()
            .executor()
            .validate(&valid)
            .map_err(|e| sweep_field(e.into()))?;
        let row = NewRun {
            id: new_id("r"),
            request: run.stored(),
            params: serde_json::to_value(&valid.spec.params)
                .map_err(|e| ApiError::internal("serialising params", e))?,
            keep_trace: request.keep_traces,
        };
        runs.push(Submission {
            row,
            run: valid,
            sweep_request: Some(run),
        });
    }
    let id = new_id("s");
    let ids: Vec<String> = runs.iter().map(|s| s.row.id.clone()).collect();
    let mut stored = serde_json::to_value(&request).unwrap_or_default();
    if let (Some(files), Some(slot)) = (&request.sumocfg, stored.get_mut("sumocfg")) {
        *slot = files.sizes();
    }
    state
        .manager()
        .submit(runs, Some((id.clone(), stored)))
        .await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(Accepted {
            id,
            status: RunStatus::Queued.as_str().into(),
            runs: Some(ids),
        }),
    )
        .into_response())
}

/// Sweeps, newest first, with their progress counts.
#[utoipa::path(get, path = "/api/sweeps", tag = "sweeps", params(SweepListQuery),
    responses(
        (status = 200, description = "a page of sweeps", body = SweepList),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn list_sweeps(
    State(state): State<AppState>,
    ApiQuery(q): ApiQuery<SweepListQuery>,
) -> Result<Json<SweepList>, ApiError> {
    let limit = q.limit.unwrap_or(50);
    if !(1..=500).contains(&limit) {
        return Err(ApiError::invalid("limit", "`limit` must be in 1..=500"));
    }
    let offset = q.offset.unwrap_or(0);
    let (rows, total) = state
        .store()
        .call(move |s| s.list_sweeps(limit, offset))
        .await
        .map_err(|e| ApiError::internal("listing sweeps", e))?;
    Ok(Json(SweepList {
        sweeps: rows.into_iter().map(SweepItem::of).collect(),
        total,
        limit,
        offset,
    }))
}

/// A sweep: progress counts, a table of per-run summaries, aggregates; with `ego`, of that
/// ego's record in each run.
#[utoipa::path(get, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = String, Path, description = "sweep id"), SweepQuery),
    responses(
        (status = 200, description = "the sweep", body = SweepView),
        (status = 404, description = "no such sweep", body = ErrorBody),
        (status = 422, description = "a bad query parameter", body = ErrorBody)))]
async fn get_sweep(
    State(state): State<AppState>,
    Path(id): Path<String>,
    ApiQuery(q): ApiQuery<SweepQuery>,
) -> Result<Json<SweepView>, ApiError> {
    if let Some(ego) = &q.ego {
        crate::world::check_id("ego", ego)?;
    }
    let (sweep, runs) = load_sweep(&state, id).await?;
    let ego = match q.ego {
        None => None,
        Some(ego) => {
            let (sweep_id, wanted) = (sweep.id.clone(), ego.clone());
            let found = state
                .store()
                .call(move |s| s.sweep_egos(&sweep_id, &wanted))
                .await
                .map_err(|e| ApiError::internal("reading a sweep's egos", e))?;
            Some((ego, found))
        }
    };
    Ok(Json(SweepView::build(sweep, runs, ego)))
}

/// A stored sweep and its runs, or 404.
async fn load_sweep(state: &AppState, id: String) -> Result<(SweepRecord, Vec<RunRow>), ApiError> {
    let lookup = id.clone();
    let found = state
        .store()
        .call(move |s| s.get_sweep(&lookup))
        .await
        .map_err(|e| ApiError::internal("reading a sweep", e))?;
    found.ok_or_else(|| ApiError::not_found(format!("no sweep `{id}`")))
}

/// `DELETE /api/sweeps/{id}`: what became of the sweep's runs.
#[derive(Serialize, utoipa::ToSchema)]
pub struct SweepCancelView {
    /// The sweep's id.
    pub id: String,
    /// Runs that were queued and are now `cancelled`.
    pub cancelled: usize,
    /// Runs that were running and stop at their next step (on Ray: their tasks are
    /// cancelled on the cluster).
    pub cancelling: usize,
    /// Runs that had already finished, left as they were.
    pub finished: usize,
}

/// Cancel every queued or running run of a sweep (its finished runs stay as they are).
/// Cancelling a sweep twice is harmless: the second time there is nothing left to stop.
#[utoipa::path(delete, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = String, Path, description = "sweep id")),
    responses(
        (status = 200, description = "what became of the sweep's runs", body = SweepCancelView),
        (status = 404, description = "no such sweep", body = ErrorBody)))]
async fn cancel_sweep(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<SweepCancelView>, ApiError> {
    let (_, runs) = load_sweep(&state, id.clone()).await?;
    let mut view = SweepCancelView {
        id,
        cancelled: 0,
        cancelling: 0,
        finished: 0,
    };
    // The newest first: the queue's tail is the furthest from a slot, so fewer of the
    // runs start while the rest are being cancelled.
    for run in runs.iter().rev() {
        match state.manager().cancel(&run.id).await? {
            Some(Cancel::Cancelled) => view.cancelled += 1,
            Some(Cancel::Requested) => view.cancelling += 1,
            None => view.finished += 1,
        }
    }
    Ok(Json(view))
}

/// One server-sent event of `GET /api/runs/{id}/events`, as OpenAPI 3.1 describes an
/// event stream (the schema of each event): `event` names it, `data` is its JSON text.
/// Its real schema is [`sse_event_schema`] (a `progress` event carries a `Progress`, the
/// `status` event a `FinalEvent`); this type only gives it a name in the document.
pub struct EventStreamEvent;

impl utoipa::PartialSchema for EventStreamEvent {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        sse_event_schema().into()
    }
}

impl utoipa::ToSchema for EventStreamEvent {
    fn schemas(
        schemas: &mut Vec<(
            String,
            utoipa::openapi::RefOr<utoipa::openapi::schema::Schema>,
        )>,
    ) {
        use utoipa::PartialSchema;
        schemas.push(("Progress".into(), crate::record::Progress::schema()));
        schemas.push(("FinalEvent".into(), FinalEvent::schema()));
        <crate::record::Progress as utoipa::ToSchema>::schemas(schemas);
        <FinalEvent as utoipa::ToSchema>::schemas(schemas);
    }
}

/// The schema of one event: `{event: "progress", data: <Progress as JSON>}` or
/// `{event: "status", data: <FinalEvent as JSON>}` (`contentMediaType`/`contentSchema`
/// say what the `data` text holds, so a client can check it).
fn sse_event_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Type};
    let event = |name: &str, payload: &str| {
        let mut data = ObjectBuilder::new()
            .schema_type(Type::String)
            .content_media_type("application/json")
            .build();
        data.extensions.get_or_insert_with(Default::default).insert(
            "contentSchema".into(),
            serde_json::json!({ "$ref": format!("#/components/schemas/{payload}") }),
        );
        ObjectBuilder::new()
            .property(
                "event",
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some([name])),
            )
            .required("event")
            .property("data", data)
            .required("data")
    };
    OneOfBuilder::new()
        .item(event("progress", "Progress"))
        .item(event("status", "FinalEvent"))
        .build()
        .into()
}

/// States the request bodies' cross-field rules: each body's schema becomes `allOf` its
/// fields' schema and the rules the server checks across fields.
struct CrossFieldRules;

impl utoipa::Modify for CrossFieldRules {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::schema::{AllOfBuilder, Schema};
        use utoipa::openapi::RefOr;
        let Some(components) = openapi.components.as_mut() else {
            return;
        };
        for (name, rules) in [
            ("RunRequest", crate::run::run_request_rules()),
            ("SweepRequest", super::api::sweep_request_rules()),
        ] {
            if let Some(RefOr::T(schema)) = components.schemas.remove(name) {
                let mut all = AllOfBuilder::new().item(schema.clone());
                for rule in rules {
                    all = all.item(rule);
                }
                let description = match &schema {
                    Schema::Object(o) => o.description.clone(),
                    _ => None,
                };
                components
                    .schemas
                    .insert(name.into(), RefOr::T(all.description(description).into()));
            }
        }
    }
}

struct BearerScheme;

impl utoipa::Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
        // Both refusals answer an `ErrorBody`.
        let error_body = || {
            utoipa::openapi::ContentBuilder::new()
                .schema(Some(utoipa::openapi::Ref::from_schema_name("ErrorBody")))
                .build()
        };
        // `guard::check_access` answers 401 on every operation that needs the token (all but
        // those that opt out with `security(())`): say so on each of them.
        let unauthorized = utoipa::openapi::ResponseBuilder::new()
            .description("the server has a token and the request does not carry it")
            .header(
                "WWW-Authenticate",
                utoipa::openapi::HeaderBuilder::new()
                    .schema(utoipa::openapi::schema::Object::with_type(
                        utoipa::openapi::schema::Type::String,
                    ))
                    .build(),
            )
            .content("application/json", error_body())
            .build();
        // `guard::check_access` answers 403 on every operation: a Host the server does not
        // answer to (loopback without a token), or a state change from another page.
        let forbidden = utoipa::openapi::ResponseBuilder::new()
            .description(
                "refused before the handler: on loopback without a token the Host header must \
                 be localhost, 127.0.0.1, [::1] or an --allowed-host (against DNS rebinding), \
                 and a POST or DELETE that carries an Origin must come from the server's own \
                 page or an --allowed-host (against other web pages); no CORS headers are sent",
            )
            .content("application/json", error_body())
            .build();
        for item in openapi.paths.paths.values_mut() {
            for op in [
                &mut item.get,
                &mut item.post,
                &mut item.delete,
                &mut item.put,
                &mut item.patch,
            ]
            .into_iter()
            .flatten()
            {
                op.responses
                    .responses
                    .insert("403".into(), forbidden.clone().into());
                let open = op
                    .security
                    .as_ref()
                    .is_some_and(|s| s.iter().any(|r| r == &Default::default()));
                if !open {
                    op.responses
                        .responses
                        .insert("401".into(), unauthorized.clone().into());
                }
            }
        }
    }
}

/// The OpenAPI 3 document, generated from the handlers' annotations.
#[derive(OpenApi)]
#[openapi(
    info(title = "lcsim", description = "Co-simulation server for safe and personalised autonomous lane changes"),
    paths(health, openapi_json, list_scenarios, create_run, list_runs, get_run, cancel_run,
          get_trace, get_series, get_frames, list_egos, get_ego_trace, get_ego_series,
          get_ego_frames, get_fcd, list_outputs, get_output, run_events, create_sweep, list_sweeps,
          get_sweep, cancel_sweep),
    components(schemas(EventStreamEvent)),
    modifiers(&BearerScheme, &CrossFieldRules),
    security(("bearer" = [])),
)]
pub struct ApiDoc;
