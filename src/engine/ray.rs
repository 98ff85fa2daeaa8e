//! [`RayExecutor`]: the server's sweeps on a Ray cluster (`lcsim serve --ray-address`).
//!
//! A sweep's runs reach the executor one per slot, as every run does (the manager, the
//! store rows, cancel and the time limit are the same as on one machine). Here they are
//! gathered into batches of `runs_per_task` jobs ([`crate::run::RunJob`]: the request and
//! whether the trace is kept); each batch is one Ray task, `lcsim batch --runs` on some
//! node, which executes its runs with the same [`LcsimExecutor`] the server would use
//! and sends one [`crate::run::JobLine`] per run back. A batch that is not full is sent
//! after `linger`. Single runs (`POST /api/runs`, which a user follows step by step) stay
//! on this machine.
//!
//! One driver process (`ray/lcsim_ray.py --serve`, see [`crate::cluster`]) holds the
//! connection to the cluster for the server's life: lcsim writes `submit`/`cancel` lines to
//! it, it answers once per task. A task lost with its node is retried by Ray; a run whose
//! task fails for good fails with the reason. A run cancelled while it waits is withdrawn
//! from its batch; a task whose runs are all withdrawn is cancelled on the cluster. If the
//! driver dies, its tasks' runs fail (`worker lost`) and the next batch starts a new one.
//!
//! Progress: a Ray task's results come back when the task ends (so a lost task's partial
//! work is never counted), so a sweep's run on Ray shows no per-step progress; the sweep's
//! counts move batch by batch.

use super::executor::{RunExecutor, RunFailure, ScenarioInfo};
use super::local::LcsimExecutor;
use super::EngineError;
use crate::cluster::{self, ClusterError, Mode};
use crate::record::Progress;
use crate::run::{JobLine, Run, RunJob, RunOutcome, RunRequest};
use crate::world::InvalidRun;
use serde::Deserialize;
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::process::ChildStdin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

/// How the server's sweeps go to the cluster.
#[derive(Debug, Clone)]
pub struct RayConfig {
    /// The cluster: `HOST:PORT` of its head (GCS), `ray://HOST:PORT`, or `auto`.
    pub address: String,
    /// Runs per Ray task: enough that a task's start-up (about a second: a Ray worker,
    /// `lcsim batch`, its SUMO workers) is small next to its runs.
    pub runs_per_task: usize,
    /// Worker processes per task (each task reserves as many CPUs on its node).
    pub workers_per_task: usize,
    /// How long a batch that is not full waits for more runs before it is sent.
    pub linger: Duration,
    /// How long connecting to the cluster may take.
    pub connect_timeout: Duration,
}

impl RayConfig {
    /// 10 runs per task, one worker each, 200 ms linger, 120 s to connect.
    pub fn new(address: impl Into<String>) -> Self {
        RayConfig {
            address: address.into(),
            runs_per_task: 10,
            workers_per_task: 1,
            linger: Duration::from_millis(200),
            connect_timeout: Duration::from_secs(120),
        }
    }
}

/// The cluster as the driver found it when it connected.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ClusterSize {
    /// Nodes alive.
    pub nodes: usize,
    /// CPUs over all nodes.
    pub cpus: f64,
    /// CPUs of the largest node.
    pub largest: f64,
}

impl ClusterSize {
    /// Runs the cluster can hold at once with this configuration, twice over (one batch
    /// running and one waiting per task slot), so the cluster never waits for the server.
    pub fn runs_in_flight(&self, config: &RayConfig) -> usize {
        let tasks = (self.cpus / config.workers_per_task.max(1) as f64).floor() as usize;
        2 * tasks.max(1) * config.runs_per_task.max(1)
    }
}

type RunReply = mpsc::Sender<Result<RunOutcome, RunFailure>>;

/// A run waiting for its batch to be sent.
struct Waiting {
    ticket: u64,
    job: RunJob,
    reply: RunReply,
}

/// A task sent to the driver and not yet answered.
struct Task {
    /// The driver it was sent to.
    generation: u64,
    /// Each job's ticket and reply; `None` once the run was withdrawn (cancelled).
    replies: Vec<Option<(u64, RunReply)>>,
}

/// The live driver.
struct Connection {
    stdin: ChildStdin,
    generation: u64,
}

struct State {
    driver: Option<Connection>,
    generations: u64,
    buffer: Vec<Waiting>,
    first_buffered: Option<Instant>,
    tasks: HashMap<u64, Task>,
    /// Where a sent run is: ticket -> (task, index).
    placed: HashMap<u64, (u64, usize)>,
    next_task: u64,
    next_ticket: u64,
    closed: bool,
}

struct Shared {
    config: RayConfig,
    state: Mutex<State>,
    /// Wakes the batcher when the first run of a batch arrives.
    wake: Condvar,
}

/// The server's executor with a Ray cluster: sweeps' runs on the cluster, single runs here.
pub struct RayExecutor {
    local: LcsimExecutor,
    shared: Arc<Shared>,
    size: ClusterSize,
}

/// How often a waiting run looks at its cancel flag.
const CANCEL_POLL: Duration = Duration::from_millis(50);

impl RayExecutor {
    /// Connect to the cluster (start the driver, wait for it to be ready). `local` runs the
    /// single runs.
    pub fn connect(config: RayConfig, local: LcsimExecutor) -> Result<Self, EngineError> {
        if config.runs_per_task == 0 || config.workers_per_task == 0 {
            return Err(EngineError::Usage(
                "runs and workers per Ray task must be at least 1".into(),
            ));
        }
        let shared = Arc::new(Shared {
            config,
            state: Mutex::new(State {
                driver: None,
                generations: 0,
                buffer: Vec::new(),
                first_buffered: None,
                tasks: HashMap::new(),
                placed: HashMap::new(),
                next_task: 0,
                next_ticket: 0,
                closed: false,
            }),
            wake: Condvar::new(),
        });
        let size = {
            let mut state = shared.lock();
            connect(&shared, &mut state)?
        };
        let batcher = Arc::downgrade(&shared);
        std::thread::Builder::new()
            .name("ray-batcher".into())
            .spawn(move || batch_loop(batcher))
            .map_err(|e| EngineError::Internal(format!("cannot start the Ray batcher: {e}")))?;
        Ok(RayExecutor {
            local,
            shared,
            size,
        })
    }

    /// The cluster as found at start.
    pub fn cluster_size(&self) -> ClusterSize {
        self.size
    }

    /// Take a cancelled run out of its batch; cancel its task once no run of it is wanted.
    fn withdraw(&self, ticket: u64) {
        let mut state = self.shared.lock();
        if let Some(i) = state.buffer.iter().position(|w| w.ticket == ticket) {
            state.buffer.remove(i);
            return;
        }
        let Some((task_id, index)) = state.placed.remove(&ticket) else {
            return;
        };
        let abandoned = state.tasks.get_mut(&task_id).is_some_and(|task| {
            if let Some(slot) = task.replies.get_mut(index) {
                *slot = None;
            }
            task.replies.iter().all(Option::is_none)
        });
        if abandoned {
            state.tasks.remove(&task_id);
            let command = serde_json::json!({ "cancel": task_id });
            let _ = send(&mut state, &command);
        }
    }
}

impl Drop for RayExecutor {
    fn drop(&mut self) {
        let mut state = self.shared.lock();
        state.closed = true;
        // Closing the driver's stdin cancels its tasks and ends it.
        state.driver = None;
        self.shared.wake.notify_all();
    }
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl RunExecutor for RayExecutor {
    fn scenarios(&self) -> Vec<ScenarioInfo> {
        self.local.scenarios()
    }

    fn validate(&self, run: &Run) -> Result<(), InvalidRun> {
        self.local.validate(run)
    }

    fn execute(
        &self,
        run: &Run,
        progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure> {
        self.local.execute(run, progress, cancel)
    }

    fn execute_sweep_run(
        &self,
        _run: &Run,
        request: &RunRequest,
        keep_trace: bool,
        _progress: &mut dyn FnMut(&Progress),
        cancel: &AtomicBool,
    ) -> Result<RunOutcome, RunFailure> {
        let (reply, answer) = mpsc::channel();
        let ticket = {
            let mut state = self.shared.lock();
            let ticket = state.next_ticket;
            state.next_ticket += 1;
            state.buffer.push(Waiting {
                ticket,
                job: RunJob {
                    request: request.clone(),
                    keep_trace,
                },
                reply,
            });
            state.first_buffered.get_or_insert_with(Instant::now);
            if state.buffer.len() >= self.shared.config.runs_per_task {
                flush(&self.shared, &mut state);
            } else {
                self.shared.wake.notify_one();
            }
            ticket
        };
        loop {
            match answer.recv_timeout(CANCEL_POLL) {
                Ok(result) => return result,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if cancel.load(Ordering::Relaxed) {
                        self.withdraw(ticket);
                        return Err(RunFailure::Cancelled);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(RunFailure::WorkerLost(
                        "the Ray driver dropped the run".into(),
                    ))
                }
            }
        }
    }
}

/// Send a partly filled batch once it has waited `linger`.
fn batch_loop(shared: Weak<Shared>) {
    loop {
        let Some(shared) = shared.upgrade() else {
            return;
        };
        let linger = shared.config.linger;
        let mut state = shared.lock();
        if state.closed {
            return;
        }
        let wait = match state.first_buffered {
            Some(t) if t.elapsed() >= linger => {
                flush(&shared, &mut state);
                linger
            }
            Some(t) => linger.saturating_sub(t.elapsed()),
            None => Duration::from_secs(1),
        };
        let (state, _) = shared
            .wake
            .wait_timeout(state, wait)
            .unwrap_or_else(|e| e.into_inner());
        drop(state);
    }
}

/// Send the buffered runs as one task (starting a driver first if the last one died).
/// Starting one holds the state's lock until it is connected (up to `connect_timeout`):
/// runs arriving or being cancelled meanwhile wait for it. Only after a driver died; the
/// first one is started before the server takes requests.
fn flush(shared: &Arc<Shared>, state: &mut State) {
    state.first_buffered = None;
    let batch = std::mem::take(&mut state.buffer);
    if batch.is_empty() {
        return;
    }
    if state.driver.is_none() {
        if let Err(e) = connect(shared, state) {
            for w in batch {
                let _ = w.reply.send(Err(RunFailure::WorkerLost(format!(
                    "cannot reach the Ray cluster: {e}"
                ))));
            }
            return;
        }
    }
    let task_id = state.next_task;
    state.next_task += 1;
    let jobs: Vec<&RunJob> = batch.iter().map(|w| &w.job).collect();
    let command = serde_json::json!({ "submit": task_id, "jobs": jobs });
    let generation = state.driver.as_ref().map_or(0, |d| d.generation);
    for (index, w) in batch.iter().enumerate() {
        state.placed.insert(w.ticket, (task_id, index));
    }
    state.tasks.insert(
        task_id,
        Task {
            generation,
            replies: batch
                .into_iter()
                .map(|w| Some((w.ticket, w.reply)))
                .collect(),
        },
    );
    if let Err(e) = send(state, &command) {
        answer_task(
            state,
            task_id,
            Err(RunFailure::WorkerLost(format!(
                "the Ray driver is gone: {e}"
            ))),
        );
    }
}

/// Write one command line to the driver.
fn send(state: &mut State, command: &serde_json::Value) -> std::io::Result<()> {
    let Some(driver) = state.driver.as_mut() else {
        return Err(std::io::Error::other("no driver"));
    };
    let mut line = command.to_string();
    line.push('\n');
    let written = driver
        .stdin
        .write_all(line.as_bytes())
        .and_then(|_| driver.stdin.flush());
    if written.is_err() {
        state.driver = None;
    }
    written
}

/// Answer every run still waiting on `task_id` with `result`.
fn answer_task(state: &mut State, task_id: u64, result: Result<(), RunFailure>) {
    let Some(task) = state.tasks.remove(&task_id) else {
        return;
    };
    for (ticket, reply) in task.replies.into_iter().flatten() {
        state.placed.remove(&ticket);
        let _ = reply.send(match &result {
            Ok(()) => Err(RunFailure::Failed(
                "the Ray task returned no result for this run".into(),
            )),
            Err(e) => Err(e.clone()),
        });
    }
}

/// One answer of the driver.
#[derive(Deserialize)]
struct Answer {
    #[serde(default)]
    ready: Option<ClusterSize>,
    #[serde(default)]
    task: Option<u64>,
    #[serde(default)]
    lines: Option<Vec<String>>,
    #[serde(default)]
    error: Option<String>,
    #[serde(default)]
    cancelled: bool,
}

/// Start a driver and wait until it is connected; its reader thread delivers the answers.
fn connect(shared: &Arc<Shared>, state: &mut State) -> Result<ClusterSize, EngineError> {
    let config = &shared.config;
    let binary = cluster::node_binary().map_err(setup_error)?;
    let spec = serde_json::json!({
        "lcsim": binary,
        "workers": config.workers_per_task,
        "ship": cluster::ship_binary(),
    });
    let cluster::Driver {
        mut child,
        stdin,
        stdout,
    } = cluster::start(&config.address, Mode::Serve, &spec).map_err(setup_error)?;
    state.generations += 1;
    let generation = state.generations;
    let (ready_tx, ready_rx) = mpsc::channel();
    let reader_shared = Arc::clone(shared);
    let address = config.address.clone();
    let reader = std::thread::Builder::new()
        .name("ray-driver".into())
        .spawn(move || {
            let mut ready = Some(ready_tx);
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                match serde_json::from_str::<Answer>(&line) {
                    Ok(answer) => {
                        if let Some(size) = answer.ready {
                            if let Some(tx) = ready.take() {
                                let _ = tx.send(Ok(size));
                            }
                        } else {
                            deliver(&reader_shared, answer);
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "the Ray driver sent `{line}`"),
                }
            }
            let status = child.wait().ok().and_then(|s| s.code());
            if let Some(tx) = ready.take() {
                let why = cluster::exit_reason(status, &address)
                    .map(EngineError::Usage)
                    .unwrap_or_else(|| {
                        EngineError::Internal(format!(
                            "the Ray driver ended before it connected (exit {status:?})"
                        ))
                    });
                let _ = tx.send(Err(why));
            }
            driver_ended(&reader_shared, generation, status);
        })
        .map_err(|e| EngineError::Internal(format!("cannot start the Ray reader: {e}")))?;
    match ready_rx.recv_timeout(config.connect_timeout) {
        Ok(Ok(size)) => {
            if size.largest < config.workers_per_task as f64 {
                return Err(EngineError::Usage(format!(
                    "no node of the Ray cluster has {} CPUs",
                    config.workers_per_task
                )));
            }
            state.driver = Some(Connection { stdin, generation });
            tracing::info!(
                address = %config.address,
                nodes = size.nodes,
                cpus = size.cpus,
                "connected to the Ray cluster"
            );
            Ok(size)
        }
        Ok(Err(e)) => Err(e),
        Err(_) => {
            // Closing stdin ends the driver; its reader then ends too.
            drop(stdin);
            drop(reader); // detached: it ends with the driver
            Err(EngineError::Usage(format!(
                "the Ray cluster at {} did not answer within {} s",
                config.address,
                config.connect_timeout.as_secs()
            )))
        }
    }
}

fn setup_error(e: ClusterError) -> EngineError {
    match e {
        ClusterError::Setup(m) => EngineError::Usage(m),
        ClusterError::Io(m) => EngineError::Internal(m),
    }
}

/// Hand a task's answer to its runs.
fn deliver(shared: &Shared, answer: Answer) {
    let Some(task_id) = answer.task else {
        return;
    };
    let mut state = shared.lock();
    if let Some(lines) = answer.lines {
        if let Some(task) = state.tasks.get_mut(&task_id) {
            let mut answered = Vec::new();
            for line in &lines {
                let parsed: JobLine = match serde_json::from_str(line) {
                    Ok(l) => l,
                    Err(e) => {
                        tracing::error!(task = task_id, error = %e, "a run's line from Ray");
                        continue;
                    }
                };
                let Some((ticket, reply)) =
                    task.replies.get_mut(parsed.index).and_then(Option::take)
                else {
                    continue;
                };
                answered.push(ticket);
                let result = match (parsed.outcome, parsed.error) {
                    (Some(outcome), _) => Ok(outcome),
                    (None, error) => {
                        let message = error.unwrap_or_else(|| "no outcome".into());
                        Err(if parsed.worker_lost {
                            RunFailure::WorkerLost(message)
                        } else {
                            RunFailure::Failed(message)
                        })
                    }
                };
                let _ = reply.send(result);
            }
            for ticket in answered {
                state.placed.remove(&ticket);
            }
        }
        answer_task(&mut state, task_id, Ok(()));
    } else if answer.cancelled {
        answer_task(&mut state, task_id, Err(RunFailure::Cancelled));
    } else {
        let message = answer.error.unwrap_or_else(|| "no answer".into());
        answer_task(&mut state, task_id, Err(RunFailure::WorkerLost(message)));
    }
}

/// The driver of `generation` has ended: its tasks' runs fail; the next batch starts a
/// new driver.
fn driver_ended(shared: &Shared, generation: u64, status: Option<i32>) {
    let mut state = shared.lock();
    if state
        .driver
        .as_ref()
        .is_some_and(|d| d.generation == generation)
    {
        state.driver = None;
    }
    if state.closed {
        return;
    }
    tracing::warn!(?status, "the Ray driver ended");
    let lost: Vec<u64> = state
        .tasks
        .iter()
        .filter(|(_, t)| t.generation == generation)
        .map(|(id, _)| *id)
        .collect();
    for id in lost {
        answer_task(
            &mut state,
            id,
            Err(RunFailure::WorkerLost(format!(
                "the Ray driver ended (exit {status:?})"
            ))),
        );
    }
}
