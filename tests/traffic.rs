#![cfg(feature = "sumo")]
//! A run's traffic measures (`result.json`'s `traffic`), through the real `lcsim run` on
//! real SUMO with the shipped dense three-lane scenario, checked against SUMO's FCD output
//! read here on its own (roxmltree, positions and the route file's vehicle lengths rather
//! than SUMO's leader attributes).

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
    assert!((traffic["section_length_m"].as_f64().unwrap() - 2000.0).abs() < 0.5);

    let mut egos: HashSet<String> = result["fleet"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].as_str().unwrap().to_string())
        .collect();
    assert!(
        !egos.is_empty(),
        "a share of the dense flows is driven by lcsim"
    );
    egos.insert("ego".to_string());

    let seen: Vec<Seen> = read_fcd(&dir.path().join("fcd.xml"))
        .into_iter()
        .filter(|s| s.t >= from - 1e-6 && !s.lane.starts_with(':'))
        .collect();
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
        let flow = km[g] * 1000.0 / (2000.0 * period) * 3600.0;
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
