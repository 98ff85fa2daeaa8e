//! The durable store: SQLite (WAL mode) holding runs, their traces and FCD exports, and
//! sweeps. Blocking: call it from `spawn_blocking` (see [`Store::call`]).
//!
//! Two connections: one writer (the run manager's updates) and one reader (the API's
//! GETs), so that reads do not wait behind a large trace being written (WAL lets a reader
//! and a writer proceed together).

use rusqlite::{params, Connection, OptionalExtension};
use serde_json::Value;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// A run's life: `queued` -> `running` -> one of the final states. `interrupted` is set
/// at start-up for a run the previous server process left queued or running.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Accepted, waiting for an executor slot.
    Queued,
    /// Executing in a slot.
    Running,
    /// Ran to its end; it has a summary.
    Succeeded,
    /// Ended with an error.
    Failed,
    /// Cancelled by a client.
    Cancelled,
    /// Stopped at the per-run wall-clock limit.
    TimedOut,
    /// Left unfinished by a previous server process.
    Interrupted,
}

impl RunStatus {
    /// Every status, in life order.
    pub const ALL: [RunStatus; 7] = [
        RunStatus::Queued,
        RunStatus::Running,
        RunStatus::Succeeded,
        RunStatus::Failed,
        RunStatus::Cancelled,
        RunStatus::TimedOut,
        RunStatus::Interrupted,
    ];

    /// The status's name in the API and the store (snake_case).
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Queued => "queued",
            RunStatus::Running => "running",
            RunStatus::Succeeded => "succeeded",
            RunStatus::Failed => "failed",
            RunStatus::Cancelled => "cancelled",
            RunStatus::TimedOut => "timed_out",
            RunStatus::Interrupted => "interrupted",
        }
    }

    /// The status of this name (see [`RunStatus::as_str`]), if it is one.
    pub fn parse(s: &str) -> Option<RunStatus> {
        RunStatus::ALL.into_iter().find(|r| r.as_str() == s)
    }

    /// No further change will happen.
    pub fn is_final(self) -> bool {
        !matches!(self, RunStatus::Queued | RunStatus::Running)
    }
}

/// A stored run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// The run's id.
    pub id: String,
    /// The sweep it belongs to, if any.
    pub sweep_id: Option<String>,
    /// Where the run is in its life.
    pub status: RunStatus,
    /// The run request as JSON, defaults filled in.
    pub request: Value,
    /// The exact parameter set of the run, as JSON.
    pub params: Value,
    /// When the run was accepted (ms since the Unix epoch).
    pub created_ms: i64,
    /// When the run started (ms since the Unix epoch).
    pub started_ms: Option<i64>,
    /// When the run reached a final state (ms since the Unix epoch).
    pub finished_ms: Option<i64>,
    /// The run's summary as JSON, once it succeeded.
    pub summary: Option<Value>,
    /// Why the run did not succeed, if it did not.
    pub error: Option<String>,
}

/// A run to insert.
#[derive(Debug, Clone)]
pub struct NewRun {
    /// The run's id.
    pub id: String,
    /// The run request as JSON, defaults filled in.
    pub request: Value,
    /// The exact parameter set of the run, as JSON.
    pub params: Value,
}

/// A stored sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRecord {
    /// The sweep's id.
    pub id: String,
    /// The sweep request as JSON.
    pub request: Value,
    /// When the sweep was accepted (ms since the Unix epoch).
    pub created_ms: i64,
}

/// What a finished run leaves behind.
#[derive(Debug, Clone, Default)]
pub struct Finish<'a> {
    /// The summary as JSON text, if the run succeeded.
    pub summary: Option<&'a str>,
    /// Why the run did not succeed, if it did not.
    pub error: Option<&'a str>,
    /// The trace as JSON (an array of trace steps).
    pub trace: Option<&'a [u8]>,
    /// SUMO's FCD export (XML), if the run made one.
    pub fcd: Option<&'a str>,
}

/// A failure of the store (SQLite or JSON), with its message.
#[derive(Debug, thiserror::Error)]
#[error("store: {0}")]
pub struct StoreError(String);

impl From<rusqlite::Error> for StoreError {
    fn from(e: rusqlite::Error) -> Self {
        StoreError(e.to_string())
    }
}

impl From<serde_json::Error> for StoreError {
    fn from(e: serde_json::Error) -> Self {
        StoreError(e.to_string())
    }
}

/// The result of a store operation.
pub type StoreResult<T> = Result<T, StoreError>;

/// Stored in `PRAGMA user_version`; a newer file is refused rather than misread.
pub const SCHEMA_VERSION: i64 = 1;

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS runs (
    id          TEXT PRIMARY KEY,
    sweep_id    TEXT,
    status      TEXT NOT NULL,
    request     TEXT NOT NULL,
    params      TEXT NOT NULL,
    created_ms  INTEGER NOT NULL,
    started_ms  INTEGER,
    finished_ms INTEGER,
    summary     TEXT,
    error       TEXT
);
CREATE INDEX IF NOT EXISTS runs_by_status ON runs(status);
CREATE INDEX IF NOT EXISTS runs_by_sweep ON runs(sweep_id);
CREATE TABLE IF NOT EXISTS traces (
    run_id   TEXT PRIMARY KEY REFERENCES runs(id),
    encoding TEXT NOT NULL,
    body     BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS fcd (
    run_id TEXT PRIMARY KEY REFERENCES runs(id),
    xml    TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS sweeps (
    id         TEXT PRIMARY KEY,
    request    TEXT NOT NULL,
    created_ms INTEGER NOT NULL
);
";

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// The SQLite store. Cheap to clone (shared connections).
#[derive(Clone)]
pub struct Store {
    writer: Arc<Mutex<Connection>>,
    reader: Arc<Mutex<Connection>>,
}

fn open_connection(path: &Path) -> StoreResult<Connection> {
    let conn = Connection::open(path)?;
    conn.busy_timeout(std::time::Duration::from_secs(10))?;
    let mode: String = conn.query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(StoreError(format!(
            "{} does not support WAL mode (journal_mode = {mode})",
            path.display()
        )));
    }
    conn.execute_batch("PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;")?;
    Ok(conn)
}

fn run_from_row(
    r: &rusqlite::Row<'_>,
) -> rusqlite::Result<(RunRow, String, String, Option<String>)> {
    let status: String = r.get(2)?;
    Ok((
        RunRow {
            id: r.get(0)?,
            sweep_id: r.get(1)?,
            status: RunStatus::parse(&status).unwrap_or(RunStatus::Failed),
            request: Value::Null,
            params: Value::Null,
            created_ms: r.get(5)?,
            started_ms: r.get(6)?,
            finished_ms: r.get(7)?,
            summary: None,
            error: r.get(9)?,
        },
        r.get(3)?,
        r.get(4)?,
        r.get(8)?,
    ))
}

fn decode(row: (RunRow, String, String, Option<String>)) -> StoreResult<RunRow> {
    let (mut run, request, params, summary) = row;
    run.request = serde_json::from_str(&request)?;
    run.params = serde_json::from_str(&params)?;
    run.summary = summary.map(|s| serde_json::from_str(&s)).transpose()?;
    Ok(run)
}

const RUN_COLUMNS: &str =
    "id, sweep_id, status, request, params, created_ms, started_ms, finished_ms, summary, error";

impl Store {
    /// Open (or create) the store at `path` in WAL mode and apply the schema.
    pub fn open(path: &Path) -> StoreResult<Store> {
        let writer = open_connection(path)?;
        let version: i64 = writer.query_row("PRAGMA user_version", [], |r| r.get(0))?;
        if version > SCHEMA_VERSION {
            return Err(StoreError(format!(
                "{} has schema version {version}; this lcsim knows up to {SCHEMA_VERSION}",
                path.display()
            )));
        }
        writer.execute_batch(SCHEMA)?;
        writer.execute_batch(&format!("PRAGMA user_version = {SCHEMA_VERSION}"))?;
        let reader = open_connection(path)?;
        Ok(Store {
            writer: Arc::new(Mutex::new(writer)),
            reader: Arc::new(Mutex::new(reader)),
        })
    }

    fn write<T>(&self, f: impl FnOnce(&mut Connection) -> StoreResult<T>) -> StoreResult<T> {
        let mut conn = self
            .writer
            .lock()
            .map_err(|_| StoreError("writer lock poisoned".into()))?;
        f(&mut conn)
    }

    fn read<T>(&self, f: impl FnOnce(&Connection) -> StoreResult<T>) -> StoreResult<T> {
        let conn = self
            .reader
            .lock()
            .map_err(|_| StoreError("reader lock poisoned".into()))?;
        f(&conn)
    }

    /// Run `f` on a blocking thread (for async callers).
    pub async fn call<T: Send + 'static>(
        &self,
        f: impl FnOnce(&Store) -> StoreResult<T> + Send + 'static,
    ) -> StoreResult<T> {
        let store = self.clone();
        tokio::task::spawn_blocking(move || f(&store))
            .await
            .map_err(|e| StoreError(format!("store task failed: {e}")))?
    }

    /// Mark every run left `queued` or `running` by a previous process as `interrupted`,
    /// with the reason. Returns how many.
    pub fn mark_interrupted(&self, reason: &str) -> StoreResult<usize> {
        let now = now_ms();
        self.write(|c| {
            Ok(c.execute(
                "UPDATE runs SET status = 'interrupted', finished_ms = ?1,
                     error = ?2 || ' (the run was ' || status || ')'
                 WHERE status IN ('queued', 'running')",
                params![now, reason],
            )?)
        })
    }

    /// Insert runs (and the sweep they belong to) in one transaction, all `queued`.
    pub fn insert_runs(&self, runs: &[NewRun], sweep: Option<(&str, &Value)>) -> StoreResult<()> {
        let now = now_ms();
        self.write(|c| {
            let tx = c.transaction()?;
            if let Some((id, request)) = sweep {
                tx.execute(
                    "INSERT INTO sweeps (id, request, created_ms) VALUES (?1, ?2, ?3)",
                    params![id, serde_json::to_string(request)?, now],
                )?;
            }
            {
                let mut stmt = tx.prepare(
                    "INSERT INTO runs (id, sweep_id, status, request, params, created_ms)
                     VALUES (?1, ?2, 'queued', ?3, ?4, ?5)",
                )?;
                for run in runs {
                    stmt.execute(params![
                        run.id,
                        sweep.map(|s| s.0),
                        serde_json::to_string(&run.request)?,
                        serde_json::to_string(&run.params)?,
                        now
                    ])?;
                }
            }
            tx.commit()?;
            Ok(())
        })
    }

    /// `queued` -> `running`. Returns false if the run was not queued (cancelled meanwhile).
    pub fn mark_running(&self, id: &str) -> StoreResult<bool> {
        let now = now_ms();
        self.write(|c| {
            Ok(c.execute(
                "UPDATE runs SET status = 'running', started_ms = ?2
                 WHERE id = ?1 AND status = 'queued'",
                params![id, now],
            )? == 1)
        })
    }

    /// Record a run's final state with what it left behind, in one transaction.
    pub fn finish(&self, id: &str, status: RunStatus, what: Finish<'_>) -> StoreResult<()> {
        let now = now_ms();
        self.write(|c| {
            let tx = c.transaction()?;
            tx.execute(
                "UPDATE runs SET status = ?2, finished_ms = ?3, summary = ?4, error = ?5
                 WHERE id = ?1",
                params![id, status.as_str(), now, what.summary, what.error],
            )?;
            if let Some(body) = what.trace {
                tx.execute(
                    "INSERT OR REPLACE INTO traces (run_id, encoding, body) VALUES (?1, 'json', ?2)",
                    params![id, body],
                )?;
            }
            if let Some(xml) = what.fcd {
                tx.execute(
                    "INSERT OR REPLACE INTO fcd (run_id, xml) VALUES (?1, ?2)",
                    params![id, xml],
                )?;
            }
            tx.commit()?;
            Ok(())
        })
    }

    /// The run of this id, if there is one.
    pub fn get_run(&self, id: &str) -> StoreResult<Option<RunRow>> {
        self.read(|c| {
            let row = c
                .query_row(
                    &format!("SELECT {RUN_COLUMNS} FROM runs WHERE id = ?1"),
                    params![id],
                    run_from_row,
                )
                .optional()?;
            row.map(decode).transpose()
        })
    }

    /// Runs, newest first, optionally of one status; and the total count matching.
    pub fn list_runs(
        &self,
        status: Option<RunStatus>,
        limit: u32,
        offset: u32,
    ) -> StoreResult<(Vec<RunRow>, u64)> {
        self.read(|c| {
            let status = status.map(RunStatus::as_str);
            let total: i64 = c.query_row(
                "SELECT COUNT(*) FROM runs WHERE ?1 IS NULL OR status = ?1",
                params![status],
                |r| r.get(0),
            )?;
            let mut stmt = c.prepare(&format!(
                "SELECT {RUN_COLUMNS} FROM runs WHERE ?1 IS NULL OR status = ?1
                 ORDER BY rowid DESC LIMIT ?2 OFFSET ?3"
            ))?;
            let rows = stmt
                .query_map(params![status, limit, offset], run_from_row)?
                .collect::<Result<Vec<_>, _>>()?;
            let runs = rows
                .into_iter()
                .map(decode)
                .collect::<StoreResult<Vec<_>>>()?;
            Ok((runs, total as u64))
        })
    }

    /// The stored trace (JSON bytes), if any.
    pub fn trace(&self, id: &str) -> StoreResult<Option<Vec<u8>>> {
        self.read(|c| {
            Ok(c.query_row(
                "SELECT body FROM traces WHERE run_id = ?1",
                params![id],
                |r| r.get(0),
            )
            .optional()?)
        })
    }

    /// The stored FCD export (XML), if any.
    pub fn fcd(&self, id: &str) -> StoreResult<Option<String>> {
        self.read(|c| {
            Ok(
                c.query_row("SELECT xml FROM fcd WHERE run_id = ?1", params![id], |r| {
                    r.get(0)
                })
                .optional()?,
            )
        })
    }

    /// The sweep of this id and its runs, if there is one.
    pub fn get_sweep(&self, id: &str) -> StoreResult<Option<(SweepRecord, Vec<RunRow>)>> {
        self.read(|c| {
            let sweep = c
                .query_row(
                    "SELECT id, request, created_ms FROM sweeps WHERE id = ?1",
                    params![id],
                    |r| {
                        Ok((
                            r.get::<_, String>(0)?,
                            r.get::<_, String>(1)?,
                            r.get::<_, i64>(2)?,
                        ))
                    },
                )
                .optional()?;
            let Some((id, request, created_ms)) = sweep else {
                return Ok(None);
            };
            let mut stmt = c.prepare(&format!(
                "SELECT {RUN_COLUMNS} FROM runs WHERE sweep_id = ?1 ORDER BY rowid"
            ))?;
            let rows = stmt
                .query_map(params![id], run_from_row)?
                .collect::<Result<Vec<_>, _>>()?;
            let runs = rows
                .into_iter()
                .map(decode)
                .collect::<StoreResult<Vec<_>>>()?;
            Ok(Some((
                SweepRecord {
                    id,
                    request: serde_json::from_str(&request)?,
                    created_ms,
                },
                runs,
            )))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn new_run(id: &str) -> NewRun {
        NewRun {
            id: id.into(),
            request: serde_json::json!({"scenario": "paper-medium"}),
            params: serde_json::json!({}),
        }
    }

    #[test]
    fn runs_survive_reopening_and_unfinished_ones_are_interrupted() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        {
            let store = Store::open(&path).unwrap();
            store
                .insert_runs(&[new_run("a"), new_run("b"), new_run("c")], None)
                .unwrap();
            assert!(store.mark_running("a").unwrap());
            assert!(store.mark_running("b").unwrap());
            store
                .finish(
                    "a",
                    RunStatus::Succeeded,
                    Finish {
                        summary: Some("{\"steps\":3}"),
                        trace: Some(b"[1,2,3]"),
                        ..Finish::default()
                    },
                )
                .unwrap();
        }
        let store = Store::open(&path).unwrap();
        assert_eq!(store.mark_interrupted("server restarted").unwrap(), 2);
        let a = store.get_run("a").unwrap().unwrap();
        assert_eq!(a.status, RunStatus::Succeeded);
        assert_eq!(a.summary, Some(serde_json::json!({"steps": 3})));
        assert_eq!(store.trace("a").unwrap().unwrap(), b"[1,2,3]");
        let b = store.get_run("b").unwrap().unwrap();
        assert_eq!(b.status, RunStatus::Interrupted);
        assert!(b.error.unwrap().contains("running"));
        let c = store.get_run("c").unwrap().unwrap();
        assert!(c.error.unwrap().contains("queued"));
        assert!(
            !store.mark_running("c").unwrap(),
            "an interrupted run stays so"
        );
        let (all, total) = store.list_runs(None, 2, 0).unwrap();
        assert_eq!((all.len(), total), (2, 3));
        assert_eq!(all[0].id, "c", "newest first");
        let (done, total) = store.list_runs(Some(RunStatus::Succeeded), 10, 0).unwrap();
        assert_eq!((done.len(), total), (1, 1));
        assert!(store.get_run("zzz").unwrap().is_none());
    }

    #[test]
    fn a_store_from_a_newer_lcsim_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.sqlite");
        drop(Store::open(&path).unwrap());
        Connection::open(&path)
            .unwrap()
            .execute_batch("PRAGMA user_version = 99")
            .unwrap();
        let err = Store::open(&path).err().expect("refused");
        assert!(err.to_string().contains("schema version 99"), "{err}");
    }
}
