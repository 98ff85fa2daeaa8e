//! What one run is, validated: the scenario, the driver, the seed, the duration and the
//! exact parameters. The CLI's and the API's request (`crate::run::RunRequest`) becomes a
//! [`RunSpec`]; both worlds run a `RunSpec`.

use super::drivers::DriverSpec;
pub use super::invalid::{check_id, InvalidRun, MAX_ID_LEN};
use super::simulate::{simulate_fleet, LoopError, Outcome};
use super::World;
use crate::params::{Network, PaperCase, Params};
use crate::record::Progress;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;

/// Longest run accepted (simulated seconds): the one duration limit of lcsim.
pub const MAX_DURATION_S: f64 = 600.0;
/// Largest seed: SUMO's `--seed` is a signed 32-bit integer.
pub const MAX_SEED: u32 = i32::MAX as u32;

/// What is simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Scenario {
    /// A Table II case on a built-in network, generated from `params.scenario`.
    Paper {
        /// Which case.
        case: PaperCase,
        /// Which network.
        network: Network,
    },
    /// A traffic seed (`seed:N`): the situation [`super::seeded::SeededTraffic`] draws from
    /// N, on the built-in two-lane network.
    Seeded {
        /// N, of at most 10 digits.
        seed: u64,
    },
    /// A journey seed (`seed:merge:N`, `seed:exit:N`, `seed:through:N`): the journey
    /// [`super::journeys::JourneyTraffic`] draws from N, on the shipped OSM motorway.
    Journey {
        /// Which journey.
        family: super::journeys::JourneyFamily,
        /// N, of at most 10 digits.
        seed: u64,
    },
    /// A user's own SUMO files: their contents, never paths (lcsim names the files it
    /// writes for SUMO itself).
    Custom {
        /// Contents of the `.net.xml` file.
        net: String,
        /// Contents of the `.rou.xml` file.
        routes: String,
        /// The ego vehicle's id in `routes`.
        ego: String,
    },
    /// A user's SUMO scenario: a `.sumocfg` and the files it names, by content. Its
    /// `begin` and `end` hold; the ego is taken over when it departs.
    Config {
        /// The configuration and its files.
        files: super::ScenarioFiles,
        /// The ego vehicle's id in the route or additional files.
        ego: String,
        /// Flows whose departures SUMO draws at random (Poisson, at the flow's rate), so
        /// that SUMO's seed varies them ([`super::config_scenario::with_random_departures`]).
        #[serde(default)]
        random_departures: Vec<String>,
    },
}

/// The ego's id in the scenarios lcsim writes itself (Table II, traffic and journey seeds).
pub const BUILT_IN_EGO_ID: &str = "ego";

impl Scenario {
    /// The ego's vehicle id in SUMO.
    pub fn ego_id(&self) -> &str {
        match self {
            Scenario::Paper { .. } | Scenario::Seeded { .. } | Scenario::Journey { .. } => {
                BUILT_IN_EGO_ID
            }
            Scenario::Custom { ego, .. } | Scenario::Config { ego, .. } => ego,
        }
    }

    /// A Table II case on the two-lane network.
    pub fn paper(case: PaperCase) -> Self {
        Scenario::Paper {
            case,
            network: Network::TwoLane,
        }
    }

    /// `paper-medium`, `paper-medium@three-lane`, or `custom`.
    pub fn name(&self) -> String {
        match self {
            Scenario::Paper {
                case,
                network: Network::TwoLane,
            } => case.name().to_string(),
            Scenario::Paper { case, network } => format!("{}@{}", case.name(), network.name()),
            Scenario::Seeded { seed } => format!("{SEED_PREFIX}{seed}"),
            Scenario::Journey { family, seed } => {
                format!("{SEED_PREFIX}{}:{seed}", family.name())
            }
            Scenario::Custom { .. } => "custom".to_string(),
            Scenario::Config { .. } => "sumocfg".to_string(),
        }
    }

    /// The scenario a name denotes: `paper-medium`, or `paper-medium@three-lane`.
    pub fn from_name(name: &str) -> Result<Self, InvalidRun> {
        if let Some(rest) = name.strip_prefix(SEED_PREFIX) {
            let (family, n) = match rest.split_once(':') {
                None => (None, rest),
                Some((family, n)) => match super::journeys::JourneyFamily::from_name(family) {
                    Some(f) => (Some(f), n),
                    None => {
                        return Err(InvalidRun::new(
                            "scenario",
                            format!(
                                "`{name}`: unknown journey `{family}`; journey seeds are \
                                 seed:merge:N, seed:exit:N and seed:through:N"
                            ),
                        ))
                    }
                },
            };
            let digits = !n.is_empty() && n.len() <= 10 && n.bytes().all(|b| b.is_ascii_digit());
            return n
                .parse::<u64>()
                .ok()
                .filter(|_| digits)
                .map(|seed| match family {
                    None => Scenario::Seeded { seed },
                    Some(family) => Scenario::Journey { family, seed },
                })
                .ok_or_else(|| {
                    InvalidRun::new(
                        "scenario",
                        format!(
                            "`{name}`: a traffic seed is seed:N (or a journey seed:merge:N, \
                             seed:exit:N, seed:through:N), N of 1 to 10 digits"
                        ),
                    )
                });
        }
        let (case, network) = match name.split_once('@') {
            None => (name, Network::TwoLane),
            Some((case, net)) => match Network::ALL.into_iter().find(|n| n.name() == net) {
                Some(network) => (case, network),
                None => {
                    return Err(InvalidRun::new(
                        "scenario",
                        format!("unknown network in `{name}`: use @two-lane or @three-lane"),
                    ))
                }
            },
        };
        let case = PaperCase::from_name(case).ok_or_else(|| {
            InvalidRun::new(
                "scenario",
                format!(
                    "unknown scenario `{name}`; known: paper-medium, paper-high, paper-low \
                     (optionally @three-lane)"
                ),
            )
        })?;
        Ok(Scenario::Paper { case, network })
    }
}

/// The prefix of a traffic seed's scenario name (`seed:42`).
pub const SEED_PREFIX: &str = "seed:";

/// One run, complete: same spec, same trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// What is simulated.
    pub scenario: Scenario,
    /// Who drives the ego.
    pub driver: DriverSpec,
    /// SUMO's `--seed`, at most [`MAX_SEED`].
    pub seed: u32,
    /// Simulated time (s), in (0, [`MAX_DURATION_S`]].
    pub duration_s: f64,
    /// The exact parameter set.
    pub params: Params,
    /// The other vehicles of the scenario lcsim drives besides the ego (the fleet), by id:
    /// each has a driver of its own, as the ego's (`driver`), from its departure.
    #[serde(default)]
    pub fleet: Vec<String>,
    /// The share of the scenario's other vehicles lcsim drives as well, in [0, 1]: each
    /// one's draw depends on the run's seed and its id only, so the same seed takes the
    /// same vehicles. Vehicles whose route file marks them (`lcsim.controller`) are driven
    /// whatever the share.
    #[serde(default)]
    pub penetration: f64,
    /// The fleet's aggressiveness (each ego's drawn from the run's seed and its id); None:
    /// the ego's own setting (`driver`'s).
    #[serde(default)]
    pub fleet_aggressiveness: Option<super::FleetAggressiveness>,
    /// Threads the drivers of one step decide on (0: one per core). The outcome is the
    /// same for any number.
    #[serde(default)]
    pub threads: usize,
    /// Keep only each fleet ego's summary, not its trace: the worker summarises the trace
    /// and drops it, so a large fleet's run stays small (its records are step by step
    /// several kB per ego).
    #[serde(default)]
    pub fleet_summaries_only: bool,
    /// How much of SUMO's FCD output the run has SUMO write (with `cosim.fcd_output`).
    #[serde(default)]
    pub fcd_export: FcdExport,
}

/// How much of SUMO's FCD output a run has SUMO write. Formatting the whole export is
/// about 40 % of SUMO's step with the Table II vehicles (`lcsim profile`, README "Where a
/// run's time goes"); a run whose FCD nobody keeps (a summaries-only sweep, a seed matrix,
/// a batch job without its trace) needs only what its traffic measures read. The measures
/// are the same either way (tests/traffic.rs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FcdExport {
    /// Every attribute SUMO writes (positions, angles, types, ...): the FCD is kept.
    #[default]
    Full,
    /// Only the attributes the traffic measures read
    /// (`record::traffic::FCD_MEASURED_ATTRIBUTES`): the FCD is not kept.
    MeasuresOnly,
}

impl FcdExport {
    /// The export a run needs: the whole one when its FCD is kept.
    pub fn kept_if(kept: bool) -> Self {
        if kept {
            FcdExport::Full
        } else {
            FcdExport::MeasuresOnly
        }
    }
}

/// Most threads a run's drivers may decide on: a worker has a few cores, and more threads
/// than cores only add switching.
pub const MAX_THREADS: usize = 64;

/// Most vehicles a run's fleet may name.
pub const MAX_FLEET: usize = 1000;

impl RunSpec {
    /// The fleet's ids: distinct, not the ego, vehicles of the user's own files.
    fn check_fleet(&self) -> Result<(), InvalidRun> {
        if self.fleet.is_empty() {
            return Ok(());
        }
        let (ego, texts): (&str, Vec<&str>) = match &self.scenario {
            Scenario::Custom { routes, ego, .. } => (ego, vec![routes.as_str()]),
            Scenario::Config { files, ego, .. } => {
                (ego, files.files.values().map(String::as_str).collect())
            }
            _ => {
                return Err(InvalidRun::new(
                    "egos",
                    "further egos are vehicles of your own route files: give `net` + `routes` \
                     or `sumocfg`",
                ))
            }
        };
        if self.fleet.len() > MAX_FLEET {
            return Err(InvalidRun::new(
                "egos",
                format!("{} egos; the limit is {MAX_FLEET}", self.fleet.len()),
            ));
        }
        for (k, id) in self.fleet.iter().enumerate() {
            check_id("egos", id)?;
            if id == ego || self.fleet[..k].contains(id) {
                return Err(InvalidRun::new(
                    "egos",
                    format!("\"{id}\" is named twice (the ego and `egos` are distinct vehicles)"),
                ));
            }
            if !texts
                .iter()
                .any(|t| super::config_scenario::names_vehicle(t, id))
            {
                return Err(InvalidRun::new(
                    "egos",
                    format!("no vehicle \"{id}\" in the scenario's route files"),
                ));
            }
        }
        Ok(())
    }

    /// Run this spec's driver in `world` (the one loop), reporting [`Progress`] after every
    /// step; `on_progress` may stop the run.
    pub fn run_in<W: World>(
        &self,
        world: &mut W,
        on_progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
    ) -> Result<Outcome, LoopError<W::Error>> {
        let params = &self.params;
        let mut driver = self.driver.build(params);
        let total = Progress::total_steps(self.duration_s, params.cosim.step_length);
        simulate_fleet(
            world,
            driver.as_mut(),
            &|id, marks| {
                let drawn = self
                    .fleet_aggressiveness
                    .map(|d| d.rho_for(u64::from(self.seed), id));
                Some(self.driver.for_fleet(marks, drawn))
            },
            self.threads,
            params,
            self.duration_s,
            &mut |record, index| on_progress(&Progress::of(record, index, total)),
        )
    }

    /// Every check a run must pass before any work is done, in one place: the CLI, the
    /// server and the SUMO worker all call it.
    pub fn check(&self) -> Result<(), InvalidRun> {
        self.params.validate().map_err(|e| match &e {
            crate::params::ParamsError::Invalid { key, .. } => {
                InvalidRun::new(format!("params.{key}"), e.to_string())
            }
            _ => InvalidRun::new("params", e.to_string()),
        })?;
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s <= MAX_DURATION_S)
        {
            return Err(InvalidRun::new(
                "duration_s",
                format!(
                    "`duration_s` must be in (0, {MAX_DURATION_S}] s, got {}",
                    self.duration_s
                ),
            ));
        }
        if self.seed > MAX_SEED {
            return Err(InvalidRun::new(
                "seed",
                format!(
                    "`seed` must be at most {MAX_SEED} (SUMO's --seed is a signed 32-bit integer), got {}",
                    self.seed
                ),
            ));
        }
        if let Scenario::Custom { net, routes, ego } = &self.scenario {
            check_id("ego", ego)?;
            // Users' SUMO files are inputs only: nothing in them may make SUMO read or
            // write another file (device outputs, includes, paths).
            crate::confine::check_net(net).map_err(|e| InvalidRun::new("net", e.to_string()))?;
            crate::confine::check_routes(routes)
                .map_err(|e| InvalidRun::new("routes", e.to_string()))?;
        }
        if let Scenario::Config {
            files,
            ego,
            random_departures,
        } = &self.scenario
        {
            files.check(ego, self.params.cosim.step_length, random_departures)?;
        }
        self.check_fleet()?;
        if let Some(d) = &self.fleet_aggressiveness {
            d.check()?;
        }
        if self.threads > MAX_THREADS {
            return Err(InvalidRun::new(
                "threads",
                format!(
                    "`threads` is at most {MAX_THREADS} (0: one per core), got {}",
                    self.threads
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.penetration) {
            return Err(InvalidRun::new(
                "penetration",
                format!(
                    "`penetration` is a share of the vehicles, in [0, 1]; got {}",
                    self.penetration
                ),
            ));
        }
        self.driver.check().map_err(|m| {
            let field = match self.driver {
                DriverSpec::Pilot { .. } => "aggressiveness",
                _ => "driver",
            };
            InvalidRun::new(field, m)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> RunSpec {
        RunSpec {
            scenario: Scenario::paper(PaperCase::Medium),
            driver: DriverSpec::Sumo,
            seed: 1,
            duration_s: 20.0,
            params: Params::default(),
            fleet: Vec::new(),
            penetration: 0.0,
            fleet_aggressiveness: None,
            threads: 0,
            fleet_summaries_only: false,
            fcd_export: FcdExport::Full,
        }
    }

    #[test]
    fn each_check_names_its_field() {
        assert_eq!(spec().check(), Ok(()));
        let field = |s: RunSpec| s.check().unwrap_err().field;
        assert_eq!(
            field(RunSpec {
                duration_s: f64::NAN,
                ..spec()
            }),
            "duration_s"
        );
        assert_eq!(
            field(RunSpec {
                duration_s: MAX_DURATION_S + 1.0,
                ..spec()
            }),
            "duration_s"
        );
        assert_eq!(
            field(RunSpec {
                seed: 3_000_000_000,
                ..spec()
            }),
            "seed"
        );
        let mut bad = spec();
        bad.params.cosim.step_length = -1.0;
        assert_eq!(field(bad), "params.cosim.step_length");
        let custom = RunSpec {
            scenario: Scenario::Custom {
                net: "<net/>".into(),
                routes: "<routes/>".into(),
                ego: "a b".into(),
            },
            ..spec()
        };
        assert_eq!(field(custom), "ego");
        // A route file asking for a device output anywhere is refused, naming the param.
        let two_lane = include_str!("../../sumo_networks/two_lane.net.xml");
        let ssm = RunSpec {
            scenario: Scenario::Custom {
                net: two_lane.into(),
                routes: r#"<routes>
    <route id="r" edges="e0 e1 e2"/>
    <vehicle id="ego" route="r" depart="0">
        <param key="has.ssm.device" value="true"/>
        <param key="device.ssm.file" value="/tmp/lcsim-owned.sqlite"/>
    </vehicle>
</routes>"#
                    .into(),
                ego: "ego".into(),
            },
            ..spec()
        };
        let err = ssm.check().unwrap_err();
        assert_eq!(err.field, "routes");
        assert!(err.message.contains("has.ssm.device"), "{}", err.message);
        let rho = RunSpec {
            driver: DriverSpec::Pilot {
                controller: crate::motion::ControllerKind::CdtApfMpc,
                fixed_rho: Some(1.5),
                lane_rule: Default::default(),
            },
            ..spec()
        };
        assert_eq!(field(rho), "aggressiveness");
    }

    #[test]
    fn scenario_names_round_trip() {
        for case in PaperCase::ALL {
            for network in Network::ALL {
                let s = Scenario::Paper { case, network };
                assert_eq!(Scenario::from_name(&s.name()), Ok(s));
            }
        }
        assert_eq!(
            Scenario::from_name("paper-extreme").unwrap_err().field,
            "scenario"
        );
        assert!(Scenario::from_name("paper-low@four-lane")
            .unwrap_err()
            .message
            .contains("network"));
    }
}
