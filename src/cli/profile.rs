//! `lcsim profile`: where the time of a batch of pooled runs goes, stage by stage, as
//! `lcsim serve` spends it. The runs go through the server's own executor (the SUMO worker
//! pool, `engine::LcsimExecutor`) on as many threads as workers, and each run's record
//! through the server's own serialisation (`server::manager::stored_record`) into a real
//! SQLite store (`server::Store`) in a temporary directory. Per run, from the run's stage
//! times (`result.json`'s `times`, measured inside the worker) and wall clocks around each
//! call here:
//! - SUMO start: loading the scenario into a worker and the warm-up to the takeover;
//! - SUMO steps and the bridge: `simulationStep` and every read and write of the step;
//! - drivers: the decision and the controller of every ego;
//! - the rest of the step loop: trace building, collision checks, progress;
//! - worker to server: the worker's encoding of the outcome, the pipe, decoding here, the
//!   FCD file read and the run directory's removal (the call's wall time less the
//!   worker's own stages);
//! - record: serialising summary, trace, egos and traffic for the store;
//! - store: the row's insert, `running` and `finish` in SQLite.
//!
//! The batch's wall time also holds starting the workers (timed on its own, before the
//! first run) and the time threads wait for each other at its end. Measure with a release
//! build (`cargo run --release -- profile`); the figures are this machine's.

use super::common::CliError;
use lcsim::engine::{for_each_on_threads, worker_pool, LcsimExecutor, RunExecutor};
use lcsim::record::percentile;
use lcsim::run::{RunRequest, WorldKind};
use lcsim::server::manager::stored_record;
use lcsim::server::store::NewRun;
use lcsim::server::Store;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// `lcsim profile`'s flags.
#[derive(Debug, clap::Args)]
pub struct ProfileArgs {
    /// Runs in the batch.
    #[arg(long, default_value_t = 120)]
    pub runs: usize,
    /// SUMO worker processes (and threads handing them runs), as `lcsim serve --workers`.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// The scenario of every run.
    #[arg(long, default_value = "paper-medium")]
    pub scenario: String,
    /// Simulated seconds per run.
    #[arg(long = "duration", default_value_t = 20.0)]
    pub duration_s: f64,
    /// `sumo`, or `kinematic` (the constant-speed world, in-process).
    #[arg(long, value_enum, default_value_t = WorldKind::Sumo)]
    pub world: WorldKind,
    /// Keep only the runs' summaries in the store (as a sweep's `keep_traces: false`).
    #[arg(long)]
    pub summaries_only: bool,
    /// Print the figures as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Where one run's time went (s of a core).
#[derive(Debug, Clone, Copy, Default, Serialize)]
struct RunStages {
    sumo_start: f64,
    world_steps: f64,
    drivers: f64,
    step_rest: f64,
    worker_to_server: f64,
    record: f64,
    store: f64,
    steps: usize,
}

impl RunStages {
    fn total(&self) -> f64 {
        self.sumo_start
            + self.world_steps
            + self.drivers
            + self.step_rest
            + self.worker_to_server
            + self.record
            + self.store
    }
}

/// One stage over the batch.
#[derive(Debug, Clone, Serialize)]
pub struct StageRow {
    /// The stage's name.
    pub stage: &'static str,
    /// Mean over the runs (ms of a core per run).
    pub mean_ms: f64,
    /// Median and 99th percentile over the runs (ms).
    pub p50_ms: f64,
    pub p99_ms: f64,
    /// Share of the runs' summed time (%).
    pub share_pct: f64,
}

/// The batch's figures.
#[derive(Debug, Clone, Serialize)]
pub struct Profile {
    pub scenario: String,
    pub world: String,
    pub runs: usize,
    pub workers: usize,
    pub steps_per_run: f64,
    /// Starting the workers before the first run (s).
    pub workers_start_s: f64,
    /// From the first run's start to the last run's end (s).
    pub batch_wall_s: f64,
    /// Runs per minute over the batch's wall time.
    pub runs_per_min: f64,
    /// The stages, then their sum (`run`).
    pub stages: Vec<StageRow>,
    /// Mean bytes of a run's record handed to the store, before its compression (summary,
    /// trace, road, FCD, traffic, outputs, egos).
    pub record_bytes: f64,
}

fn row(stage: &'static str, values: impl Iterator<Item = f64>, whole: f64) -> StageRow {
    let mut v: Vec<f64> = values.map(|s| s * 1e3).collect();
    v.sort_by(f64::total_cmp);
    let sum: f64 = v.iter().sum();
    // `run` refuses an empty batch, so there is a value to take.
    StageRow {
        stage,
        mean_ms: sum / v.len().max(1) as f64,
        p50_ms: percentile(&v, 0.5),
        p99_ms: percentile(&v, 0.99),
        share_pct: if whole > 0.0 {
            100.0 * sum / whole
        } else {
            0.0
        },
    }
}

fn markdown(p: &Profile) -> String {
    let mut out = format!(
        "{} runs of {} ({} world, {:.0} steps each) on {} workers: {:.1} s, {:.0} runs/min; \
         workers started in {:.2} s before the first run; a record of {:.0} bytes per run\n\n",
        p.runs,
        p.scenario,
        p.world,
        p.steps_per_run,
        p.workers,
        p.batch_wall_s,
        p.runs_per_min,
        p.workers_start_s,
        p.record_bytes,
    );
    out.push_str("| stage | mean (ms of a core per run) | p50 (ms) | p99 (ms) | share |\n");
    out.push_str("| --- | ---: | ---: | ---: | ---: |\n");
    for s in &p.stages {
        out.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.1} % |\n",
            s.stage, s.mean_ms, s.p50_ms, s.p99_ms, s.share_pct
        ));
    }
    out
}

pub fn run(args: ProfileArgs) -> Result<(), CliError> {
    let usage = |m: String| CliError::Usage(m);
    if args.runs == 0 || args.workers == 0 {
        return Err(usage("--runs and --workers must be at least 1".into()));
    }
    let world = args.world;
    let request = RunRequest {
        scenario: Some(args.scenario.clone()),
        world,
        duration_s: args.duration_s,
        ..RunRequest::default()
    };
    let mut run = request
        .validate()
        .map_err(|e| usage(format!("{}: {}", e.field, e.message)))?;
    // As a sweep that keeps no traces: no FCD kept either.
    run.spec.fcd_export = lcsim::world::FcdExport::kept_if(!args.summaries_only);
    let params =
        serde_json::to_value(&run.spec.params).map_err(|e| CliError::Internal(e.to_string()))?;
    let stored_request = request.stored();

    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let store = Mutex::new(
        Store::open(&scratch.path().join("profile.sqlite"))
            .map_err(|e| CliError::Internal(format!("cannot open the store: {e}")))?,
    );
    let started_workers = Instant::now();
    let pool = match world {
        WorldKind::Sumo => {
            let pool = worker_pool(args.workers, scratch.path())
                .map_err(|e| CliError::Internal(e.to_string()))?;
            pool.warm_up(args.workers)
                .map_err(|e| CliError::Internal(format!("cannot start the workers: {e}")))?;
            Some(Arc::new(pool))
        }
        WorldKind::Kinematic => None,
    };
    let workers_start_s = started_workers.elapsed().as_secs_f64();
    let executor = LcsimExecutor::new(pool, scratch.path().to_path_buf());

    let results: Mutex<Vec<Result<(RunStages, usize), String>>> = Mutex::new(Vec::new());
    let never = AtomicBool::new(false);
    let batch = Instant::now();
    for_each_on_threads(args.runs, args.workers, |i| {
        let measured = (|| -> Result<(RunStages, usize), String> {
            let t0 = Instant::now();
            let outcome = executor
                .execute(&run, &mut |_| {}, &never)
                .map_err(|e| e.to_string())?;
            let called = t0.elapsed().as_secs_f64();
            let times = outcome.result.times.unwrap_or_default();
            let t1 = Instant::now();
            let (status, finish) =
                stored_record(&run, outcome, !args.summaries_only).map_err(|e| e.to_string())?;
            let record = t1.elapsed().as_secs_f64();
            let text = |t: &Option<String>| t.as_ref().map_or(0, String::len);
            let bytes = text(&finish.summary)
                + finish.trace.as_ref().map_or(0, Vec::len)
                + text(&finish.road)
                + text(&finish.fcd)
                + text(&finish.traffic)
                + finish
                    .outputs
                    .iter()
                    .map(|(_, xml)| xml.len())
                    .sum::<usize>()
                + finish
                    .egos
                    .iter()
                    .map(|e| e.summary.len() + e.trace.as_ref().map_or(0, Vec::len))
                    .sum::<usize>();
            let t2 = Instant::now();
            {
                let store = store.lock().map_err(|e| e.to_string())?;
                let id = format!("p{i}");
                store
                    .insert_runs(
                        &[NewRun {
                            id: id.clone(),
                            request: stored_request.clone(),
                            params: params.clone(),
                            keep_trace: !args.summaries_only,
                        }],
                        None,
                    )
                    .and_then(|_| store.mark_running(&id))
                    .and_then(|_| store.finish(&id, status, &finish))
                    .map_err(|e| format!("store: {e}"))?;
            }
            let stored = t2.elapsed().as_secs_f64();
            let world_steps = times.world_s;
            let drivers = times.drivers_s;
            Ok((
                RunStages {
                    sumo_start: times.start_s,
                    world_steps,
                    drivers,
                    step_rest: (times.steps_s - world_steps - drivers).max(0.0),
                    worker_to_server: (called - times.start_s - times.steps_s).max(0.0),
                    record,
                    store: stored,
                    steps: times.steps,
                },
                bytes,
            ))
        })();
        if let Ok(mut r) = results.lock() {
            r.push(measured);
        }
    });
    let batch_wall_s = batch.elapsed().as_secs_f64();
    let results = results
        .into_inner()
        .map_err(|e| CliError::Internal(e.to_string()))?;
    let mut runs = Vec::with_capacity(results.len());
    let mut bytes = 0usize;
    for r in results {
        let (stages, b) = r.map_err(|e| CliError::Internal(format!("a run failed: {e}")))?;
        runs.push(stages);
        bytes += b;
    }
    let whole: f64 = runs.iter().map(RunStages::total).sum::<f64>() * 1e3;
    let stage = |name, f: fn(&RunStages) -> f64| row(name, runs.iter().map(f), whole);
    let stages = vec![
        stage("SUMO start (load, warm-up)", |r| r.sumo_start),
        stage("SUMO steps and the bridge", |r| r.world_steps),
        stage("drivers (decision, controller)", |r| r.drivers),
        stage("rest of the step loop (trace, checks)", |r| r.step_rest),
        stage("worker to server (encode, pipe, decode, FCD)", |r| {
            r.worker_to_server
        }),
        stage("record (serialise for the store)", |r| r.record),
        stage("store (SQLite)", |r| r.store),
        stage("run", RunStages::total),
    ];
    let n = runs.len().max(1) as f64;
    let profile = Profile {
        scenario: args.scenario.clone(),
        world: world.name().to_string(),
        runs: runs.len(),
        workers: args.workers,
        steps_per_run: runs.iter().map(|r| r.steps as f64).sum::<f64>() / n,
        workers_start_s,
        batch_wall_s,
        runs_per_min: runs.len() as f64 / batch_wall_s * 60.0,
        stages,
        record_bytes: bytes as f64 / n,
    };
    if args.json {
        let text = serde_json::to_string_pretty(&profile)
            .map_err(|e| CliError::Internal(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{}", markdown(&profile));
    }
    Ok(())
}
