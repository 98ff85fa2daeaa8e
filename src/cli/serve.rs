//! `lcsim serve`: the REST/JSON co-simulation server (see `lcsim::server`).

use super::common::CliError;
use lcsim::server::{default_executor, serve, ServeError, ServerConfig};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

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
    #[arg(long, default_value_t = 600.0, value_name = "SECS")]
    pub run_timeout: f64,
    /// Bearer token required on every /api route but /api/health.
    #[arg(long, env = "LCSIM_TOKEN", hide_env_values = true, value_name = "T")]
    pub token: Option<String>,
}

pub fn run(args: ServeArgs) -> Result<(), CliError> {
    if args.workers == Some(0) {
        return Err(CliError::Usage("--workers must be at least 1".into()));
    }
    if !(args.run_timeout.is_finite() && args.run_timeout >= 0.0) {
        return Err(CliError::Usage(format!(
            "--run-timeout must be a finite number >= 0, got {}",
            args.run_timeout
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
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Internal(format!("cannot start the async runtime: {e}")))?;
    let executor = default_executor(&config).map_err(|e| CliError::Internal(e.to_string()))?;
    runtime
        .block_on(serve(config, executor))
        .map_err(|e| match e {
            ServeError::Config(m) => CliError::Usage(m),
            ServeError::Bind { .. } => CliError::Usage(e.to_string()),
            other => CliError::Internal(other.to_string()),
        })
}
