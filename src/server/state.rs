//! The server's configuration, its start-up errors, and the state its handlers share.

use super::guard::AccessPolicy;
use super::manager::{ManagerConfig, RunManager};
use super::store::{self, Store};
use crate::engine::RunExecutor;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// How to run the server.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address to listen on.
    pub addr: SocketAddr,
    /// Path of the SQLite database file (created if missing).
    pub db: PathBuf,
    /// Executor slots (runs at once).
    pub workers: usize,
    /// Runs that may wait for a slot; more are refused with 429.
    pub queue_limit: usize,
    /// Per-run wall-clock limit.
    pub run_timeout: Option<Duration>,
    /// Bearer token for every `/api` route but `/api/health`.
    pub token: Option<String>,
    /// More names the server answers to (`--allowed-host`), beside the loopback names, and
    /// whose pages may change its state (`server::guard`).
    pub allowed_hosts: Vec<String>,
    /// Retention: keep the newest N finished runs (None: keep every run).
    pub keep_runs: Option<usize>,
}

impl ServerConfig {
    /// Loopback on 8080, `lcsim.sqlite`, one slot per core, 256 queued, 10 min per run.
    pub fn new(db: PathBuf) -> Self {
        ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            db,
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue_limit: 256,
            run_timeout: Some(Duration::from_secs(600)),
            token: None,
            allowed_hosts: Vec::new(),
            keep_runs: None,
        }
    }
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The configuration is refused (exit code 2).
    #[error("{0}")]
    Config(String),
    /// The store could not be opened or prepared.
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// The listening socket could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// An I/O error while serving.
    #[error("server error: {0}")]
    Io(#[from] std::io::Error),
}

struct Inner {
    manager: Arc<RunManager>,
    store: Store,
    access: AccessPolicy,
}

/// What the handlers share.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

impl AppState {
    /// Open the store, mark what a previous process left unfinished as `interrupted`, and
    /// start the run manager's slots (needs a tokio runtime).
    pub fn new(executor: Arc<dyn RunExecutor>, config: &ServerConfig) -> Result<Self, ServeError> {
        let access = AccessPolicy::new(
            config.addr.ip(),
            config.token.clone(),
            &config.allowed_hosts,
        )
        .map_err(|e| ServeError::Config(e.to_string()))?;
        if config.queue_limit == 0 {
            return Err(ServeError::Config(
                "--queue-limit must be at least 1".into(),
            ));
        }
        let store = Store::open(&config.db)?.with_retention(config.keep_runs);
        let interrupted = store.mark_interrupted(
            "the server stopped (crash, kill or shutdown) before the run finished",
        )?;
        if interrupted > 0 {
            tracing::warn!(
                interrupted,
                "runs left unfinished by a previous server marked interrupted"
            );
        }
        let manager = RunManager::new(
            executor,
            store.clone(),
            ManagerConfig {
                workers: config.workers,
                queue_limit: config.queue_limit,
                run_timeout: config.run_timeout,
            },
        );
        manager.start();
        Ok(AppState {
            inner: Arc::new(Inner {
                manager,
                store,
                access,
            }),
        })
    }

    /// The run manager.
    pub fn manager(&self) -> &Arc<RunManager> {
        &self.inner.manager
    }

    /// The SQLite store.
    pub fn store(&self) -> &Store {
        &self.inner.store
    }

    /// Who may use the server: `Host`, `Origin`, the bearer token.
    pub fn access(&self) -> &AccessPolicy {
        &self.inner.access
    }
}
