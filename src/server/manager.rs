//! The run manager: a bounded queue in front of N executor slots (one run per slot),
//! cooperative cancellation, a per-run time limit, and the live state that
//! server-sent events follow.
//!
//! Memory is bounded by construction: at most `queue_limit` runs wait (a submission that
//! does not fit is refused whole with 429), at most `workers` run, and the live state of
//! a run is its latest progress, not a history.

use super::error::ApiError;
use super::store::{EgoRole, Finish, NewEgo, NewRun, RunStatus, Store};
use crate::engine::{RunExecutor, RunFailure};
use crate::record::{Progress, RunResult, TraceStep};
use crate::run::{Run, RunOutcome, RunRequest};
use serde::Serialize;
use serde_json::Value;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{watch, Notify};

/// The last word on a run, as the final server-sent event carries it.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FinalEvent {
    /// The run's id.
    pub id: String,
    /// The final status.
    pub status: RunStatus,
    /// `lcsim::run::Summary`, if the run succeeded (null otherwise).
    #[schema(value_type = Option<Object>)]
    pub summary: Option<Value>,
    /// Why the run did not succeed, if it did not.
    pub error: Option<String>,
}

/// What a client following a run sees.
#[derive(Debug, Clone, Default)]
pub struct LiveState {
    /// The run has started in a slot (false while queued).
    pub running: bool,
    /// The latest progress reported, if any yet.
    pub progress: Option<Progress>,
    /// Set once the run has reached a final state.
    pub done: Option<FinalEvent>,
}

/// A run that is queued or running.
struct LiveRun {
    cancel: AtomicBool,
    timed_out: AtomicBool,
    state: watch::Sender<LiveState>,
}

struct Queued {
    id: String,
    run: Arc<Run>,
    /// Store the trace and FCD export (false: the summary only).
    keep_trace: bool,
    /// A sweep's run: the request it was validated from.
    sweep_request: Option<Arc<RunRequest>>,
}

/// A run handed to [`RunManager::submit`].
pub struct Submission {
    /// Its row in the store.
    pub row: NewRun,
    /// The validated run.
    pub run: Run,
    /// For a sweep's run, the request it was validated from (what a cluster executes).
    pub sweep_request: Option<RunRequest>,
}

struct Queue {
    items: VecDeque<Queued>,
    /// Places promised to submissions whose rows are being written.
    reserved: usize,
}

/// Counters for `/api/health` and the load tests.
#[derive(Debug, Clone, Copy, Serialize, utoipa::ToSchema)]
pub struct ManagerStats {
    /// Executor slots.
    pub workers: usize,
    /// Runs executing now.
    pub running: usize,
    /// Runs waiting for a slot.
    pub queued: usize,
    /// Most runs that may wait.
    pub queue_limit: usize,
    /// The longest the queue has been since start (never above `queue_limit`).
    pub queue_high_water: usize,
    /// Runs refused since start because the queue was full.
    pub rejected: usize,
}

/// Outcome of a cancel request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cancel {
    /// The run was queued and is now `cancelled`.
    Cancelled,
    /// The run is running; its executor will stop at its next step.
    Requested,
}

/// How the run manager is sized.
pub struct ManagerConfig {
    /// Executor slots (runs at once); at least 1 is used.
    pub workers: usize,
    /// Runs that may wait for a slot; more are refused with 429.
    pub queue_limit: usize,
    /// Per-run wall-clock limit; None: no limit.
    pub run_timeout: Option<Duration>,
}

/// The run manager: queue, executor slots and the live state of queued and running runs.
pub struct RunManager {
    executor: Arc<dyn RunExecutor>,
    store: Store,
    config: ManagerConfig,
    queue: Mutex<Queue>,
    notify: Notify,
    live: Mutex<HashMap<String, Arc<LiveRun>>>,
    running: AtomicUsize,
    high_water: AtomicUsize,
    /// Exponential average of the wall time of a run (us), for `Retry-After`.
    mean_run_us: AtomicU64,
    rejected: AtomicUsize,
    shutting_down: AtomicBool,
}

/// How often the executor's per-step progress reaches the live state.
const PROGRESS_INTERVAL: Duration = Duration::from_millis(20);

impl RunManager {
    /// A manager; call [`RunManager::start`] to spawn its worker slots.
    pub fn new(executor: Arc<dyn RunExecutor>, store: Store, config: ManagerConfig) -> Arc<Self> {
        Arc::new(RunManager {
            executor,
            store,
            config: ManagerConfig {
                workers: config.workers.max(1),
                ..config
            },
            queue: Mutex::new(Queue {
                items: VecDeque::new(),
                reserved: 0,
            }),
            notify: Notify::new(),
            live: Mutex::new(HashMap::new()),
            running: AtomicUsize::new(0),
            high_water: AtomicUsize::new(0),
            mean_run_us: AtomicU64::new(0),
            rejected: AtomicUsize::new(0),
            shutting_down: AtomicBool::new(false),
        })
    }

    /// Spawn the worker slots on the current tokio runtime.
    pub fn start(self: &Arc<Self>) {
        for slot in 0..self.config.workers {
            let me = Arc::clone(self);
            tokio::spawn(async move { me.worker(slot).await });
        }
    }

    /// The executor runs are handed to.
    pub fn executor(&self) -> &Arc<dyn RunExecutor> {
        &self.executor
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> ManagerStats {
        let queued = self.queue.lock().map(|q| q.items.len()).unwrap_or(0);
        ManagerStats {
            workers: self.config.workers,
            running: self.running.load(Ordering::Relaxed),
            queued,
            queue_limit: self.config.queue_limit,
            queue_high_water: self.high_water.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
        }
    }

    /// Queue runs (all or none). Writes them to the store as `queued` first, so a run
    /// that is accepted is never lost.
    pub async fn submit(
        &self,
        runs: Vec<Submission>,
        sweep: Option<(String, Value)>,
    ) -> Result<(), ApiError> {
        let n = runs.len();
        if self.shutting_down.load(Ordering::Relaxed) {
            return Err(ApiError::unavailable("the server is shutting down"));
        }
        {
            let mut q = self.lock_queue()?;
            if q.items.len() + q.reserved + n > self.config.queue_limit {
                self.rejected.fetch_add(n, Ordering::Relaxed);
                let free = self
                    .config
                    .queue_limit
                    .saturating_sub(q.items.len() + q.reserved);
                return Err(ApiError::queue_full(
                    format!(
                        "the run queue is full ({} places, {free} free, {n} asked for); retry later",
                        self.config.queue_limit
                    ),
                    self.retry_after(n.min(self.config.queue_limit)),
                ));
            }
            q.reserved += n;
        }
        let rows: Vec<NewRun> = runs.iter().map(|s| s.row.clone()).collect();
        let written = self
            .store
            .call(move |s| s.insert_runs(&rows, sweep.as_ref().map(|(id, req)| (id.as_str(), req))))
            .await;
        let mut q = self.lock_queue()?;
        q.reserved -= n;
        if let Err(e) = written {
            return Err(ApiError::internal("writing new runs", e));
        }
        {
            let mut live = self.lock_live()?;
            for Submission { row, .. } in &runs {
                let (state, _) = watch::channel(LiveState::default());
                live.insert(
                    row.id.clone(),
                    Arc::new(LiveRun {
                        cancel: AtomicBool::new(false),
                        timed_out: AtomicBool::new(false),
                        state,
                    }),
                );
            }
        }
        for Submission {
            row,
            mut run,
            sweep_request,
        } in runs
        {
            // A run whose trace is not kept keeps no FCD either.
            run.spec.fcd_export = crate::world::FcdExport::kept_if(row.keep_trace);
            q.items.push_back(Queued {
                id: row.id,
                keep_trace: row.keep_trace,
                run: Arc::new(run),
                sweep_request: sweep_request.map(Arc::new),
            });
            self.notify.notify_one();
        }
        self.high_water.fetch_max(q.items.len(), Ordering::Relaxed);
        Ok(())
    }

    /// Seconds until about `n` places are free: `n` runs' worth of the mean run time
    /// (an exponential average) over the slots; 1 to 60.
    fn retry_after(&self, n: usize) -> u64 {
        let mean_s = self.mean_run_us.load(Ordering::Relaxed) as f64 * 1e-6;
        let secs = (mean_s * n as f64 / self.config.workers as f64).ceil();
        (secs as u64).clamp(1, 60)
    }

    fn lock_queue(&self) -> Result<std::sync::MutexGuard<'_, Queue>, ApiError> {
        self.queue
            .lock()
            .map_err(|_| ApiError::internal("run queue", "lock poisoned"))
    }

    fn lock_live(
        &self,
    ) -> Result<std::sync::MutexGuard<'_, HashMap<String, Arc<LiveRun>>>, ApiError> {
        self.live
            .lock()
            .map_err(|_| ApiError::internal("live runs", "lock poisoned"))
    }

    /// Follow a queued or running run; `None` once it is finished (read the store then).
    pub fn subscribe(&self, id: &str) -> Option<watch::Receiver<LiveState>> {
        self.live.lock().ok()?.get(id).map(|l| l.state.subscribe())
    }

    /// The latest progress of a running run.
    pub fn progress(&self, id: &str) -> Option<Progress> {
        let live = self.live.lock().ok()?;
        let run = live.get(id)?;
        let state = run.state.borrow();
        state.progress.clone()
    }

    /// Cancel a queued or running run. `Ok(None)`: not queued nor running here.
    pub async fn cancel(&self, id: &str) -> Result<Option<Cancel>, ApiError> {
        let removed = {
            let mut q = self.lock_queue()?;
            match q.items.iter().position(|r| r.id == id) {
                Some(i) => q.items.remove(i),
                None => None,
            }
        };
        if removed.is_some() {
            self.finish(
                id,
                RunStatus::Cancelled,
                Finish::error("cancelled while queued"),
            )
            .await?;
            return Ok(Some(Cancel::Cancelled));
        }
        let live = self.lock_live()?.get(id).cloned();
        Ok(live.map(|l| {
            l.cancel.store(true, Ordering::Relaxed);
            Cancel::Requested
        }))
    }

    /// Stop taking runs, cancel the running ones; the caller then marks what is left as
    /// interrupted in the store.
    pub fn shutdown(&self) {
        self.shutting_down.store(true, Ordering::Relaxed);
        if let Ok(mut q) = self.queue.lock() {
            q.items.clear();
        }
        if let Ok(live) = self.live.lock() {
            for l in live.values() {
                l.cancel.store(true, Ordering::Relaxed);
            }
        }
        self.notify.notify_waiters();
    }

    async fn next(&self) -> Option<Queued> {
        loop {
            if self.shutting_down.load(Ordering::Relaxed) {
                return None;
            }
            let notified = self.notify.notified();
            if let Some(item) = self.queue.lock().ok()?.items.pop_front() {
                return Some(item);
            }
            notified.await;
        }
    }

    async fn worker(self: Arc<Self>, slot: usize) {
        while let Some(item) = self.next().await {
            self.running.fetch_add(1, Ordering::Relaxed);
            let started = Instant::now();
            self.execute(slot, item).await;
            let took = started.elapsed().as_micros() as u64;
            let mean = self.mean_run_us.load(Ordering::Relaxed);
            let mean = if mean == 0 {
                took
            } else {
                (mean * 7 + took) / 8
            };
            self.mean_run_us.store(mean, Ordering::Relaxed);
            self.running.fetch_sub(1, Ordering::Relaxed);
        }
    }

    async fn execute(&self, slot: usize, item: Queued) {
        let id = item.id.clone();
        let Some(live) = self.live.lock().ok().and_then(|l| l.get(&id).cloned()) else {
            tracing::error!(run = %id, "queued run without live state");
            return;
        };
        let marked = {
            let id = id.clone();
            self.store.call(move |s| s.mark_running(&id)).await
        };
        match marked {
            Ok(true) => {}
            Ok(false) => {
                tracing::warn!(run = %id, "run no longer queued in the store; skipped");
                self.forget(&id);
                return;
            }
            Err(e) => {
                tracing::error!(run = %id, error = %e, "cannot mark run running");
                let _ = self
                    .finish(
                        &id,
                        RunStatus::Failed,
                        Finish::error(format!("store error: {e}")),
                    )
                    .await;
                return;
            }
        }
        live.state.send_modify(|s| s.running = true);
        tracing::info!(run = %id, slot, scenario = %item.run.spec.scenario.name(), "run started");

        let executor = Arc::clone(&self.executor);
        let worker_live = Arc::clone(&live);
        let run = Arc::clone(&item.run);
        let keep_trace = item.keep_trace;
        let sweep_request = item.sweep_request.clone();
        let mut handle = tokio::task::spawn_blocking(move || {
            let mut last: Option<Instant> = None;
            let mut report = |p: &Progress| {
                if last.is_none_or(|t| t.elapsed() >= PROGRESS_INTERVAL) {
                    last = Some(Instant::now());
                    worker_live
                        .state
                        .send_modify(|s| s.progress = Some(p.clone()));
                }
            };
            let result = match &sweep_request {
                Some(request) => executor.execute_sweep_run(
                    &run,
                    request,
                    keep_trace,
                    &mut report,
                    &worker_live.cancel,
                ),
                None => executor.execute(&run, &mut report, &worker_live.cancel),
            };
            // Serialise off the async threads, too.
            result.map(|out| stored_record(&run, out, keep_trace))
        });
        let joined = match self.config.run_timeout {
            Some(limit) => tokio::select! {
                r = &mut handle => r,
                _ = tokio::time::sleep(limit) => {
                    live.timed_out.store(true, Ordering::Relaxed);
                    live.cancel.store(true, Ordering::Relaxed);
                    handle.await
                }
            },
            None => handle.await,
        };

        let (status, ended) = match joined {
            Ok(Ok(Ok((status, ended)))) => {
                // Failed at a step: stored as failed, with the record up to the failure.
                if let Some(failure) = &ended.error {
                    tracing::warn!(run = %id, error = %failure, "run failed");
                }
                (status, ended)
            }
            Ok(Ok(Err(err))) => {
                tracing::error!(run = %id, error = %err, "cannot serialise the run record");
                (
                    RunStatus::Failed,
                    Finish::error("internal error: cannot serialise the run record"),
                )
            }
            Err(join) => {
                tracing::error!(run = %id, error = %join, "executor panicked");
                (
                    RunStatus::Failed,
                    Finish::error("internal error: the executor panicked"),
                )
            }
            Ok(Err(RunFailure::Cancelled)) if live.timed_out.load(Ordering::Relaxed) => {
                let limit = self.config.run_timeout.unwrap_or_default().as_secs_f64();
                (
                    RunStatus::TimedOut,
                    Finish::error(format!(
                        "the run exceeded the server's time limit of {limit} s"
                    )),
                )
            }
            Ok(Err(RunFailure::Cancelled)) if self.shutting_down.load(Ordering::Relaxed) => (
                RunStatus::Interrupted,
                Finish::error("server shut down while the run was running"),
            ),
            Ok(Err(RunFailure::Cancelled)) => (
                RunStatus::Cancelled,
                Finish::error("cancelled by the client while running"),
            ),
            Ok(Err(e @ (RunFailure::Failed(_) | RunFailure::WorkerLost(_)))) => {
                tracing::warn!(run = %id, error = %e, "run failed");
                (RunStatus::Failed, Finish::error(e.to_string()))
            }
        };
        tracing::info!(run = %id, slot, status = status.as_str(), "run finished");
        if let Err(e) = self.finish(&id, status, ended).await {
            tracing::error!(run = %id, error = %e, "cannot record the run's end");
        }
    }

    /// Record the end in the store, then tell the followers, then forget the live state
    /// (in that order, so a follower that finds no live state finds the final row).
    async fn finish(&self, id: &str, status: RunStatus, ended: Finish) -> Result<(), ApiError> {
        let run_id = id.to_string();
        let (summary, error) = (ended.summary.clone(), ended.error.clone());
        let stored = self
            .store
            .call(move |st| st.finish(&run_id, status, &ended))
            .await;
        let live = self.live.lock().ok().and_then(|mut l| l.remove(id));
        if let Some(live) = live {
            let summary = summary.and_then(|s| serde_json::from_str(&s).ok());
            live.state.send_modify(|st| {
                st.running = false;
                st.done = Some(FinalEvent {
                    id: id.to_string(),
                    status,
                    summary,
                    error,
                });
            });
        }
        stored.map_err(|e| ApiError::internal("recording a run's end", e))
    }

    fn forget(&self, id: &str) {
        if let Ok(mut l) = self.live.lock() {
            l.remove(id);
        }
    }
}

/// The main ego's vehicle id: the one the request named, or the built-in scenarios' `ego`.
fn main_ego_id(run: &Run) -> String {
    match &run.spec.scenario {
        crate::world::Scenario::Custom { ego, .. } | crate::world::Scenario::Config { ego, .. } => {
            ego.clone()
        }
        _ => "ego".to_string(),
    }
}

/// What the store keeps of a run's outcome, and the status it ends with: `succeeded`, or
/// `failed` for a run that failed at a step (its record up to the failure, with the
/// error). A summaries-only run's trace, fleet traces and FCD are dropped here, never
/// serialised. What `lcsim serve` stores for every run, and what `lcsim profile` times.
pub fn stored_record(
    run: &Run,
    out: RunOutcome,
    keep_trace: bool,
) -> Result<(RunStatus, Finish), serde_json::Error> {
    let summary = serde_json::to_string(&out.result.summary)?;
    // The road (what the page draws the lanes and the corridor with) goes with the trace.
    let (trace, road) = if keep_trace {
        let road = out.result.road.as_ref().map(serde_json::to_string);
        (
            Some(serde_json::to_vec(&out.result.trace)?),
            road.transpose()?,
        )
    } else {
        (None, None)
    };
    let error = out
        .result
        .failure
        .as_ref()
        .map(|f| format!("the run failed {f}"));
    let egos = ego_records(run, &out.result, keep_trace)?;
    let traffic = out
        .result
        .traffic
        .as_ref()
        .map(serde_json::to_string)
        .transpose()?;
    let status = if error.is_some() {
        RunStatus::Failed
    } else {
        RunStatus::Succeeded
    };
    Ok((
        status,
        Finish {
            summary: Some(summary),
            error,
            trace,
            fcd: out.fcd_xml.filter(|_| keep_trace),
            road,
            outputs: out.outputs.into_iter().map(|o| (o.name, o.xml)).collect(),
            egos,
            traffic,
        },
    ))
}

/// The last rho_e the ego's decision core reported in its record: the estimate it decided
/// by last (steps without a decision, or before the first encounter, report none).
fn reported_rho_e(trace: &[TraceStep]) -> Option<f64> {
    trace.iter().rev().find_map(|s| s.decision.as_ref()?.rho_e)
}

/// Every ego of a run's result as the store keeps it: the main ego (its trace is the
/// run's own), then the fleet in takeover order, each fleet trace only when kept.
fn ego_records(
    run: &Run,
    result: &RunResult,
    keep_trace: bool,
) -> Result<Vec<NewEgo>, serde_json::Error> {
    let name = |end: &crate::record::EndReason| {
        serde_json::to_value(end).map(|v| v.as_str().map(String::from))
    };
    let mut egos = vec![NewEgo {
        id: main_ego_id(run),
        role: EgoRole::Ego,
        driver: result.controller.name().to_string(),
        end: name(&result.end)?,
        failure: result.failure.as_ref().map(|f| f.to_string()),
        summary: serde_json::to_string(&result.summary)?,
        rho_e: reported_rho_e(&result.trace),
        trace: None,
    }];
    for f in &result.fleet {
        egos.push(NewEgo {
            id: f.id.clone(),
            role: EgoRole::Fleet,
            driver: f.driver.clone(),
            end: name(&f.end)?,
            failure: f.failure.clone(),
            summary: serde_json::to_string(&f.summary)?,
            rho_e: reported_rho_e(&f.trace),
            trace: keep_trace
                .then(|| serde_json::to_vec(&f.trace))
                .transpose()?,
        });
    }
    Ok(egos)
}
