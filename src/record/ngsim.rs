//! NGSIM trajectories (US-101, I-80: the CSV of the "Next Generation Simulation Vehicle
//! Trajectories" release, one row per vehicle and frame, a header naming the columns) read
//! as a [`Recording`] in highD's frame, so that the recorded-decisions rule and the fit
//! take either dataset.
//!
//! The conversion (decided here; NGSIM and highD describe the same things differently):
//! - feet to metres, ft/s to m/s; the frame rate is NGSIM's 10 Hz;
//! - `Local_Y` (the front's distance along the section) becomes x of the rear,
//!   `Local_X` (the front centre's offset from the section's left edge) the centre's y,
//!   every vehicle driving to +x on highD's lower road, the driver's right toward +y;
//! - `Lane_ID` 1 (the leftmost) becomes highD's lane 2, and so on; the markings are
//!   12 ft (3.6576 m, the lanes' width in both sites' documentation) apart for the lanes
//!   1-6 (the main lanes and the auxiliary lane); a ramp's lane (7, 8) has no markings and
//!   no lane beside it;
//! - the lateral velocity, which NGSIM does not give, is the central difference of the
//!   centre's y (one-sided at a track's ends);
//! - the neighbours highD names (preceding, following; left and right preceding,
//!   alongside and following) come from the positions of each frame: the nearest rear
//!   ahead of the front, the nearest front behind the rear, and alongside an overlap, in
//!   the lane and in the lanes beside it (NGSIM's own `Preceding` and `Following` are not
//!   used, so both datasets' neighbours are found alike).
//!
//! Rows are read one at a time (the reader of `super::highd`), a malformed cell named by
//! file, line and column; the neighbours need every frame, so the recording is held whole.

use super::highd::{open, RecordingError, Table};
use super::highd::{Recording, RecordingMeta, TrackMeta, TrackRow};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

const FOOT_M: f64 = 0.3048;
/// NGSIM's frames per second.
pub const FRAME_RATE_HZ: f64 = 10.0;
/// The lane width both sites document (12 ft).
pub const LANE_WIDTH_M: f64 = 12.0 * FOOT_M;
/// The lanes given markings: the main lanes and the auxiliary lane.
const MARKED_LANES: u32 = 6;

/// The columns read, as the release names them (matched whatever their case).
pub const NGSIM_COLUMNS: [&str; 9] = [
    "Vehicle_ID",
    "Frame_ID",
    "Local_X",
    "Local_Y",
    "v_Length",
    "v_Width",
    "v_Vel",
    "v_Acc",
    "Lane_ID",
];

/// One row as read, in metres.
struct NgsimRow {
    id: u32,
    frame: u32,
    centre_y: f64,
    front_x: f64,
    length: f64,
    width: f64,
    speed: f64,
    accel: f64,
    lane: u32,
}

/// Read an NGSIM trajectory file as recording `id`.
pub fn read_ngsim(path: &Path, id: u32) -> Result<Recording, RecordingError> {
    let (name, file) = open(path)?;
    read_ngsim_from(&name, file, id)
}

/// Read NGSIM trajectories from `input` (named `file` in errors) as recording `id`.
pub fn read_ngsim_from<R: Read>(
    file: &str,
    input: R,
    id: u32,
) -> Result<Recording, RecordingError> {
    let mut table = Table::new(file, std::io::BufReader::with_capacity(1 << 16, input))?;
    let c = table.require_any_case(NGSIM_COLUMNS)?;
    let mut rows = Vec::new();
    while table.next()? {
        rows.push(NgsimRow {
            id: table.count(c[0])?,
            frame: table.count(c[1])?,
            centre_y: table.number(c[2])? * FOOT_M,
            front_x: table.number(c[3])? * FOOT_M,
            length: table.number(c[4])? * FOOT_M,
            width: table.number(c[5])? * FOOT_M,
            speed: table.number(c[6])? * FOOT_M,
            accel: table.number(c[7])? * FOOT_M,
            lane: table.count(c[8])?,
        });
    }
    Ok(recording(id, rows))
}

fn recording(id: u32, mut rows: Vec<NgsimRow>) -> Recording {
    rows.sort_by_key(|r| (r.id, r.frame));
    let highest_lane = rows
        .iter()
        .map(|r| r.lane)
        .filter(|&l| l <= MARKED_LANES)
        .max()
        .unwrap_or(0);
    let markings: Vec<f64> = (0..=highest_lane)
        .map(|k| f64::from(k) * LANE_WIDTH_M)
        .collect();
    let mut out: Vec<TrackRow> = rows
        .iter()
        .map(|r| TrackRow {
            frame: r.frame,
            id: r.id,
            x: r.front_x - r.length,
            y: r.centre_y - 0.5 * r.width,
            length: r.length,
            width: r.width,
            x_velocity: r.speed,
            y_velocity: 0.0,
            x_acceleration: r.accel,
            y_acceleration: 0.0,
            preceding_id: 0,
            following_id: 0,
            left_preceding_id: 0,
            left_alongside_id: 0,
            left_following_id: 0,
            right_preceding_id: 0,
            right_alongside_id: 0,
            right_following_id: 0,
            lane_id: r.lane + 1,
        })
        .collect();
    lateral_velocities(&mut out);
    neighbours(&mut out);
    let tracks = track_meta(&out);
    let frames = out.iter().map(|r| r.frame);
    let duration = match (frames.clone().min(), frames.max()) {
        (Some(a), Some(b)) => f64::from(b - a + 1) / FRAME_RATE_HZ,
        _ => 0.0,
    };
    Recording {
        meta: RecordingMeta {
            id,
            frame_rate: FRAME_RATE_HZ,
            speed_limit: -1.0,
            duration_s: duration,
            num_vehicles: tracks.len() as u32,
            upper_lane_markings: Vec::new(),
            lower_lane_markings: markings,
        },
        tracks,
        rows: out,
    }
}

/// The central difference of each track's centre y (rows sorted by vehicle, then frame).
fn lateral_velocities(rows: &mut [TrackRow]) {
    let centre = |r: &TrackRow| r.y + 0.5 * r.width;
    let dt = 1.0 / FRAME_RATE_HZ;
    for i in 0..rows.len() {
        let same = |j: usize| {
            rows.get(j)
                .filter(|o| o.id == rows[i].id && o.frame.abs_diff(rows[i].frame) == 1)
        };
        let before = i.checked_sub(1).and_then(same);
        let after = same(i + 1);
        let v = match (before, after) {
            (Some(b), Some(a)) => (centre(a) - centre(b)) / (2.0 * dt),
            (Some(b), None) => (centre(&rows[i]) - centre(b)) / dt,
            (None, Some(a)) => (centre(a) - centre(&rows[i])) / dt,
            (None, None) => 0.0,
        };
        rows[i].y_velocity = v;
    }
}

/// highD's eight neighbour ids of every row, from each frame's positions.
fn neighbours(rows: &mut [TrackRow]) {
    let mut by_frame: HashMap<u32, Vec<usize>> = HashMap::new();
    for (i, r) in rows.iter().enumerate() {
        by_frame.entry(r.frame).or_default().push(i);
    }
    for members in by_frame.values() {
        // (rear, front, id) per lane of this frame.
        let mut lanes: HashMap<u32, Vec<(f64, f64, u32)>> = HashMap::new();
        for &i in members {
            let r = &rows[i];
            lanes
                .entry(r.lane_id)
                .or_default()
                .push((r.x, r.x + r.length, r.id));
        }
        for &i in members {
            let (rear, front, id, lane) = {
                let r = &rows[i];
                (r.x, r.x + r.length, r.id, r.lane_id)
            };
            let around = |lane: u32| -> (u32, u32, u32) {
                let Some(others) = lanes.get(&lane) else {
                    return (0, 0, 0);
                };
                let mut ahead = (f64::INFINITY, 0);
                let mut behind = (f64::INFINITY, 0);
                let mut beside = (f64::INFINITY, 0);
                for &(o_rear, o_front, o_id) in others {
                    if o_id == id {
                        continue;
                    }
                    if o_rear >= front {
                        if o_rear - front < ahead.0 {
                            ahead = (o_rear - front, o_id);
                        }
                    } else if o_front <= rear {
                        if rear - o_front < behind.0 {
                            behind = (rear - o_front, o_id);
                        }
                    } else {
                        let d = (0.5 * (o_rear + o_front) - 0.5 * (rear + front)).abs();
                        if d < beside.0 {
                            beside = (d, o_id);
                        }
                    }
                }
                (ahead.1, beside.1, behind.1)
            };
            let (preceding, _, following) = around(lane);
            // highD's lane ids grow to the driver's right (toward +y) on the lower road.
            let (left_ahead, left_beside, left_behind) = around(lane.saturating_sub(1));
            let (right_ahead, right_beside, right_behind) = around(lane + 1);
            let r = &mut rows[i];
            r.preceding_id = preceding;
            r.following_id = following;
            r.left_preceding_id = left_ahead;
            r.left_alongside_id = left_beside;
            r.left_following_id = left_behind;
            r.right_preceding_id = right_ahead;
            r.right_alongside_id = right_beside;
            r.right_following_id = right_behind;
        }
    }
}

fn track_meta(rows: &[TrackRow]) -> Vec<TrackMeta> {
    let mut out: Vec<TrackMeta> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some(m) if m.id == r.id => {
                m.final_frame = r.frame;
                m.num_frames += 1;
            }
            _ => out.push(TrackMeta {
                id: r.id,
                length: r.length,
                width: r.width,
                initial_frame: r.frame,
                final_frame: r.frame,
                num_frames: 1,
                class: if r.length >= 10.0 { "Truck" } else { "Car" }.to_string(),
                driving_direction: 2,
                num_lane_changes: 0,
            }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three vehicles over three frames, as the release writes them (feet, its column
    /// names and order, the columns lcsim does not read included): 2 ahead of 1 in lane 2,
    /// 3 in lane 1 beside 1.
    const SAMPLE: &str = "\
Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceding,Following,Space_Headway,Time_Headway
1,100,3,1118846980200,18.0,500.0,6451203.7,1873252.3,15.0,6.0,2,50.0,0.0,2,2,0,100.0,2.0
1,101,3,1118846980300,18.2,505.0,6451203.7,1873257.3,15.0,6.0,2,50.0,0.0,2,2,0,100.0,2.0
1,102,3,1118846980400,18.6,510.0,6451203.7,1873262.3,15.0,6.0,2,50.0,0.0,2,2,0,100.0,2.0
2,100,3,1118846980200,18.0,600.0,6451203.7,1873352.3,15.0,6.0,2,40.0,-1.0,2,0,1,0.0,0.0
2,101,3,1118846980300,18.0,604.0,6451203.7,1873356.3,15.0,6.0,2,40.0,-1.0,2,0,1,0.0,0.0
2,102,3,1118846980400,18.0,608.0,6451203.7,1873360.3,15.0,6.0,2,40.0,-1.0,2,0,1,0.0,0.0
3,100,3,1118846980200,6.0,495.0,6451203.7,1873252.3,14.0,6.0,2,50.0,0.0,1,0,0,0.0,0.0
3,101,3,1118846980300,6.0,500.0,6451203.7,1873257.3,14.0,6.0,2,50.0,0.0,1,0,0,0.0,0.0
3,102,3,1118846980400,6.0,505.0,6451203.7,1873262.3,14.0,6.0,2,50.0,0.0,1,0,0,0.0,0.0
";

    #[test]
    fn an_ngsim_file_reads_in_metres_with_highds_lanes_and_neighbours() {
        let rec = read_ngsim_from("trajectories.csv", SAMPLE.as_bytes(), 3).unwrap();
        assert_eq!(rec.meta.frame_rate, 10.0);
        assert_eq!(rec.meta.lower_lane_markings.len(), 3);
        assert_eq!(rec.tracks.len(), 3);
        let row = |id: u32, frame: u32| {
            rec.rows
                .iter()
                .find(|r| r.id == id && r.frame == frame)
                .unwrap()
        };
        let r = row(1, 101);
        // The rear at 505 - 15 ft, the speed 50 ft/s, lane 2 -> highD's 3.
        assert!((r.x - 490.0 * FOOT_M).abs() < 1e-9);
        assert!((r.x_velocity - 50.0 * FOOT_M).abs() < 1e-9);
        assert_eq!(r.lane_id, 3);
        // Its centre moved 0.6 ft right over two frames: 3 ft/s toward +y.
        assert!(
            (r.y_velocity - 3.0 * FOOT_M).abs() < 1e-9,
            "{}",
            r.y_velocity
        );
        assert_eq!((r.preceding_id, r.following_id), (2, 0));
        // Vehicle 3 overlaps it in the lane to its left (NGSIM's lane 1).
        assert_eq!(r.left_alongside_id, 3);
        assert_eq!(r.right_preceding_id, 0);
        assert_eq!(row(3, 100).right_alongside_id, 1);
        assert_eq!(row(2, 100).following_id, 1);
    }

    #[test]
    fn a_column_missing_in_any_case_and_a_bad_cell_are_named() {
        let without = SAMPLE.replace("Lane_ID", "Lane");
        let e = read_ngsim_from("t.csv", without.as_bytes(), 1).unwrap_err();
        assert!(e.to_string().contains("Lane_ID"), "{e}");
        // Other releases write the names in lower case.
        let lower = SAMPLE.replacen("Vehicle_ID,Frame_ID", "vehicle_id,frame_id", 1);
        assert!(read_ngsim_from("t.csv", lower.as_bytes(), 1).is_ok());
        let bad = SAMPLE.replacen("50.0,0.0,2,2,0", "fast,0.0,2,2,0", 1);
        let e = read_ngsim_from("t.csv", bad.as_bytes(), 1).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("t.csv") && text.contains("line 2") && text.contains("v_Vel"),
            "{text}"
        );
    }
}
