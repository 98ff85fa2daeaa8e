//! `lcsim sweep REQUEST.json`: a sweep from the command line, the same body as
//! `POST /api/sweeps` (every combination of scenarios, controllers, aggressiveness and
//! seeds), on this machine's worker pool or on a Ray cluster (`--engine ray`). Writes
//! `OUT/sweep.json`, the view `GET /api/sweeps/{id}` gives of the same sweep (counts, one
//! row per run in the sweep's order, aggregates), and with `keep_traces` every run's
//! `result.json` under `OUT/runs/`.
//!
//! Both engines execute each run with the server's own executor (`LcsimExecutor`; on Ray,
//! inside `lcsim batch --runs` on a node), so a run's summary is the one the server would
//! store for it, whichever engine ran it.

use super::common::{read_input, CliError};
use super::report::{EngineArgs, MatrixProgress};
use lcsim::engine::RunFailure;
use lcsim::run::{Run, RunJob, RunRequest};
use lcsim::server::api::{SweepRequest, SweepView};
use lcsim::server::store::{epoch_ms, now_ms, RunRow, SweepRecord};
use lcsim::server::RunStatus;
use std::path::PathBuf;
use std::sync::Mutex;

/// `lcsim sweep`'s flags.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The sweep: a JSON file holding the body of `POST /api/sweeps` (`-`: stdin).
    #[arg(value_name = "REQUEST.json")]
    pub request: PathBuf,
    /// Where to write sweep.json (and runs/ with `keep_traces`).
    #[arg(long, default_value = "sweep", value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub engine: EngineArgs,
}

pub fn run(args: SweepArgs) -> Result<(), CliError> {
    let engine = args.engine.engine()?;
    let text = read_input(&args.request, "")?;
    let request: SweepRequest = serde_json::from_slice(&text)
        .map_err(|e| CliError::Usage(format!("{}: {e}", args.request.display())))?;
    let requests = request
        .expand()
        .map_err(|e| CliError::Usage(format!("{}: {}", args.request.display(), e.message)))?;
    let runs = requests
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut run = r
                .validate()
                .map_err(|e| CliError::Usage(format!("run {i}: {}: {}", e.field, e.message)))?;
            // Without its trace a run keeps no FCD either.
            run.spec.fcd_export = lcsim::world::FcdExport::kept_if(request.keep_traces);
            Ok(run)
        })
        .collect::<Result<Vec<Run>, CliError>>()?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", args.out.display())))?;

    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let created = now_ms();
    let progress = MatrixProgress::new(runs.len());
    let rows: Vec<Mutex<Option<RunRow>>> = runs.iter().map(|_| Mutex::new(None)).collect();
    let results = args.out.join("runs");
    if request.keep_traces {
        std::fs::create_dir_all(&results)
            .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", results.display())))?;
    }
    let jobs: Vec<RunJob> = requests
        .iter()
        .map(|r| RunJob {
            request: r.clone(),
            keep_trace: request.keep_traces,
        })
        .collect();
    let failure = Mutex::new(None);
    lcsim::engine::sweep::run_jobs(
        &engine,
        &jobs,
        &runs,
        scratch.path(),
        &|i, started, outcome| {
            let (run, req) = (&runs[i], &requests[i]);
            let started = epoch_ms(started);
            let row = match outcome {
                Ok(outcome) => {
                    if request.keep_traces {
                        let written = serde_json::to_vec(&outcome.result)
                            .map_err(|e| e.to_string())
                            .and_then(|t| {
                                std::fs::write(results.join(format!("{}.json", row_id(i))), t)
                                    .map_err(|e| e.to_string())
                            });
                        if let Err(e) = written {
                            failure
                                .lock()
                                .unwrap_or_else(|p| p.into_inner())
                                .get_or_insert(e);
                        }
                    }
                    let failure = outcome.result.failure.as_ref();
                    let failure = failure.map(|f| format!("the run failed {f}"));
                    row(
                        i,
                        req,
                        run,
                        created,
                        started,
                        Ok((
                            &outcome.result.summary,
                            failure,
                            outcome.result.traffic.as_ref(),
                        )),
                    )
                }
                Err(e) => row(i, req, run, created, started, Err(e)),
            };
            *rows[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(row);
            progress.tick();
        },
    )?;
    let wall = progress.finish();
    if let Some(e) = failure.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(CliError::Usage(format!(
            "writing {}: {e}",
            results.display()
        )));
    }
    let rows: Vec<RunRow> = rows
        .into_iter()
        .filter_map(|r| r.into_inner().unwrap_or_else(|p| p.into_inner()))
        .collect();
    let view = SweepView::build(
        SweepRecord {
            id: "cli".into(),
            request: serde_json::to_value(&request).unwrap_or_default(),
            created_ms: created,
        },
        rows,
        None,
    );
    let json = serde_json::to_vec_pretty(&view).map_err(|e| CliError::Internal(e.to_string()))?;
    let path = args.out.join("sweep.json");
    std::fs::write(&path, json)
        .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))?;
    let failed = view.total - view.aggregates.succeeded;
    println!(
        "{} runs in {wall:.0} s ({:.0} runs/min): {} succeeded, {failed} did not, {} lane \
         changes, {} collisions; written {}",
        view.total,
        view.total as f64 / wall.max(1e-9) * 60.0,
        view.aggregates.succeeded,
        view.aggregates.lane_changes,
        view.aggregates.collisions,
        path.display()
    );
    Ok(())
}

/// The id of the sweep's i-th run (its place in the expansion).
fn row_id(i: usize) -> String {
    format!("r{i:05}")
}

/// The row the server would store for the run.
fn row(
    i: usize,
    request: &RunRequest,
    run: &Run,
    created_ms: i64,
    started_ms: i64,
    outcome: Result<
        (
            &lcsim::record::Summary,
            Option<String>,
            Option<&lcsim::record::TrafficMeasures>,
        ),
        RunFailure,
    >,
) -> RunRow {
    let (status, summary, error, traffic) = match outcome {
        Ok((summary, failure, traffic)) => (
            if failure.is_some() {
                RunStatus::Failed
            } else {
                RunStatus::Succeeded
            },
            serde_json::to_value(summary).ok(),
            failure,
            traffic.and_then(|t| serde_json::to_value(t).ok()),
        ),
        Err(RunFailure::Cancelled) => (RunStatus::Cancelled, None, Some("cancelled".into()), None),
        Err(e) => (RunStatus::Failed, None, Some(e.to_string()), None),
    };
    RunRow {
        id: row_id(i),
        sweep_id: Some("cli".into()),
        status,
        request: request.stored(),
        params: serde_json::to_value(&run.spec.params).unwrap_or_default(),
        created_ms,
        started_ms: Some(started_ms),
        finished_ms: Some(now_ms()),
        summary,
        error,
        keep_trace: false,
        traffic,
    }
}
