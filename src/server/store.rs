//! The durable store: SQLite (WAL mode) holding runs, their traces and FCD exports, and
//! sweeps. Blocking: call it from `spawn_blocking` (see [`Store::call`]).
//!
//! A finished run has one row per ego in `egos`: its main ego (role `ego`) and each fleet
//! ego lcsim drove besides it (role `fleet`), with its driver, end, summary and, for a fleet
//! ego of a run that keeps its trace, its trace. The main ego's trace is the run's own (in
//! `traces`), never stored twice.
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
    /// The traffic measures of the run (`lcsim::record::TrafficMeasures` as JSON), when
    /// SUMO's FCD gave them; kept with every run, summaries-only ones included.
    pub traffic: Option<Value>,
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
    /// The run's traffic measures (`lcsim::record::TrafficMeasures` as JSON), if SUMO's
    /// FCD gave them: kept with every run (a penetration sweep's figure is made of them).
    pub traffic: Option<String>,
    /// The files SUMO wrote for the scenario's additional files (name, XML): kept with
    /// every run, summaries-only ones included (they are the scenario's own measurements).
    pub outputs: Vec<(String, String)>,
    /// The run's egos: the main ego first, then the fleet in takeover order. Kept with
    /// every run that has a record; a fleet ego's trace only when the run keeps its trace.
    pub egos: Vec<NewEgo>,
}

/// What an ego is to its run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum EgoRole {
    /// The run's main ego (the request's `ego`, or the built-in scenario's).
    Ego,
    /// A further vehicle lcsim drove in the same run (`egos`, `lcsim.controller`,
    /// `penetration`).
    Fleet,
}

impl EgoRole {
    /// The role's name in the API and the store.
    pub fn as_str(self) -> &'static str {
        match self {
            EgoRole::Ego => "ego",
            EgoRole::Fleet => "fleet",
        }
    }

    fn parse(s: &str) -> EgoRole {
        if s == "ego" {
            EgoRole::Ego
        } else {
            EgoRole::Fleet
        }
    }
}

/// One ego of a finished run, to store.
#[derive(Debug, Clone)]
pub struct NewEgo {
    /// Its vehicle id.
    pub id: String,
    /// Main ego or fleet.
    pub role: EgoRole,
    /// Who drove it (`cdt-apf-mpc`, `apf-mpc`, `sumo`, ...).
    pub driver: String,
    /// Why its record ended (`lcsim::record::EndReason` as named in JSON).
    pub end: Option<String>,
    /// What failed, when its record ended in a failure.
    pub failure: Option<String>,
    /// Its summary as JSON text (`lcsim::record::Summary`).
    pub summary: String,
    /// The last rho_e its decision core reported (None: none reported).
    pub rho_e: Option<f64>,
    /// Its trace as JSON (an array of trace steps); ignored for the main ego, whose trace
    /// is the run's own ([`Finish::trace`]).
    pub trace: Option<Vec<u8>>,
}

/// A stored ego of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct EgoRow {
    /// Its vehicle id.
    pub id: String,
    /// Main ego or fleet.
    pub role: EgoRole,
    /// Who drove it.
    pub driver: String,
    /// Why its record ended.
    pub end: Option<String>,
    /// What failed, when its record ended in a failure.
    pub failure: Option<String>,
    /// Its summary.
    pub summary: Value,
    /// The last rho_e its decision core reported.
    pub rho_e: Option<f64>,
    /// Whether its trace is stored.
    pub has_trace: bool,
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
/// Version 5: `egos` (one row per ego of a finished run: the main ego and the fleet).
/// Version 6: `runs.traffic` (the traffic measures SUMO's FCD gave the run, as JSON).
pub const SCHEMA_VERSION: i64 = 6;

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
    road        TEXT,
    traffic     TEXT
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
CREATE TABLE IF NOT EXISTS egos (
    run_id     TEXT NOT NULL REFERENCES runs(id),
    ego_id     TEXT NOT NULL,
    position   INTEGER NOT NULL,
    role       TEXT NOT NULL,
    driver     TEXT NOT NULL,
    end_reason TEXT,
    failure    TEXT,
    summary    TEXT NOT NULL,
    rho_e      REAL,
    encoding   TEXT,
    trace      BLOB,
    PRIMARY KEY (run_id, ego_id)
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

/// A run's row with its JSON columns still as text: request, params, summary, traffic.
type RawRun = (RunRow, String, String, Option<String>, Option<String>);

fn run_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<RawRun> {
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
            traffic: None,
        },
        r.get(3)?,
        r.get(4)?,
        r.get(8)?,
        r.get(11)?,
    ))
}

fn decode((mut run, request, params, summary, traffic): RawRun) -> StoreResult<RunRow> {
    run.request = serde_json::from_str(&request)?;
    run.params = serde_json::from_str(&params)?;
    run.summary = summary.map(|s| serde_json::from_str(&s)).transpose()?;
    run.traffic = traffic.map(|s| serde_json::from_str(&s)).transpose()?;
    Ok(run)
}

/// An ego row's columns, from `egos e` (the main ego's trace is the run's, in `traces`).
const EGO_COLUMNS: &str = "e.ego_id, e.role, e.driver, e.end_reason, e.failure, e.summary, \
     e.rho_e, e.trace IS NOT NULL OR (e.role = 'ego' AND EXISTS \
     (SELECT 1 FROM traces t WHERE t.run_id = e.run_id))";

fn ego_at(r: &rusqlite::Row<'_>, from: usize) -> rusqlite::Result<(EgoRow, String)> {
    let role: String = r.get(from + 1)?;
    Ok((
        EgoRow {
            id: r.get(from)?,
            role: EgoRole::parse(&role),
            driver: r.get(from + 2)?,
            end: r.get(from + 3)?,
            failure: r.get(from + 4)?,
            summary: Value::Null,
            rho_e: r.get(from + 6)?,
            has_trace: r.get(from + 7)?,
        },
        r.get(from + 5)?,
    ))
}

fn ego_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<(EgoRow, String)> {
    ego_at(r, 0)
}

fn decode_ego((mut ego, summary): (EgoRow, String)) -> StoreResult<EgoRow> {
    ego.summary = serde_json::from_str(&summary)?;
    Ok(ego)
}

const RUN_COLUMNS: &str = "id, sweep_id, status, request, params, created_ms, started_ms, \
     finished_ms, summary, error, keep_trace, traffic";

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
        if (1..=5).contains(&version) {
            // Versions 1 to 5 did not keep traffic measures: those runs have none.
            writer.execute_batch("ALTER TABLE runs ADD COLUMN traffic TEXT")?;
        }
        if (1..=4).contains(&version) {
            // Versions 1 to 4 kept no ego rows: a run with a summary gets its main ego's,
            // from its request and summary (the built-in scenarios' ego is `ego`); its
            // trace is the run's own, as for a new run.
            writer.execute_batch(
                "INSERT OR IGNORE INTO egos
                     (run_id, ego_id, position, role, driver, end_reason, failure, summary, rho_e)
                 SELECT id, COALESCE(json_extract(request, '$.ego'), 'ego'), 0, 'ego',
                        COALESCE(json_extract(request, '$.controller'), ''),
                        json_extract(summary, '$.end'),
                        CASE WHEN status = 'failed' THEN error END,
                        summary, json_extract(summary, '$.rho_e')
                 FROM runs WHERE summary IS NOT NULL",
            )?;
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
        let ego_traces = what
            .egos
            .iter()
            .map(|e| match (e.role, &e.trace) {
                (EgoRole::Fleet, Some(t)) => compress(t).map(Some),
                _ => Ok(None),
            })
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
                 road = ?6, traffic = ?7 WHERE id = ?1",
                params![id, status.as_str(), now, what.summary, what.error, road, what.traffic],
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
            for (position, (ego, trace)) in what.egos.iter().zip(&ego_traces).enumerate() {
                let trace = trace.as_ref().filter(|_| keep_trace);
                tx.execute(
                    "INSERT OR REPLACE INTO egos (run_id, ego_id, position, role, driver,
                         end_reason, failure, summary, rho_e, encoding, trace)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
                    params![
                        id,
                        ego.id,
                        position as i64,
                        ego.role.as_str(),
                        ego.driver,
                        ego.end,
                        ego.failure,
                        ego.summary,
                        ego.rho_e,
                        trace.map(|_| "json+zstd"),
                        trace
                    ],
                )?;
            }
            if let Some(keep) = keep {
                // The newest `keep` finished runs stay; older finished ones go, with their
                // traces, FCD, outputs and egos (rowid order is creation order).
                let old = "SELECT id FROM runs WHERE status NOT IN ('queued', 'running')
                           ORDER BY rowid DESC LIMIT -1 OFFSET ?1";
                for table in ["traces", "fcd", "outputs", "egos"] {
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
    /// summary and error, its trace and FCD export, and its egos' summaries and traces (for the README's figures and the
    /// retention and summaries-only tests). SQLite's own page and index overhead is not
    /// counted.
    pub fn stored_bytes(&self, id: &str) -> StoreResult<u64> {
        self.read(|c| {
            let n: i64 = c.query_row(
                "SELECT COALESCE((SELECT length(CAST(request AS BLOB)) + length(CAST(params AS BLOB))
                                         + COALESCE(length(CAST(summary AS BLOB)), 0)
                                         + COALESCE(length(CAST(error AS BLOB)), 0)
                                         + COALESCE(length(CAST(road AS BLOB)), 0)
                                         + COALESCE(length(CAST(traffic AS BLOB)), 0)
                                  FROM runs WHERE id = ?1), 0)
                      + COALESCE((SELECT length(body) FROM traces WHERE run_id = ?1), 0)
                      + COALESCE((SELECT length(CAST(xml AS BLOB)) FROM fcd WHERE run_id = ?1), 0)
                      + COALESCE((SELECT SUM(length(CAST(summary AS BLOB))
                                             + COALESCE(length(trace), 0))
                                  FROM egos WHERE run_id = ?1), 0)",
                params![id],
                |r| r.get(0),
            )?;
            Ok(n as u64)
        })
    }

    /// The egos of a run, the main ego first, then the fleet in takeover order (none for a
    /// run that has not finished, or left no record).
    pub fn egos(&self, run_id: &str) -> StoreResult<Vec<EgoRow>> {
        self.read(|c| {
            let mut stmt = c.prepare(&format!(
                "SELECT {EGO_COLUMNS} FROM egos e WHERE run_id = ?1 ORDER BY position"
            ))?;
            let rows = stmt
                .query_map(params![run_id], ego_from_row)?
                .collect::<Result<Vec<_>, _>>()?;
            rows.into_iter().map(decode_ego).collect()
        })
    }

    /// The ego of this id of each run of a sweep that has it, by run id.
    pub fn sweep_egos(
        &self,
        sweep_id: &str,
        ego_id: &str,
    ) -> StoreResult<std::collections::HashMap<String, EgoRow>> {
        self.read(|c| {
            let mut stmt = c.prepare(&format!(
                "SELECT e.run_id, {EGO_COLUMNS} FROM egos e JOIN runs r ON r.id = e.run_id
                 WHERE r.sweep_id = ?1 AND e.ego_id = ?2"
            ))?;
            let rows = stmt
                .query_map(params![sweep_id, ego_id], |r| {
                    let run: String = r.get(0)?;
                    let (ego, summary) = ego_at(r, 1)?;
                    Ok((run, ego, summary))
                })?
                .collect::<Result<Vec<_>, _>>()?;
            rows.into_iter()
                .map(|(run, ego, summary)| Ok((run, decode_ego((ego, summary))?)))
                .collect()
        })
    }

    /// An ego's stored trace as stored (compressed), if it is stored: the run's own trace
    /// for its main ego, the ego's row for a fleet ego. `Ok(None)` also when the run has
    /// no such ego (ask [`Store::egos`] which).
    pub fn ego_trace_body(&self, run_id: &str, ego_id: &str) -> StoreResult<Option<StoredBody>> {
        let role: Option<String> = self.read(|c| {
            Ok(c.query_row(
                "SELECT role FROM egos WHERE run_id = ?1 AND ego_id = ?2",
                params![run_id, ego_id],
                |r| r.get(0),
            )
            .optional()?)
        })?;
        match role.as_deref().map(EgoRole::parse) {
            None => Ok(None),
            Some(EgoRole::Ego) => self.trace_body(run_id),
            Some(EgoRole::Fleet) => self.read(|c| {
                Ok(c.query_row(
                    "SELECT trace, encoding FROM egos
                     WHERE run_id = ?1 AND ego_id = ?2 AND trace IS NOT NULL",
                    params![run_id, ego_id],
                    |r| {
                        Ok(StoredBody {
                            body: r.get(0)?,
                            encoding: r.get(1)?,
                        })
                    },
                )
                .optional()?)
            }),
        }
    }

    /// An ego's stored trace (JSON bytes), decompressed whole, if it is stored.
    pub fn ego_trace(&self, run_id: &str, ego_id: &str) -> StoreResult<Option<Vec<u8>>> {
        self.ego_trace_body(run_id, ego_id)?
            .map(|body| {
                let mut out = Vec::new();
                body.reader()?
                    .read_to_end(&mut out)
                    .map_err(|e| StoreError(format!("decompressing a stored trace: {e}")))?;
                Ok(out)
            })
            .transpose()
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
                    egos: Vec::new(),
                    traffic: None,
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
                        egos: Vec::new(),
                        traffic: None,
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
                        egos: Vec::new(),
                        traffic: None,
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

    fn ego(id: &str, role: EgoRole, trace: Option<&[u8]>) -> NewEgo {
        NewEgo {
            id: id.into(),
            role,
            driver: "cdt-apf-mpc".into(),
            end: Some("duration".into()),
            failure: None,
            summary: format!("{{\"steps\":3,\"of\":\"{id}\"}}"),
            rho_e: Some(0.25),
            trace: trace.map(<[u8]>::to_vec),
        }
    }

    fn with_egos(trace: &[u8], egos: Vec<NewEgo>) -> Finish {
        Finish {
            summary: Some("{\"steps\":3}".into()),
            trace: Some(trace.to_vec()),
            egos,
            ..Finish::default()
        }
    }

    #[test]
    fn traffic_measures_are_kept_with_every_run_summaries_only_ones_too() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.sqlite")).unwrap();
        let mut lean = new_run("lean");
        lean.keep_trace = false;
        store
            .insert_runs(&[new_run("full"), lean, new_run("none")], None)
            .unwrap();
        let measures = serde_json::json!({"all": {"flow_veh_h": 4100.5}, "window_s": [1.0, 21.0]});
        for id in ["full", "lean"] {
            let what = Finish {
                traffic: Some(measures.to_string()),
                ..with_egos(b"[1]", vec![])
            };
            store.finish(id, RunStatus::Succeeded, &what).unwrap();
        }
        store
            .finish("none", RunStatus::Succeeded, &with_egos(b"[1]", vec![]))
            .unwrap();
        for id in ["full", "lean"] {
            let run = store.get_run(id).unwrap().unwrap();
            assert_eq!(run.traffic.as_ref(), Some(&measures), "{id}");
        }
        assert!(!store.get_run("lean").unwrap().unwrap().keep_trace);
        assert_eq!(store.get_run("none").unwrap().unwrap().traffic, None);
        let listed = store.list_runs(None, 10, 0).unwrap();
        assert!(listed
            .0
            .iter()
            .any(|r| r.traffic.as_ref() == Some(&measures)));
    }

    #[test]
    fn a_runs_egos_are_stored_with_their_fleet_traces_and_the_main_trace_once() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("e.sqlite")).unwrap();
        let mut lean = new_run("lean");
        lean.keep_trace = false;
        store
            .insert_runs(
                &[new_run("full"), lean],
                Some(("s1", &serde_json::json!({}))),
            )
            .unwrap();
        let fleet_trace = b"[{\"t\":0.0}]".repeat(50);
        for id in ["full", "lean"] {
            let mut failed = ego("b", EgoRole::Fleet, Some(&fleet_trace));
            failed.failure = Some("at t = 1.00 s: no corridor".into());
            failed.end = Some("failed".into());
            store
                .finish(
                    id,
                    RunStatus::Succeeded,
                    &with_egos(
                        b"[1,2,3]",
                        vec![
                            ego("a", EgoRole::Ego, Some(b"ignored: the run's own trace")),
                            failed,
                            ego("c", EgoRole::Fleet, None),
                        ],
                    ),
                )
                .unwrap();
        }
        let egos = store.egos("full").unwrap();
        let ids: Vec<(&str, EgoRole, bool)> = egos
            .iter()
            .map(|e| (e.id.as_str(), e.role, e.has_trace))
            .collect();
        assert_eq!(
            ids,
            [
                ("a", EgoRole::Ego, true),
                ("b", EgoRole::Fleet, true),
                ("c", EgoRole::Fleet, false)
            ],
            "the main ego first, then the fleet in its order"
        );
        assert_eq!(egos[1].summary, serde_json::json!({"steps": 3, "of": "b"}));
        assert_eq!(egos[1].end.as_deref(), Some("failed"));
        assert!(egos[1].failure.as_ref().unwrap().contains("no corridor"));
        assert_eq!(
            (egos[0].rho_e, egos[0].driver.as_str()),
            (Some(0.25), "cdt-apf-mpc")
        );
        assert_eq!(store.ego_trace("full", "a").unwrap().unwrap(), b"[1,2,3]");
        assert_eq!(store.ego_trace("full", "b").unwrap().unwrap(), fleet_trace);
        assert!(store.ego_trace("full", "c").unwrap().is_none());
        assert!(store.ego_trace("full", "nobody").unwrap().is_none());
        // The fleet trace is compressed; the main ego's is not stored a second time.
        let raw: (i64, String) = store
            .read(|c| {
                Ok(c.query_row(
                    "SELECT length(trace), encoding FROM egos WHERE run_id = 'full' AND ego_id = 'b'",
                    [],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )?)
            })
            .unwrap();
        assert!((raw.0 as usize) < fleet_trace.len() / 4, "{raw:?}");
        assert_eq!(raw.1, "json+zstd");
        let main_stored: Option<Vec<u8>> = store
            .read(|c| {
                Ok(c.query_row(
                    "SELECT trace FROM egos WHERE run_id = 'full' AND ego_id = 'a'",
                    [],
                    |r| r.get(0),
                )?)
            })
            .unwrap();
        assert!(main_stored.is_none());
        // A summaries-only run keeps its egos' summaries, not their traces.
        let lean = store.egos("lean").unwrap();
        assert_eq!(lean.len(), 3);
        assert!(lean.iter().all(|e| !e.has_trace), "{lean:?}");
        assert!(store.ego_trace("lean", "b").unwrap().is_none());
        assert!(store.ego_trace("lean", "a").unwrap().is_none());
        // A sweep's runs by ego.
        let b = store.sweep_egos("s1", "b").unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(b["lean"].role, EgoRole::Fleet);
        assert!(store.sweep_egos("s1", "nobody").unwrap().is_empty());
        assert!(store.stored_bytes("full").unwrap() > store.stored_bytes("lean").unwrap());
    }

    #[test]
    fn retention_removes_a_runs_egos_with_it() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("re.sqlite"))
            .unwrap()
            .with_retention(Some(1));
        store
            .insert_runs(&[new_run("old"), new_run("new")], None)
            .unwrap();
        for id in ["old", "new"] {
            store
                .finish(
                    id,
                    RunStatus::Succeeded,
                    &with_egos(
                        b"[]",
                        vec![
                            ego("a", EgoRole::Ego, None),
                            ego("b", EgoRole::Fleet, Some(b"[]")),
                        ],
                    ),
                )
                .unwrap();
        }
        assert!(store.get_run("old").unwrap().is_none());
        assert!(store.egos("old").unwrap().is_empty());
        assert!(store.ego_trace("old", "b").unwrap().is_none());
        let left: i64 = store
            .read(|c| Ok(c.query_row("SELECT COUNT(*) FROM egos", [], |r| r.get(0))?))
            .unwrap();
        assert_eq!(left, 2, "only the kept run's egos are left");
        assert_eq!(store.egos("new").unwrap().len(), 2);
    }

    #[test]
    fn a_version_4_store_is_migrated_and_its_runs_list_their_main_ego() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v4.sqlite");
        {
            // The version 4 schema, as an lcsim of that version left it.
            let c = Connection::open(&path).unwrap();
            c.execute_batch(
                "CREATE TABLE runs (id TEXT PRIMARY KEY, sweep_id TEXT, status TEXT NOT NULL,
                     request TEXT NOT NULL, params TEXT NOT NULL, created_ms INTEGER NOT NULL,
                     started_ms INTEGER, finished_ms INTEGER, summary TEXT, error TEXT,
                     keep_trace INTEGER NOT NULL DEFAULT 1, road TEXT);
                 CREATE TABLE traces (run_id TEXT PRIMARY KEY REFERENCES runs(id),
                     encoding TEXT NOT NULL, body BLOB NOT NULL);
                 CREATE TABLE fcd (run_id TEXT PRIMARY KEY REFERENCES runs(id), xml BLOB NOT NULL,
                     encoding TEXT NOT NULL DEFAULT 'xml');
                 CREATE TABLE outputs (run_id TEXT NOT NULL REFERENCES runs(id), name TEXT NOT NULL,
                     encoding TEXT NOT NULL, body BLOB NOT NULL, PRIMARY KEY (run_id, name));
                 CREATE TABLE sweeps (id TEXT PRIMARY KEY, request TEXT NOT NULL,
                     created_ms INTEGER NOT NULL);
                 INSERT INTO runs VALUES ('paper', NULL, 'succeeded',
                     '{\"scenario\":\"paper-medium\",\"controller\":\"apf-mpc\"}', '{}', 1, 2, 3,
                     '{\"steps\":3,\"rho_e\":0.5,\"end\":\"duration\"}', NULL, 1, NULL);
                 INSERT INTO runs VALUES ('mine', NULL, 'failed',
                     '{\"ego\":\"car7\",\"controller\":\"cdt-apf-mpc\"}', '{}', 1, 2, 3,
                     '{\"steps\":2,\"rho_e\":null,\"end\":\"failed\"}', 'the run failed at step 2', 1, NULL);
                 INSERT INTO runs VALUES ('queued', NULL, 'queued', '{}', '{}', 1, NULL, NULL, NULL, NULL, 1, NULL);
                 INSERT INTO traces VALUES ('paper', 'json', CAST('[1,2]' AS BLOB));
                 PRAGMA user_version = 4;",
            )
            .unwrap();
        }
        let store = Store::open(&path).unwrap();
        let version: i64 = store
            .read(|c| Ok(c.query_row("PRAGMA user_version", [], |r| r.get(0))?))
            .unwrap();
        assert_eq!(version, SCHEMA_VERSION);
        let paper = store.egos("paper").unwrap();
        assert_eq!(
            paper,
            vec![EgoRow {
                id: "ego".into(),
                role: EgoRole::Ego,
                driver: "apf-mpc".into(),
                end: Some("duration".into()),
                failure: None,
                summary: serde_json::json!({"steps": 3, "rho_e": 0.5, "end": "duration"}),
                rho_e: Some(0.5),
                has_trace: true,
            }]
        );
        assert_eq!(store.ego_trace("paper", "ego").unwrap().unwrap(), b"[1,2]");
        let mine = store.egos("mine").unwrap();
        assert_eq!((mine[0].id.as_str(), mine[0].has_trace), ("car7", false));
        assert_eq!(mine[0].failure.as_deref(), Some("the run failed at step 2"));
        assert!(store.egos("queued").unwrap().is_empty());
        // A new run finishes into the migrated file as into a new one.
        store.insert_runs(&[new_run("after")], None).unwrap();
        store
            .finish(
                "after",
                RunStatus::Succeeded,
                &with_egos(
                    b"[]",
                    vec![
                        ego("a", EgoRole::Ego, None),
                        ego("b", EgoRole::Fleet, Some(b"[7]")),
                    ],
                ),
            )
            .unwrap();
        assert_eq!(store.ego_trace("after", "b").unwrap().unwrap(), b"[7]");
        assert_eq!(store.get_run("paper").unwrap().unwrap().traffic, None);
        drop(store);
        // Opening it again changes nothing.
        let store = Store::open(&path).unwrap();
        assert_eq!(store.egos("paper").unwrap(), paper);
    }
}
