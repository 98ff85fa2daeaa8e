//! Recordings in the highD format, both ways: a run written as a recording (so tools made
//! for the drone datasets read lcsim's output), and recordings read back, streaming, with
//! every malformed cell named by file, line and column.
//!
//! A recording `NN` is three CSV files: `NN_recordingMeta.csv` (one row: frame rate, lane
//! markings, ...), `NN_tracksMeta.csv` (one row per vehicle) and `NN_tracks.csv` (one row
//! per vehicle and frame). The format's conventions, which lcsim keeps:
//! - x runs along the road, y across it and downwards as in the drone's image, so for
//!   traffic moving to +x (`drivingDirection` 2, the lower half of the image) y grows to
//!   the right of the traffic; (x, y) is the top-left corner of the bounding box, `width`
//!   is the vehicle's length along x and `height` its width;
//! - frames count from 1; a neighbour id of 0 means none;
//! - `laneId` is 1 plus the number of lane markings (upper road's, then lower road's) above
//!   the vehicle's centre: the lanes of a road with markings `[a0, a1, a2]` above one with
//!   `[b0, b1, b2]` are 2, 3 and 5, 6.
//!
//! How lcsim writes a run (decided here, the format being one straight stretch per
//! recording): the road frame of the run (s along the route, d to the left) becomes the
//! recording's x = s and y = -d, every vehicle moving to +x (`drivingDirection` 2); the
//! lower road's markings are the borders of the lane bands the route's sections use
//! (`road::LaneSection::first_band`), the upper road has none; the frame rate is the run's
//! step (20 Hz at 0.05 s); accelerations are the velocities' central differences; `dhw` is
//! the gap from the front bumper to the preceding vehicle's rear (lcsim's reader computes
//! its gaps from positions and never reads `dhw`); a vehicle is a `Truck` from 10 m of
//! length. A fourth file, `NN_lcsimIds.csv`, maps the recording's ids to lcsim's and says
//! which vehicles lcsim drove.

use super::{RunResult, TraceStep};
use crate::road::RoadLayout;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::io::Read;
use std::path::Path;

/// The columns of a highD `tracks.csv`, in the format's order.
pub const TRACK_COLUMNS: [&str; 25] = [
    "frame",
    "id",
    "x",
    "y",
    "width",
    "height",
    "xVelocity",
    "yVelocity",
    "xAcceleration",
    "yAcceleration",
    "frontSightDistance",
    "backSightDistance",
    "dhw",
    "thw",
    "ttc",
    "precedingXVelocity",
    "precedingId",
    "followingId",
    "leftPrecedingId",
    "leftAlongsideId",
    "leftFollowingId",
    "rightPrecedingId",
    "rightAlongsideId",
    "rightFollowingId",
    "laneId",
];

/// The columns of a highD `tracksMeta.csv`.
pub const TRACK_META_COLUMNS: [&str; 16] = [
    "id",
    "width",
    "height",
    "initialFrame",
    "finalFrame",
    "numFrames",
    "class",
    "drivingDirection",
    "traveledDistance",
    "minXVelocity",
    "maxXVelocity",
    "meanXVelocity",
    "minDHW",
    "minTHW",
    "minTTC",
    "numLaneChanges",
];

/// The columns of a highD `recordingMeta.csv`.
pub const RECORDING_META_COLUMNS: [&str; 15] = [
    "id",
    "frameRate",
    "locationId",
    "speedLimit",
    "month",
    "weekDay",
    "startTime",
    "duration",
    "totalDrivenDistance",
    "totalDrivenTime",
    "numVehicles",
    "numCars",
    "numTrucks",
    "upperLaneMarkings",
    "lowerLaneMarkings",
];

/// One vehicle in one frame (a row of `tracks.csv`; the columns lcsim reads).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackRow {
    /// The frame (from 1).
    pub frame: u32,
    /// The vehicle's id in the recording (from 1).
    pub id: u32,
    /// Left edge of the bounding box, the smaller x (m).
    pub x: f64,
    /// Top edge of the bounding box, the smaller y (m).
    pub y: f64,
    /// Along x: the vehicle's length (the format's `width`, m).
    pub length: f64,
    /// Along y: the vehicle's width (the format's `height`, m).
    pub width: f64,
    /// Velocity along x (m/s; negative for the upper road's traffic).
    pub x_velocity: f64,
    /// Velocity along y, downwards (m/s).
    pub y_velocity: f64,
    /// Acceleration along x (m/s^2).
    pub x_acceleration: f64,
    /// Acceleration along y (m/s^2).
    pub y_acceleration: f64,
    /// The vehicle ahead in its lane (0: none).
    pub preceding_id: u32,
    /// The vehicle behind in its lane (0: none).
    pub following_id: u32,
    /// Ahead in the lane to the traffic's left (0: none).
    pub left_preceding_id: u32,
    /// Beside it in the lane to the left, overlapping along x (0: none).
    pub left_alongside_id: u32,
    /// Behind in the lane to the left (0: none).
    pub left_following_id: u32,
    /// Ahead in the lane to the traffic's right (0: none).
    pub right_preceding_id: u32,
    /// Beside it in the lane to the right (0: none).
    pub right_alongside_id: u32,
    /// Behind in the lane to the right (0: none).
    pub right_following_id: u32,
    /// The lane: 1 + the lane markings above the centre.
    pub lane_id: u32,
}

impl TrackRow {
    /// The centre of the bounding box (m).
    pub fn centre(&self) -> [f64; 2] {
        [self.x + self.length / 2.0, self.y + self.width / 2.0]
    }
}

/// A vehicle's row of `tracksMeta.csv` (the columns lcsim reads).
#[derive(Debug, Clone, PartialEq)]
pub struct TrackMeta {
    /// The vehicle's id.
    pub id: u32,
    /// Its length (the format's `width`, m).
    pub length: f64,
    /// Its width (the format's `height`, m).
    pub width: f64,
    /// Its first frame.
    pub initial_frame: u32,
    /// Its last frame.
    pub final_frame: u32,
    /// Frames it is in.
    pub num_frames: u32,
    /// `Car` or `Truck`.
    pub class: String,
    /// 1: moving to -x (the upper road), 2: moving to +x (the lower road).
    pub driving_direction: u8,
    /// Lane changes the dataset counted.
    pub num_lane_changes: u32,
}

/// `recordingMeta.csv` (the columns lcsim reads).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingMeta {
    /// The recording's number.
    pub id: u32,
    /// Frames per second (Hz).
    pub frame_rate: f64,
    /// The speed limit (m/s; -1: none).
    pub speed_limit: f64,
    /// The recording's length (s).
    pub duration_s: f64,
    /// Vehicles in it.
    pub num_vehicles: u32,
    /// y of the upper road's lane markings, top to bottom (m).
    pub upper_lane_markings: Vec<f64>,
    /// y of the lower road's lane markings, top to bottom (m).
    pub lower_lane_markings: Vec<f64>,
}

/// A recording read whole.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// `recordingMeta.csv`.
    pub meta: RecordingMeta,
    /// `tracksMeta.csv`, one per vehicle.
    pub tracks: Vec<TrackMeta>,
    /// In the file's order (by vehicle, then frame).
    pub rows: Vec<TrackRow>,
}

/// Why a recording could not be read: the file, and where in it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be opened or read.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        message: String,
    },
    /// A column the reader needs is not in the header.
    #[error("{file}: the header has no column `{column}`")]
    MissingColumn {
        /// The file.
        file: String,
        /// The column.
        column: String,
    },
    /// A cell that is not what its column holds.
    #[error("{file}, line {line}, column `{column}`: {message}")]
    Cell {
        /// The file.
        file: String,
        /// Its line (from 1, the header's is 1).
        line: u64,
        /// The column's name.
        column: String,
        /// What is wrong with the cell.
        message: String,
    },
    /// A line that is not a row of the table (too few or too many cells, ...).
    #[error("{file}, line {line}: {message}")]
    Line {
        /// The file.
        file: String,
        /// Its line.
        line: u64,
        /// What is wrong with it.
        message: String,
    },
}

/// The files of recording `id` in `dir`, as the dataset names them.
pub fn recording_files(dir: &Path, id: u32) -> [std::path::PathBuf; 3] {
    [
        dir.join(format!("{id:02}_recordingMeta.csv")),
        dir.join(format!("{id:02}_tracksMeta.csv")),
        dir.join(format!("{id:02}_tracks.csv")),
    ]
}

/// A CSV table read row by row, its columns found by name in the header (also the NGSIM
/// reader's, `super::ngsim`).
pub(crate) struct Table<R: Read> {
    file: String,
    reader: csv::Reader<R>,
    /// Header name -> column index.
    columns: HashMap<String, usize>,
    record: csv::StringRecord,
}

impl<R: Read> Table<R> {
    pub(crate) fn new(file: &str, input: R) -> Result<Self, RecordingError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(false)
            .trim(csv::Trim::All)
            .from_reader(input);
        let headers = reader.headers().map_err(|e| csv_error(file, e))?.clone();
        let columns = headers
            .iter()
            .enumerate()
            .map(|(i, name)| (name.trim_start_matches('\u{feff}').to_string(), i))
            .collect();
        Ok(Table {
            file: file.to_string(),
            reader,
            columns,
            record: csv::StringRecord::new(),
        })
    }

    /// The index of each of `names`, or the first missing one named.
    pub(crate) fn require<const N: usize>(
        &self,
        names: [&str; N],
    ) -> Result<[usize; N], RecordingError> {
        self.require_by(names, |header, name| header == name)
    }

    /// As [`Table::require`], the names matched whatever their case (releases of one
    /// dataset spell them differently).
    pub(crate) fn require_any_case<const N: usize>(
        &self,
        names: [&str; N],
    ) -> Result<[usize; N], RecordingError> {
        self.require_by(names, |header, name| header.eq_ignore_ascii_case(name))
    }

    fn require_by<const N: usize>(
        &self,
        names: [&str; N],
        same: impl Fn(&str, &str) -> bool,
    ) -> Result<[usize; N], RecordingError> {
        let mut out = [0; N];
        for (slot, name) in out.iter_mut().zip(names) {
            *slot = self
                .columns
                .iter()
                .find(|(header, _)| same(header, name))
                .map(|(_, &i)| i)
                .ok_or_else(|| RecordingError::MissingColumn {
                    file: self.file.clone(),
                    column: name.to_string(),
                })?;
        }
        Ok(out)
    }

    /// The next row; false at the end.
    pub(crate) fn next(&mut self) -> Result<bool, RecordingError> {
        self.reader
            .read_record(&mut self.record)
            .map_err(|e| csv_error(&self.file, e))
    }

    fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    fn text(&self, column: usize) -> &str {
        self.record.get(column).unwrap_or("")
    }

    fn cell_error(&self, column: usize, message: String) -> RecordingError {
        let name = self
            .columns
            .iter()
            .find(|(_, &i)| i == column)
            .map_or_else(|| column.to_string(), |(n, _)| n.clone());
        RecordingError::Cell {
            file: self.file.clone(),
            line: self.line(),
            column: name,
            message,
        }
    }

    pub(crate) fn number(&self, column: usize) -> Result<f64, RecordingError> {
        let text = self.text(column);
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.cell_error(column, format!("{text:?} is not a number"))),
        }
    }

    /// A whole number >= 0 (ids, frames, counts); the dataset writes some as `5.0`.
    pub(crate) fn count(&self, column: usize) -> Result<u32, RecordingError> {
        let v = self.number(column)?;
        if v >= 0.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX) {
            Ok(v as u32)
        } else {
            Err(self.cell_error(
                column,
                format!("{:?} is not a whole number >= 0", self.text(column)),
            ))
        }
    }

    /// Numbers separated by `;` (lane markings); empty for an empty cell.
    fn numbers(&self, column: usize) -> Result<Vec<f64>, RecordingError> {
        let text = self.text(column);
        text.split(';')
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .map(|t| {
                t.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        self.cell_error(
                            column,
                            format!("{t:?} in {text:?} is not a number (markings are y;y;...)"),
                        )
                    })
            })
            .collect()
    }
}

fn csv_error(file: &str, e: csv::Error) -> RecordingError {
    let line = e.position().map_or(0, |p| p.line());
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => RecordingError::Line {
            file: file.to_string(),
            line,
            message: format!(
                "{len} cells where the header has {expected_len} (a truncated or joined line?)"
            ),
        },
        csv::ErrorKind::Utf8 { .. } => RecordingError::Line {
            file: file.to_string(),
            line,
            message: "not UTF-8 text".into(),
        },
        csv::ErrorKind::Io(io) => RecordingError::Io {
            file: file.to_string(),
            message: io.to_string(),
        },
        _ => RecordingError::Line {
            file: file.to_string(),
            line,
            message: e.to_string(),
        },
    }
}

pub(crate) fn open(path: &Path) -> Result<(String, std::fs::File), RecordingError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| RecordingError::Io {
        file: name.clone(),
        message: e.to_string(),
    })?;
    Ok((name, file))
}

/// Read `tracks.csv` from `input` (named `file` in errors) row by row, handing each row to
/// `visit`; the number of rows read. Holds one row at a time, whatever the file's size.
pub fn read_tracks<R: Read>(
    file: &str,
    input: R,
    mut visit: impl FnMut(TrackRow),
) -> Result<u64, RecordingError> {
    let mut table = Table::new(file, std::io::BufReader::with_capacity(1 << 16, input))?;
    let c = table.require([
        "frame",
        "id",
        "x",
        "y",
        "width",
        "height",
        "xVelocity",
        "yVelocity",
        "xAcceleration",
        "yAcceleration",
        "precedingId",
        "followingId",
        "leftPrecedingId",
        "leftAlongsideId",
        "leftFollowingId",
        "rightPrecedingId",
        "rightAlongsideId",
        "rightFollowingId",
        "laneId",
    ])?;
    let mut rows = 0;
    while table.next()? {
        visit(TrackRow {
            frame: table.count(c[0])?,
            id: table.count(c[1])?,
            x: table.number(c[2])?,
            y: table.number(c[3])?,
            length: table.number(c[4])?,
            width: table.number(c[5])?,
            x_velocity: table.number(c[6])?,
            y_velocity: table.number(c[7])?,
            x_acceleration: table.number(c[8])?,
            y_acceleration: table.number(c[9])?,
            preceding_id: table.count(c[10])?,
            following_id: table.count(c[11])?,
            left_preceding_id: table.count(c[12])?,
            left_alongside_id: table.count(c[13])?,
            left_following_id: table.count(c[14])?,
            right_preceding_id: table.count(c[15])?,
            right_alongside_id: table.count(c[16])?,
            right_following_id: table.count(c[17])?,
            lane_id: table.count(c[18])?,
        });
        rows += 1;
    }
    Ok(rows)
}

/// Read `tracksMeta.csv`.
pub fn read_tracks_meta<R: Read>(file: &str, input: R) -> Result<Vec<TrackMeta>, RecordingError> {
    let mut table = Table::new(file, input)?;
    let c = table.require([
        "id",
        "width",
        "height",
        "initialFrame",
        "finalFrame",
        "numFrames",
        "class",
        "drivingDirection",
        "numLaneChanges",
    ])?;
    let mut out = Vec::new();
    while table.next()? {
        let direction = table.count(c[7])?;
        if !(1..=2).contains(&direction) {
            return Err(table.cell_error(
                c[7],
                format!("{direction} is not a driving direction (1 or 2)"),
            ));
        }
        out.push(TrackMeta {
            id: table.count(c[0])?,
            length: table.number(c[1])?,
            width: table.number(c[2])?,
            initial_frame: table.count(c[3])?,
            final_frame: table.count(c[4])?,
            num_frames: table.count(c[5])?,
            class: table.text(c[6]).to_string(),
            driving_direction: direction as u8,
            num_lane_changes: table.count(c[8])?,
        });
    }
    Ok(out)
}

/// Read `recordingMeta.csv` (its first row).
pub fn read_recording_meta<R: Read>(file: &str, input: R) -> Result<RecordingMeta, RecordingError> {
    let mut table = Table::new(file, input)?;
    let c = table.require([
        "id",
        "frameRate",
        "speedLimit",
        "duration",
        "numVehicles",
        "upperLaneMarkings",
        "lowerLaneMarkings",
    ])?;
    if !table.next()? {
        return Err(RecordingError::Line {
            file: file.to_string(),
            line: 2,
            message: "no row under the header".into(),
        });
    }
    let frame_rate = table.number(c[1])?;
    if frame_rate <= 0.0 {
        return Err(table.cell_error(c[1], format!("{frame_rate} is not a frame rate (Hz > 0)")));
    }
    Ok(RecordingMeta {
        id: table.count(c[0])?,
        frame_rate,
        speed_limit: table.number(c[2])?,
        duration_s: table.number(c[3])?,
        num_vehicles: table.count(c[4])?,
        upper_lane_markings: table.numbers(c[5])?,
        lower_lane_markings: table.numbers(c[6])?,
    })
}

/// Read recording `id` of `dir` whole: all of it, or the first error (nothing of a file
/// that failed is returned).
pub fn read_recording(dir: &Path, id: u32) -> Result<Recording, RecordingError> {
    let [meta_path, tracks_meta_path, tracks_path] = recording_files(dir, id);
    let (name, file) = open(&meta_path)?;
    let meta = read_recording_meta(&name, file)?;
    let (name, file) = open(&tracks_meta_path)?;
    let tracks = read_tracks_meta(&name, file)?;
    let (name, file) = open(&tracks_path)?;
    let mut rows = Vec::new();
    read_tracks(&name, file, |row| rows.push(row))?;
    Ok(Recording { meta, tracks, rows })
}

/// `NN_lcsimIds.csv` of recording `id` in `dir` (written by [`export_run`]): each of the
/// recording's vehicle ids with lcsim's id and its role (`ego`, `fleet`, `traffic`).
pub fn read_lcsim_ids(
    dir: &Path,
    id: u32,
) -> Result<HashMap<u32, (String, String)>, RecordingError> {
    let (name, file) = open(&dir.join(format!("{id:02}_lcsimIds.csv")))?;
    let mut table = Table::new(&name, file)?;
    let c = table.require(["id", "lcsimId", "role"])?;
    let mut out = HashMap::new();
    while table.next()? {
        let vehicle = table.count(c[0])?;
        out.insert(
            vehicle,
            (table.text(c[1]).to_string(), table.text(c[2]).to_string()),
        );
    }
    Ok(out)
}

/// The recordings `dir` holds: the numbers of its `NN_tracks.csv` files, in order.
pub fn recordings_in(dir: &Path) -> Result<Vec<u32>, RecordingError> {
    let entries = std::fs::read_dir(dir).map_err(|e| RecordingError::Io {
        file: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let mut ids: Vec<u32> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            name.strip_suffix("_tracks.csv")?.parse().ok()
        })
        .collect();
    ids.sort_unstable();
    Ok(ids)
}

/// A run written as a highD recording: the four files' names and texts.
#[derive(Debug, Clone, PartialEq)]
pub struct HighdExport {
    /// (file name, CSV text), in the order meta, tracks meta, tracks, ids.
    pub files: Vec<(String, String)>,
    /// Vehicles written.
    pub vehicles: usize,
    /// Rows of `tracks.csv` written.
    pub rows: usize,
}

/// Why a run cannot be written as a recording.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// No road frame in the result.
    #[error("the run has no road frame (result.json's `road`), which the recording's x and y are taken in")]
    NoRoad,
    /// No trace in the result.
    #[error("the run's trace is empty (a summaries-only run): there is nothing to write")]
    NoTrace,
}

/// Length from which a vehicle is a `Truck` in the recording (m).
const TRUCK_LENGTH_M: f64 = 10.0;

/// One vehicle at one step, in the recording's frame (centre, velocity).
#[derive(Debug, Clone, Copy)]
struct Placed {
    index: usize,
    s: f64,
    /// Centre y (= -d).
    y: f64,
    vx: f64,
    vy: f64,
    length: f64,
    width: f64,
    lane_id: u32,
}

/// The lower road's lane markings (y, top to bottom) of the road's lane bands.
fn lane_markings(road: &RoadLayout) -> Vec<f64> {
    let mut lo = i32::MAX;
    let mut hi = i32::MIN;
    let mut width = 0.0_f64;
    for section in &road.sections {
        lo = lo.min(section.first_band());
        hi = hi.max(section.first_band() + section.lane_count as i32);
        width = width.max(section.lane_width);
    }
    if lo > hi {
        return Vec::new();
    }
    // d = band * width, and y = -d: from the leftmost border (top) down.
    (lo..=hi)
        .rev()
        .map(|band| -(f64::from(band) * width) + 0.0)
        .collect()
}

fn lane_id_of(markings: &[f64], y: f64) -> u32 {
    1 + markings.iter().filter(|&&m| m < y).count() as u32
}

/// Write `result` as highD recording `recording_id`: every vehicle of the ego's trace (the
/// ego, whose vehicle id is `ego_id`, the fleet egos, SUMO's vehicles) at every step.
pub fn export_run(
    result: &RunResult,
    ego_id: &str,
    recording_id: u32,
) -> Result<HighdExport, ExportError> {
    let road = result.road.as_ref().ok_or(ExportError::NoRoad)?;
    if result.trace.is_empty() {
        return Err(ExportError::NoTrace);
    }
    let markings = lane_markings(road);
    let step = result.params.cosim.step_length;
    let frame_rate = 1.0 / step;

    // Vehicle ids in order of first appearance; the recording's ids count from 1.
    let mut index_of: HashMap<String, usize> = HashMap::new();
    let mut names: Vec<String> = Vec::new();
    let mut id = |name: &str| -> usize {
        if let Some(&i) = index_of.get(name) {
            return i;
        }
        names.push(name.to_string());
        index_of.insert(name.to_string(), names.len() - 1);
        names.len() - 1
    };
    let ego_name = ego_id.to_string();
    let frames: Vec<Vec<Placed>> = result
        .trace
        .iter()
        .map(|step| placed_vehicles(step, road, &markings, &ego_name, &mut id))
        .collect();

    // Per vehicle: its frames (index into `frames`) in order, for the differences.
    let mut per_vehicle: Vec<Vec<(usize, usize)>> = vec![Vec::new(); names.len()];
    for (f, vehicles) in frames.iter().enumerate() {
        for (k, v) in vehicles.iter().enumerate() {
            per_vehicle[v.index].push((f, k));
        }
    }
    let road_end = road.route_end.unwrap_or_else(|| road.reference.length());

    let mut tracks = String::new();
    let _ = writeln!(tracks, "{}", TRACK_COLUMNS.join(","));
    let mut meta = String::new();
    let _ = writeln!(meta, "{}", TRACK_META_COLUMNS.join(","));
    let (mut cars, mut trucks) = (0, 0);
    let (mut driven_distance, mut driven_time) = (0.0, 0.0);
    for (vehicle, seen) in per_vehicle.iter().enumerate() {
        let Some(&(first_frame, first_k)) = seen.first() else {
            continue;
        };
        let (last_frame, last_k) = *seen.last().expect("not empty");
        let first = frames[first_frame][first_k];
        let last = frames[last_frame][last_k];
        let (mut min_v, mut max_v, mut sum_v) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        let (mut min_dhw, mut min_thw, mut min_ttc) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut lane_changes = 0;
        for (n, &(f, k)) in seen.iter().enumerate() {
            let v = frames[f][k];
            // Central differences inside the track, one-sided at its ends.
            let before = n.checked_sub(1).map(|m| seen[m]);
            let after = seen.get(n + 1).copied();
            let at = |(f, k): (usize, usize)| (f, frames[f][k]);
            let (ax, ay) = match (before.map(at), after.map(at)) {
                (Some((f0, a)), Some((f1, b))) => {
                    let dt = (f1 - f0) as f64 * step;
                    ((b.vx - a.vx) / dt, (b.vy - a.vy) / dt)
                }
                (Some((f0, a)), None) => {
                    let dt = (f - f0) as f64 * step;
                    ((v.vx - a.vx) / dt, (v.vy - a.vy) / dt)
                }
                (None, Some((f1, b))) => {
                    let dt = (f1 - f) as f64 * step;
                    ((b.vx - v.vx) / dt, (b.vy - v.vy) / dt)
                }
                (None, None) => (0.0, 0.0),
            };
            if let Some(&(pf, pk)) = n.checked_sub(1).map(|m| &seen[m]) {
                if frames[pf][pk].lane_id != v.lane_id {
                    lane_changes += 1;
                }
            }
            let around = neighbours(&frames[f], k);
            let id_of = |i: Option<usize>| i.map_or(0, |i| frames[f][i].index + 1);
            let (dhw, thw, ttc, preceding_vx) = match around.preceding {
                Some(p) => {
                    let p = frames[f][p];
                    let gap = (p.s - p.length / 2.0) - (v.s + v.length / 2.0);
                    let thw = if v.vx > 0.0 { gap / v.vx } else { 0.0 };
                    let ttc = if v.vx > p.vx {
                        gap / (v.vx - p.vx)
                    } else {
                        0.0
                    };
                    min_dhw = min_dhw.min(gap);
                    if thw > 0.0 {
                        min_thw = min_thw.min(thw);
                    }
                    if ttc > 0.0 {
                        min_ttc = min_ttc.min(ttc);
                    }
                    (gap, thw, ttc, p.vx)
                }
                None => (0.0, 0.0, 0.0, 0.0),
            };
            min_v = min_v.min(v.vx);
            max_v = max_v.max(v.vx);
            sum_v += v.vx;
            let _ = writeln!(
                tracks,
                "{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{},{},{}",
                f + 1,
                vehicle + 1,
                cell(v.s - v.length / 2.0),
                cell(v.y - v.width / 2.0),
                cell(v.length),
                cell(v.width),
                cell(v.vx),
                cell(v.vy),
                cell(ax),
                cell(ay),
                cell((road_end - (v.s + v.length / 2.0)).max(0.0)),
                cell((v.s - v.length / 2.0).max(0.0)),
                cell(dhw),
                cell(thw),
                cell(ttc),
                cell(preceding_vx),
                id_of(around.preceding),
                id_of(around.following),
                id_of(around.left_preceding),
                id_of(around.left_alongside),
                id_of(around.left_following),
                id_of(around.right_preceding),
                id_of(around.right_alongside),
                id_of(around.right_following),
                v.lane_id,
            );
        }
        let truck = first.length >= TRUCK_LENGTH_M;
        if truck {
            trucks += 1;
        } else {
            cars += 1;
        }
        let travelled = last.s - first.s;
        driven_distance += travelled;
        driven_time += seen.len() as f64 * step;
        let or_none = |v: f64| if v.is_finite() { v } else { -1.0 };
        let _ = writeln!(
            meta,
            "{},{:.3},{:.3},{},{},{},{},2,{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{}",
            vehicle + 1,
            first.length,
            first.width,
            first_frame + 1,
            last_frame + 1,
            seen.len(),
            if truck { "Truck" } else { "Car" },
            travelled,
            min_v,
            max_v,
            sum_v / seen.len() as f64,
            or_none(min_dhw),
            or_none(min_thw),
            or_none(min_ttc),
            lane_changes,
        );
    }

    let speed_limit = road
        .sections
        .iter()
        .filter_map(|s| s.speed_limit)
        .fold(f64::NAN, f64::max);
    let mut recording = String::new();
    let _ = writeln!(recording, "{}", RECORDING_META_COLUMNS.join(","));
    let _ = writeln!(
        recording,
        "{recording_id},{},0,{:.2},,,00:00,{:.2},{:.3},{:.3},{},{cars},{trucks},,{}",
        frame_rate.round() as u32,
        if speed_limit.is_finite() {
            speed_limit
        } else {
            -1.0
        },
        result.trace.len() as f64 * step,
        driven_distance,
        driven_time,
        names.len(),
        markings
            .iter()
            .map(|m| format!("{m:.3}"))
            .collect::<Vec<_>>()
            .join(";"),
    );

    let driven: std::collections::HashSet<&str> = std::iter::once(ego_name.as_str())
        .chain(result.fleet.iter().map(|f| f.id.as_str()))
        .collect();
    let mut ids = String::from("id,lcsimId,role\n");
    for (i, name) in names.iter().enumerate() {
        let role = if name == &ego_name {
            "ego"
        } else if driven.contains(name.as_str()) {
            "fleet"
        } else {
            "traffic"
        };
        let _ = writeln!(ids, "{},{},{role}", i + 1, csv_cell(name));
    }

    let rows = per_vehicle.iter().map(Vec::len).sum();
    let prefix = format!("{recording_id:02}");
    Ok(HighdExport {
        files: vec![
            (format!("{prefix}_recordingMeta.csv"), recording),
            (format!("{prefix}_tracksMeta.csv"), meta),
            (format!("{prefix}_tracks.csv"), tracks),
            (format!("{prefix}_lcsimIds.csv"), ids),
        ],
        vehicles: names.len(),
        rows,
    })
}

/// A number as the files print it, to the mm (or mm/s): rounded first, so that a tiny
/// negative value is written `0.000`, not `-0.000`.
fn cell(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0 + 0.0
}

/// A text cell, quoted when CSV needs it.
fn csv_cell(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Every vehicle of `step` in the recording's frame: the ego first, then the others.
fn placed_vehicles(
    step: &TraceStep,
    road: &RoadLayout,
    markings: &[f64],
    ego_name: &str,
    id: &mut impl FnMut(&str) -> usize,
) -> Vec<Placed> {
    let place = |index: usize, s: f64, d: f64, psi: f64, speed: f64, length: f64, width: f64| {
        // `+ 0.0` turns -0 into 0, which the files would print as `-0.000`.
        let y = -d + 0.0;
        Placed {
            index,
            s,
            y,
            vx: speed * psi.cos(),
            vy: -speed * psi.sin() + 0.0,
            length,
            width,
            lane_id: lane_id_of(markings, y),
        }
    };
    let ego = &step.ego;
    let speed = ego.state.vx.hypot(ego.state.vy);
    let mut out = vec![place(
        id(ego_name),
        ego.road.s,
        ego.road.d,
        ego.road.psi,
        speed,
        ego.length,
        ego.width,
    )];
    for other in &step.others {
        let pose = road.to_road(other.x, other.y, other.psi);
        out.push(place(
            id(&other.id),
            pose.s,
            pose.d,
            pose.psi,
            other.speed,
            other.length,
            other.width,
        ));
    }
    out
}

/// The neighbours of vehicle `k` in its frame, as highD names them (indices into `frame`).
#[derive(Debug, Default)]
struct Around {
    preceding: Option<usize>,
    following: Option<usize>,
    left_preceding: Option<usize>,
    left_alongside: Option<usize>,
    left_following: Option<usize>,
    right_preceding: Option<usize>,
    right_alongside: Option<usize>,
    right_following: Option<usize>,
}

fn neighbours(frame: &[Placed], k: usize) -> Around {
    let me = frame[k];
    let mut around = Around::default();
    // Nearest by centre distance in each slot.
    let mut best: BTreeMap<u8, (f64, usize)> = BTreeMap::new();
    for (i, other) in frame.iter().enumerate() {
        if i == k {
            continue;
        }
        let ds = other.s - me.s;
        let overlap = ds.abs() < (other.length + me.length) / 2.0;
        // Moving to +x with y downwards, the traffic's left is the lane above (smaller id).
        let slot = match other.lane_id as i64 - me.lane_id as i64 {
            0 if ds > 0.0 => 0,
            0 => 1,
            -1 if overlap => 3,
            -1 if ds > 0.0 => 2,
            -1 => 4,
            1 if overlap => 6,
            1 if ds > 0.0 => 5,
            1 => 7,
            _ => continue,
        };
        let distance = ds.abs();
        let entry = best.entry(slot).or_insert((distance, i));
        if distance < entry.0 {
            *entry = (distance, i);
        }
    }
    for (slot, (_, i)) in best {
        let i = Some(i);
        match slot {
            0 => around.preceding = i,
            1 => around.following = i,
            2 => around.left_preceding = i,
            3 => around.left_alongside = i,
            4 => around.left_following = i,
            5 => around.right_preceding = i,
            6 => around.right_alongside = i,
            _ => around.right_following = i,
        }
    }
    around
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tracks file as the dataset writes it (its columns, two decimals, ids as integers).
    const TRACKS: &str = "frame,id,x,y,width,height,xVelocity,yVelocity,xAcceleration,yAcceleration,frontSightDistance,backSightDistance,dhw,thw,ttc,precedingXVelocity,precedingId,followingId,leftPrecedingId,leftAlongsideId,leftFollowingId,rightPrecedingId,rightAlongsideId,rightFollowingId,laneId
1,1,362.26,21.68,4.85,2.12,40.85,0.00,0.30,0.00,42.05,362.26,0.00,0.00,0.00,0.00,0,0,0,0,0,0,0,0,6
2,1,363.89,21.68,4.85,2.12,40.86,0.00,0.29,0.00,40.42,363.89,0.00,0.00,0.00,0.00,0,0,0,0,0,0,0,0,6
1,2,162.75,9.39,4.24,1.92,-32.48,0.00,-0.09,0.00,162.75,242.62,51.34,1.58,58.88,-33.35,5,0,0,0,0,0,0,0,2
";

    fn read(text: &str) -> Result<Vec<TrackRow>, RecordingError> {
        let mut rows = Vec::new();
        read_tracks("01_tracks.csv", text.as_bytes(), |r| rows.push(r))?;
        Ok(rows)
    }

    #[test]
    fn a_tracks_file_as_the_dataset_writes_it_is_read_row_by_row() {
        let rows = read(TRACKS).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!((rows[0].frame, rows[0].id, rows[0].lane_id), (1, 1, 6));
        assert_eq!(rows[2].preceding_id, 5);
        assert!((rows[2].x_velocity + 32.48).abs() < 1e-12);
        assert!((rows[0].centre()[0] - (362.26 + 4.85 / 2.0)).abs() < 1e-9);
    }

    #[test]
    fn a_missing_column_is_named() {
        let text = TRACKS.replacen(",laneId", ",lane", 1);
        assert_eq!(
            read(&text).unwrap_err(),
            RecordingError::MissingColumn {
                file: "01_tracks.csv".into(),
                column: "laneId".into()
            }
        );
    }

    #[test]
    fn a_cell_that_is_not_a_number_is_named_by_line_and_column() {
        let text = TRACKS.replacen("363.89", "36x.89", 1);
        let err = read(&text).unwrap_err();
        assert_eq!(
            err,
            RecordingError::Cell {
                file: "01_tracks.csv".into(),
                line: 3,
                column: "x".into(),
                message: "\"36x.89\" is not a number".into()
            }
        );
        assert_eq!(
            err.to_string(),
            "01_tracks.csv, line 3, column `x`: \"36x.89\" is not a number"
        );
        let text = TRACKS.replacen(",6\n2,1", ",6.5\n2,1", 1);
        assert!(matches!(
            read(&text).unwrap_err(),
            RecordingError::Cell { line: 2, ref column, .. } if column == "laneId"
        ));
    }

    #[test]
    fn a_truncated_line_is_named() {
        let cut = TRACKS.trim_end().rsplit_once(",0,0,0,0,").unwrap().0;
        let err = read(cut).unwrap_err();
        assert!(
            matches!(err, RecordingError::Line { line: 4, .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("line 4"), "{err}");
        assert!(err.to_string().contains("where the header has 25"), "{err}");
    }

    #[test]
    fn recording_meta_reads_the_lane_markings_and_refuses_a_bad_frame_rate() {
        let text = "id,frameRate,locationId,speedLimit,month,weekDay,startTime,duration,totalDrivenDistance,totalDrivenTime,numVehicles,numCars,numTrucks,upperLaneMarkings,lowerLaneMarkings
1,25,2,-1.00,09.2017,Tue,08:38,1047.56,434528.99,15547.84,1047,842,205,8.51;12.59;16.43,21.00;24.96;28.80
";
        let meta = read_recording_meta("01_recordingMeta.csv", text.as_bytes()).unwrap();
        assert_eq!(meta.frame_rate, 25.0);
        assert_eq!(meta.upper_lane_markings, vec![8.51, 12.59, 16.43]);
        assert_eq!(meta.lower_lane_markings, vec![21.0, 24.96, 28.8]);
        // highD's lane ids: 1 + the markings above the centre.
        let all: Vec<f64> = meta
            .upper_lane_markings
            .iter()
            .chain(&meta.lower_lane_markings)
            .copied()
            .collect();
        assert_eq!(lane_id_of(&all, 21.68 + 2.12 / 2.0), 5);
        assert_eq!(lane_id_of(&all, 9.39 + 1.92 / 2.0), 2);
        let bad = text.replacen("\n1,25,", "\n1,0,", 1);
        let err = read_recording_meta("01_recordingMeta.csv", bad.as_bytes()).unwrap_err();
        assert!(err.to_string().contains("column `frameRate`"), "{err}");
    }
}
