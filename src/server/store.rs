//! The durable store: SQLite (WAL mode) holding runs, their traces and FCD exports, and
//! sweeps. Blocking: call it from `spawn_blocking` (see [`Store::call`]).
//!
//! Two connections: one writer (the run manager's updates) and one reader (the API's
//! GETs), so that reads do not wait behind a large trace being written (WAL lets a reader
//! and a writer proceed together).

use rusqlite::{params, Connection, OptionalExtension};
use serde_json::Value;
use std::io::Read as _;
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
    /// Whether the run's trace and FCD export are stored (false: summary only).
    pub keep_trace: bool,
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
    /// Store its trace and FCD export (false: its summary and metadata only).
    pub keep_trace: bool,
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

/// A stored sweep with its number of runs and of finished runs.
pub type SweepCounts = (SweepRecord, u64, u64);

/// What a finished run leaves behind.
#[derive(Debug, Clone, Default)]
pub struct Finish {
    /// The summary as JSON text, if the run succeeded.
    pub summary: Option<String>,
    /// Why the run did not succeed, if it did not.
    pub error: Option<String>,
    /// The trace as JSON (an array of trace steps).
    pub trace: Option<Vec<u8>>,
    /// SUMO's FCD export (XML), if the run made one.
    pub fcd: Option<String>,
    /// The road the run drove on (`lcsim::road::RoadLayout` as JSON), kept with the trace.
    pub road: Option<String>,
    /// The files SUMO wrote for the scenario's additional files (name, XML): kept with
    /// every run, summaries-only ones included (they are the scenario's own measurements).
    pub outputs: Vec<(String, String)>,
}

impl Finish {
    /// A run that left nothing but the reason it did not succeed.
    pub fn error(message: impl Into<String>) -> Self {
        Finish {
            error: Some(message.into()),
            ..Finish::default()
        }
    }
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
/// Version 2: traces and FCD exports are stored zstd-compressed (`encoding` says how).
/// Version 3: `runs.keep_trace` (0 for a sweep's run that keeps its summary only).
/// Version 4: `runs.road` (the run's road layout as JSON, kept with its trace).
pub const SCHEMA_VERSION: i64 = 4;

/// Bytes of a stored trace handed to the HTTP body at a time when it is streamed.
pub const TRACE_CHUNK_BYTES: usize = 64 * 1024;

/// zstd level of stored traces and FCD: level 3 is zstd's default, a few ms per run for
/// about 6x on a trace and 15x on an FCD export; higher levels gain little on float-heavy JSON.
const COMPRESSION_LEVEL: i32 = 3;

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
    error       TEXT,
    keep_trace  INTEGER NOT NULL DEFAULT 1,
    road        TEXT
);
CREATE INDEX IF NOT EXISTS runs_by_status ON runs(status);
CREATE INDEX IF NOT EXISTS runs_by_sweep ON runs(sweep_id);
CREATE TABLE IF NOT EXISTS traces (
    run_id   TEXT PRIMARY KEY REFERENCES runs(id),
    encoding TEXT NOT NULL,
    body     BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS fcd (
    run_id   TEXT PRIMARY KEY REFERENCES runs(id),
    xml      BLOB NOT NULL,
    encoding TEXT NOT NULL DEFAULT 'xml'
);
CREATE TABLE IF NOT EXISTS outputs (
    run_id   TEXT NOT NULL REFERENCES runs(id),
    name     TEXT NOT NULL,
    encoding TEXT NOT NULL,
    body     BLOB NOT NULL,
    PRIMARY KEY (run_id, name)
);
CREATE TABLE IF NOT EXISTS sweeps (
    id         TEXT PRIMARY KEY,
    request    TEXT NOT NULL,
    created_ms INTEGER NOT NULL
);
";

fn compress(bytes: &[u8]) -> StoreResult<Vec<u8>> {
    zstd::encode_all(bytes, COMPRESSION_LEVEL).map_err(|e| StoreError(format!("compressing: {e}")))
}

/// A stored body in its encoding: plain (`json`, `xml`, schema version 1) or `*+zstd`.
fn decode_body(body: Vec<u8>, encoding: &str) -> StoreResult<Vec<u8>> {
    match encoding {
        "json" | "xml" => Ok(body),
        "json+zstd" | "xml+zstd" => zstd::decode_all(&body[..])
            .map_err(|e| StoreError(format!("decompressing a stored {encoding} body: {e}"))),
        other => Err(StoreError(format!("unknown stored encoding `{other}`"))),
    }
}

/// A body as the store holds it (compressed or, from a version 1 store, plain).
pub struct StoredBody {
    body: Vec<u8>,
    encoding: String,
}

impl StoredBody {
    /// A reader of the decoded body, decompressing as it is read.
    pub fn reader(self) -> StoreResult<Box<dyn std::io::Read + Send>> {
        let plain = std::io::Cursor::new(self.body);
        match self.encoding.as_str() {
            "json" | "xml" => Ok(Box::new(plain)),
            "json+zstd" | "xml+zstd" => Ok(Box::new(
                zstd::stream::read::Decoder::new(plain)
                    .map_err(|e| StoreError(format!("decompressing a stored body: {e}")))?,
            )),
            other => Err(StoreError(format!("unknown stored encoding `{other}`"))),
        }
    }
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    epoch_ms(std::time::SystemTime::now())
}

/// `t` in milliseconds since the Unix epoch, as the store keeps times.
pub fn epoch_ms(t: std::time::SystemTime) -> i64 {
    t.duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// The SQLite store. Cheap to clone (shared connections).
#[derive(Clone)]
pub struct Store {
    writer: Arc<Mutex<Connection>>,
    reader: Arc<Mutex<Connection>>,
    /// Retention: how many finished runs to keep (None: all).
    keep_runs: Option<usize>,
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
            keep_trace: r.get(10)?,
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

const RUN_COLUMNS: &str = "id, sweep_id, status, request, params, created_ms, started_ms, \
     finished_ms, summary, error, keep_trace";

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
        if version == 1 {
            // Version 1 stored FCD as plain text without an encoding column.
            writer
                .execute_batch("ALTER TABLE fcd ADD COLUMN encoding TEXT NOT NULL DEFAULT 'xml'")?;
        }
        if (1..=2).contains(&version) {
            // Versions 1 and 2 kept every run's trace.
            writer.execute_batch(
                "ALTER TABLE runs ADD COLUMN keep_trace INTEGER NOT NULL DEFAULT 1",
            )?;
        }
        if (1..=3).contains(&version) {
            // Versions 1 to 3 did not keep the road: those runs have none.
            writer.execute_batch("ALTER TABLE runs ADD COLUMN road TEXT")?;
        }
        writer.execute_batch(&format!("PRAGMA user_version = {SCHEMA_VERSION}"))?;
        let reader = open_connection(path)?;
        Ok(Store {
            writer: Arc::new(Mutex::new(writer)),
            reader: Arc::new(Mutex::new(reader)),
            keep_runs: None,
        })
    }

    /// Keep only the newest `n` finished runs (and their traces and FCD); older ones are
    /// deleted as new runs finish. Queued and running runs are never pruned.
    pub fn with_retention(mut self, keep_runs: Option<usize>) -> Self {
        self.keep_runs = keep_runs;
        self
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
                    "INSERT INTO runs (id, sweep_id, status, request, params, created_ms, keep_trace)
                     VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6)",
                )?;
                for run in runs {
                    stmt.execute(params![
                        run.id,
                        sweep.map(|s| s.0),
                        serde_json::to_string(&run.request)?,
                        serde_json::to_string(&run.params)?,
                        now,
                        run.keep_trace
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

    /// Record a run's final state with what it left behind, in one transaction. A run
    /// inserted with `keep_trace: false` stores no trace or FCD, whatever `what` holds.
    pub fn finish(&self, id: &str, status: RunStatus, what: &Finish) -> StoreResult<()> {
        let now = now_ms();
        // Compressed before the writer lock is taken, so other writes do not wait on it.
        let trace = what.trace.as_deref().map(compress).transpose()?;
        let fcd = what
            .fcd
            .as_deref()
            .map(|x| compress(x.as_bytes()))
            .transpose()?;
        let outputs = what
            .outputs
            .iter()
            .map(|(name, xml)| Ok((name, compress(xml.as_bytes())?)))
            .collect::<StoreResult<Vec<_>>>()?;
        let keep = self.keep_runs;
        self.write(|c| {
            let tx = c.transaction()?;
            let keep_trace: bool = tx
                .query_row(
                    "SELECT keep_trace FROM runs WHERE id = ?1",
                    params![id],
                    |r| r.get(0),
                )
                .optional()?
                .unwrap_or(true);
            let (trace, fcd, road) = if keep_trace {
                (trace, fcd, what.road.as_deref())
            } else {
                (None, None, None)
            };
            tx.execute(
                "UPDATE runs SET status = ?2, finished_ms = ?3, summary = ?4, error = ?5,
                 road = ?6 WHERE id = ?1",
                params![id, status.as_str(), now, what.summary, what.error, road],
            )?;
            if let Some(body) = &trace {
                tx.execute(
                    "INSERT OR REPLACE INTO traces (run_id, encoding, body) VALUES (?1, 'json+zstd', ?2)",
                    params![id, body],
                )?;
            }
            if let Some(xml) = &fcd {
                tx.execute(
                    "INSERT OR REPLACE INTO fcd (run_id, xml, encoding) VALUES (?1, ?2, 'xml+zstd')",
                    params![id, xml],
                )?;
            }
            for (name, body) in &outputs {
                tx.execute(
                    "INSERT OR REPLACE INTO outputs (run_id, name, encoding, body)
                     VALUES (?1, ?2, 'xml+zstd', ?3)",
                    params![id, name, body],
                )?;
            }
            if let Some(keep) = keep {
                // The newest `keep` finished runs stay; older finished ones go, with their
                // traces and FCD (rowid order is creation order).
                let old = "SELECT id FROM runs WHERE status NOT IN ('queued', 'running')
                           ORDER BY rowid DESC LIMIT -1 OFFSET ?1";
                for table in ["traces", "fcd", "outputs"] {
                    tx.execute(
                        &format!("DELETE FROM {table} WHERE run_id IN ({old})"),
                        params![keep as i64],
                    )?;
                }
                tx.execute(
                    &format!("DELETE FROM runs WHERE id IN ({old})"),
                    params![keep as i64],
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

    /// The stored trace (JSON bytes), if any, decompressed whole (see [`Store::trace_body`]
    /// for the streamed form the API uses).
    pub fn trace(&self, id: &str) -> StoreResult<Option<Vec<u8>>> {
        self.trace_body(id)?
            .map(|body| {
                let mut out = Vec::new();
                body.reader()?
                    .read_to_end(&mut out)
                    .map_err(|e| StoreError(format!("decompressing a stored trace: {e}")))?;
                Ok(out)
            })
            .transpose()
    }

    /// The stored trace as stored (compressed), if any. Only this blob is read under the
    /// reader lock; the caller decompresses it after the lock is released, chunk by chunk.
    pub fn trace_body(&self, id: &str) -> StoreResult<Option<StoredBody>> {
        self.read(|c| {
            Ok(c.query_row(
                "SELECT body, encoding FROM traces WHERE run_id = ?1",
                params![id],
                |r| {
                    Ok(StoredBody {
                        body: r.get(0)?,
                        encoding: r.get(1)?,
                    })
                },
            )
            .optional()?)
        })
    }

    /// The stored road of a run (`lcsim::road::RoadLayout` as JSON), if it has one: runs
    /// that kept their trace, stored by an lcsim with schema version 4 or later.
    pub fn road(&self, id: &str) -> StoreResult<Option<Value>> {
        let text: Option<String> = self.read(|c| {
            Ok(
                c.query_row("SELECT road FROM runs WHERE id = ?1", params![id], |r| {
                    r.get(0)
                })
                .optional()?
                .flatten(),
            )
        })?;
        Ok(text.map(|t| serde_json::from_str(&t)).transpose()?)
    }

    /// The stored FCD export (XML), if any.
    pub fn fcd(&self, id: &str) -> StoreResult<Option<String>> {
        let stored: Option<(Vec<u8>, String)> = self.read(|c| {
            Ok(c.query_row(
                "SELECT CAST(xml AS BLOB), encoding FROM fcd WHERE run_id = ?1",
                params![id],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?)
        })?;
        stored
            .map(|(body, encoding)| {
                let bytes = decode_body(body, &encoding)?;
                String::from_utf8(bytes).map_err(|e| StoreError(format!("FCD is not UTF-8: {e}")))
            })
            .transpose()
    }

    /// The names and sizes (bytes, uncompressed) of a run's scenario outputs, by name.
    pub fn outputs(&self, id: &str) -> StoreResult<Vec<(String, u64)>> {
        let stored: Vec<(String, Vec<u8>, String)> = self.read(|c| {
            let mut stmt = c.prepare(
                "SELECT name, body, encoding FROM outputs WHERE run_id = ?1 ORDER BY name",
            )?;
            let rows = stmt
                .query_map(params![id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect::<Result<Vec<_>, _>>()?;
            Ok(rows)
        })?;
        stored
            .into_iter()
            .map(|(name, body, encoding)| Ok((name, decode_body(body, &encoding)?.len() as u64)))
            .collect()
    }

    /// One of a run's scenario outputs (XML), if it has one of that name.
    pub fn output(&self, id: &str, name: &str) -> StoreResult<Option<String>> {
        let stored: Option<(Vec<u8>, String)> = self.read(|c| {
            Ok(c.query_row(
                "SELECT body, encoding FROM outputs WHERE run_id = ?1 AND name = ?2",
                params![id, name],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?)
        })?;
        stored
            .map(|(body, encoding)| {
                let bytes = decode_body(body, &encoding)?;
                String::from_utf8(bytes)
                    .map_err(|e| StoreError(format!("an output is not UTF-8: {e}")))
            })
            .transpose()
    }

    /// Bytes the store holds for one run, as stored: its row's request, parameters,
    /// summary and error, and its trace and FCD export (for the README's figures and the
    /// retention and summaries-only tests). SQLite's own page and index overhead is not
    /// counted.
    pub fn stored_bytes(&self, id: &str) -> StoreResult<u64> {
        self.read(|c| {
            let n: i64 = c.query_row(
                "SELECT COALESCE((SELECT length(CAST(request AS BLOB)) + length(CAST(params AS BLOB))
                                         + COALESCE(length(CAST(summary AS BLOB)), 0)
                                         + COALESCE(length(CAST(error AS BLOB)), 0)
                                         + COALESCE(length(CAST(road AS BLOB)), 0)
                                  FROM runs WHERE id = ?1), 0)
                      + COALESCE((SELECT length(body) FROM traces WHERE run_id = ?1), 0)
                      + COALESCE((SELECT length(CAST(xml AS BLOB)) FROM fcd WHERE run_id = ?1), 0)",
                params![id],
                |r| r.get(0),
            )?;
            Ok(n as u64)
        })
    }

    /// Sweeps, newest first, each with its number of runs and of finished runs; and the
    /// number of sweeps.
    pub fn list_sweeps(&self, limit: u32, offset: u32) -> StoreResult<(Vec<SweepCounts>, u64)> {
        self.read(|c| {
            let total: i64 = c.query_row("SELECT COUNT(*) FROM sweeps", [], |r| r.get(0))?;
            let mut stmt = c.prepare(
                "SELECT s.id, s.request, s.created_ms,
                        (SELECT COUNT(*) FROM runs r WHERE r.sweep_id = s.id),
                        (SELECT COUNT(*) FROM runs r WHERE r.sweep_id = s.id
                            AND r.status NOT IN ('queued', 'running'))
                 FROM sweeps s ORDER BY s.rowid DESC LIMIT ?1 OFFSET ?2",
            )?;
            let rows = stmt
                .query_map(params![limit, offset], |r| {
                    Ok((
                        r.get::<_, String>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, i64>(2)?,
                        r.get::<_, i64>(3)?,
                        r.get::<_, i64>(4)?,
                    ))
                })?
                .collect::<Result<Vec<_>, _>>()?;
            let sweeps = rows
                .into_iter()
                .map(|(id, request, created_ms, n, done)| {
                    Ok((
                        SweepRecord {
                            id,
                            request: serde_json::from_str(&request)?,
                            created_ms,
                        },
                        n as u64,
                        done as u64,
                    ))
                })
                .collect::<StoreResult<Vec<_>>>()?;
            Ok((sweeps, total as u64))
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
            keep_trace: true,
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
                    &Finish {
                        summary: Some("{\"steps\":3}".into()),
                        trace: Some(b"[1,2,3]".to_vec()),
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

    #[test]
    fn traces_and_fcd_are_stored_compressed_and_read_back_whole() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("s.sqlite")).unwrap();
        store.insert_runs(&[new_run("c")], None).unwrap();
        // A trace-like body: repetitive JSON, as real traces are.
        let trace: Vec<u8> = serde_json::to_vec(
            &(0..2000)
                .map(|k| serde_json::json!({"t": k as f64 * 0.05, "ego": {"x": k as f64 * 0.65, "y": 0.0}}))
                .collect::<Vec<_>>(),
        )
        .unwrap();
        let fcd = "<fcd-export>\n".to_string() + &"  <timestep time=\"0.00\"/>\n".repeat(2000);
        let loops = "<detector>\n".to_string() + &"  <interval begin=\"0\"/>\n".repeat(100);
        store
            .finish(
                "c",
                RunStatus::Succeeded,
                &Finish {
                    summary: Some("{}".into()),
                    error: None,
                    trace: Some(trace.clone()),
                    fcd: Some(fcd.clone()),
                    road: Some("{\"lanes\":[]}".into()),
                    outputs: vec![("0-loops.xml".into(), loops.clone())],
                },
            )
            .unwrap();
        assert_eq!(store.trace("c").unwrap().unwrap(), trace);
        assert_eq!(store.fcd("c").unwrap().unwrap(), fcd);
        assert_eq!(
            store.outputs("c").unwrap(),
            vec![("0-loops.xml".to_string(), loops.len() as u64)]
        );
        assert_eq!(store.output("c", "0-loops.xml").unwrap(), Some(loops));
        assert_eq!(store.output("c", "other.xml").unwrap(), None);
        assert_eq!(
            store.road("c").unwrap(),
            Some(serde_json::json!({"lanes": []}))
        );
        let stored = store.stored_bytes("c").unwrap();
        assert!(
            stored * 10 < (trace.len() + fcd.len()) as u64,
            "{stored} bytes stored for {} + {}",
            trace.len(),
            fcd.len()
        );
    }

    #[test]
    fn a_summary_only_run_stores_no_trace_nor_fcd() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("k.sqlite")).unwrap();
        let mut lean = new_run("lean");
        lean.keep_trace = false;
        store.insert_runs(&[lean, new_run("full")], None).unwrap();
        for id in ["lean", "full"] {
            store
                .finish(
                    id,
                    RunStatus::Succeeded,
                    &Finish {
                        summary: Some("{\"steps\":3}".into()),
                        error: None,
                        trace: Some(vec![b'1'; 4096]),
                        fcd: Some("<fcd-export/>".into()),
                        road: Some("{}".into()),
                        outputs: Vec::new(),
                    },
                )
                .unwrap();
        }
        let lean = store.get_run("lean").unwrap().unwrap();
        assert!(!lean.keep_trace);
        assert_eq!(lean.summary, Some(serde_json::json!({"steps": 3})));
        assert!(store.trace("lean").unwrap().is_none());
        assert!(store.fcd("lean").unwrap().is_none());
        assert!(
            store.road("lean").unwrap().is_none(),
            "kept with the trace only"
        );
        assert_eq!(store.road("full").unwrap(), Some(serde_json::json!({})));
        assert!(store.get_run("full").unwrap().unwrap().keep_trace);
        assert_eq!(store.trace("full").unwrap().unwrap(), vec![b'1'; 4096]);
        assert!(store.stored_bytes("lean").unwrap() < store.stored_bytes("full").unwrap());
    }

    #[test]
    fn a_version_1_store_is_migrated_and_its_plain_bodies_still_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v1.sqlite");
        {
            let c = Connection::open(&path).unwrap();
            c.execute_batch(
                "CREATE TABLE runs (id TEXT PRIMARY KEY, sweep_id TEXT, status TEXT NOT NULL,
                     request TEXT NOT NULL, params TEXT NOT NULL, created_ms INTEGER NOT NULL,
                     started_ms INTEGER, finished_ms INTEGER, summary TEXT, error TEXT);
                 CREATE TABLE traces (run_id TEXT PRIMARY KEY, encoding TEXT NOT NULL, body BLOB NOT NULL);
                 CREATE TABLE fcd (run_id TEXT PRIMARY KEY, xml TEXT NOT NULL);
                 INSERT INTO runs VALUES ('old', NULL, 'succeeded', '{}', '{}', 1, 2, 3, '{}', NULL);
                 INSERT INTO traces VALUES ('old', 'json', CAST('[1,2]' AS BLOB));
                 INSERT INTO fcd VALUES ('old', '<fcd-export/>');
                 PRAGMA user_version = 1;",
            )
            .unwrap();
        }
        let store = Store::open(&path).unwrap();
        assert!(store.get_run("old").unwrap().unwrap().keep_trace);
        assert_eq!(store.trace("old").unwrap().unwrap(), b"[1,2]");
        assert_eq!(store.fcd("old").unwrap().unwrap(), "<fcd-export/>");
        assert!(
            store.road("old").unwrap().is_none(),
            "old runs have no road"
        );
        assert!(store.road("nonexistent").unwrap().is_none());
    }

    #[test]
    fn retention_keeps_the_newest_finished_runs_and_never_a_queued_one() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("r.sqlite"))
            .unwrap()
            .with_retention(Some(2));
        let ids = ["r1", "r2", "r3", "r4"];
        store.insert_runs(&ids.map(new_run), None).unwrap();
        for id in &ids[..3] {
            store
                .finish(
                    id,
                    RunStatus::Succeeded,
                    &Finish {
                        summary: Some("{}".into()),
                        error: None,
                        trace: Some(b"[]".to_vec()),
                        fcd: None,
                        road: None,
                        outputs: Vec::new(),
                    },
                )
                .unwrap();
        }
        assert!(
            store.get_run("r1").unwrap().is_none(),
            "the oldest finished run is gone"
        );
        assert!(store.trace("r1").unwrap().is_none());
        assert!(store.get_run("r2").unwrap().is_some() && store.get_run("r3").unwrap().is_some());
        assert_eq!(
            store.get_run("r4").unwrap().unwrap().status,
            RunStatus::Queued,
            "queued runs are never pruned"
        );
    }
}
