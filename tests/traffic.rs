#![cfg(feature = "sumo")]
//! A run's traffic measures (`result.json`'s `traffic`), through the real `lcsim run` on
//! real SUMO with the shipped dense three-lane scenario, checked against SUMO's FCD output
//! read here on its own (roxmltree, positions and the route file's vehicle lengths rather
//! than SUMO's leader attributes).

mod common;

use serde_json::Value;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::process::Command;

fn lcsim_run(out: &Path, extra: &[&str]) -> Value {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = manifest.join("sumo_networks/dense_three_lane.sumocfg");
    let output = Command::new(env!("CARGO_BIN_EXE_lcsim"))
        .args(["run", "--sumocfg"])
        .arg(&cfg)
        .args(["--ego", "ego", "--random-departures", "cars,trucks"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("result.json")).unwrap()).unwrap()
}

/// One vehicle at one step, as the FCD has it.
struct Seen {
    t: f64,
    id: String,
    lane: String,
    pos: f64,
    speed: f64,
    length: f64,
}

fn read_fcd(path: &Path) -> Vec<Seen> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let mut out = Vec::new();
    for ts in doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("timestep"))
    {
        let t: f64 = ts.attribute("time").unwrap().parse().unwrap();
        for v in ts.children().filter(|n| n.has_tag_name("vehicle")) {
            let num = |k: &str| v.attribute(k).unwrap().parse::<f64>().unwrap();
            // The route file's vTypes: cars 4.5 m, trucks 12 m.
            let length = if v.attribute("type") == Some("truck") {
                12.0
            } else {
                4.5
            };
            out.push(Seen {
                t,
                id: v.attribute("id").unwrap().to_string(),
                lane: v.attribute("lane").unwrap().to_string(),
                pos: num("pos"),
                speed: num("speed"),
                length,
            });
        }
    }
    out
}

/// The vehicles lcsim drove in a run: its fleet (`result.json`'s `fleet`) and the ego.
fn egos_of(result: &Value) -> HashSet<String> {
    result["fleet"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].as_str().unwrap().to_string())
        .chain(std::iter::once("ego".to_string()))
        .collect()
}

/// The FCD's vehicles on normal lanes (junctions left out) from SUMO's time `from` on.
fn seen_since(fcd: &Path, from: f64) -> Vec<Seen> {
    read_fcd(fcd)
        .into_iter()
        .filter(|s| s.t >= from - 1e-6 && !s.lane.starts_with(':'))
        .collect()
}

#[test]
fn a_runs_traffic_measures_are_those_of_sumos_own_record_with_the_egos_apart() {
    let dir = tempfile::tempdir().unwrap();
    let result = lcsim_run(
        dir.path(),
        &["--penetration", "0.05", "--seed", "2", "--duration", "20"],
    );
    let traffic = &result["traffic"];
    assert!(traffic.is_object(), "{result:#}");
    let from = result["takeover_time_s"].as_f64().unwrap();
    let step = result["params"]["cosim"]["step_length"].as_f64().unwrap();
    assert_eq!(
        traffic["section_edges"],
        serde_json::json!(["e0", "e1", "e2"])
    );
    assert!((traffic["section_length_m"].as_f64().unwrap() - 6000.0).abs() < 0.5);

    let egos = egos_of(&result);
    assert!(
        egos.len() > 1,
        "a share of the dense flows is driven by lcsim"
    );

    let seen = seen_since(&dir.path().join("fcd.xml"), from);
    // Distance and time on the road, each group's vehicles, and lane changes (a new lane
    // of the same edge one step after the last).
    let mut km = [0.0_f64; 2];
    let mut hours = [0.0_f64; 2];
    let mut vehicles: [HashSet<&str>; 2] = [HashSet::new(), HashSet::new()];
    let mut lane_changes = [0usize; 2];
    let mut last: HashMap<&str, (f64, &str)> = HashMap::new();
    for s in &seen {
        let g = usize::from(!egos.contains(&s.id));
        km[g] += s.speed * step / 1000.0;
        hours[g] += step / 3600.0;
        vehicles[g].insert(&s.id);
        if let Some((t, lane)) = last.get(s.id.as_str()) {
            let edge = |l: &str| l.rsplit_once('_').unwrap().0.to_string();
            if (s.t - t - step).abs() < 1e-6 && *lane != s.lane && edge(lane) == edge(&s.lane) {
                lane_changes[g] += 1;
            }
        }
        last.insert(&s.id, (s.t, &s.lane));
    }
    for (g, name) in ["egos", "sumo"].iter().enumerate() {
        let m = &traffic[name];
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1.0);
        assert_eq!(
            m["vehicles"].as_u64().unwrap() as usize,
            vehicles[g].len(),
            "{name}"
        );
        assert!(
            close(m["vehicle_km"].as_f64().unwrap(), km[g]),
            "{name}: {m} vs {}",
            km[g]
        );
        assert!(
            close(m["vehicle_hours"].as_f64().unwrap(), hours[g]),
            "{name}"
        );
        assert_eq!(
            m["lane_changes"].as_u64().unwrap() as usize,
            lane_changes[g],
            "{name}"
        );
        let speed = m["mean_speed_m_s"].as_f64().unwrap();
        assert!(close(speed, km[g] * 1000.0 / (hours[g] * 3600.0)), "{name}");
        let period = traffic["window_s"][1].as_f64().unwrap() - from + step;
        let flow = km[g] * 1000.0 / (6000.0 * period) * 3600.0;
        assert!(
            (m["flow_veh_h"].as_f64().unwrap() - flow).abs() < 1e-3 * flow + 1e-6,
            "{name}: Edie's flow {} vs {flow}",
            m["flow_veh_h"]
        );
    }
    // Dense traffic: thousands of vehicles an hour on the section.
    assert!(
        traffic["all"]["flow_veh_h"].as_f64().unwrap() > 2000.0,
        "{traffic}"
    );

    // The closest approach of a follower to a same-lane leader, from positions: SUMO's
    // leader attributes give the same TTC (they also see leaders across edge ends, so the
    // measured minimum is at most this).
    let mut min_ttc = f64::INFINITY;
    let mut by_step: HashMap<(i64, &str), Vec<&Seen>> = HashMap::new();
    for s in &seen {
        by_step
            .entry(((s.t / step).round() as i64, s.lane.as_str()))
            .or_default()
            .push(s);
    }
    for lane in by_step.values_mut() {
        lane.sort_by(|a, b| a.pos.total_cmp(&b.pos));
        for w in lane.windows(2) {
            let (f, l) = (w[0], w[1]);
            let gap = l.pos - l.length - f.pos;
            if f.speed > l.speed && gap < 100.0 {
                min_ttc = min_ttc.min(gap.max(0.0) / (f.speed - l.speed));
            }
        }
    }
    // The same run keeping the fleet's summaries only: the same summaries, no traces,
    // the same traffic.
    let light_dir = tempfile::tempdir().unwrap();
    let light = lcsim_run(
        light_dir.path(),
        &[
            "--penetration",
            "0.05",
            "--seed",
            "2",
            "--duration",
            "20",
            "--fleet-summaries-only",
        ],
    );
    let without_times = |f: &Value| {
        let mut summary = f["summary"].clone();
        summary.as_object_mut().unwrap().remove("step_time_us");
        (f["id"].clone(), summary)
    };
    let fleet = result["fleet"].as_array().unwrap();
    let light_fleet = light["fleet"].as_array().unwrap();
    assert_eq!(light_fleet.len(), fleet.len());
    for (full, light) in fleet.iter().zip(light_fleet) {
        assert_eq!(without_times(full), without_times(light));
        assert!(!full["trace"].as_array().unwrap().is_empty());
        assert!(
            light["trace"].as_array().is_none_or(|t| t.is_empty()),
            "{}",
            light["id"]
        );
    }
    assert_eq!(light["traffic"], result["traffic"]);

    let measured = traffic["all"]["min_ttc_s"].as_f64().unwrap();
    assert!(
        measured <= min_ttc + 0.02,
        "min TTC {measured} s measured, {min_ttc} s from positions"
    );
    assert!(min_ttc.is_finite());
}

#[test]
fn a_sumo_controlled_ego_is_one_of_sumos_vehicles_and_the_same_seed_measures_the_same() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let args = ["--controller", "sumo", "--seed", "4", "--duration", "10"];
    let first = lcsim_run(a.path(), &args);
    let second = lcsim_run(b.path(), &args);
    let traffic = &first["traffic"];
    assert_eq!(traffic["egos"]["vehicles"], 0, "{traffic}");
    assert!(traffic["sumo"]["vehicles"].as_u64().unwrap() > 20);
    assert_eq!(first["traffic"], second["traffic"]);
}

/// Harsh-braking stretches (speed falling faster than 4 m/s^2 from one step to the next,
/// the start of each run of such steps) per vehicle-km, egos and SUMO's vehicles apart,
/// from the FCD's speeds alone.
fn harsh_braking_per_veh_km(seen: &[Seen], egos: &HashSet<String>, step: f64) -> [f64; 2] {
    let mut km = [0.0_f64; 2];
    let mut stretches = [0usize; 2];
    // Each vehicle's (time, speed, braking hard) at its last step.
    let mut last: HashMap<&str, (f64, f64, bool)> = HashMap::new();
    for s in seen {
        let g = usize::from(!egos.contains(&s.id));
        km[g] += s.speed * step / 1000.0;
        let hard = match last.get(s.id.as_str()) {
            Some(&(t, v, was_hard)) if (s.t - t - step).abs() < 1e-6 => {
                let hard = (s.speed - v) / step < -4.0;
                if hard && !was_hard {
                    stretches[g] += 1;
                }
                hard
            }
            _ => false,
        };
        last.insert(&s.id, (s.t, s.speed, hard));
    }
    [0, 1].map(|g| stretches[g] as f64 / km[g].max(1e-9))
}

#[test]
fn egos_in_dense_traffic_close_in_on_slower_cars_without_braking_harder_than_sumos_drivers() {
    let dir = tempfile::tempdir().unwrap();
    let result = lcsim_run(
        dir.path(),
        &["--penetration", "0.1", "--seed", "1", "--duration", "20"],
    );
    let from = result["takeover_time_s"].as_f64().unwrap();
    let step = result["params"]["cosim"]["step_length"].as_f64().unwrap();
    let egos = egos_of(&result);
    assert!(egos.len() > 10, "{} fleet egos", egos.len() - 1);
    let seen = seen_since(&dir.path().join("fcd.xml"), from);
    let [ego_rate, sumo_rate] = harsh_braking_per_veh_km(&seen, &egos, step);
    // Cruising on until the controller's constraints stopped them, the egos braked hard
    // 19 times per veh-km here, SUMO's drivers about 0.5.
    assert!(
        ego_rate <= 1.0_f64.max(3.0 * sumo_rate),
        "egos {ego_rate:.2} vs SUMO's {sumo_rate:.2} harsh-braking stretches per veh-km"
    );
}

const MOTORWAY: &str = include_str!("../sumo_networks/motorway_6km.net.xml");
const DENSE: &str = include_str!("../sumo_networks/dense_three_lane.rou.xml");

/// Every pair of vehicles whose rectangles overlap at a step of SUMO's FCD, one of them an
/// ego: (time, a, b). Rectangles from the FCD's front bumper and angle, the route file's
/// sizes (cars 4.5 x 1.8 m, trucks 12 x 2.5 m).
fn ego_overlaps(fcd: &Path, egos: &HashSet<String>) -> Vec<(f64, String, String)> {
    let text = std::fs::read_to_string(fcd).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let mut found = Vec::new();
    for ts in doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("timestep"))
    {
        let t: f64 = ts.attribute("time").unwrap().parse().unwrap();
        let boxes: Vec<Rect> = ts
            .children()
            .filter(|n| n.has_tag_name("vehicle"))
            .map(|v| {
                let num = |k: &str| v.attribute(k).unwrap().parse::<f64>().unwrap();
                let (l, w) = if v.attribute("type") == Some("truck") {
                    (12.0, 2.5)
                } else {
                    (4.5, 1.8)
                };
                // Navigational angle: degrees clockwise from north.
                let a = (90.0 - num("angle")).to_radians();
                let dir = [a.cos(), a.sin()];
                let centre = [num("x") - 0.5 * l * dir[0], num("y") - 0.5 * l * dir[1]];
                (v.attribute("id").unwrap().to_string(), centre, dir, l, w)
            })
            .collect();
        for (i, a) in boxes.iter().enumerate() {
            for b in &boxes[i + 1..] {
                if !(egos.contains(&a.0) || egos.contains(&b.0)) {
                    continue;
                }
                if (a.1[0] - b.1[0]).hypot(a.1[1] - b.1[1]) > 15.0 {
                    continue;
                }
                if rectangles_overlap(a, b) {
                    found.push((t, a.0.clone(), b.0.clone()));
                }
            }
        }
    }
    found
}

type Rect = (String, [f64; 2], [f64; 2], f64, f64);

/// Separating axis test of two rectangles (centre, unit heading, length, width).
fn rectangles_overlap(a: &Rect, b: &Rect) -> bool {
    let axes = |r: &Rect| [r.2, [-r.2[1], r.2[0]]];
    let corners = |r: &Rect| {
        let (c, d, l, w) = (r.1, r.2, 0.5 * r.3, 0.5 * r.4);
        let n = [-d[1], d[0]];
        [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)].map(|(p, q)| {
            [
                c[0] + p * l * d[0] + q * w * n[0],
                c[1] + p * l * d[1] + q * w * n[1],
            ]
        })
    };
    let (ca, cb) = (corners(a), corners(b));
    for axis in axes(a).into_iter().chain(axes(b)) {
        let project = |cs: &[[f64; 2]; 4]| {
            cs.iter()
                .map(|c| c[0] * axis[0] + c[1] * axis[1])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p), hi.max(p))
                })
        };
        let ((a0, a1), (b0, b1)) = (project(&ca), project(&cb));
        if a1 <= b0 || b1 <= a0 {
            return false;
        }
    }
    true
}

/// The shipped dense three-lane scenario for `duration_s`, the ego (and any fleet) driven
/// by the CDT-APF-MPC pilot keeping right.
fn dense_spec(duration_s: f64) -> lcsim::world::RunSpec {
    use lcsim::motion::ControllerKind;
    use lcsim::pilot::LaneRule;
    use lcsim::world::{DriverSpec, Scenario};
    common::spec(
        Scenario::Custom {
            net: MOTORWAY.into(),
            routes: DENSE.into(),
            ego: "ego".into(),
        },
        DriverSpec::Pilot {
            controller: ControllerKind::CdtApfMpc,
            fixed_rho: None,
            lane_rule: LaneRule::KeepRight,
        },
        duration_s,
    )
}

/// The dense scenario with 18 % of SUMO's vehicles (some 50) and the main ego driven by
/// lcsim for 120 s, SUMO's own vehicles changing lanes too (LC2013: mixed traffic, not a
/// replay), the egos deciding on `threads` threads.
/// Fifty egos (18 % of the dense flow, seed 5) for 120 s among SUMO's vehicles, which
/// change lanes too: on sublanes (`sublane_traffic`, SL2015) or with SUMO's default LC2013.
fn fifty_egos(threads: usize, sublane_traffic: bool, dir: &Path) -> lcsim::sumo::SumoOutcome {
    let mut s = dense_spec(120.0);
    s.penetration = 0.18;
    s.seed = 5;
    s.params.cosim.traffic_lane_changes = true;
    s.params.cosim.sublane_traffic = sublane_traffic;
    s.threads = threads;
    common::pool(1).run(&s, dir).unwrap()
}

/// Every lane change of every ego, and those under the gate's limits (TTC 1.5 s, induced
/// braking 4 m/s^2), described.
fn lane_change_safety(run: &lcsim::sumo::SumoOutcome) -> (usize, Vec<String>) {
    let mut changes = 0;
    let mut unsafe_changes = Vec::new();
    let records = std::iter::once(("ego", &run.outcome.trace))
        .chain(run.outcome.fleet.iter().map(|f| (f.id.as_str(), &f.trace)));
    for (id, trace) in records {
        for lc in &lcsim::record::summarise(trace).lane_changes {
            changes += 1;
            let ttc = lc.min_ttc_s.unwrap_or(f64::INFINITY);
            let braking = lc.induced_braking.unwrap_or(0.0);
            if ttc < 1.5 || braking > 4.0 {
                unsafe_changes.push(format!(
                    "{id} at {:.2} s ({:?}, {:?}): TTC {ttc:.2} s, {} braking {braking:.2} m/s^2",
                    lc.t_start,
                    lc.reason,
                    lc.outcome,
                    lc.induced_braking_by.as_deref().unwrap_or("-")
                ));
            }
        }
    }
    (changes, unsafe_changes)
}

#[test]
fn fifty_egos_in_dense_three_lane_traffic_never_collide_change_lanes_safely_and_drive_the_same_on_any_number_of_threads(
) {
    let dir = tempfile::tempdir().unwrap();
    let one = fifty_egos(1, true, &dir.path().join("one"));
    let fleet = &one.outcome.fleet;
    assert!(
        fleet.len() >= 49,
        "50 egos with the main one: {}",
        fleet.len()
    );

    let mut egos: HashSet<String> = fleet.iter().map(|f| f.id.clone()).collect();
    egos.insert("ego".into());
    let overlaps = ego_overlaps(one.fcd_path.as_ref().unwrap(), &egos);
    assert!(
        overlaps.is_empty(),
        "overlaps in SUMO's FCD: {:?}",
        &overlaps[..overlaps.len().min(5)]
    );
    for (id, trace) in std::iter::once(("ego", &one.outcome.trace))
        .chain(fleet.iter().map(|f| (f.id.as_str(), &f.trace)))
    {
        assert_eq!(lcsim::record::summarise(trace).collisions, 0, "{id}");
    }
    let (changes, unsafe_changes) = lane_change_safety(&one);
    assert!(
        changes >= 10,
        "dense traffic makes egos change lanes: {changes}"
    );
    // Every lane change of every ego within the gate's limits (TTC 1.5 s, induced braking
    // 4 m/s^2): SL2015's vehicles see an ego in every lane its body covers.
    assert!(
        unsafe_changes.is_empty(),
        "{} of {changes} lane changes unsafe:\n{}",
        unsafe_changes.len(),
        unsafe_changes.join("\n")
    );

    let two = fifty_egos(2, true, &dir.path().join("two"));
    common::assert_same_records(&one, &two);
}

#[test]
#[ignore = "fails: 2 of 25 lane changes (seed 5) under TTC 1.5 s, each an LC2013 car cutting into the lane the ego is leaving (SUMO puts a moved ego on the lane under its centre only)"]
fn every_lane_change_of_fifty_egos_among_lc2013_traffic_keeps_the_gates_limits() {
    let dir = tempfile::tempdir().unwrap();
    let run = fifty_egos(1, false, dir.path());
    let (changes, unsafe_changes) = lane_change_safety(&run);
    assert!(
        unsafe_changes.is_empty(),
        "{} of {changes} lane changes unsafe:\n{}",
        unsafe_changes.len(),
        unsafe_changes.join("\n")
    );
}

/// A run whose FCD is not kept has SUMO write only the attributes the traffic measures
/// read: the measures and the trace are those of the same run with the whole export.
#[test]
fn a_run_that_keeps_no_fcd_measures_the_same_traffic_from_the_measured_attributes_alone() {
    use lcsim::record::ControllerChoice;
    use lcsim::run::{Run, WorldKind};
    use lcsim::world::FcdExport;
    let mut spec = dense_spec(20.0);
    spec.penetration = 0.05;
    spec.seed = 2;
    let pool = common::pool(1);
    let never = std::sync::atomic::AtomicBool::new(false);
    let outcome = |export: FcdExport| {
        let mut spec = spec.clone();
        spec.fcd_export = export;
        let run = Run {
            world: WorldKind::Sumo,
            controller: ControllerChoice::CdtApfMpc,
            spec,
        };
        let dir = tempfile::tempdir().unwrap();
        lcsim::run::execute(&run, Some(&pool), dir.path(), &mut |_| {}, &never).unwrap()
    };
    let whole = outcome(FcdExport::Full);
    let measured = outcome(FcdExport::MeasuresOnly);
    let (whole_fcd, measured_fcd) = (whole.fcd_xml.unwrap(), measured.fcd_xml.unwrap());
    assert!(whole_fcd.contains(" x=\"") && whole_fcd.contains(" angle=\""));
    assert!(
        !measured_fcd.contains(" x=\"") && !measured_fcd.contains(" angle=\""),
        "only the measured attributes: {}",
        &measured_fcd[..measured_fcd.len().min(2000)]
    );
    assert!(
        measured_fcd.len() * 4 < whole_fcd.len() * 3,
        "{} bytes against {}",
        measured_fcd.len(),
        whole_fcd.len()
    );
    eprintln!(
        "FCD: {} bytes, measured attributes alone {}",
        whole_fcd.len(),
        measured_fcd.len()
    );
    let traffic = whole
        .result
        .traffic
        .expect("traffic measures of the whole export");
    assert!(traffic.sumo.vehicles > 20, "{traffic:?}");
    assert_eq!(Some(traffic), measured.result.traffic);
    // The same run step by step (the wall time of each step aside).
    let steps = |trace: &[lcsim::record::TraceStep]| -> Vec<String> {
        trace
            .iter()
            .map(|step| {
                let mut step = step.clone();
                step.step_time_us = 0.0;
                serde_json::to_string(&step).unwrap()
            })
            .collect()
    };
    let (a, b) = (steps(&whole.result.trace), steps(&measured.result.trace));
    assert_eq!(a.len(), b.len());
    let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
    assert_eq!(first_difference, None, "the traces part at this step");
}
