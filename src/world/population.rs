//! Who the fleet's drivers are: the aggressiveness each fleet ego drives with, drawn from a
//! distribution reproducibly (the run's seed and the ego's id fix the draw), and what a
//! scenario's own files say about one ego (its `lcsim.*` params).

use super::InvalidRun;
use crate::motion::ControllerKind;
use crate::params::PaperCase;
use crate::pilot::LaneRule;
use rand::SeedableRng;
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// The aggressiveness of the fleet's egos (the main ego keeps the run's own
/// `aggressiveness`).
///
/// JSON: `"auto"`, `{"fixed": 0.6}`, `{"beta": {"alpha": 2, "beta": 5}}` or
/// `{"levels": {"low": 0.3, "medium": 0.4, "high": 0.3}}`. A vehicle whose route file gives
/// it `lcsim.rho_e` drives with that value whatever the distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FleetAggressiveness {
    /// Each ego's own fuzzy estimate from its situation (Table I), as the main ego's.
    Auto,
    /// Every fleet ego drives with this rho_e, in [0, 1].
    Fixed(f64),
    /// rho_e drawn per ego from Beta(alpha, beta) on [0, 1] (mean alpha / (alpha + beta)).
    Beta {
        /// > 0
        alpha: f64,
        /// > 0
        beta: f64,
    },
    /// rho_e one of the paper's three reported values (Section V-B: low 0.2969, medium
    /// 0.5139, high 0.7163), drawn per ego with these weights (non-negative, any sum > 0).
    Levels {
        /// Weight of rho_e = 0.2969.
        low: f64,
        /// Weight of rho_e = 0.5139.
        medium: f64,
        /// Weight of rho_e = 0.7163.
        high: f64,
    },
}

impl FleetAggressiveness {
    /// The request's field.
    pub const FIELD: &'static str = "fleet_aggressiveness";

    /// Its numbers are a distribution.
    pub fn check(&self) -> Result<(), InvalidRun> {
        let bad = |m: String| Err(InvalidRun::new(Self::FIELD, m));
        match *self {
            FleetAggressiveness::Auto => Ok(()),
            FleetAggressiveness::Fixed(r) if !(0.0..=1.0).contains(&r) => {
                bad(format!("a fixed rho_e lies in [0, 1], got {r}"))
            }
            FleetAggressiveness::Fixed(_) => Ok(()),
            FleetAggressiveness::Beta { alpha, beta } => {
                if alpha > 0.0 && beta > 0.0 && alpha.is_finite() && beta.is_finite() {
                    Ok(())
                } else {
                    bad(format!(
                        "a beta distribution needs alpha > 0 and beta > 0, got alpha = {alpha}, beta = {beta}"
                    ))
                }
            }
            FleetAggressiveness::Levels { low, medium, high } => {
                let weights = [low, medium, high];
                if weights.iter().all(|w| w.is_finite() && *w >= 0.0)
                    && weights.iter().sum::<f64>() > 0.0
                {
                    Ok(())
                } else {
                    bad(format!(
                        "the levels' weights are non-negative with a positive sum, got low = {low}, medium = {medium}, high = {high}"
                    ))
                }
            }
        }
    }

    /// The rho_e fleet ego `id` drives with in a run of seed `seed` (None: its own
    /// estimate). The draw depends on the seed and the id only: the same ego gets the same
    /// value in every run of that seed, whatever else joins the run or in which order.
    pub fn rho_for(&self, seed: u64, id: &str) -> Option<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(stable_hash(seed, id));
        match *self {
            FleetAggressiveness::Auto => None,
            FleetAggressiveness::Fixed(r) => Some(r),
            FleetAggressiveness::Beta { alpha, beta } => rand_distr::Beta::new(alpha, beta)
                .ok()
                .map(|d| d.sample(&mut rng).clamp(0.0, 1.0)),
            FleetAggressiveness::Levels { low, medium, high } => {
                let levels = [PaperCase::Low, PaperCase::Medium, PaperCase::High];
                rand_distr::weighted::WeightedIndex::new([low, medium, high])
                    .ok()
                    .map(|d| levels[d.sample(&mut rng)].reported_rho_e())
            }
        }
    }
}

impl std::str::FromStr for FleetAggressiveness {
    type Err = String;

    /// `auto`, a number, `beta:ALPHA,BETA` or `levels:LOW,MEDIUM,HIGH` (the command line's
    /// spelling).
    fn from_str(s: &str) -> Result<Self, String> {
        let numbers = |list: &str, n: usize| -> Result<Vec<f64>, String> {
            let v: Vec<f64> = list
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{list:?}: {e}"))?;
            if v.len() == n {
                Ok(v)
            } else {
                Err(format!("{list:?}: expected {n} numbers"))
            }
        };
        let parsed =
            if s == "auto" {
                FleetAggressiveness::Auto
            } else if let Some(rest) = s.strip_prefix("beta:") {
                let v = numbers(rest, 2)?;
                FleetAggressiveness::Beta {
                    alpha: v[0],
                    beta: v[1],
                }
            } else if let Some(rest) = s.strip_prefix("levels:") {
                let v = numbers(rest, 3)?;
                FleetAggressiveness::Levels {
                    low: v[0],
                    medium: v[1],
                    high: v[2],
                }
            } else {
                s.parse::<f64>().map(FleetAggressiveness::Fixed).map_err(|_| {
                format!("{s:?}: expected auto, a rho_e, beta:ALPHA,BETA or levels:LOW,MEDIUM,HIGH")
            })?
            };
        parsed.check().map_err(|e| e.message)?;
        Ok(parsed)
    }
}

/// FNV-1a over the seed's and the id's bytes: a hash whose value is fixed by its input
/// (std's hashers promise no stable value across releases).
fn stable_hash(seed: u64, id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in seed.to_le_bytes().iter().chain(id.as_bytes()) {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What a scenario's own files say about one fleet ego: its vehicle's (or vType's)
/// `lcsim.controller`, `lcsim.rho_e` and `lcsim.lane_rule` params. Each given one overrides
/// the run's own setting for this ego.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FleetMarks {
    /// The controller that drives it.
    pub controller: Option<ControllerKind>,
    /// Its aggressiveness: `Some(None)` for its own estimate (`auto`), `Some(Some(r))` for
    /// a fixed rho_e.
    pub rho_e: Option<Option<f64>>,
    /// Its lane rule.
    pub lane_rule: Option<LaneRule>,
}

impl FleetMarks {
    /// Read `lcsim.rho_e`'s value (`auto` or a number in [0, 1]).
    pub fn parse_rho(value: &str) -> Result<Option<f64>, String> {
        if value == "auto" {
            return Ok(None);
        }
        match value.parse::<f64>() {
            Ok(r) if (0.0..=1.0).contains(&r) => Ok(Some(r)),
            _ => Err(format!(
                "lcsim.rho_e {value:?} is neither auto nor a number in [0, 1]"
            )),
        }
    }

    /// Read `lcsim.lane_rule`'s value (`keep-right`, `keep-left` or `free`).
    pub fn parse_lane_rule(value: &str) -> Result<LaneRule, String> {
        LaneRule::ALL
            .into_iter()
            .find(|r| r.name() == value)
            .ok_or_else(|| {
                format!("lcsim.lane_rule {value:?} is not one of keep-right, keep-left, free")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_draw_depends_on_the_seed_and_the_id_only() {
        let d = FleetAggressiveness::Beta {
            alpha: 2.0,
            beta: 5.0,
        };
        let a = d.rho_for(7, "veh.3").unwrap();
        assert_eq!(a, d.rho_for(7, "veh.3").unwrap());
        assert_ne!(a, d.rho_for(8, "veh.3").unwrap());
        assert_ne!(a, d.rho_for(7, "veh.4").unwrap());
        assert!((0.0..=1.0).contains(&a));
    }

    #[test]
    fn beta_draws_have_the_distributions_mean() {
        let d = FleetAggressiveness::Beta {
            alpha: 2.0,
            beta: 5.0,
        };
        let n = 4000;
        let mean = (0..n)
            .map(|k| d.rho_for(1, &format!("v{k}")).unwrap())
            .sum::<f64>()
            / n as f64;
        // Beta(2, 5): mean 2/7 = 0.2857, standard deviation 0.16; the mean of 4000 draws
        // is within 0.01 of it with probability above 0.99.
        assert!((mean - 2.0 / 7.0).abs() < 0.01, "mean {mean}");
    }

    #[test]
    fn levels_draw_the_papers_values_by_weight() {
        let d = FleetAggressiveness::Levels {
            low: 1.0,
            medium: 0.0,
            high: 3.0,
        };
        let draws: Vec<f64> = (0..2000)
            .map(|k| d.rho_for(3, &format!("v{k}")).unwrap())
            .collect();
        assert!(draws.iter().all(|r| *r == 0.2969 || *r == 0.7163));
        let high = draws.iter().filter(|r| **r == 0.7163).count() as f64 / 2000.0;
        assert!((high - 0.75).abs() < 0.04, "share of high {high}");
    }

    #[test]
    fn the_command_lines_spelling_parses_and_bad_numbers_are_refused() {
        assert_eq!("auto".parse(), Ok(FleetAggressiveness::Auto));
        assert_eq!("0.4".parse(), Ok(FleetAggressiveness::Fixed(0.4)));
        assert_eq!(
            "beta:2,5".parse(),
            Ok(FleetAggressiveness::Beta {
                alpha: 2.0,
                beta: 5.0
            })
        );
        assert_eq!(
            "levels:1,2,1".parse(),
            Ok(FleetAggressiveness::Levels {
                low: 1.0,
                medium: 2.0,
                high: 1.0
            })
        );
        for bad in [
            "1.5",
            "beta:0,1",
            "beta:2",
            "levels:0,0,0",
            "levels:1,-1,1",
            "x",
        ] {
            assert!(bad.parse::<FleetAggressiveness>().is_err(), "{bad}");
        }
        let json: FleetAggressiveness =
            serde_json::from_str(r#"{"beta": {"alpha": 2, "beta": 5}}"#).unwrap();
        assert_eq!(
            json,
            FleetAggressiveness::Beta {
                alpha: 2.0,
                beta: 5.0
            }
        );
        assert_eq!(
            serde_json::from_str::<FleetAggressiveness>(r#""auto""#).unwrap(),
            FleetAggressiveness::Auto
        );
        assert_eq!(
            serde_json::from_str::<FleetAggressiveness>(r#"{"fixed": 0.2}"#).unwrap(),
            FleetAggressiveness::Fixed(0.2)
        );
    }

    #[test]
    fn marks_parse_their_values() {
        assert_eq!(FleetMarks::parse_rho("auto"), Ok(None));
        assert_eq!(FleetMarks::parse_rho("0.25"), Ok(Some(0.25)));
        assert!(FleetMarks::parse_rho("2").is_err());
        assert_eq!(FleetMarks::parse_lane_rule("free"), Ok(LaneRule::Free));
        assert!(FleetMarks::parse_lane_rule("left").is_err());
    }
}
