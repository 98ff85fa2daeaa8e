//! The framed protocol between the pool and a worker: one JSON object per line.
//!
//! The worker reads requests on its stdin and writes replies on a duplicate of its original
//! stdout; its fd 1 is pointed at stderr before Python starts, so whatever SUMO prints can
//! never corrupt the protocol (see [`super::worker`]).

use super::scenario::PreparedRun;
use super::{FailureKind, SumoOutcome};
use crate::record::Progress;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};

/// Pool -> worker.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Request {
    /// Run one prepared run to its end.
    Run(Box<PreparedRun>),
    /// Exit cleanly.
    Shutdown,
}

/// Worker -> pool.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Reply {
    /// Sent once, when Python, libsumo and the bridge are loaded.
    Ready {
        /// The worker's process id.
        pid: u32,
        /// SUMO's version string, as libsumo reports it.
        sumo_version: String,
    },
    /// During a run, every `cosim.progress_interval` of simulated time.
    Progress(Progress),
    /// One fleet ego's record, sent before `Done` (whose outcome then has no fleet): one
    /// message per ego, so that a large fleet's records never make one message over
    /// [`MAX_MESSAGE_BYTES`].
    FleetEgo(Box<crate::world::FleetOutcome>),
    /// The run finished.
    Done(Box<SumoOutcome>),
    /// The run failed; the worker is still usable.
    Failed {
        /// What kind of failure it was.
        kind: FailureKind,
        /// What went wrong.
        message: String,
    },
}

/// Write one message and flush it.
pub fn write_message<W: Write, T: Serialize>(w: &mut W, msg: &T) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, msg)?;
    w.write_all(b"\n")?;
    w.flush()
}

/// Largest message (one line, newline included) either side accepts, bytes: 128 MiB.
///
/// The largest message is a worker's `Done` reply, which carries the run's whole trace
/// (every vehicle at every step). A run of the longest duration the server accepts (600 s,
/// `world::MAX_DURATION_S`) with 50 vehicles replies with about 80 MB of JSON (measured by
/// `benches/serve_throughput.rs`, see the README); the limit leaves 60 % room above that
/// and bounds what one slot can make the server hold (the line, the trace parsed from it
/// and its stored form: about 2.7 times the reply, 220 MB for that run). A longer reply
/// is refused as a worker failure: its run fails with this limit in its error, its worker
/// is ended and replaced, the server goes on.
pub const MAX_MESSAGE_BYTES: usize = 128 * 1024 * 1024;

/// A read buffer larger than this is given back after its message is parsed, so one large
/// reply does not pin its memory for the worker's lifetime.
const KEEP_BUFFER_BYTES: usize = 1024 * 1024;

/// Why reading a message failed.
#[derive(Debug)]
pub enum ReadError {
    /// The other end closed the pipe (or the read failed).
    Closed(String),
    /// A line that is not a valid message.
    Malformed(String),
    /// A line longer than the limit (bytes); the rest of it was not read.
    TooLong(usize),
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::Closed(m) => write!(f, "the pipe closed ({m})"),
            ReadError::Malformed(m) => write!(f, "malformed message: {m}"),
            ReadError::TooLong(limit) => write!(
                f,
                "a message longer than the protocol's limit of {limit} bytes was refused"
            ),
        }
    }
}

/// Read one message of at most [`MAX_MESSAGE_BYTES`]; `Closed` at end of stream.
pub fn read_message<R: BufRead, T: DeserializeOwned>(
    r: &mut R,
    line: &mut String,
) -> Result<T, ReadError> {
    read_message_within(r, line, MAX_MESSAGE_BYTES)
}

/// Read one message of at most `limit` bytes (newline included): a longer line is
/// `TooLong` as soon as `limit + 1` bytes have arrived, without reading (or buffering)
/// the rest; the stream is then out of step and its peer must be dropped.
pub fn read_message_within<R: BufRead, T: DeserializeOwned>(
    r: &mut R,
    line: &mut String,
    limit: usize,
) -> Result<T, ReadError> {
    line.clear();
    let read = std::io::Read::take(&mut *r, limit as u64 + 1).read_line(line);
    let parsed = match read {
        Ok(0) => Err(ReadError::Closed("end of stream".into())),
        Ok(n) if n > limit => Err(ReadError::TooLong(limit)),
        Ok(_) => serde_json::from_str(line.trim_end()).map_err(|e| {
            let mut shown: String = line.chars().take(200).collect();
            if shown.len() < line.len() {
                shown.push_str("...");
            }
            ReadError::Malformed(format!("{e} in {shown:?}"))
        }),
        Err(e) => Err(ReadError::Closed(e.to_string())),
    };
    if line.capacity() > KEEP_BUFFER_BYTES {
        *line = String::new();
    }
    parsed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_round_trip_one_per_line() {
        let mut buf = Vec::new();
        let progress = Progress {
            step: 30,
            t: 1.5,
            total_steps: 400,
            lc_intention: true,
            lc_safety: false,
            decision: crate::decision::Decision::LaneKeep,
        };
        write_message(&mut buf, &Reply::Progress(progress.clone())).unwrap();
        write_message(
            &mut buf,
            &Reply::Failed {
                kind: FailureKind::Sumo,
                message: "line one\nline two".into(),
            },
        )
        .unwrap();
        assert_eq!(buf.iter().filter(|&&b| b == b'\n').count(), 2);
        let mut r = std::io::BufReader::new(&buf[..]);
        let mut line = String::new();
        assert!(matches!(
            read_message::<_, Reply>(&mut r, &mut line),
            Ok(Reply::Progress(p)) if p == progress
        ));
        match read_message::<_, Reply>(&mut r, &mut line) {
            Ok(Reply::Failed { kind, message }) => {
                assert_eq!(kind, FailureKind::Sumo);
                assert_eq!(message, "line one\nline two");
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            read_message::<_, Reply>(&mut r, &mut line),
            Err(ReadError::Closed(_))
        ));
        let mut bad = std::io::BufReader::new(&b"Loading net-file ... done\n"[..]);
        assert!(matches!(
            read_message::<_, Reply>(&mut bad, &mut line),
            Err(ReadError::Malformed(_))
        ));
    }

    /// Through a real pipe, as from a worker: a message of exactly the limit is read, one
    /// byte more is refused before the rest of the line is read.
    #[test]
    fn a_line_over_the_limit_is_refused_through_a_pipe() {
        use std::os::fd::FromRawFd;
        let progress = Reply::Progress(Progress {
            step: 1,
            t: 0.05,
            total_steps: 400,
            lc_intention: false,
            lc_safety: false,
            decision: crate::decision::Decision::LaneKeep,
        });
        let mut one = Vec::new();
        write_message(&mut one, &progress).unwrap();
        let limit = one.len();
        let mut fds = [0; 2];
        // SAFETY: pipe(2) fills both descriptors, each then owned by one File.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        let (read_end, write_end) = unsafe {
            (
                std::fs::File::from_raw_fd(fds[0]),
                std::fs::File::from_raw_fd(fds[1]),
            )
        };
        // A writer thread: the message at the limit, then a 1 MiB line that never ends.
        let writer = std::thread::spawn(move || {
            let mut w = std::io::BufWriter::new(write_end);
            write_message(&mut w, &progress).unwrap();
            let long = vec![b'x'; 1 << 20];
            // The reader stops reading and drops its end: the write then fails, as a
            // worker's would once the pool has refused its reply.
            let _ = w.write_all(&long).and_then(|_| w.flush());
        });
        let mut r = std::io::BufReader::with_capacity(4096, read_end);
        let mut line = String::new();
        assert!(matches!(
            read_message_within::<_, Reply>(&mut r, &mut line, limit),
            Ok(Reply::Progress(p)) if p.step == 1
        ));
        let err = read_message_within::<_, Reply>(&mut r, &mut line, limit).unwrap_err();
        assert!(
            matches!(err, ReadError::TooLong(l) if l == limit),
            "{err:?}"
        );
        assert!(err.to_string().contains(&format!("limit of {limit} bytes")));
        assert!(
            line.len() <= limit + 1,
            "no more than limit + 1 bytes were buffered ({})",
            line.len()
        );
        drop(r);
        writer.join().unwrap();
    }
}
