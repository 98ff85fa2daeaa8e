//! Traffic seeds: `seed:N` is a motorway situation drawn from N, on the built-in two-lane
//! network. The same N gives the same situation on every machine and with every version
//! of lcsim's dependencies: the generator is SplitMix64 (Steele, Lea and Flood 2014), a
//! fixed sequence of 64-bit integers, written out here rather than taken from `rand`,
//! whose value stability across major versions is not promised.
//!
//! What a seed draws (every distance is bumper to bumper, every speed in m/s):
//! - the ego in the right lane at x = 0, at v_e in [10, 33] (the pilot's desired speed is
//!   its initial speed);
//! - the car ahead in the ego's lane, 20-100 m ahead: slower by 2-10 m/s (80 % of seeds,
//!   at least 5 m/s) or faster by 0-4 (20 %, nothing to overtake);
//! - the left lane, one of four families: `empty` (15 %); `single` (25 %), one car 80 m
//!   behind to 80 m ahead of the ego, at v_e - 8 to v_e + 5; `platoon` (40 %), 2-8 cars
//!   starting 120 m behind to 40 m ahead of the ego with gaps of 4-60 m, all at one speed
//!   v_e - 8 to v_e + 5 (each +-1); `dense` (20 %), 4-8 cars with gaps of 4-15 m, slower
//!   than the ego by 3-8;
//! - SUMO's driver imperfection sigma: 0 (50 %) or 0.5, for every SUMO car;
//! - background traffic (50 % of seeds): a flow on each lane from the start of the
//!   network (200 m behind the ego), 300-1200 vehicles/h, wanting 22-33 m/s;
//! - SUMO's own random seed: N modulo 2^31 (unless the run sets another).
//!
//! A car of the left lane that would overlap the ego is left out (it would start in a
//! collision), and so is one more than [`MAX_AHEAD_M`] ahead (past the network's first
//! edge, where SUMO inserts the cars). No two cars of a lane overlap (a test checks it).

/// The fastest any car starts or wants to drive (m/s): under the network's limit (33.33
/// m/s), which SUMO refuses to insert a car above.
pub const MAX_SPEED: f64 = 33.0;

/// The farthest a car starts ahead of the ego (m): the first edge of the two-lane network
/// ends 400 m ahead, less netconvert's junction shortening and half a car.
pub const MAX_AHEAD_M: f64 = 380.0;

use serde::{Deserialize, Serialize};

/// SplitMix64: each call returns the next 64-bit value of the sequence that starts at
/// the seed.
#[derive(Debug, Clone)]
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), from the top 53 bits.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// An integer in [lo, hi].
    pub(crate) fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    pub(crate) fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// The left lane's traffic, as drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetLaneFamily {
    /// No car.
    Empty,
    /// One car.
    Single,
    /// 2-8 cars at one speed with gaps of every size.
    Platoon,
    /// 4-8 slow cars close together.
    Dense,
}

/// One vehicle of a seeded situation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeededVehicle {
    /// SUMO id.
    pub id: String,
    /// 0 = right lane.
    pub lane: usize,
    /// Centre's position along the road, relative to the ego's start (m).
    pub x: f64,
    /// Initial speed (m/s).
    pub speed: f64,
    /// The speed it wants (m/s).
    pub desired_speed: f64,
}

/// A flow of background traffic into one lane from the start of the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeededFlow {
    /// Lane it enters.
    pub lane: usize,
    /// Vehicles per hour.
    pub vehicles_per_hour: f64,
    /// The speed its vehicles want (m/s).
    pub desired_speed: f64,
}

/// Everything a seed draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeededTraffic {
    /// The seed.
    pub seed: u64,
    /// The ego (id `ego`, lane 0, x = 0).
    pub ego: SeededVehicle,
    /// The car ahead of the ego and the left lane's cars.
    pub others: Vec<SeededVehicle>,
    /// The left lane's family.
    pub family: TargetLaneFamily,
    /// Background flows (none, or one per lane).
    pub flows: Vec<SeededFlow>,
    /// SUMO's sigma for every car but the ego.
    pub sigma: f64,
}

impl SeededTraffic {
    /// The situation of `seed` for cars of `length` (m).
    pub fn generate(seed: u64, length: f64) -> Self {
        let mut rng = SplitMix64(seed);
        let v_e = rng.range(10.0, 33.0);
        let ego = SeededVehicle {
            id: "ego".into(),
            lane: 0,
            x: 0.0,
            speed: v_e,
            desired_speed: v_e,
        };
        let mut others = Vec::new();
        let gap = rng.range(20.0, 100.0);
        let speed = if rng.chance(0.8) {
            (v_e - rng.range(2.0, 10.0)).max(5.0)
        } else {
            (v_e + rng.range(0.0, 4.0)).min(MAX_SPEED)
        };
        others.push(SeededVehicle {
            id: "preceding".into(),
            lane: 0,
            x: gap + length,
            speed,
            desired_speed: speed,
        });

        let pick = rng.unit();
        let family = match pick {
            p if p < 0.15 => TargetLaneFamily::Empty,
            p if p < 0.40 => TargetLaneFamily::Single,
            p if p < 0.80 => TargetLaneFamily::Platoon,
            _ => TargetLaneFamily::Dense,
        };
        let mut left: Vec<(f64, f64)> = Vec::new();
        match family {
            TargetLaneFamily::Empty => {}
            TargetLaneFamily::Single => {
                left.push((rng.range(-80.0, 80.0), v_e + rng.range(-8.0, 5.0)));
            }
            TargetLaneFamily::Platoon | TargetLaneFamily::Dense => {
                let dense = family == TargetLaneFamily::Dense;
                let n = if dense { rng.int(4, 8) } else { rng.int(2, 8) };
                let speed = if dense {
                    v_e - rng.range(3.0, 8.0)
                } else {
                    v_e + rng.range(-8.0, 5.0)
                };
                let mut x = rng.range(-120.0, 40.0);
                for _ in 0..n {
                    let own = speed + if dense { 0.0 } else { rng.range(-1.0, 1.0) };
                    left.push((x, own));
                    let gap = if dense {
                        rng.range(4.0, 15.0)
                    } else {
                        rng.range(4.0, 60.0)
                    };
                    x += gap + length;
                }
            }
        }
        for (k, (x, speed)) in left.into_iter().enumerate() {
            // Alongside the ego is allowed (another lane); only a car that would start in
            // the ego's own footprint region beside it is dropped, as SUMO would refuse it
            // or it would be a collision at t = 0 once the ego moves over.
            if x.abs() < length + 1.0 || x > MAX_AHEAD_M {
                continue;
            }
            let speed = speed.clamp(3.0, MAX_SPEED);
            others.push(SeededVehicle {
                id: format!("left{k}"),
                lane: 1,
                x,
                speed,
                desired_speed: speed,
            });
        }
        let sigma = if rng.chance(0.5) { 0.0 } else { 0.5 };
        let flows = if rng.chance(0.5) {
            (0..2)
                .map(|lane| SeededFlow {
                    lane,
                    vehicles_per_hour: rng.range(300.0, 1200.0),
                    desired_speed: rng.range(22.0, MAX_SPEED),
                })
                .collect()
        } else {
            Vec::new()
        };
        SeededTraffic {
            seed,
            ego,
            others,
            family,
            flows,
            sigma,
        }
    }

    /// SUMO's random seed for this situation.
    pub fn sumo_seed(&self) -> u32 {
        Self::sumo_seed_of(self.seed)
    }

    /// SUMO's random seed for traffic seed `seed`: N modulo 2^31 (SUMO's is an i32).
    pub fn sumo_seed_of(seed: u64) -> u32 {
        (seed % (1u64 << 31)) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_its_reference_sequence() {
        // The first outputs from seed 1234567 in the authors' reference implementation
        // (prng.di.unimi.it/splitmix64.c).
        let mut r = SplitMix64(1234567);
        assert_eq!(r.next_u64(), 6457827717110365317);
        assert_eq!(r.next_u64(), 3203168211198807973);
    }

    #[test]
    fn a_seed_is_a_fixed_situation_and_seeds_cover_the_families() {
        assert_eq!(
            SeededTraffic::generate(7, 4.5),
            SeededTraffic::generate(7, 4.5)
        );
        assert_ne!(
            SeededTraffic::generate(7, 4.5),
            SeededTraffic::generate(8, 4.5)
        );
        let all: Vec<_> = (0..200).map(|s| SeededTraffic::generate(s, 4.5)).collect();
        for family in [
            TargetLaneFamily::Empty,
            TargetLaneFamily::Single,
            TargetLaneFamily::Platoon,
            TargetLaneFamily::Dense,
        ] {
            assert!(all.iter().any(|t| t.family == family), "{family:?}");
        }
        assert!(all.iter().any(|t| t.flows.is_empty()) && all.iter().any(|t| !t.flows.is_empty()));
        assert!(all.iter().any(|t| t.sigma > 0.0) && all.iter().any(|t| t.sigma == 0.0));
        for t in &all {
            assert!((10.0..33.0).contains(&t.ego.speed));
            assert!(t
                .others
                .iter()
                .all(|o| (3.0..=MAX_SPEED).contains(&o.speed)));
            // No two cars of a lane overlap, and none overlaps the ego.
            for lane in 0..2 {
                let mut xs: Vec<f64> = t
                    .others
                    .iter()
                    .filter(|o| o.lane == lane)
                    .map(|o| o.x)
                    .collect();
                if lane == 0 {
                    xs.push(0.0);
                }
                xs.sort_by(f64::total_cmp);
                assert!(
                    xs.windows(2).all(|w| w[1] - w[0] > 4.5),
                    "seed {}: {xs:?}",
                    t.seed
                );
            }
            assert!(t.others.iter().all(|o| o.lane != 1 || o.x.abs() >= 5.5));
        }
    }
}
