//! `lcsim export --format highd`: a real SUMO run written as a highD recording, read back by
//! lcsim's reader and, independently, by Python's csv module as a highD tool would.

#![cfg(feature = "sumo")]

mod common;

use lcsim::record::highd::{
    read_recording, TrackRow, RECORDING_META_COLUMNS, TRACK_COLUMNS, TRACK_META_COLUMNS,
};
use lcsim::record::RunResult;
use std::collections::HashMap;
use std::path::Path;
use std::process::{Command, Output};

fn lcsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(args)
        .output()
        .expect("run lcsim")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A 20 s run of traffic seed 3 (SUMO's vehicles around the ego), exported as recording 7.
fn exported(dir: &Path) -> RunResult {
    let run = dir.join("run");
    let out = lcsim(&[
        "run",
        "--scenario",
        "seed:3",
        "--duration",
        "20",
        "--out",
        run.to_str().unwrap(),
    ]);
    ok(&out);
    let result = run.join("result.json");
    let out = lcsim(&[
        "export",
        result.to_str().unwrap(),
        "--format",
        "highd",
        "--recording",
        "7",
        "--out",
        dir.join("highd").to_str().unwrap(),
    ]);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("wrote recording 07"));
    serde_json::from_slice(&std::fs::read(result).unwrap()).unwrap()
}

#[test]
fn a_run_exported_as_highd_holds_every_vehicle_at_every_step_with_its_lane_and_neighbours() {
    let dir = tempfile::tempdir().unwrap();
    let result = exported(dir.path());
    let highd = dir.path().join("highd");
    let recording = read_recording(&highd, 7).unwrap();
    let step = result.params.cosim.step_length;
    assert_eq!(recording.meta.id, 7);
    assert_eq!(recording.meta.frame_rate, (1.0 / step).round());
    assert!(recording.meta.upper_lane_markings.is_empty());
    let markings = &recording.meta.lower_lane_markings;
    assert!(markings.len() >= 3, "{markings:?}");
    assert!(markings.windows(2).all(|w| w[0] < w[1]), "{markings:?}");

    // Every vehicle at every step: one row per vehicle and frame.
    let mut per_frame: HashMap<u32, Vec<&TrackRow>> = HashMap::new();
    for row in &recording.rows {
        per_frame.entry(row.frame).or_default().push(row);
    }
    assert_eq!(per_frame.len(), result.trace.len());
    for (k, step) in result.trace.iter().enumerate() {
        assert_eq!(
            per_frame[&(k as u32 + 1)].len(),
            1 + step.others.len(),
            "frame {}",
            k + 1
        );
    }
    for meta in &recording.tracks {
        let rows: Vec<&TrackRow> = recording.rows.iter().filter(|r| r.id == meta.id).collect();
        assert_eq!(rows.len() as u32, meta.num_frames, "vehicle {}", meta.id);
        assert_eq!(rows[0].frame, meta.initial_frame);
        assert_eq!(rows.last().unwrap().frame, meta.final_frame);
        assert_eq!(meta.driving_direction, 2);
    }

    // The ego: its road frame position and speed, and a lane id that follows its lane.
    let ids = std::fs::read_to_string(highd.join("07_lcsimIds.csv")).unwrap();
    let ego_id: u32 = ids
        .lines()
        .find(|l| l.ends_with(",ego"))
        .and_then(|l| l.split(',').next())
        .and_then(|v| v.parse().ok())
        .expect("the ego in the ids file");
    assert!(ids.lines().filter(|l| l.ends_with(",traffic")).count() > 5);
    let ego_rows: Vec<&TrackRow> = recording.rows.iter().filter(|r| r.id == ego_id).collect();
    assert_eq!(ego_rows.len(), result.trace.len());
    let lane_sum = ego_rows[0].lane_id as usize + result.trace[0].ego.lane;
    let mut lanes_seen = std::collections::BTreeSet::new();
    for (row, step) in ego_rows.iter().zip(&result.trace) {
        let ego = &step.ego;
        assert!((row.centre()[0] - ego.road.s).abs() < 2e-3, "t {}", step.t);
        assert!((row.centre()[1] + ego.road.d).abs() < 2e-3, "t {}", step.t);
        let speed = ego.state.vx.hypot(ego.state.vy);
        assert!((row.x_velocity - speed * ego.road.psi.cos()).abs() < 1e-3);
        // Lane 0 is the rightmost, the bottom of the image: the largest lane id.
        assert_eq!(row.lane_id as usize + ego.lane, lane_sum, "t {}", step.t);
        lanes_seen.insert(ego.lane);
    }
    assert_eq!(
        !result.summary.lane_changes.is_empty(),
        lanes_seen.len() > 1,
        "the ego's lane changes show in its lane ids"
    );

    // Neighbours, checked from the rows alone: the preceding vehicle is the nearest ahead
    // in the same lane, the following the nearest behind.
    let mut checked = 0;
    for rows in per_frame.values() {
        for row in rows {
            let same_lane = |ahead: bool| {
                rows.iter()
                    .filter(|o| o.id != row.id && o.lane_id == row.lane_id)
                    .filter(|o| (o.centre()[0] > row.centre()[0]) == ahead)
                    .min_by(|a, b| {
                        let d = |o: &&&TrackRow| (o.centre()[0] - row.centre()[0]).abs();
                        d(a).total_cmp(&d(b))
                    })
                    .map_or(0, |o| o.id)
            };
            assert_eq!(
                row.preceding_id,
                same_lane(true),
                "frame {} id {}",
                row.frame,
                row.id
            );
            assert_eq!(
                row.following_id,
                same_lane(false),
                "frame {} id {}",
                row.frame,
                row.id
            );
            checked += usize::from(row.preceding_id != 0);
        }
    }
    assert!(checked > 100, "{checked} rows with a preceding vehicle");
}

/// What a highD tool sees: the three files read with Python's csv module, the format's
/// columns in order, and every lane id as the dataset numbers lanes (1 + the markings
/// above the centre), computed there.
#[test]
fn python_reads_the_export_as_a_highd_recording() {
    let dir = tempfile::tempdir().unwrap();
    exported(dir.path());
    let highd = dir.path().join("highd");
    let script = r#"
import csv, sys, json
d, n = sys.argv[1], sys.argv[2]
def table(name):
    with open(f"{d}/{n}_{name}.csv", newline="") as f:
        r = csv.DictReader(f)
        return r.fieldnames, list(r)
rec_cols, rec = table("recordingMeta")
meta_cols, meta = table("tracksMeta")
track_cols, tracks = table("tracks")
marks = [float(v) for v in (rec[0]["upperLaneMarkings"] + ";" + rec[0]["lowerLaneMarkings"]).split(";") if v]
wrong = 0
for t in tracks:
    y = float(t["y"]) + float(t["height"]) / 2
    if int(t["laneId"]) != 1 + sum(1 for m in marks if m < y):
        wrong += 1
frames = {}
for t in tracks:
    frames.setdefault(int(t["id"]), []).append(int(t["frame"]))
ordered = all(f == sorted(f) for f in frames.values())
print(json.dumps({"rec": rec_cols, "meta": meta_cols, "tracks": track_cols, "rows": len(tracks),
                  "vehicles": len(meta), "wrong_lanes": wrong, "ordered": ordered,
                  "num_vehicles": int(rec[0]["numVehicles"]), "frame_rate": float(rec[0]["frameRate"])}))
"#;
    let out = Command::new(common::venv_python())
        .args(["-c", script, highd.to_str().unwrap(), "07"])
        .output()
        .unwrap();
    ok(&out);
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names = |v: &serde_json::Value| -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names(&seen["rec"]), RECORDING_META_COLUMNS);
    assert_eq!(names(&seen["meta"]), TRACK_META_COLUMNS);
    assert_eq!(names(&seen["tracks"]), TRACK_COLUMNS);
    assert_eq!(seen["wrong_lanes"], 0, "{seen}");
    assert_eq!(seen["ordered"], true);
    assert_eq!(seen["vehicles"], seen["num_vehicles"]);
    assert_eq!(seen["frame_rate"], 20.0);
    assert!(seen["rows"].as_u64().unwrap() > 1000, "{seen}");
}

#[test]
fn export_refuses_what_is_not_a_run_with_a_trace() {
    let dir = tempfile::tempdir().unwrap();
    let not_json = dir.path().join("result.json");
    std::fs::write(&not_json, "{\"not\": \"a result\"}").unwrap();
    let out_dir = dir.path().join("x");
    let export = |format: &str| {
        lcsim(&[
            "export",
            not_json.to_str().unwrap(),
            "--format",
            format,
            "--out",
            out_dir.to_str().unwrap(),
        ])
    };
    let out = export("highd");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not an lcsim result.json"), "{err}");
    assert!(!out_dir.exists(), "nothing written");
    // A format lcsim does not write.
    assert_eq!(export("ngsim").status.code(), Some(2));
}

/// The recorded-decisions rule on lcsim's own ego, whose decisions the trace holds: its
/// lane changes are found from its lateral motion in the recording (starting after the
/// decision, crossing the line when the trace says its centre did), and its decision
/// events see the preceding vehicle the pilot saw, at the gap it saw.
#[test]
fn the_egos_lane_changes_and_gaps_are_found_again_in_its_exported_recording() {
    use lcsim::record::recorded_decisions::{
        decision_events, recorded_lane_changes, EventRule, Side,
    };
    use lcsim::record::LaneChangeOutcome;
    let dir = tempfile::tempdir().unwrap();
    let result = exported(dir.path());
    let highd = dir.path().join("highd");
    let recording = read_recording(&highd, 7).unwrap();
    let step = result.params.cosim.step_length;
    let ids = std::fs::read_to_string(highd.join("07_lcsimIds.csv")).unwrap();
    let lcsim_id: HashMap<u32, String> = ids
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut cells = l.split(',');
            Some((cells.next()?.parse().ok()?, cells.next()?.to_string()))
        })
        .collect();
    let ego = *lcsim_id.iter().find(|(_, v)| *v == "ego").unwrap().0;

    let rule = EventRule::default();
    let found: Vec<_> = recorded_lane_changes(&recording, &rule)
        .into_iter()
        .filter(|c| c.vehicle == ego)
        .collect();
    let completed: Vec<_> = result
        .summary
        .lane_changes
        .iter()
        .filter(|c| c.outcome == LaneChangeOutcome::Completed)
        .collect();
    assert!(!completed.is_empty(), "seed 3's ego changes lanes");
    assert_eq!(found.len(), completed.len(), "{found:?}");
    for (f, c) in found.iter().zip(&completed) {
        let frame_time = |frame: u32| f64::from(frame - 1) * step;
        let crossed = c.t_lane_line.unwrap();
        assert!(
            (frame_time(f.crossing_frame) - crossed).abs() < step + 1e-9,
            "crossing at {} s, the trace's centre at {crossed} s",
            frame_time(f.crossing_frame)
        );
        let start = frame_time(f.start_frame);
        assert!(
            start >= c.t_start - 1e-9 && start < crossed,
            "the lateral motion from {start} s, decided at {} s",
            c.t_start
        );
        // lcsim's lane 0 is the rightmost: a change to a higher lane is to the left.
        let side = if c.to_lane > c.from_lane {
            Side::Left
        } else {
            Side::Right
        };
        assert_eq!(f.side, side);
    }

    // The ego's decision events toward the lane it changed to, against the trace.
    let events: Vec<_> = decision_events(&recording, &rule)
        .into_iter()
        .filter(|e| e.vehicle == ego)
        .collect();
    assert!(events.len() > 5, "{} events", events.len());
    let mut compared = 0;
    for e in &events {
        let at = &result.trace[(e.frame - 1) as usize];
        if let Some(p) = &at.preceding {
            if lcsim_id[&e.preceding.id.parse::<u32>().unwrap()] == p.id {
                assert!(
                    (e.preceding.gap - p.gap).abs() < 0.01,
                    "t {}: {} against the pilot's {}",
                    at.t,
                    e.preceding.gap,
                    p.gap
                );
                assert!((e.preceding.speed - p.speed).abs() < 0.01);
                compared += 1;
            }
        }
    }
    assert!(
        compared * 2 > events.len(),
        "{compared} of {} compared",
        events.len()
    );
    let started: Vec<_> = events.iter().filter(|e| e.started).collect();
    assert_eq!(started.len(), found.len());
}

/// A seed report's kept runs, exported at once: one recording per run, numbered in the
/// order of controller and seed, `recordings.csv` saying which is which, each the run's
/// every step.
#[test]
fn a_seed_reports_kept_runs_are_exported_as_one_recording_each() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    ok(&lcsim(&[
        "report",
        "--seeds",
        "4..6",
        "--duration",
        "6",
        "--keep-runs",
        "--out",
        report.to_str().unwrap(),
    ]));
    let highd = dir.path().join("highd");
    let out = lcsim(&[
        "export",
        report.to_str().unwrap(),
        "--format",
        "highd",
        "--recording",
        "3",
        "--out",
        highd.to_str().unwrap(),
    ]);
    ok(&out);
    let index = std::fs::read_to_string(highd.join("recordings.csv")).unwrap();
    let lines: Vec<&str> = index.lines().collect();
    assert_eq!(lines[0], "recording,controller,seed,result");
    assert_eq!(lines.len(), 3, "{index}");
    for (line, (recording, seed)) in lines[1..].iter().zip([(3, 4), (4, 5)]) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(
            cells[..3],
            [&recording.to_string(), "cdt-apf-mpc", &seed.to_string()]
        );
        let result: RunResult = serde_json::from_slice(&std::fs::read(cells[3]).unwrap()).unwrap();
        let rec = read_recording(&highd, recording).unwrap();
        let frames: std::collections::HashSet<u32> = rec.rows.iter().map(|r| r.frame).collect();
        assert_eq!(frames.len(), result.trace.len());
    }

    // A directory that is no report with kept runs is refused, naming the flag.
    let out = lcsim(&[
        "export",
        highd.to_str().unwrap(),
        "--format",
        "highd",
        "--out",
        dir.path().join("y").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--keep-runs"));
}
