//! A pool of worker processes, each owning one simulation at a time, reused between runs.
//!
//! A run that fails inside a healthy worker (SUMO refused a file, unknown ego, ...) returns
//! its error and the worker goes back to the pool. A worker that dies (SUMO segfaults on a
//! malformed net, it is killed) fails only its own run, with its exit status and the tail of
//! its stderr, and is dropped; the next run spawns a replacement.
//!
//! Each worker's stderr (which also receives SUMO's stdout) goes to an anonymous file opened
//! with O_APPEND: the file is truncated at the start of every run, and whatever the worker
//! wrote before replying or dying is already there when the pool reads its tail.

use super::protocol::{read_message_within, write_message, ReadError, Reply, Request};
use super::python::PYTHON_ENV;
use super::scenario::{self, PreparedRun};
use super::worker::WRITE_DIR_ENV;
use super::{CosimError, SumoOutcome};
use crate::record::Progress;
use crate::world::RunSpec;
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::os::fd::AsRawFd;
use std::os::unix::fs::FileExt;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

/// How often the watchdog looks at a run's cancel flag and time limit.
const WATCHDOG_PERIOD: Duration = Duration::from_millis(20);

/// How the pool starts workers.
#[derive(Debug, Clone, PartialEq)]
pub struct PoolConfig {
    /// The lcsim executable; workers run `<worker_exe> worker`.
    pub worker_exe: PathBuf,
    /// Most workers alive (and runs in parallel) at once.
    pub size: usize,
    /// Interpreter for the workers (sets `LCSIM_PYTHON`); None: the one lcsim was built with.
    pub python: Option<PathBuf>,
    /// Bytes of a worker's stderr quoted in an error.
    pub stderr_tail_bytes: usize,
    /// Wall time after which a run's worker is killed (a hung SUMO cannot block the pool).
    pub run_timeout: Option<Duration>,
    /// The only directory the workers may write beneath (Landlock, see
    /// [`crate::confine`]); every run directory must lie inside it. None: unconfined.
    pub write_dir: Option<PathBuf>,
    /// Largest reply line accepted from a worker (bytes); a longer one fails its run and
    /// ends the worker. [`super::protocol::MAX_MESSAGE_BYTES`] unless a test lowers it.
    pub max_reply_bytes: usize,
}

impl PoolConfig {
    /// Workers of `worker_exe`, at most `size` (at least 1), without a run time limit.
    pub fn new(worker_exe: impl Into<PathBuf>, size: usize) -> Self {
        PoolConfig {
            worker_exe: worker_exe.into(),
            size: size.max(1),
            python: None,
            stderr_tail_bytes: 2048,
            run_timeout: None,
            write_dir: None,
            max_reply_bytes: super::protocol::MAX_MESSAGE_BYTES,
        }
    }

    /// Workers are this very executable (`lcsim`), one per core.
    pub fn from_current_exe() -> Result<Self, CosimError> {
        let exe = std::env::current_exe().map_err(|e| CosimError::Spawn {
            message: format!("cannot find the lcsim executable: {e}"),
            stderr_tail: String::new(),
        })?;
        let size = std::thread::available_parallelism().map_or(1, |n| n.get());
        Ok(Self::new(exe, size))
    }
}

/// What happens during a run, for progress reports (and tests).
#[derive(Debug, Clone, PartialEq)]
pub enum RunEvent {
    /// The run was handed to the worker with this pid.
    Started {
        /// The worker's pid.
        pid: u32,
    },
    /// The worker reports its progress.
    Progress {
        /// The worker's pid.
        pid: u32,
        /// Where the run is.
        progress: Progress,
    },
}

struct Worker {
    child: Child,
    pid: u32,
    input: BufWriter<ChildStdin>,
    output: BufReader<ChildStdout>,
    stderr: File,
    line: String,
    tail_bytes: usize,
    max_reply_bytes: usize,
}

fn describe_status(status: Option<ExitStatus>) -> String {
    match status {
        None => "exit status unknown".to_string(),
        Some(s) => match (s.code(), s.signal()) {
            (Some(c), _) => format!("exited with status {c}"),
            (None, Some(sig)) => {
                let name = match sig {
                    libc::SIGSEGV => " (SIGSEGV, segmentation fault)",
                    libc::SIGKILL => " (SIGKILL)",
                    libc::SIGABRT => " (SIGABRT, abort)",
                    libc::SIGBUS => " (SIGBUS)",
                    libc::SIGTERM => " (SIGTERM)",
                    _ => "",
                };
                format!("killed by signal {sig}{name}")
            }
            (None, None) => format!("{s}"),
        },
    }
}

impl Worker {
    fn spawn(cfg: &PoolConfig) -> Result<Worker, CosimError> {
        let spawn_err = |message: String| CosimError::Spawn {
            message,
            stderr_tail: String::new(),
        };
        let stderr = tempfile::tempfile()
            .map_err(|e| spawn_err(format!("cannot create a file for its stderr: {e}")))?;
        // O_APPEND on the shared file description: the worker always writes at the end,
        // so truncating the file between runs is safe.
        // SAFETY: fcntl on a descriptor we own.
        let ok = unsafe {
            let fd = stderr.as_raw_fd();
            let flags = libc::fcntl(fd, libc::F_GETFL);
            flags >= 0 && libc::fcntl(fd, libc::F_SETFL, flags | libc::O_APPEND) >= 0
        };
        if !ok {
            return Err(spawn_err(format!(
                "cannot set O_APPEND on its stderr file: {}",
                std::io::Error::last_os_error()
            )));
        }
        let child_err = stderr
            .try_clone()
            .map_err(|e| spawn_err(format!("cannot share its stderr file: {e}")))?;
        let mut cmd = Command::new(&cfg.worker_exe);
        cmd.arg("worker")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(child_err));
        if let Some(python) = &cfg.python {
            cmd.env(PYTHON_ENV, python);
        }
        if let Some(dir) = &cfg.write_dir {
            cmd.env(WRITE_DIR_ENV, dir);
        }
        let mut child = cmd.spawn().map_err(|e| {
            spawn_err(format!(
                "cannot run {} worker: {e}",
                cfg.worker_exe.display()
            ))
        })?;
        let pid = child.id();
        let (Some(input), Some(output)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(spawn_err("the worker's pipes were not created".into()));
        };
        let mut worker = Worker {
            child,
            pid,
            input: BufWriter::new(input),
            output: BufReader::new(output),
            stderr,
            line: String::new(),
            tail_bytes: cfg.stderr_tail_bytes,
            max_reply_bytes: cfg.max_reply_bytes,
        };
        match worker.read() {
            Ok(Reply::Ready { .. }) => Ok(worker),
            Ok(Reply::Failed { kind, message }) => Err(CosimError::Spawn {
                message: format!("worker {pid} failed to start ({kind}): {message}"),
                stderr_tail: worker.stderr_tail(),
            }),
            Ok(other) => Err(CosimError::Spawn {
                message: format!("worker {pid} sent {other:?} instead of Ready"),
                stderr_tail: worker.stderr_tail(),
            }),
            Err(e @ (ReadError::Malformed(_) | ReadError::TooLong(_))) => Err(CosimError::Spawn {
                message: format!("worker {pid} sent garbage instead of Ready: {e}"),
                stderr_tail: worker.stderr_tail(),
            }),
            Err(ReadError::Closed(_)) => {
                let status = worker.child.wait().ok();
                Err(CosimError::Spawn {
                    message: format!(
                        "worker {pid} {} before it was ready",
                        describe_status(status)
                    ),
                    stderr_tail: worker.stderr_tail(),
                })
            }
        }
    }

    /// The worker's next message, of at most `max_reply_bytes`.
    fn read(&mut self) -> Result<Reply, ReadError> {
        read_message_within(&mut self.output, &mut self.line, self.max_reply_bytes)
    }

    /// The last `tail_bytes` of the worker's stderr, starting at a line boundary.
    fn stderr_tail(&self) -> String {
        let len = self.stderr.metadata().map(|m| m.len()).unwrap_or(0);
        let start = len.saturating_sub(self.tail_bytes as u64);
        let mut buf = vec![0; (len - start) as usize];
        let n = self.stderr.read_at(&mut buf, start).unwrap_or(0);
        buf.truncate(n);
        let text = String::from_utf8_lossy(&buf).into_owned();
        let text = if start > 0 {
            match text.find('\n') {
                Some(i) => text[i + 1..].to_string(),
                None => text,
            }
        } else {
            text
        };
        text.trim_end().to_string()
    }

    /// Run one prepared run. A watchdog thread kills the worker as soon as `cancel` is set
    /// or the run takes longer than `timeout`, whatever the worker is doing (a SUMO step
    /// that hangs, a stopped process): the pool never depends on the worker answering.
    /// On error, the bool says whether the worker is still usable.
    fn run(
        &mut self,
        job: &PreparedRun,
        timeout: Option<Duration>,
        on_event: &mut dyn FnMut(&RunEvent),
        cancel: &AtomicBool,
    ) -> Result<SumoOutcome, (CosimError, bool)> {
        #[derive(PartialEq)]
        enum Fired {
            No,
            Cancelled,
            TimedOut,
        }
        // The run's end wakes the watchdog at once (the channel closes); until then it looks
        // at the flag and the clock every WATCHDOG_PERIOD.
        let (finished, wait) = mpsc::channel::<()>();
        let fired = Mutex::new(Fired::No);
        let fired_ref = &fired;
        let pid = self.pid as libc::pid_t;
        let started = std::time::Instant::now();
        let result = std::thread::scope(|scope| {
            scope.spawn(move || loop {
                match wait.recv_timeout(WATCHDOG_PERIOD) {
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    _ => return,
                }
                let why = if cancel.load(Ordering::SeqCst) {
                    Fired::Cancelled
                } else if timeout.is_some_and(|t| started.elapsed() >= t) {
                    Fired::TimedOut
                } else {
                    continue;
                };
                *fired_ref.lock().unwrap_or_else(|e| e.into_inner()) = why;
                // The only way to stop libsumo mid-step is to end its process; SIGKILL ends a
                // stopped process too. SAFETY: kill(2) on our own child, which is reaped only
                // after this scope has joined the thread.
                unsafe { libc::kill(pid, libc::SIGKILL) };
                return;
            });
            let result = self.run_inner(job, on_event);
            drop(finished);
            result
        });
        let fired = fired.into_inner().unwrap_or_else(|e| e.into_inner());
        match (fired, result) {
            (Fired::No, result) => result,
            (Fired::Cancelled, _) => {
                let _ = self.died();
                Err((CosimError::Cancelled { pid: self.pid }, false))
            }
            (Fired::TimedOut, _) => {
                let limit = timeout.unwrap_or_default().as_secs_f64();
                match self.died() {
                    CosimError::WorkerDied {
                        pid,
                        status,
                        stderr_tail,
                    } => Err((
                        CosimError::WorkerDied {
                            pid,
                            status: format!(
                                "killed after the run timeout of {limit:.1} s: {status}"
                            ),
                            stderr_tail,
                        },
                        false,
                    )),
                    other => Err((other, false)),
                }
            }
        }
    }

    fn run_inner(
        &mut self,
        job: &PreparedRun,
        on_event: &mut dyn FnMut(&RunEvent),
    ) -> Result<SumoOutcome, (CosimError, bool)> {
        let _ = self.stderr.set_len(0);
        let request = Request::Run(Box::new(job.clone()));
        if write_message(&mut self.input, &request).is_err() {
            return Err((self.died(), false));
        }
        let mut fleet = Vec::new();
        loop {
            match self.read() {
                Ok(Reply::Progress(progress)) => {
                    on_event(&RunEvent::Progress {
                        pid: self.pid,
                        progress,
                    });
                }
                Ok(Reply::FleetEgo(ego)) => fleet.push(*ego),
                Ok(Reply::Done(mut result)) => {
                    result.stderr_tail = self.stderr_tail();
                    result.outcome.fleet.extend(fleet);
                    return Ok(*result);
                }
                Ok(Reply::Failed { kind, message }) => {
                    return Err((
                        CosimError::Run {
                            kind,
                            message,
                            stderr_tail: self.stderr_tail(),
                        },
                        true,
                    ))
                }
                Ok(Reply::Ready { .. }) => {
                    return Err((
                        CosimError::Protocol {
                            pid: self.pid,
                            message: "unexpected Ready during a run".into(),
                        },
                        false,
                    ))
                }
                Err(ReadError::Malformed(m)) => {
                    return Err((
                        CosimError::Protocol {
                            pid: self.pid,
                            message: m,
                        },
                        false,
                    ))
                }
                // The rest of the line is still in the pipe: the worker is out of step and
                // is ended (dropped) by the caller, which frees its slot.
                Err(e @ ReadError::TooLong(_)) => {
                    return Err((
                        CosimError::Protocol {
                            pid: self.pid,
                            message: format!("its reply was refused: {e}"),
                        },
                        false,
                    ))
                }
                Err(ReadError::Closed(_)) => return Err((self.died(), false)),
            }
        }
    }

    fn died(&mut self) -> CosimError {
        // The protocol pipe closes as the process exits; give it a moment to be reaped.
        // Should it still be alive (only its pipe broke), kill it.
        let mut status = None;
        for _ in 0..200 {
            match self.child.try_wait() {
                Ok(Some(s)) => {
                    status = Some(s);
                    break;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(10)),
                Err(_) => break,
            }
        }
        if status.is_none() {
            let _ = self.child.kill();
            status = self.child.wait().ok();
        }
        CosimError::WorkerDied {
            pid: self.pid,
            status: describe_status(status),
            stderr_tail: self.stderr_tail(),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = write_message(&mut self.input, &Request::Shutdown);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

struct PoolState {
    idle: Vec<Worker>,
    /// Workers alive, idle or busy.
    live: usize,
}

/// A pool of co-simulation workers. `Send + Sync`: runs may be started from many threads;
/// at most `size` run at once, the others wait for a worker.
pub struct Pool {
    config: PoolConfig,
    state: Mutex<PoolState>,
    freed: Condvar,
}

impl Pool {
    /// A pool with no worker yet; workers start on demand (or with [`Pool::warm_up`]).
    pub fn new(config: PoolConfig) -> Self {
        Pool {
            config,
            state: Mutex::new(PoolState {
                idle: Vec::new(),
                live: 0,
            }),
            freed: Condvar::new(),
        }
    }

    /// How the pool starts workers.
    pub fn config(&self) -> &PoolConfig {
        &self.config
    }

    fn lock(&self) -> MutexGuard<'_, PoolState> {
        // A panic while holding the lock leaves the state consistent (plain pushes/pops).
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Start workers until `n` (at most `size`) are idle, so later runs need not wait.
    pub fn warm_up(&self, n: usize) -> Result<(), CosimError> {
        let n = n.min(self.config.size);
        let wanted = {
            let mut st = self.lock();
            let wanted = n
                .saturating_sub(st.idle.len())
                .min(self.config.size - st.live);
            st.live += wanted;
            wanted
        };
        let mut first_err = None;
        for _ in 0..wanted {
            match Worker::spawn(&self.config) {
                Ok(w) => self.give_back(w),
                Err(e) => {
                    self.forget_one();
                    first_err.get_or_insert(e);
                }
            }
        }
        first_err.map_or(Ok(()), Err)
    }

    /// Pids of the idle workers.
    pub fn idle_pids(&self) -> Vec<u32> {
        self.lock().idle.iter().map(|w| w.pid).collect()
    }

    /// Workers alive (idle or busy).
    pub fn live_workers(&self) -> usize {
        self.lock().live
    }

    fn checkout(&self) -> Result<Worker, CosimError> {
        let mut st = self.lock();
        loop {
            if let Some(w) = st.idle.pop() {
                return Ok(w);
            }
            if st.live < self.config.size {
                st.live += 1;
                drop(st);
                return Worker::spawn(&self.config).inspect_err(|_| self.forget_one());
            }
            st = self.freed.wait(st).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn give_back(&self, w: Worker) {
        self.lock().idle.push(w);
        self.freed.notify_one();
    }

    fn forget_one(&self) {
        let mut st = self.lock();
        st.live = st.live.saturating_sub(1);
        drop(st);
        self.freed.notify_one();
    }

    /// Check and run one run on a worker of the pool, its files in `run_dir`.
    pub fn run(&self, spec: &RunSpec, run_dir: &Path) -> Result<SumoOutcome, CosimError> {
        self.run_cancellable(spec, run_dir, &mut |_| {}, &AtomicBool::new(false))
    }

    /// [`Pool::run`], reporting [`RunEvent`]s as the run goes and stopped when `cancel`
    /// is set: checked at every progress event (`cosim.progress_interval` of simulated
    /// time); the worker is then killed and replaced, and the run ends with
    /// [`CosimError::Cancelled`].
    pub fn run_cancellable(
        &self,
        spec: &RunSpec,
        run_dir: &Path,
        on_event: &mut dyn FnMut(&RunEvent),
        cancel: &AtomicBool,
    ) -> Result<SumoOutcome, CosimError> {
        let job = scenario::prepare(spec, run_dir)?;
        if let Some(allowed) = &self.config.write_dir {
            let allowed = allowed.canonicalize().unwrap_or_else(|_| allowed.clone());
            if !job.run_dir.starts_with(&allowed) {
                return Err(CosimError::run(
                    super::FailureKind::Config,
                    format!(
                        "the run directory {} is outside the workers' write directory {}",
                        job.run_dir.display(),
                        allowed.display()
                    ),
                ));
            }
        }
        let mut worker = self.checkout()?;
        on_event(&RunEvent::Started { pid: worker.pid });
        match worker.run(&job, self.config.run_timeout, on_event, cancel) {
            Ok(result) => {
                self.give_back(worker);
                Ok(result)
            }
            Err((e, true)) => {
                self.give_back(worker);
                Err(e)
            }
            Err((e, false)) => {
                drop(worker);
                self.forget_one();
                Err(e)
            }
        }
    }
}
