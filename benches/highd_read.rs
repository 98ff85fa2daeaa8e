//! The memory of reading a long highD recording: a `tracks.csv` of 100,000 frames (an hour
//! and six minutes at highD's 25 Hz, some four times its longest recording) with 30
//! vehicles in every frame, written here row by row, then read by `read_tracks`
//! (streaming, a row at a time) and, for comparison, held whole as `read_recording` and
//! `lcsim calibrate --tracks` hold it.
//!
//! Prints the file's size, each reading's rows per second and the process's peak resident
//! set during it (`VmHWM` of /proc/self/status, reset before each reading). Usage:
//! `cargo bench --bench highd_read` (`-- --frames N --vehicles M` for another size).

use lcsim::record::highd::{read_tracks, TrackRow, TRACK_COLUMNS};
use std::io::{BufWriter, Write};
use std::time::Instant;

/// A `kB` field of /proc/self/status (0 where there is none).
fn status_kb(field: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// The process's peak resident set so far (kB).
fn peak_rss_kb() -> u64 {
    status_kb("VmHWM")
}

/// Start the peak resident set afresh from the current one (Linux: `5` into
/// /proc/self/clear_refs), so each reading's peak is its own.
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The current resident set (kB).
fn rss_kb() -> u64 {
    status_kb("VmRSS")
}

/// A recording of `frames` frames, `vehicles` in each: every vehicle drives 500 frames
/// (20 s at 25 Hz) in one of three lanes at its own speed, then the next takes its place.
/// Rows in the dataset's order (by vehicle, then frame), written as they are made.
fn write_recording(path: &std::path::Path, frames: u32, vehicles: u32) -> u64 {
    const LIFE: u32 = 500;
    let mut out = BufWriter::with_capacity(1 << 20, std::fs::File::create(path).unwrap());
    writeln!(out, "{}", TRACK_COLUMNS.join(",")).unwrap();
    let mut rows = 0u64;
    // Slot k holds one vehicle at a time; its n-th occupant starts at frame n * LIFE.
    for k in 0..vehicles {
        let offset = (k * 37) % LIFE;
        let mut start = 1u32;
        let mut n = 0u32;
        while start <= frames {
            let end = if n == 0 {
                offset.max(1)
            } else {
                start + LIFE - 1
            }
            .min(frames);
            let id = 1 + k + vehicles * n;
            let lane = 2 + k % 3;
            let speed = 22.0 + f64::from(k % 11);
            for frame in start..=end {
                let x = 10.0 + speed * f64::from(frame - start) / 25.0;
                writeln!(
                    out,
                    "{frame},{id},{x:.2},{:.2},4.50,1.80,{speed:.2},0.00,0.00,0.00,\
                     0.00,0.00,0.00,0.00,0.00,0.00,0,0,0,0,0,0,0,0,{lane}",
                    3.5 * f64::from(lane - 2) + 0.85
                )
                .unwrap();
                rows += 1;
            }
            start = end + 1;
            n += 1;
        }
    }
    out.flush().unwrap();
    rows
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: u32| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let (frames, vehicles) = (arg("--frames", 100_000), arg("--vehicles", 30));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("01_tracks.csv");
    let written = write_recording(&path, frames, vehicles);
    let bytes = std::fs::metadata(&path).unwrap().len();
    println!(
        "highd_read: {frames} frames x {vehicles} vehicles = {written} rows, {:.0} MB of tracks.csv",
        bytes as f64 / 1e6
    );

    reset_peak();
    let before = rss_kb();
    let started = Instant::now();
    let mut checksum = 0.0;
    let rows = read_tracks(
        "01_tracks.csv",
        std::fs::File::open(&path).unwrap(),
        |row| {
            checksum += row.x;
        },
    )
    .unwrap();
    let secs = started.elapsed().as_secs_f64();
    let peak = peak_rss_kb();
    assert_eq!(rows, written);
    println!(
        "  streamed (read_tracks): {rows} rows in {secs:.2} s ({:.2} M rows/s), peak RSS {:.1} MB ({:.1} MB before; checksum {checksum:.0})",
        rows as f64 / secs / 1e6,
        peak as f64 / 1024.0,
        before as f64 / 1024.0
    );

    reset_peak();
    let before = rss_kb();
    let started = Instant::now();
    let mut held: Vec<TrackRow> = Vec::new();
    read_tracks(
        "01_tracks.csv",
        std::fs::File::open(&path).unwrap(),
        |row| held.push(row),
    )
    .unwrap();
    let secs = started.elapsed().as_secs_f64();
    let peak = peak_rss_kb();
    println!(
        "  held whole (as read_recording): {} rows in {secs:.2} s, peak RSS {:.1} MB ({:.1} MB before; {} B a row)",
        held.len(),
        peak as f64 / 1024.0,
        before as f64 / 1024.0,
        std::mem::size_of::<TrackRow>()
    );
}
