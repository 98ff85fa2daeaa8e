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

/// Why reading a message failed.
#[derive(Debug)]
pub enum ReadError {
    /// The other end closed the pipe (or the read failed).
    Closed(String),
    /// A line that is not a valid message.
    Malformed(String),
}

/// Read one message; `Closed` at end of stream.
pub fn read_message<R: BufRead, T: DeserializeOwned>(
    r: &mut R,
    line: &mut String,
) -> Result<T, ReadError> {
    line.clear();
    match r.read_line(line) {
        Ok(0) => Err(ReadError::Closed("end of stream".into())),
        Ok(_) => serde_json::from_str(line.trim_end()).map_err(|e| {
            let mut shown: String = line.chars().take(200).collect();
            if shown.len() < line.len() {
                shown.push_str("...");
            }
            ReadError::Malformed(format!("{e} in {shown:?}"))
        }),
        Err(e) => Err(ReadError::Closed(e.to_string())),
    }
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
}
