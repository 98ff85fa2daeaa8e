//! Journey seeds: `seed:merge:N`, `seed:exit:N` and `seed:through:N`, a motorway journey
//! drawn from N on the shipped OpenStreetMap motorway (`sumo_networks/osm_motorway.osm`,
//! imported by netconvert with its ramps guessed, see `sumo_networks/README.md`). Like
//! `seed:N` ([`super::seeded`]) the same N gives the same journey everywhere (SplitMix64,
//! and SUMO's own seed N modulo 2^31).
//!
//! The network, in driving order: the main line `100` (two lanes, 120 km/h, 600 m), the
//! acceleration-lane edge `101-AddedOnRampEdge` (three lanes, 95 m: its right lane is the
//! on-ramp's, and ends), `101` (two lanes, 1.8 km, a 3 km-radius bend), the
//! deceleration-lane edge `101-AddedOffRampEdge` (three lanes, 95 m: its right lane leads
//! only to the exit), then `102` (two lanes, 100 km/h) or the exit ramp `201` (one lane,
//! 80 km/h). The on-ramp `200` (one lane, 80 km/h, 400 m) joins the acceleration lane.
//!
//! What a journey seed draws:
//! - the main line's density, one of three equally likely: `free` (100-400 vehicles/h per
//!   lane), `medium` (700-1100), `dense` (1300-1700); cars are placed along `100` and `101`
//!   at that density at t = 0, and flows of the same rate enter at the start of `100`; 10-30
//!   % of them take the exit (but no car placed in the left lane of `101` within 500 m of the
//!   diverge, which it could not reach);
//! - the on-ramp's traffic: 0-200 vehicles/h (`merge`) or 100-400 (`exit`, `through`),
//!   half of it leaving again by the exit;
//! - SUMO's driver imperfection sigma for every car but the ego: 0 (50 %) or 0.5; the cars'
//!   speed factors are SUMO's (`speedDev` 0.1 around the limit);
//! - the ego, with a speed factor of 0.9-1.1 (its desired speed is SUMO's: the limit times
//!   the factor):
//!   - `merge`: on the on-ramp, 80-160 m from its start, at 15-19.5 m/s, through to `102`;
//!   - `exit`: in the left lane of `101`, 500-900 m before the diverge, at 24-29 m/s, out by
//!     the exit `201`;
//!   - `through`: in either lane of `100`, 150-350 m from its start, at 24-29 m/s, through
//!     to `102`, past the merging and the leaving traffic.
//!
//! No car is placed within 15 m of the ego in its lane (it would start in a collision or
//! force SUMO to delay it).

use super::seeded::SplitMix64;
use serde::{Deserialize, Serialize};

/// The main line's edges, in driving order, as netconvert names them.
pub const MAIN_EDGES: [&str; 5] = [
    "100",
    "101-AddedOnRampEdge",
    "101",
    "101-AddedOffRampEdge",
    "102",
];
/// The on-ramp edge.
pub const ON_RAMP: &str = "200";
/// The exit ramp edge.
pub const EXIT_RAMP: &str = "201";
/// Lengths of the edges cars are placed on (m), from `osm_motorway.net.xml`.
pub const EDGE_LENGTHS: [(&str, f64); 3] = [("100", 599.5), ("101", 1795.0), ("200", 401.5)];
/// Cars are placed at this speed (m/s) for the spacing of their density.
const PLACEMENT_SPEED: f64 = 30.0;
/// No car is placed within this distance of the ego in its lane (m).
const EGO_CLEARANCE_M: f64 = 15.0;
/// A car placed in the left lane of `101` closer than this to the diverge goes through,
/// whatever its draw (m). Two lane changes in SUMO's dense traffic need more road than
/// that; a car placed nearer with an exit route stops at the end of the left lane and
/// blocks it for the rest of the run (`lcsim run --scenario seed:exit:99` before this rule:
/// a car placed 23 m before the diverge stood there from t = 8 s and queued the lane).
const EXIT_FROM_LEFT_LANE_MIN_M: f64 = 500.0;

/// What a journey asks of the ego.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JourneyFamily {
    /// Join the motorway from the on-ramp.
    Merge,
    /// Leave it by the exit, from its left lane.
    Exit,
    /// Drive through past the ramps.
    Through,
}

impl JourneyFamily {
    /// Every family.
    pub const ALL: [JourneyFamily; 3] = [
        JourneyFamily::Merge,
        JourneyFamily::Exit,
        JourneyFamily::Through,
    ];

    /// `merge`, `exit`, `through`.
    pub fn name(self) -> &'static str {
        match self {
            JourneyFamily::Merge => "merge",
            JourneyFamily::Exit => "exit",
            JourneyFamily::Through => "through",
        }
    }

    /// The family called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The edge whose reaching completes the journey: the main line for a merge, the exit
    /// ramp for an exit; none for a drive through (completed when it does not fail).
    pub fn goal_edge(self) -> Option<&'static str> {
        match self {
            JourneyFamily::Merge => Some("101"),
            JourneyFamily::Exit => Some(EXIT_RAMP),
            JourneyFamily::Through => None,
        }
    }

    /// Simulated time that covers the journey's manoeuvre with room to spare (s): the
    /// duration the seed report and the tests run it for.
    pub fn duration_s(self) -> f64 {
        match self {
            JourneyFamily::Merge => 40.0,
            JourneyFamily::Exit => 45.0,
            JourneyFamily::Through => 60.0,
        }
    }
}

/// The main line's traffic, as drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Density {
    /// 100-400 vehicles/h per lane.
    Free,
    /// 700-1100.
    Medium,
    /// 1300-1700.
    Dense,
}

/// A vehicle placed at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JourneyVehicle {
    /// SUMO id.
    pub id: String,
    /// The edges it drives, from the one it starts on.
    pub route: Vec<String>,
    /// Lane index on its first edge (0 = rightmost).
    pub lane: usize,
    /// Front bumper's position along its first edge (m, SUMO's departPos).
    pub pos: f64,
}

/// A flow entering at the start of an edge, its vehicles taking one of two routes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JourneyFlow {
    /// Its id.
    pub id: String,
    /// The lane it enters.
    pub lane: usize,
    /// Vehicles per hour.
    pub vehicles_per_hour: f64,
    /// The route of most of its vehicles, and the route of the others with their share.
    pub routes: (Vec<String>, Vec<String>, f64),
}

/// Everything a journey seed draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JourneyTraffic {
    /// The seed.
    pub seed: u64,
    /// The family.
    pub family: JourneyFamily,
    /// The main line's density.
    pub density: Density,
    /// The ego (id `ego`).
    pub ego: JourneyVehicle,
    /// The ego's initial speed (m/s).
    pub ego_speed: f64,
    /// The ego's speed factor (its desired speed is the lane's limit times it).
    pub ego_speed_factor: f64,
    /// The cars placed at t = 0.
    pub vehicles: Vec<JourneyVehicle>,
    /// The flows (the main line's lanes, the on-ramp).
    pub flows: Vec<JourneyFlow>,
    /// SUMO's sigma for every car but the ego.
    pub sigma: f64,
}

fn edges(list: &[&str]) -> Vec<String> {
    list.iter().map(|e| e.to_string()).collect()
}

/// The route through from `first` (an edge of the main line or the on-ramp).
fn through_from(first: &str) -> Vec<String> {
    route_from(first, false)
}

/// The route from `first` out by the exit.
fn exit_from(first: &str) -> Vec<String> {
    route_from(first, true)
}

fn route_from(first: &str, exit: bool) -> Vec<String> {
    let mut route = vec![first.to_string()];
    let start = match first {
        ON_RAMP => 1,
        e => MAIN_EDGES.iter().position(|m| *m == e).map_or(1, |k| k + 1),
    };
    route.extend(edges(&MAIN_EDGES[start..4]));
    route.push(if exit { EXIT_RAMP } else { MAIN_EDGES[4] }.to_string());
    route
}

impl JourneyTraffic {
    /// The journey of `family` and `seed`.
    pub fn generate(family: JourneyFamily, seed: u64) -> Self {
        // A family of its own stream: seed 7 of `merge` and of `exit` are unrelated.
        let salt = match family {
            JourneyFamily::Merge => 0x6d65_7267_6500_0000,
            JourneyFamily::Exit => 0x6578_6974_0000_0000,
            JourneyFamily::Through => 0x7468_726f_7567_6800,
        };
        let mut rng = SplitMix64(seed ^ salt);
        let density = match rng.int(0, 2) {
            0 => Density::Free,
            1 => Density::Medium,
            _ => Density::Dense,
        };
        let (lo, hi) = match density {
            Density::Free => (100.0, 400.0),
            Density::Medium => (700.0, 1100.0),
            Density::Dense => (1300.0, 1700.0),
        };
        let main_vph = [rng.range(lo, hi), rng.range(lo, hi)];
        let exit_share = rng.range(0.1, 0.3);
        let ramp_vph = match family {
            JourneyFamily::Merge => rng.range(0.0, 200.0),
            _ => rng.range(100.0, 400.0),
        };
        let sigma = if rng.chance(0.5) { 0.0 } else { 0.5 };
        let ego_speed_factor = rng.range(0.9, 1.1);
        let (ego, ego_speed) = match family {
            JourneyFamily::Merge => (
                JourneyVehicle {
                    id: "ego".into(),
                    route: through_from(ON_RAMP),
                    lane: 0,
                    pos: rng.range(80.0, 160.0),
                },
                rng.range(15.0, 19.5),
            ),
            JourneyFamily::Exit => (
                JourneyVehicle {
                    id: "ego".into(),
                    route: exit_from("101"),
                    lane: 1,
                    pos: EDGE_LENGTHS[1].1 - rng.range(500.0, 900.0),
                },
                rng.range(24.0, 29.0),
            ),
            JourneyFamily::Through => (
                JourneyVehicle {
                    id: "ego".into(),
                    route: through_from("100"),
                    lane: rng.int(0, 1),
                    pos: rng.range(150.0, 350.0),
                },
                rng.range(24.0, 29.0),
            ),
        };
        let mut vehicles = Vec::new();
        for (edge, length) in EDGE_LENGTHS.iter().take(2) {
            for (lane, &vph) in main_vph.iter().enumerate() {
                let spacing = PLACEMENT_SPEED * 3600.0 / vph;
                let mut pos = rng.range(10.0, 10.0 + spacing);
                let mut k = 0;
                while pos < length - 10.0 {
                    // Drawn for every car so that the rule below moves no other draw.
                    let drawn_exit = rng.chance(exit_share);
                    let exits = drawn_exit
                        && !(*edge == "101"
                            && lane == 1
                            && length - pos < EXIT_FROM_LEFT_LANE_MIN_M);
                    let clear = !(ego.route[0] == *edge
                        && ego.lane == lane
                        && (pos - ego.pos).abs() < EGO_CLEARANCE_M);
                    if clear {
                        vehicles.push(JourneyVehicle {
                            id: format!("m{edge}_{lane}_{k}"),
                            route: if exits {
                                exit_from(edge)
                            } else {
                                through_from(edge)
                            },
                            lane,
                            pos,
                        });
                        k += 1;
                    }
                    pos += spacing * rng.range(0.7, 1.3);
                }
            }
        }
        let mut flows: Vec<JourneyFlow> = main_vph
            .iter()
            .enumerate()
            .map(|(lane, &vph)| JourneyFlow {
                id: format!("main{lane}"),
                lane,
                vehicles_per_hour: vph,
                routes: (through_from("100"), exit_from("100"), exit_share),
            })
            .collect();
        if ramp_vph >= 1.0 {
            flows.push(JourneyFlow {
                id: "ramp".into(),
                lane: 0,
                vehicles_per_hour: ramp_vph,
                routes: (through_from(ON_RAMP), exit_from(ON_RAMP), 0.5),
            });
        }
        JourneyTraffic {
            seed,
            family,
            density,
            ego,
            ego_speed,
            ego_speed_factor,
            vehicles,
            flows,
            sigma,
        }
    }

    /// SUMO's random seed for this journey: N modulo 2^31.
    pub fn sumo_seed_of(seed: u64) -> u32 {
        super::seeded::SeededTraffic::sumo_seed_of(seed)
    }
}

/// One family's figures over journey seeds under one controller: what `lcsim journeys`
/// tabulates and tests/journeys.rs checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JourneyFigures {
    /// The family.
    pub family: JourneyFamily,
    /// Who drove the ego.
    pub controller: crate::record::ControllerChoice,
    /// Runs counted.
    pub runs: usize,
    /// Runs that completed the journey (see [`JourneyFamily::goal_edge`]).
    pub completed: usize,
    /// Runs that failed at a step (off the road, off the route, ...).
    pub failed: usize,
    /// Collisions SUMO reported with the ego, over all runs.
    pub collisions: usize,
    /// Lane changes, over all runs.
    pub lane_changes: usize,
    /// The smallest TTC of any lane change (s); None if no one was closing in.
    pub min_ttc_s: Option<f64>,
    /// The hardest braking of a new follower after any lane change (m/s^2).
    pub max_induced_braking: f64,
    /// The largest peak lateral acceleration of any lane change (m/s^2).
    pub max_lateral_accel: f64,
    /// Each run that failed and each lane change that broke a motorway target
    /// ([`crate::record::regress::Limits`]), with the command that replays it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub misses: Vec<String>,
}

impl JourneyFigures {
    /// No runs yet.
    pub fn new(family: JourneyFamily, controller: crate::record::ControllerChoice) -> Self {
        JourneyFigures {
            family,
            controller,
            runs: 0,
            completed: 0,
            failed: 0,
            collisions: 0,
            lane_changes: 0,
            min_ttc_s: None,
            max_induced_braking: 0.0,
            max_lateral_accel: 0.0,
            misses: Vec::new(),
        }
    }

    /// Count one run's (journey `seed`'s) trace (SUMO lanes of the ego), how it ended and
    /// its collisions.
    pub fn add(
        &mut self,
        seed: u64,
        trace: &[crate::record::TraceStep],
        end: crate::record::EndReason,
    ) {
        self.runs += 1;
        let failed = end == crate::record::EndReason::Failed;
        self.failed += failed as usize;
        let replay = format!(
            "lcsim run --scenario seed:{}:{seed} --controller {} --duration {}",
            self.family.name(),
            self.controller,
            self.family.duration_s()
        );
        if failed {
            let t = trace.last().map_or(0.0, |s| s.t);
            self.misses
                .push(format!("failed at t = {t:.2} s: {replay}"));
        }
        let limits = crate::record::regress::Limits::default();
        let reached = |goal: &str| {
            trace.iter().any(|s| {
                s.sumo_lane
                    .as_ref()
                    .is_some_and(|l| crate::record::edge_of_lane(&l.id) == Some(goal))
            })
        };
        self.completed += match self.family.goal_edge() {
            Some(goal) => reached(goal),
            None => !failed,
        } as usize;
        let summary = crate::record::summarise(trace);
        self.collisions += summary.collisions;
        for lc in &summary.lane_changes {
            self.lane_changes += 1;
            let mut broken = Vec::new();
            if let Some(ttc) = lc.min_ttc_s.filter(|t| *t < limits.min_ttc) {
                broken.push(format!("min TTC {ttc:.2} s"));
            }
            if let Some(b) = lc.induced_braking.filter(|b| *b > limits.induced_braking) {
                broken.push(format!("follower braking {b:.2} m/s^2"));
            }
            if lc.peak_lateral_accel > limits.lateral_accel {
                broken.push(format!("lateral {:.2} m/s^2", lc.peak_lateral_accel));
            }
            if !broken.is_empty() {
                self.misses.push(format!(
                    "lane change {} -> {} at t = {:.2} s: {}: {replay}",
                    lc.from_lane,
                    lc.to_lane,
                    lc.t_start,
                    broken.join(", ")
                ));
            }
            if let Some(ttc) = lc.min_ttc_s {
                self.min_ttc_s = Some(self.min_ttc_s.map_or(ttc, |m| m.min(ttc)));
            }
            if let Some(b) = lc.induced_braking {
                self.max_induced_braking = self.max_induced_braking.max(b);
            }
            self.max_lateral_accel = self.max_lateral_accel.max(lc.peak_lateral_accel);
        }
    }

    /// The Markdown table of `rows`, one row per family and controller.
    pub fn markdown(rows: &[JourneyFigures]) -> String {
        let mut out = String::from(
            "| journey | controller | runs | completed | failed | collisions | lane changes | min TTC (s) | max follower braking (m/s^2) | max lateral accel. (m/s^2) |\n\
             | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        );
        for r in rows {
            let ttc = r.min_ttc_s.map_or("-".to_string(), |t| format!("{t:.2}"));
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} |\n",
                r.family.name(),
                r.controller,
                r.runs,
                r.completed,
                r.failed,
                r.collisions,
                r.lane_changes,
                ttc,
                r.max_induced_braking,
                r.max_lateral_accel,
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_journey_seed_is_a_fixed_journey_and_the_families_differ() {
        for family in JourneyFamily::ALL {
            assert_eq!(
                JourneyTraffic::generate(family, 3),
                JourneyTraffic::generate(family, 3)
            );
            assert_ne!(
                JourneyTraffic::generate(family, 3),
                JourneyTraffic::generate(family, 4)
            );
        }
        let merge = JourneyTraffic::generate(JourneyFamily::Merge, 1);
        assert_eq!(merge.ego.route[0], ON_RAMP);
        assert_eq!(merge.ego.route.last().unwrap(), "102");
        let exit = JourneyTraffic::generate(JourneyFamily::Exit, 1);
        assert_eq!(
            exit.ego.route,
            edges(&["101", "101-AddedOffRampEdge", "201"])
        );
        assert_eq!(exit.ego.lane, 1);
    }

    #[test]
    fn no_car_starts_in_the_left_lane_too_close_to_the_exit_it_must_take() {
        let length_101 = EDGE_LENGTHS[1].1;
        let mut exiting_left = 0;
        for seed in 0..200 {
            for v in &JourneyTraffic::generate(JourneyFamily::Exit, seed).vehicles {
                if v.route[0] == "101" && v.lane == 1 && v.route.last().unwrap() == EXIT_RAMP {
                    exiting_left += 1;
                    assert!(
                        length_101 - v.pos >= EXIT_FROM_LEFT_LANE_MIN_M,
                        "{seed}: {v:?}"
                    );
                }
            }
        }
        // The rule narrows the draw, it does not remove left-lane exits.
        assert!(exiting_left > 100, "{exiting_left}");
    }

    #[test]
    fn densities_cover_the_three_levels_and_no_car_starts_on_the_ego() {
        let all: Vec<_> = (0..90)
            .map(|s| JourneyTraffic::generate(JourneyFamily::Through, s))
            .collect();
        for d in [Density::Free, Density::Medium, Density::Dense] {
            assert!(all.iter().filter(|j| j.density == d).count() >= 15, "{d:?}");
        }
        for j in &all {
            for v in &j.vehicles {
                assert!(v.pos > 0.0);
                let same = v.route[0] == j.ego.route[0] && v.lane == j.ego.lane;
                assert!(!same || (v.pos - j.ego.pos).abs() >= EGO_CLEARANCE_M);
            }
            // A denser main line holds more cars.
            let n = j.vehicles.len() as f64;
            let expected = (j.flows[0].vehicles_per_hour + j.flows[1].vehicles_per_hour)
                / (PLACEMENT_SPEED * 3600.0)
                * (EDGE_LENGTHS[0].1 + EDGE_LENGTHS[1].1);
            assert!(
                (n - expected).abs() <= 0.35 * expected + 4.0,
                "{n} vs {expected}"
            );
        }
    }
}
