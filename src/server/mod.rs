//! The co-simulation server: a REST/JSON API for runs, sweeps and results over a durable
//! SQLite store, with live progress as server-sent events.
//!
//! - [`manager`]: bounded queue, executor slots, cancel, time limit, live progress;
//! - [`store`]: SQLite in WAL mode (runs, traces, FCD, sweeps);
//! - [`api`]: request/response bodies and their validation;
//! - [`routes`]: handlers, route table, router, OpenAPI document;
//! - [`error`]: [`ApiError`] and the extractors that produce it;
//! - [`guard`]: who may use the server (`Host` against DNS rebinding, `Origin` against
//!   other web pages, the bearer token) and the security headers of every response;
//! - [`figures`]: what the web page draws (downsampled series, frames of a window, sweeps);
//! - [`page`]: the web page itself (`web/`, embedded), served at `/`.
//!
//! Runs are executed by the engine ([`crate::engine`]: the [`RunExecutor`] seam, the local
//! and Ray executors); the server queues them, stores what comes back and shows it.
//! Nothing in the crate but the command line depends on `server`.

pub mod api;
pub mod error;
pub mod figures;
pub mod guard;
pub mod manager;
pub mod page;
pub mod routes;
mod state;
pub mod store;

pub use error::ApiError;
pub use manager::{ManagerConfig, RunManager, Submission};
pub use routes::{route_table, router, ApiDoc};
pub use state::{AppState, ServeError, ServerConfig};
pub use store::{RunStatus, Store};

use crate::engine::{LcsimExecutor, RunExecutor};
use std::path::PathBuf;
use std::sync::Arc;

/// The executor of `lcsim serve`: SUMO runs on a pool of `config.workers` worker
/// processes of this binary, constant-speed runs in-process. SUMO's run files go to a
/// folder next to the database.
/// Without the `sumo` feature, the constant-speed world only.
pub fn default_executor(config: &ServerConfig) -> Result<Arc<dyn RunExecutor>, ServeError> {
    Ok(Arc::new(local_executor(config)?))
}

/// The executor of [`default_executor`] itself (what a Ray executor runs single runs on).
pub fn local_executor(config: &ServerConfig) -> Result<LcsimExecutor, ServeError> {
    let mut runs_dir = config.db.clone().into_os_string();
    runs_dir.push(".runs");
    let runs_dir = PathBuf::from(runs_dir);
    #[cfg(feature = "sumo")]
    let pool = {
        let mut pool = crate::sumo::PoolConfig::from_current_exe()
            .map_err(|e| ServeError::Config(format!("cannot set up the SUMO workers: {e}")))?;
        pool.size = config.workers.max(1);
        // The workers may write only beneath the runs directory, never next to the store.
        std::fs::create_dir_all(&runs_dir).map_err(|e| {
            ServeError::Config(format!("cannot create {}: {e}", runs_dir.display()))
        })?;
        pool.write_dir = Some(runs_dir.clone());
        Some(Arc::new(crate::sumo::Pool::new(pool)))
    };
    #[cfg(not(feature = "sumo"))]
    let pool = None;
    Ok(LcsimExecutor::new(pool, runs_dir))
}

/// Refuse to listen beyond loopback without a token.
pub fn check_exposure(config: &ServerConfig) -> Result<(), ServeError> {
    if !config.addr.ip().is_loopback() && config.token.as_deref().is_none_or(str::is_empty) {
        return Err(ServeError::Config(format!(
            "refusing to listen on {} (not loopback) without a token: pass --token or set LCSIM_TOKEN",
            config.addr
        )));
    }
    Ok(())
}

/// Bind, print the URL, serve until SIGINT/SIGTERM, then cancel what runs and mark what
/// is left `interrupted`.
pub async fn serve(config: ServerConfig, executor: Arc<dyn RunExecutor>) -> Result<(), ServeError> {
    check_exposure(&config)?;
    let state = AppState::new(executor, &config)?;
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|source| ServeError::Bind {
            addr: config.addr,
            source,
        })?;
    let addr = listener.local_addr()?;
    // The one line a script waits for (tests read it to find the port).
    println!("lcsim serving on http://{addr}/api");
    tracing::info!(%addr, db = %config.db.display(), workers = config.workers,
        queue_limit = config.queue_limit, auth = state.access().token().is_some(),
        host_check = state.access().checks_host(), "listening");
    let app = router(state.clone());
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown_signal())
        .await?;
    tracing::info!("shutting down");
    state.manager().shutdown();
    let store = state.store().clone();
    store
        .call(|s| s.mark_interrupted("the server shut down before the run finished"))
        .await?;
    Ok(())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
