//! What a run did to traffic, measured from SUMO's own record of every vehicle: its FCD
//! output, written with SUMO's leader (`--fcd-output.max-leader-distance`: the leader's
//! id, speed and bumper-to-bumper gap) and acceleration (`--fcd-output.acceleration`).
//!
//! Why FCD and not SUMO's edge data or SSM device: those aggregate by edge or vType, and
//! an lcsim ego keeps the vType of its route file, so they cannot split the egos from
//! SUMO's vehicles. The FCD has every vehicle by id at every step, and the leader and gap
//! in it are SUMO's own (measured: `leaderGap` is the leader's back minus the follower's
//! front, minGap not subtracted), so no vehicle length has to be guessed here.
//!
//! The measures are Edie's generalised ones over a section (the route's edges) and a
//! period (the run's, from the takeover): with TTD the distance every vehicle travelled on
//! the section and TTS the time it spent there, flow = TTD / (L T), density = TTS / (L T),
//! space-mean speed = TTD / TTS. Counts per vehicle-km are events over TTD.
//!
//! Pure: text in, numbers out.

use quick_xml::events::{BytesStart, Event};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

/// How far ahead SUMO looks for each vehicle's leader in the FCD output (m): a conflict
/// (TTC under 1.5 s) at a closing speed of even 50 m/s is within 75 m, and a longer search
/// costs SUMO time at every step for nothing the measures use.
pub const FCD_LEADER_RANGE_M: f64 = 100.0;

/// The stretch of road the measures are taken on: edges in route order with their length.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// (edge id, length in m), in the order a vehicle passes them.
    pub edges: Vec<(String, f64)>,
}

impl Section {
    /// The route's edges of `road`'s lanes (junction lanes left out): each edge as long as
    /// its longest lane's centre line.
    pub fn of_road(road: &crate::road::RoadLayout) -> Section {
        let mut edges: Vec<(String, f64)> = Vec::new();
        for lane in &road.lanes {
            let Some(edge) = super::edge_of_lane(&lane.id) else {
                continue;
            };
            let length: f64 = lane
                .shape
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            match edges.iter_mut().find(|(e, _)| e == edge) {
                Some((_, l)) => *l = l.max(length),
                None => edges.push((edge.to_string(), length)),
            }
        }
        Section { edges }
    }

    /// Total length (m).
    pub fn length(&self) -> f64 {
        self.edges.iter().map(|(_, l)| l).sum()
    }
}

/// Where a conflict and a harsh braking begin: the same limits the seed gate holds every
/// lane change to ([`super::regress::Limits`]), so the two speak of the same events.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct TrafficThresholds {
    /// A follower closing on its leader with a time to collision under this is in a
    /// conflict (s).
    pub conflict_ttc_s: f64,
    /// A deceleration over this is harsh braking (m/s^2, positive).
    pub harsh_braking_m_s2: f64,
}

impl Default for TrafficThresholds {
    fn default() -> Self {
        let limits = super::regress::Limits::default();
        TrafficThresholds {
            conflict_ttc_s: limits.min_ttc,
            harsh_braking_m_s2: limits.induced_braking,
        }
    }
}

/// A run's traffic measures: the egos lcsim drove, SUMO's vehicles, and both together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct TrafficMeasures {
    /// SUMO's times the measures cover, [from, to] (s): from the takeover to the run's end.
    pub window_s: [f64; 2],
    /// The section's edges, in route order.
    pub section_edges: Vec<String>,
    /// The section's length (m).
    pub section_length_m: f64,
    /// The thresholds the counts use.
    pub thresholds: TrafficThresholds,
    /// The vehicles lcsim drove.
    pub egos: GroupMeasures,
    /// The vehicles SUMO drove (a SUMO controller's ego among them).
    pub sumo: GroupMeasures,
    /// Every vehicle.
    pub all: GroupMeasures,
}

/// The measures of one group of vehicles on the section over the window.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct GroupMeasures {
    /// Vehicles seen on the section.
    pub vehicles: usize,
    /// Distance travelled on the section (vehicle-km, TTD).
    pub vehicle_km: f64,
    /// Time spent on the section (vehicle-hours, TTS).
    pub vehicle_hours: f64,
    /// Edie's flow over the section: TTD / (L T) (veh/h).
    pub flow_veh_h: f64,
    /// Edie's density over the section: TTS / (L T) (veh/km).
    pub density_veh_km: f64,
    /// Space-mean speed: TTD / TTS (m/s); none when no one was there.
    pub mean_speed_m_s: Option<f64>,
    /// Vehicles that drove the whole section, from its first edge to its last, in the window.
    pub traversals: usize,
    /// Their mean time from entering the first edge to leaving the last (s).
    pub travel_time_s: Option<f64>,
    /// Changes of lane within an edge.
    pub lane_changes: usize,
    /// Stretches of deceleration over the threshold (each counted once).
    pub harsh_braking_events: usize,
    /// Stretches of closing on the leader with TTC under the threshold (each counted once,
    /// against the follower).
    pub conflicts: usize,
    /// The smallest TTC to the leader of any vehicle of the group (s); none when none closed.
    pub min_ttc_s: Option<f64>,
    /// `lane_changes` per vehicle-km.
    pub lane_changes_per_veh_km: Option<f64>,
    /// `harsh_braking_events` per vehicle-km.
    pub harsh_braking_per_veh_km: Option<f64>,
    /// `conflicts` per vehicle-km.
    pub conflicts_per_veh_km: Option<f64>,
}

/// Why the FCD could not be measured.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrafficError {
    /// Not well-formed XML, or a vehicle without its id, lane or speed.
    #[error("SUMO's FCD output at byte {position}: {message}")]
    Fcd {
        /// Byte offset in the FCD text.
        position: u64,
        /// What is wrong.
        message: String,
    },
}

/// One vehicle's line of a timestep, the attributes the measures read.
struct Sample {
    id: String,
    lane: String,
    speed: f64,
    acceleration: Option<f64>,
    leader: Option<(f64, f64)>,
}

/// What is carried from one of a vehicle's samples to its next.
#[derive(Default)]
struct Track {
    seen: bool,
    last_time: f64,
    last_lane: String,
    last_speed: f64,
    braking: bool,
    conflict: bool,
    entered_first: Option<f64>,
    left_last: Option<f64>,
}

#[derive(Default)]
struct Tally {
    vehicles: HashSet<String>,
    distance_m: f64,
    time_s: f64,
    travel_times: Vec<f64>,
    lane_changes: usize,
    braking: usize,
    conflicts: usize,
    min_ttc: Option<f64>,
}

impl Tally {
    fn add(&mut self, other: &Tally) {
        self.vehicles.extend(other.vehicles.iter().cloned());
        self.distance_m += other.distance_m;
        self.time_s += other.time_s;
        self.travel_times.extend(&other.travel_times);
        self.lane_changes += other.lane_changes;
        self.braking += other.braking;
        self.conflicts += other.conflicts;
        self.min_ttc = match (self.min_ttc, other.min_ttc) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
    }

    fn measures(&self, length_m: f64, period_s: f64) -> GroupMeasures {
        let km = self.distance_m / 1000.0;
        let per_km = |n: usize| (km > 0.0).then(|| n as f64 / km);
        let area = length_m * period_s;
        let (flow, density) = if area > 0.0 {
            (self.distance_m / area * 3600.0, self.time_s / area * 1000.0)
        } else {
            (0.0, 0.0)
        };
        GroupMeasures {
            vehicles: self.vehicles.len(),
            vehicle_km: km,
            vehicle_hours: self.time_s / 3600.0,
            flow_veh_h: flow,
            density_veh_km: density,
            mean_speed_m_s: (self.time_s > 0.0).then(|| self.distance_m / self.time_s),
            traversals: self.travel_times.len(),
            travel_time_s: (!self.travel_times.is_empty())
                .then(|| self.travel_times.iter().sum::<f64>() / self.travel_times.len() as f64),
            lane_changes: self.lane_changes,
            harsh_braking_events: self.braking,
            conflicts: self.conflicts,
            min_ttc_s: self.min_ttc,
            lane_changes_per_veh_km: per_km(self.lane_changes),
            harsh_braking_per_veh_km: per_km(self.braking),
            conflicts_per_veh_km: per_km(self.conflicts),
        }
    }
}

/// Measure `fcd` (SUMO's FCD output) on `section` over SUMO's times from `from_s` on,
/// each of SUMO's steps `step_length_s` long; `egos` are the vehicles lcsim drove.
pub fn measure_traffic(
    fcd: &str,
    section: &Section,
    egos: &HashSet<String>,
    from_s: f64,
    step_length_s: f64,
    thresholds: TrafficThresholds,
) -> Result<TrafficMeasures, TrafficError> {
    let on_section: HashMap<&str, usize> = section
        .edges
        .iter()
        .enumerate()
        .map(|(i, (e, _))| (e.as_str(), i))
        .collect();
    let last_edge = section.edges.len().checked_sub(1);
    let mut tracks: HashMap<String, Track> = HashMap::new();
    let (mut ego_tally, mut sumo_tally) = (Tally::default(), Tally::default());
    let mut reader = quick_xml::Reader::from_str(fcd);
    let mut time: Option<f64> = None;
    let mut last_time = from_s;
    // A tiny tolerance: SUMO prints times with two decimals.
    let from = from_s - 1e-6;
    loop {
        let position = reader.buffer_position();
        let event = reader.read_event().map_err(|e| TrafficError::Fcd {
            position,
            message: e.to_string(),
        })?;
        let element = match &event {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => break,
            _ => continue,
        };
        match element.name().as_ref() {
            b"timestep" => {
                let t = number(element, b"time", position)?
                    .ok_or_else(|| missing("timestep", "time", position))?;
                time = (t >= from).then_some(t);
                last_time = last_time.max(t);
            }
            b"vehicle" => {
                let Some(t) = time else { continue };
                let sample = sample(element, position)?;
                let tally = if egos.contains(&sample.id) {
                    &mut ego_tally
                } else {
                    &mut sumo_tally
                };
                let track = tracks.entry(sample.id.clone()).or_default();
                observe(
                    track,
                    tally,
                    &sample,
                    t,
                    step_length_s,
                    &on_section,
                    last_edge,
                    &thresholds,
                );
            }
            _ => {}
        }
    }
    // A vehicle that left SUMO (arrived) before the end after the section's last edge has
    // driven the section too: its route ended there.
    // In id order, so that the mean is summed the same way in every run.
    let mut ids: Vec<&String> = tracks.keys().collect();
    ids.sort();
    for id in ids {
        let track = &tracks[id];
        if let (Some(entered), Some(left)) = (track.entered_first, track.left_last) {
            if track.last_time < last_time - 0.5 * step_length_s && track.last_time == left {
                let tally = if egos.contains(id) {
                    &mut ego_tally
                } else {
                    &mut sumo_tally
                };
                tally.travel_times.push(left + step_length_s - entered);
            }
        }
    }
    let period = (last_time - from_s + step_length_s).max(0.0);
    let length = section.length();
    let mut all = Tally::default();
    all.add(&ego_tally);
    all.add(&sumo_tally);
    Ok(TrafficMeasures {
        window_s: [from_s, last_time],
        section_edges: section.edges.iter().map(|(e, _)| e.clone()).collect(),
        section_length_m: length,
        thresholds,
        egos: ego_tally.measures(length, period),
        sumo: sumo_tally.measures(length, period),
        all: all.measures(length, period),
    })
}

/// One sample of a vehicle at SUMO's time `t`, into its track and its group's tally.
#[allow(clippy::too_many_arguments)]
fn observe(
    track: &mut Track,
    tally: &mut Tally,
    sample: &Sample,
    t: f64,
    step_length_s: f64,
    on_section: &HashMap<&str, usize>,
    last_edge: Option<usize>,
    thresholds: &TrafficThresholds,
) {
    let edge = super::edge_of_lane(&sample.lane);
    let index = edge.and_then(|e| on_section.get(e).copied());
    // Consecutive: the vehicle's previous sample was the step before (not a teleport's gap).
    let consecutive =
        track.seen && (t - track.last_time - step_length_s).abs() < 0.5 * step_length_s;
    if let Some(index) = index {
        tally.vehicles.insert(sample.id.clone());
        tally.distance_m += sample.speed * step_length_s;
        tally.time_s += step_length_s;
        if index == 0 && track.entered_first.is_none() {
            // Seen first on the first edge: it entered the section there (a vehicle that
            // departs on it enters at its departure).
            track.entered_first = Some(t);
        }
        if Some(index) == last_edge {
            track.left_last = Some(t);
        }
        let same_edge = consecutive && super::edge_of_lane(&track.last_lane) == edge;
        if same_edge && track.last_lane != sample.lane {
            tally.lane_changes += 1;
        }
        let acceleration = sample
            .acceleration
            .or_else(|| consecutive.then(|| (sample.speed - track.last_speed) / step_length_s));
        let braking = acceleration.is_some_and(|a| a < -thresholds.harsh_braking_m_s2);
        if braking && !track.braking {
            tally.braking += 1;
        }
        track.braking = braking;
        let ttc = sample.leader.and_then(|(gap, leader_speed)| {
            let closing = sample.speed - leader_speed;
            (closing > 0.0).then(|| gap.max(0.0) / closing)
        });
        if let Some(ttc) = ttc {
            tally.min_ttc = Some(tally.min_ttc.map_or(ttc, |m: f64| m.min(ttc)));
        }
        let conflict = ttc.is_some_and(|ttc| ttc < thresholds.conflict_ttc_s);
        if conflict && !track.conflict {
            tally.conflicts += 1;
        }
        track.conflict = conflict;
    } else {
        track.braking = false;
        track.conflict = false;
        // Off the section after its last edge: the traversal, if it began on the first.
        if let (Some(entered), Some(left)) = (track.entered_first, track.left_last) {
            if edge.is_some() {
                tally.travel_times.push(left + step_length_s - entered);
                track.entered_first = None;
                track.left_last = None;
            }
        }
    }
    track.seen = true;
    track.last_time = t;
    track.last_lane.clone_from(&sample.lane);
    track.last_speed = sample.speed;
}

fn missing(element: &str, attribute: &str, position: u64) -> TrafficError {
    TrafficError::Fcd {
        position,
        message: format!("a <{element}> without `{attribute}`"),
    }
}

fn attribute(
    e: &BytesStart<'_>,
    key: &[u8],
    position: u64,
) -> Result<Option<String>, TrafficError> {
    for a in e.attributes() {
        let a = a.map_err(|err| TrafficError::Fcd {
            position,
            message: err.to_string(),
        })?;
        if a.key.as_ref() == key {
            let value = a.unescape_value().map_err(|err| TrafficError::Fcd {
                position,
                message: err.to_string(),
            })?;
            return Ok(Some(value.into_owned()));
        }
    }
    Ok(None)
}

fn number(e: &BytesStart<'_>, key: &[u8], position: u64) -> Result<Option<f64>, TrafficError> {
    attribute(e, key, position)?
        .map(|text| parse_number(key, &text, position))
        .transpose()
}

fn parse_number(key: &[u8], text: &str, position: u64) -> Result<f64, TrafficError> {
    text.trim().parse::<f64>().map_err(|_| TrafficError::Fcd {
        position,
        message: format!(
            "`{}` is not a number: {text:?}",
            String::from_utf8_lossy(key)
        ),
    })
}

/// The FCD attributes of a vehicle the measures read, in [`sample`]'s slots: a run whose
/// FCD is not kept has SUMO write these alone (`fcd-output.attributes`, see
/// `world::FcdExport`).
pub const FCD_MEASURED_ATTRIBUTES: [&str; 7] = [
    "id",
    "lane",
    "speed",
    "acceleration",
    "leaderID",
    "leaderGap",
    "leaderSpeed",
];

/// [`FCD_MEASURED_ATTRIBUTES`] as the parser compares them.
const SAMPLE_KEYS: [&[u8]; 7] = {
    let mut keys: [&[u8]; 7] = [b""; 7];
    let mut i = 0;
    while i < keys.len() {
        keys[i] = FCD_MEASURED_ATTRIBUTES[i].as_bytes();
        i += 1;
    }
    keys
};

fn sample(e: &BytesStart<'_>, position: u64) -> Result<Sample, TrafficError> {
    // One pass over the element's attributes (SUMO writes about twenty per vehicle and
    // the FCD of a dense run has millions of vehicle elements); the first of a name counts.
    let mut found: [Option<String>; SAMPLE_KEYS.len()] = Default::default();
    for a in e.attributes() {
        let a = a.map_err(|err| TrafficError::Fcd {
            position,
            message: err.to_string(),
        })?;
        let Some(k) = SAMPLE_KEYS.iter().position(|key| a.key.as_ref() == *key) else {
            continue;
        };
        if found[k].is_none() {
            let value = a.unescape_value().map_err(|err| TrafficError::Fcd {
                position,
                message: err.to_string(),
            })?;
            found[k] = Some(value.into_owned());
        }
    }
    let [id, lane, speed, acceleration, leader_id, leader_gap, leader_speed] = found;
    let id = id.ok_or_else(|| missing("vehicle", "id", position))?;
    let number = |text: Option<String>, key: &[u8]| {
        text.map(|t| parse_number(key, &t, position)).transpose()
    };
    let speed = number(speed, b"speed")?.ok_or_else(|| missing("vehicle", "speed", position))?;
    let acceleration = number(acceleration, b"acceleration")?;
    // SUMO writes an empty leaderID and -1 for gap and speed when it found no leader.
    let leader = match leader_id {
        Some(l) if !l.is_empty() => {
            let (gap, speed) = (
                number(leader_gap, b"leaderGap")?,
                number(leader_speed, b"leaderSpeed")?,
            );
            gap.zip(speed).filter(|(g, s)| *g >= 0.0 && *s >= 0.0)
        }
        _ => None,
    };
    Ok(Sample {
        id,
        lane: lane.unwrap_or_default(),
        speed,
        acceleration,
        leader,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> Section {
        Section {
            edges: vec![("a".into(), 100.0), ("b".into(), 100.0)],
        }
    }

    /// `rows` per timestep: (id, lane, speed, acceleration, leader (id, speed, gap)).
    type Row<'a> = (&'a str, &'a str, f64, f64, Option<(&'a str, f64, f64)>);

    fn fcd(steps: &[(f64, Vec<Row<'_>>)]) -> String {
        let mut s = String::from("<fcd-export>\n");
        for (t, rows) in steps {
            s.push_str(&format!("<timestep time=\"{t:.2}\">\n"));
            for (id, lane, v, a, leader) in rows {
                let (lid, ls, lg) = leader.map_or(("".to_string(), -1.0, -1.0), |(i, s, g)| {
                    (i.to_string(), s, g)
                });
                s.push_str(&format!(
                    "<vehicle id=\"{id}\" x=\"0\" y=\"0\" angle=\"90\" type=\"car\" speed=\"{v}\" pos=\"0\" lane=\"{lane}\" acceleration=\"{a}\" leaderID=\"{lid}\" leaderSpeed=\"{ls}\" leaderGap=\"{lg}\"/>\n"
                ));
            }
            s.push_str("</timestep>\n");
        }
        s.push_str("</fcd-export>\n");
        s
    }

    fn egos(ids: &[&str]) -> HashSet<String> {
        ids.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn edie_measures_count_distance_and_time_on_the_section_only() {
        // Ten 1 s steps: e at 20 m/s on the section, c at 10 m/s off it ("ramp").
        let steps: Vec<_> = (0..10)
            .map(|k| {
                (
                    k as f64,
                    vec![
                        ("e", "a_0", 20.0, 0.0, None),
                        ("c", "ramp_0", 10.0, 0.0, None),
                    ],
                )
            })
            .collect();
        let m = measure_traffic(
            &fcd(&steps),
            &section(),
            &egos(&["e"]),
            0.0,
            1.0,
            TrafficThresholds::default(),
        )
        .unwrap();
        assert_eq!(m.egos.vehicles, 1);
        assert_eq!(m.sumo.vehicles, 0, "c never was on the section");
        assert!((m.egos.vehicle_km - 0.2).abs() < 1e-12);
        assert_eq!(m.egos.mean_speed_m_s, Some(20.0));
        // 200 m over 200 m x 10 s: 0.1 veh/s = 360 veh/h; 10 s over 2000 m s: 5 veh/km.
        assert!(
            (m.egos.flow_veh_h - 360.0).abs() < 1e-9,
            "{}",
            m.egos.flow_veh_h
        );
        assert!((m.egos.density_veh_km - 5.0).abs() < 1e-9);
        assert_eq!(m.all.vehicle_km, m.egos.vehicle_km);
        assert_eq!(m.window_s, [0.0, 9.0]);
    }

    #[test]
    fn a_stretch_of_hard_braking_or_closing_counts_once_and_the_window_starts_at_the_takeover() {
        let row = |a: f64, gap: f64| -> Vec<Row<'static>> {
            vec![("f", "a_0", 20.0, a, Some(("l", 15.0, gap)))]
        };
        let steps = vec![
            (0.0, row(-6.0, 2.0)), // before the window: not counted
            (1.0, row(0.0, 20.0)),
            (2.0, row(-5.0, 6.0)), // braking 1, TTC 1.2 s: conflict 1
            (3.0, row(-5.0, 5.0)), // the same stretches
            (4.0, row(0.0, 20.0)),
            (5.0, row(-4.5, 7.0)), // braking 2, TTC 1.4 s: conflict 2
            (6.0, row(-3.0, 8.0)), // TTC 1.6 s: none
        ];
        let m = measure_traffic(
            &fcd(&steps),
            &section(),
            &egos(&[]),
            1.0,
            1.0,
            TrafficThresholds::default(),
        )
        .unwrap();
        assert_eq!(m.sumo.harsh_braking_events, 2);
        assert_eq!(m.sumo.conflicts, 2);
        assert_eq!(m.sumo.min_ttc_s, Some(1.0));
        assert_eq!(m.egos, GroupMeasures::default());
        assert!(
            (m.sumo.vehicle_km - 0.12).abs() < 1e-12,
            "six steps at 20 m/s"
        );
    }

    #[test]
    fn a_lane_change_is_a_new_lane_on_the_same_edge_and_a_traversal_runs_from_the_first_edge_to_past_the_last(
    ) {
        let steps: Vec<_> = [
            "a_0", "a_0", "a_1", ":j_0", "b_1", "b_0", "b_0", "out_0", "out_0",
        ]
        .iter()
        .enumerate()
        .map(|(k, lane)| (k as f64, vec![("v", *lane, 25.0, 0.0, None)]))
        .chain((0..5).map(|k| {
            // w departs on b (never on a: no traversal) ; u drives a and b and arrives.
            let mut rows = vec![("w", "b_0", 25.0, 0.0, None)];
            if k < 3 {
                rows.push(("u", if k < 2 { "a_0" } else { "b_0" }, 25.0, 0.0, None));
            }
            (9.0 + k as f64, rows)
        }))
        .collect();
        let m = measure_traffic(
            &fcd(&steps),
            &section(),
            &egos(&[]),
            0.0,
            1.0,
            TrafficThresholds::default(),
        )
        .unwrap();
        // a_0 -> a_1 and b_1 -> b_0; crossing the junction is not a lane change.
        assert_eq!(m.sumo.lane_changes, 2);
        // v: on a from t = 0, on b to t = 6 (inclusive): 7 s; u: t = 9 to 11, then arrived.
        assert_eq!(m.sumo.traversals, 2);
        assert_eq!(m.sumo.travel_time_s, Some(5.0));
    }

    #[test]
    fn a_broken_fcd_is_an_error_naming_where() {
        let err = measure_traffic(
            "<fcd-export><timestep time=\"0\"><vehicle id=\"v\" lane=\"a_0\" speed=\"fast\"/></timestep></fcd-export>",
            &section(),
            &egos(&[]),
            0.0,
            1.0,
            TrafficThresholds::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("`speed` is not a number"), "{err}");
    }
}
