//! `lcsim serve`: the REST/JSON co-simulation server (see `lcsim::server`).

use super::common::CliError;
use lcsim::engine::RunExecutor;
use lcsim::server::{default_executor, serve, ServeError, ServerConfig};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Longest per-run wall-clock limit (s): a day; a run of 600 simulated seconds takes well
/// under a minute.
const MAX_RUN_TIMEOUT_S: f64 = 86_400.0;
/// Most queued runs: each waiting run holds its request (up to a few MB with SUMO files).
const MAX_QUEUE_LIMIT: usize = 100_000;
/// Most executor slots: each SUMO slot is a worker process of about 100 MB.
const MAX_WORKERS: usize = 256;

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on; loopback unless a token is set.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The SQLite store (created if missing; WAL mode).
    #[arg(long, default_value = "lcsim.sqlite", value_name = "FILE")]
    pub db: PathBuf,
    /// Runs at once (executor slots); default: one per core.
    #[arg(long, value_name = "N")]
    pub workers: Option<usize>,
    /// Runs that may wait for a slot; more are refused with 429 and Retry-After.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub queue_limit: usize,
    /// Wall-clock limit per run (s, fractions allowed); 0 for none.
    #[arg(
        long,
        default_value_t = 600.0,
        value_name = "SECS",
        allow_negative_numbers = true
    )]
    pub run_timeout: f64,
    /// Keep only the newest N finished runs (with their traces); older ones are deleted as
    /// new ones finish. Default: keep every run.
    #[arg(long, value_name = "N")]
    pub keep_runs: Option<usize>,
    /// Bearer token required on every /api route but /api/health.
    #[arg(long, env = "LCSIM_TOKEN", hide_env_values = true, value_name = "T")]
    pub token: Option<String>,
    /// Another name this server answers to and whose pages may launch and cancel runs
    /// (`NAME` or `NAME:PORT`; repeatable). On loopback without a token the server answers
    /// only localhost, 127.0.0.1 and [::1]: any other Host header gets 403, so a web page
    /// cannot reach it by DNS rebinding.
    #[arg(long = "allowed-host", value_name = "NAME")]
    pub allowed_hosts: Vec<String>,
    /// Run the sweeps' runs on this Ray cluster (`HOST:PORT` of its head, `ray://HOST:PORT`
    /// or `auto`; docs/ray.md); single runs stay on this machine. Needs Ray in the venv
    /// (`make setup`).
    #[arg(long, value_name = "ADDR")]
    pub ray_address: Option<String>,
    /// Runs per Ray task (with --ray-address).
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub ray_runs_per_task: usize,
    /// Worker processes per Ray task; each task reserves as many CPUs on its node.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub ray_workers_per_task: usize,
}

pub fn run(args: ServeArgs) -> Result<(), CliError> {
    if args.workers == Some(0) {
        return Err(CliError::Usage("--workers must be at least 1".into()));
    }
    if !(args.run_timeout.is_finite() && (0.0..=MAX_RUN_TIMEOUT_S).contains(&args.run_timeout)) {
        return Err(CliError::Usage(format!(
            "--run-timeout must lie in [0, {MAX_RUN_TIMEOUT_S}] s (0: no limit), got {}",
            args.run_timeout
        )));
    }
    if args.queue_limit == 0 || args.queue_limit > MAX_QUEUE_LIMIT {
        return Err(CliError::Usage(format!(
            "--queue-limit must lie in [1, {MAX_QUEUE_LIMIT}], got {}",
            args.queue_limit
        )));
    }
    if args.workers.is_some_and(|n| n > MAX_WORKERS) {
        return Err(CliError::Usage(format!(
            "--workers must be at most {MAX_WORKERS}"
        )));
    }
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    let mut config = ServerConfig::new(args.db);
    config.addr = args.addr;
    if let Some(n) = args.workers {
        config.workers = n;
    }
    config.queue_limit = args.queue_limit;
    config.run_timeout =
        (args.run_timeout > 0.0).then(|| Duration::from_secs_f64(args.run_timeout));
    config.token = args.token.filter(|t| !t.is_empty());
    lcsim::server::guard::AccessPolicy::new(
        config.addr.ip(),
        config.token.clone(),
        &args.allowed_hosts,
    )
    .map_err(|e| CliError::Usage(e.to_string()))?;
    config.allowed_hosts = args.allowed_hosts;
    if args.keep_runs == Some(0) {
        return Err(CliError::Usage("--keep-runs must be at least 1".into()));
    }
    config.keep_runs = args.keep_runs;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Internal(format!("cannot start the async runtime: {e}")))?;
    if !(1..=MAX_RAY_RUNS_PER_TASK).contains(&args.ray_runs_per_task) {
        return Err(CliError::Usage(format!(
            "--ray-runs-per-task must lie in [1, {MAX_RAY_RUNS_PER_TASK}]"
        )));
    }
    if !(1..=MAX_RAY_WORKERS_PER_TASK).contains(&args.ray_workers_per_task) {
        return Err(CliError::Usage(format!(
            "--ray-workers-per-task must lie in [1, {MAX_RAY_WORKERS_PER_TASK}]"
        )));
    }
    let executor = match args.ray_address {
        None => default_executor(&config).map_err(|e| CliError::Internal(e.to_string()))?,
        Some(address) => ray_executor(
            &mut config,
            address,
            args.ray_runs_per_task,
            args.ray_workers_per_task,
            args.workers.is_some(),
        )?,
    };
    runtime
        .block_on(serve(config, executor))
        .map_err(|e| match e {
            ServeError::Config(m) => CliError::Usage(m),
            ServeError::Bind { .. } => CliError::Usage(e.to_string()),
            other => CliError::Internal(other.to_string()),
        })
}

/// Most runs per Ray task, and most workers per task.
const MAX_RAY_RUNS_PER_TASK: usize = 10_000;
const MAX_RAY_WORKERS_PER_TASK: usize = 64;

/// The executor of a server whose sweeps run on Ray: connects to the cluster now, so a
/// wrong address fails at start. Without `--workers`, the slots are this machine's cores
/// (single runs) plus what the cluster can hold at once, twice over.
#[cfg(feature = "sumo")]
fn ray_executor(
    config: &mut ServerConfig,
    address: String,
    runs_per_task: usize,
    workers_per_task: usize,
    workers_given: bool,
) -> Result<Arc<dyn RunExecutor>, CliError> {
    use lcsim::engine::ray::{RayConfig, RayExecutor};
    use lcsim::engine::EngineError;
    let local =
        lcsim::server::local_executor(config).map_err(|e| CliError::Internal(e.to_string()))?;
    let mut ray = RayConfig::new(address);
    ray.runs_per_task = runs_per_task;
    ray.workers_per_task = workers_per_task;
    let executor = RayExecutor::connect(ray.clone(), local).map_err(|e| match e {
        EngineError::Usage(m) => CliError::Usage(format!("--ray-address: {m}")),
        EngineError::Internal(m) => CliError::Internal(m),
    })?;
    if !workers_given {
        config.workers += executor.cluster_size().runs_in_flight(&ray);
    }
    Ok(Arc::new(executor))
}

#[cfg(not(feature = "sumo"))]
fn ray_executor(
    _config: &mut ServerConfig,
    _address: String,
    _runs_per_task: usize,
    _workers_per_task: usize,
    _workers_given: bool,
) -> Result<Arc<dyn RunExecutor>, CliError> {
    Err(CliError::Usage(
        "--ray-address: this lcsim was built without SUMO (feature `sumo`), so without Ray".into(),
    ))
}
