//! The scenarios: networks, the paper's Table II route files, and the run directory.
//!
//! lcsim writes every file SUMO reads or writes into a run directory it chooses: the net
//! and route files (the paper's are generated from `params`, a user's are copied), and a
//! `.sumocfg` that names them and SUMO's outputs (`fcd.xml`) by fixed relative names. SUMO
//! gets nothing but `-c run.sumocfg`: no user-chosen path reaches its command line.

use super::sim::SimStart;
use super::{CosimError, FailureKind};
use crate::confine;
use crate::params::{Network, PaperCase, ScenarioParams};
use crate::world::config_scenario::with_random_departures;
use crate::world::journeys::JourneyTraffic;
use crate::world::seeded::SeededTraffic;
use crate::world::{
    CheckedScenario, DriverSpec, FcdExport, FileRole, RunSpec, Scenario, ScenarioFiles,
    MAX_DURATION_S,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The generated networks, embedded so that a run directory is complete and a worker needs
/// no source tree. `sumo_networks/*.net.xml` are built from the `.nod.xml`/`.edg.xml` next
/// to them by `make networks`; a test checks they are up to date.
const TWO_LANE_NET: &str = include_str!("../../sumo_networks/two_lane.net.xml");
const THREE_LANE_NET: &str = include_str!("../../sumo_networks/three_lane.net.xml");
/// The OpenStreetMap motorway of the journey seeds (`sumo_networks/osm_motorway.osm`,
/// imported by netconvert as `osm_motorway.netccfg` says).
pub const OSM_MOTORWAY_NET: &str = include_str!("../../sumo_networks/osm_motorway.net.xml");

/// Distance from the start of the road (edge `e0`) to the ego's initial centre: the
/// paper's x = 0 is 200 m into the built-in networks (x = 200 m once netconvert has
/// normalised them).
pub const RUN_IN: f64 = 200.0;
/// The edges of every network, in driving order.
pub const ROUTE_EDGES: &str = "e0 e1 e2";
/// The ego's id in the paper scenarios.
pub const EGO_ID: &str = crate::world::BUILT_IN_EGO_ID;
/// File names inside a run directory.
pub const NET_FILE: &str = "net.net.xml";
/// The route file inside a run directory.
pub const ROUTE_FILE: &str = "routes.rou.xml";
/// The SUMO configuration inside a run directory.
pub const SUMOCFG_FILE: &str = "run.sumocfg";
/// SUMO's FCD output inside a run directory.
pub const FCD_FILE: &str = "fcd.xml";

/// The embedded net of a built-in network.
pub fn net_xml(network: Network) -> &'static str {
    match network {
        Network::TwoLane => TWO_LANE_NET,
        Network::ThreeLane => THREE_LANE_NET,
    }
}

/// A run whose files are written: what a worker receives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreparedRun {
    /// The run.
    pub spec: RunSpec,
    /// How SUMO is started.
    pub sim: SimStart,
    /// The directory lcsim wrote the run's files into.
    pub run_dir: PathBuf,
    /// Where SUMO writes its FCD output, if `cosim.fcd_output` is on.
    pub fcd_path: Option<PathBuf>,
}

fn config_error(message: impl Into<String>) -> CosimError {
    CosimError::run(FailureKind::Config, message)
}

fn io_error(what: &str, path: &Path, e: std::io::Error) -> CosimError {
    CosimError::run(FailureKind::Io, format!("{what} {}: {e}", path.display()))
}

/// Check a run and write its directory `run_dir` (net, routes, `.sumocfg`).
pub fn prepare(spec: &RunSpec, run_dir: &Path) -> Result<PreparedRun, CosimError> {
    spec.check().map_err(|e| config_error(e.to_string()))?;
    std::fs::create_dir_all(run_dir)
        .map_err(|e| io_error("cannot create run directory", run_dir, e))?;
    let run_dir = run_dir
        .canonicalize()
        .map_err(|e| io_error("cannot resolve run directory", run_dir, e))?;
    let net_path = run_dir.join(NET_FILE);
    let route_path = run_dir.join(ROUTE_FILE);
    let ego_id = match &spec.scenario {
        Scenario::Paper { case, network } => {
            write(&net_path, net_xml(*network))?;
            write(&route_path, &paper_routes(*case, &spec.params.scenario))?;
            EGO_ID.to_string()
        }
        Scenario::Seeded { seed } => {
            write(&net_path, net_xml(Network::TwoLane))?;
            let traffic = SeededTraffic::generate(*seed, spec.params.scenario.vehicle_length);
            write(&route_path, &seeded_routes(&traffic, &spec.params.scenario))?;
            EGO_ID.to_string()
        }
        Scenario::Journey { family, seed } => {
            write(&net_path, OSM_MOTORWAY_NET)?;
            let traffic = JourneyTraffic::generate(*family, *seed);
            write(
                &route_path,
                &journey_routes(&traffic, &spec.params.scenario),
            )?;
            EGO_ID.to_string()
        }
        Scenario::Custom { net, routes, ego } => {
            write(&net_path, net)?;
            write(&route_path, routes)?;
            ego.clone()
        }
        Scenario::Config { .. } => String::new(),
    };
    let sumocfg = run_dir.join(SUMOCFG_FILE);
    let cosim = &spec.params.cosim;
    let lateral_resolution = (matches!(spec.driver, DriverSpec::SumoSublane)
        || cosim.sublane_traffic)
        .then_some(cosim.sublane_resolution);
    let (ego_id, inputs) = match &spec.scenario {
        Scenario::Config {
            files,
            ego,
            random_departures,
        } => {
            let checked = files
                .check(ego, cosim.step_length, random_departures)
                .map_err(|e| config_error(e.to_string()))?;
            let inputs = write_scenario(files, &checked, random_departures, &run_dir)?;
            (ego.clone(), inputs)
        }
        _ => (ego_id, SumoInputs::lcsim_written()),
    };
    write(
        &sumocfg,
        &sumocfg_for(
            &inputs,
            spec.seed,
            cosim.step_length,
            cosim.fcd_output.then_some(spec.fcd_export),
            lateral_resolution,
        ),
    )?;
    Ok(PreparedRun {
        sim: SimStart {
            sumocfg,
            ego_id,
            ego_external: !matches!(spec.driver, DriverSpec::Sumo | DriverSpec::SumoSublane),
            hold_traffic_speed: cosim.hold_traffic_speed,
            traffic_lane_changes: cosim.traffic_lane_changes,
            max_warmup: cosim.max_warmup,
            end: inputs.end,
            fleet: spec.fleet.clone(),
            penetration: spec.penetration,
            penetration_seed: u64::from(spec.seed),
        },
        fcd_path: cosim.fcd_output.then(|| run_dir.join(FCD_FILE)),
        spec: spec.clone(),
        run_dir,
    })
}

/// `value` escaped for a double-quoted XML attribute.
fn xml_attr(value: &str) -> String {
    value
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

fn write(path: &Path, text: &str) -> Result<(), CosimError> {
    std::fs::write(path, text).map_err(|e| io_error("cannot write", path, e))
}

/// The folder of a run directory that holds a user's scenario files, under the names its
/// configuration gives them.
pub const SCENARIO_DIR: &str = "scenario";
/// The folder of a run directory where SUMO writes the outputs a user's additional files
/// ask for (detectors, edge data).
pub const OUTPUTS_DIR: &str = "outputs";

/// What a run's `.sumocfg` loads and how its time runs: lcsim's own files, or a user's
/// scenario copied into [`SCENARIO_DIR`].
#[derive(Debug, Clone, PartialEq)]
pub struct SumoInputs {
    /// The network, relative to the run directory.
    pub net: String,
    /// The route files, in order.
    pub routes: Vec<String>,
    /// The additional files, in order.
    pub additional: Vec<String>,
    /// SUMO's `begin` (s).
    pub begin: f64,
    /// SUMO's `end` (s), if the scenario has one.
    pub end: Option<f64>,
    /// Options of the user's configuration passed on unchanged.
    pub passed: Vec<(String, String)>,
}

impl SumoInputs {
    /// The files lcsim writes for a built-in scenario or a net + route file.
    pub fn lcsim_written() -> Self {
        SumoInputs {
            net: NET_FILE.into(),
            routes: vec![ROUTE_FILE.into()],
            additional: Vec::new(),
            begin: 0.0,
            end: None,
            passed: Vec::new(),
        }
    }
}

/// Copy a checked scenario into `run_dir/scenario/`, each file under the name its
/// configuration uses, the additional files with every output they name redirected into
/// `run_dir/outputs/` (a plain file name each; the same name for the same value, as
/// several detectors may share one file), and the flows of `random_departures` departing
/// at random.
fn write_scenario(
    files: &ScenarioFiles,
    checked: &CheckedScenario,
    random_departures: &[String],
    run_dir: &Path,
) -> Result<SumoInputs, CosimError> {
    let scenario_dir = run_dir.join(SCENARIO_DIR);
    let outputs_dir = run_dir.join(OUTPUTS_DIR);
    std::fs::create_dir_all(&outputs_dir)
        .map_err(|e| io_error("cannot create", &outputs_dir, e))?;
    let mut output_names: BTreeMap<String, String> = BTreeMap::new();
    let in_scenario = |name: &str| format!("{SCENARIO_DIR}/{name}");
    for (name, role) in checked.named_files() {
        let path = scenario_dir.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| io_error("cannot create", parent, e))?;
        }
        let original = files.files[name].as_str();
        // Outputs first: their ranges are those of the checked text.
        let mut text = match (role, checked.outputs.get(name)) {
            (FileRole::Additional, Some(outputs)) if !outputs.is_empty() => {
                // SUMO resolves an additional file's relative paths against the file's own
                // folder: climb back to the run directory from where it lies.
                let up = "../".repeat(1 + name.matches('/').count());
                confine::redirect_outputs(original, outputs, &mut |attr| {
                    if !output_names.contains_key(&attr.value) {
                        let file = output_file_name(&attr.value, &output_names);
                        output_names.insert(attr.value.clone(), file);
                    }
                    format!("{up}{OUTPUTS_DIR}/{}", output_names[&attr.value])
                })
            }
            _ => original.to_string(),
        };
        if role != FileRole::Net && !random_departures.is_empty() {
            text = with_random_departures(&text, random_departures)
                .map_err(|e| config_error(format!("`{name}`: {e}")))?
                .0;
        }
        write(&path, &text)?;
    }
    let config = &checked.config;
    Ok(SumoInputs {
        net: in_scenario(&config.net_file),
        routes: config.route_files.iter().map(|f| in_scenario(f)).collect(),
        additional: config
            .additional_files
            .iter()
            .map(|f| in_scenario(f))
            .collect(),
        begin: config.begin_s.unwrap_or(0.0),
        end: config.end_s,
        passed: config.passed.clone(),
    })
}

/// The file an output attribute's value is written to inside [`OUTPUTS_DIR`]: its last
/// path component reduced to `[A-Za-z0-9_.-]`, numbered when another value already has
/// that name (`taken`: the names given so far, by value) or nothing usable is left.
fn output_file_name(value: &str, taken: &BTreeMap<String, String>) -> String {
    let last = value.rsplit(['/', '\\']).next().unwrap_or("");
    let clean: String = last
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let clean = clean.trim_start_matches('.');
    let free = |name: &String| !taken.values().any(|f| f == name);
    let first = if clean.is_empty() {
        "output.xml".to_string()
    } else {
        clean.to_string()
    };
    std::iter::once(first.clone())
        .chain((1..).map(|k| format!("{k}-{first}")))
        .find(free)
        .expect("an unbounded sequence of names has a free one")
}

/// The outputs SUMO wrote into a run directory's [`OUTPUTS_DIR`] (name and text), in name
/// order; none when the scenario asked for none.
pub fn read_outputs(run_dir: &Path) -> Result<Vec<(String, String)>, CosimError> {
    let dir = run_dir.join(OUTPUTS_DIR);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| io_error("cannot list", &dir, e))?;
        let path = entry.path();
        if path.is_file() {
            let text =
                std::fs::read_to_string(&path).map_err(|e| io_error("cannot read", &path, e))?;
            out.push((entry.file_name().to_string_lossy().into_owned(), text));
        }
    }
    out.sort();
    Ok(out)
}

/// The `.sumocfg` of a run on lcsim's own files (see [`sumocfg_for`]).
pub fn sumocfg_xml(
    seed: u32,
    step_length: f64,
    fcd: Option<FcdExport>,
    lateral_resolution: Option<f64>,
) -> String {
    sumocfg_for(
        &SumoInputs::lcsim_written(),
        seed,
        step_length,
        fcd,
        lateral_resolution,
    )
}

/// Options the `.sumocfg` of every run sets; a user's configuration cannot change them.
pub const LCSIM_SETS: &[&str] = &[
    "collision.action",
    "collision.check-junctions",
    "collision.mingap-factor",
    "time-to-teleport",
    "threads",
    "seed",
    "no-step-log",
    "duration-log.disable",
    "fcd-output.max-leader-distance",
    "fcd-output.acceleration",
    "fcd-output.attributes",
];

/// The `.sumocfg` of a run. Relative file names resolve against the run directory.
///
/// - collisions are reported, not resolved: `collision.action warn`, junctions checked
///   (a vehicle placed by moveToXY is otherwise not checked), and only physical overlaps
///   count (`collision.mingap-factor 0`; by default SUMO calls a gap below the follower's
///   minGap, 2.5 m, a collision);
/// - no teleports (`time-to-teleport -1`), so a jammed vehicle stays where it is;
/// - one thread and an explicit seed, so that a run is reproducible;
/// - with `fcd`, SUMO's FCD output into [`FCD_FILE`], whole or with the traffic measures'
///   attributes alone ([`FcdExport`]);
/// - with `lateral_resolution` (m), SUMO's sublane model for the whole simulation;
/// - the inputs, `begin` and `end` are those of `inputs`, and its passed options follow
///   lcsim's own, except those lcsim sets itself ([`LCSIM_SETS`]).
pub fn sumocfg_for(
    inputs: &SumoInputs,
    seed: u32,
    step_length: f64,
    fcd: Option<FcdExport>,
    lateral_resolution: Option<f64>,
) -> String {
    let output = fcd.map_or(String::new(), |export| {
        // SUMO's leader and acceleration in every line: what the traffic measures read
        // (`lcsim::record::traffic`).
        let leader = crate::record::traffic::FCD_LEADER_RANGE_M;
        let attributes = match export {
            FcdExport::Full => String::new(),
            FcdExport::MeasuresOnly => format!(
                "\n        <fcd-output.attributes value=\"{}\"/>",
                crate::record::traffic::FCD_MEASURED_ATTRIBUTES.join(",")
            ),
        };
        format!(
            "\n    <output>\n        <fcd-output value=\"{FCD_FILE}\"/>\n        \
             <fcd-output.max-leader-distance value=\"{leader}\"/>\n        \
             <fcd-output.acceleration value=\"true\"/>{attributes}\n    </output>"
        )
    });
    let sublanes = lateral_resolution.map_or(String::new(), |r| {
        format!("\n        <lateral-resolution value=\"{r:.3}\"/>")
    });
    let mut files = format!(
        "<net-file value=\"{}\"/>\n        <route-files value=\"{}\"/>",
        xml_attr(&inputs.net),
        xml_attr(&inputs.routes.join(","))
    );
    if !inputs.additional.is_empty() {
        let _ = write!(
            files,
            "\n        <additional-files value=\"{}\"/>",
            xml_attr(&inputs.additional.join(","))
        );
    }
    let begin = inputs.begin;
    let end = inputs
        .end
        .map_or(String::new(), |e| format!("\n        <end value=\"{e}\"/>"));
    let mut passed = String::new();
    for (name, value) in &inputs.passed {
        let sublane_set = lateral_resolution.is_some() && name == "lateral-resolution";
        if sublane_set || LCSIM_SETS.contains(&name.as_str()) {
            continue;
        }
        let _ = write!(passed, "\n        <{name} value=\"{}\"/>", xml_attr(value));
    }
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- Written by lcsim for one run; SUMO is started with `-c` on this file only. -->
<configuration>
    <input>
        {files}
    </input>
    <time>
        <begin value="{begin}"/>{end}
        <step-length value="{step_length}"/>
    </time>
    <processing>
        <collision.action value="warn"/>
        <collision.check-junctions value="true"/>
        <collision.mingap-factor value="0"/>
        <time-to-teleport value="-1"/>
        <threads value="1"/>{sublanes}{passed}
    </processing>
    <random_number>
        <seed value="{seed}"/>
    </random_number>{output}
    <report>
        <no-step-log value="true"/>
        <duration-log.disable value="true"/>
    </report>
</configuration>
"#
    )
}

/// The route file of a Table II case: ego in lane 0 at the paper's x = 0 (centre), the preceding
/// vehicle ahead of it in lane 0, the leader and the follower in lane 1 (the target lane).
///
/// SUMO positions a vehicle by its front bumper; the gaps of Table II are bumper to bumper:
/// front(preceding) = front(ego) + gap + length, front(follower) = front(ego) - length - gap.
pub fn paper_routes(case: PaperCase, p: &ScenarioParams) -> String {
    let len = p.vehicle_length;
    let ego_front = RUN_IN + 0.5 * len;
    // Front bumpers, in the order SUMO inserts them (the file is sorted by position).
    let mut vehicles: Vec<(&str, usize, f64, f64)> = p
        .table_ii()
        .iter()
        .map(|v| {
            (
                v.id,
                v.lane,
                ego_front + p.centre_offset(v.gap, len),
                v.speed,
            )
        })
        .collect();
    vehicles.push((EGO_ID, 0, ego_front, case.ego_speed(p)));
    vehicles.sort_by(|a, b| a.2.total_cmp(&b.2));
    let mut out = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- lcsim scenario {name} (paper Section V-A, Table II), generated by lcsim from the
     scenario.* parameters; a test checks this file matches the code. departPos is the front
     bumper on edge e0, which starts {RUN_IN} m behind the ego's initial centre.
     Each vehicle's desired speed (desiredMaxSpeed, speedDev 0) is its Table II speed, so
     SUMO's vehicles cruise at it and brake only when they must. -->
<routes>
    <route id="motorway" edges="{ROUTE_EDGES}"/>
"#,
        name = case.name(),
    );
    for (id, _, _, speed) in &vehicles {
        let _ = writeln!(
            out,
            r#"    <vType id="{id}_type" length="{len:.3}" width="{w:.3}" desiredMaxSpeed="{speed:.3}" speedDev="0" sigma="{sigma:.3}"/>"#,
            w = p.vehicle_width,
            sigma = p.driver_sigma,
        );
    }
    for (id, lane, pos, speed) in vehicles {
        let _ = writeln!(
            out,
            r#"    <vehicle id="{id}" type="{id}_type" route="motorway" depart="0" departLane="{lane}" departPos="{pos:.3}" departSpeed="{speed:.3}" insertionChecks="none"/>"#
        );
    }
    out.push_str("</routes>\n");
    out
}

/// The route file of a traffic seed (see [`crate::world::seeded`]) on the two-lane
/// network: its cars as in [`paper_routes`] (front bumpers on e0, desired speed = initial
/// speed, the seed's sigma), and its background flows from the start of e0.
pub fn seeded_routes(traffic: &SeededTraffic, p: &ScenarioParams) -> String {
    let len = p.vehicle_length;
    let mut vehicles: Vec<&crate::world::seeded::SeededVehicle> = std::iter::once(&traffic.ego)
        .chain(&traffic.others)
        .collect();
    vehicles.sort_by(|a, b| a.x.total_cmp(&b.x));
    let mut out = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- lcsim traffic seed {seed} ({family:?} left lane, sigma {sigma}), generated by lcsim.
     departPos is the front bumper on edge e0, which starts {RUN_IN} m behind the ego. -->
<routes>
    <route id="motorway" edges="{ROUTE_EDGES}"/>
"#,
        seed = traffic.seed,
        family = traffic.family,
        sigma = traffic.sigma,
    );
    for v in &vehicles {
        let sigma = if v.id == EGO_ID { 0.0 } else { traffic.sigma };
        let _ = writeln!(
            out,
            r#"    <vType id="{id}_type" length="{len:.3}" width="{w:.3}" desiredMaxSpeed="{speed:.3}" speedDev="0" sigma="{sigma:.3}"/>"#,
            id = v.id,
            w = p.vehicle_width,
            speed = v.desired_speed,
        );
    }
    for (k, f) in traffic.flows.iter().enumerate() {
        let _ = writeln!(
            out,
            r#"    <vType id="background{k}_type" length="{len:.3}" width="{w:.3}" desiredMaxSpeed="{speed:.3}" sigma="{sigma:.3}"/>"#,
            w = p.vehicle_width,
            speed = f.desired_speed,
            sigma = traffic.sigma,
        );
    }
    for v in &vehicles {
        let _ = writeln!(
            out,
            r#"    <vehicle id="{id}" type="{id}_type" route="motorway" depart="0" departLane="{lane}" departPos="{pos:.3}" departSpeed="{speed:.3}" insertionChecks="none"/>"#,
            id = v.id,
            lane = v.lane,
            pos = RUN_IN + v.x + 0.5 * len,
            speed = v.speed,
        );
    }
    for (k, f) in traffic.flows.iter().enumerate() {
        let _ = writeln!(
            out,
            r#"    <flow id="background{k}" type="background{k}_type" route="motorway" begin="0" end="{MAX_DURATION_S}" vehsPerHour="{rate:.1}" departLane="{lane}" departPos="base" departSpeed="desired"/>"#,
            rate = f.vehicles_per_hour,
            lane = f.lane,
        );
    }
    out.push_str("</routes>\n");
    out
}

/// The route file of a journey seed (see [`crate::world::journeys`]) on the OSM motorway:
/// the ego's own type (the scenario's size, its speed factor, no speed deviation), every
/// other car of one type with SUMO's speed distribution, the cars placed at t = 0 and the
/// flows, their two routes a distribution.
pub fn journey_routes(traffic: &JourneyTraffic, p: &ScenarioParams) -> String {
    let mut out = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- lcsim journey seed {family}:{seed} ({density:?} main line, sigma {sigma}), generated by lcsim
     for sumo_networks/osm_motorway.net.xml. -->
<routes>
    <vType id="ego_type" length="{len:.3}" width="{w:.3}" speedFactor="{sf:.4}" speedDev="0" sigma="0"/>
    <vType id="car" length="{len:.3}" width="{w:.3}" speedDev="0.1" sigma="{sigma:.3}"/>
"#,
        family = traffic.family.name(),
        seed = traffic.seed,
        density = traffic.density,
        sigma = traffic.sigma,
        len = p.vehicle_length,
        w = p.vehicle_width,
        sf = traffic.ego_speed_factor,
    );
    for f in &traffic.flows {
        let (main, other, share) = &f.routes;
        let _ = write!(
            out,
            r#"    <routeDistribution id="{id}_routes">
        <route id="{id}_a" edges="{a}" probability="{pa:.4}"/>
        <route id="{id}_b" edges="{b}" probability="{share:.4}"/>
    </routeDistribution>
"#,
            id = f.id,
            a = main.join(" "),
            b = other.join(" "),
            pa = 1.0 - share,
        );
    }
    let ego = &traffic.ego;
    let _ = writeln!(
        out,
        r#"    <vehicle id="{EGO_ID}" type="ego_type" depart="0" departLane="{lane}" departPos="{pos:.3}" departSpeed="{speed:.3}" insertionChecks="none">
        <route edges="{edges}"/>
    </vehicle>"#,
        lane = ego.lane,
        pos = ego.pos,
        speed = traffic.ego_speed,
        edges = ego.route.join(" "),
    );
    for v in &traffic.vehicles {
        let _ = writeln!(
            out,
            r#"    <vehicle id="{id}" type="car" depart="0" departLane="{lane}" departPos="{pos:.3}" departSpeed="max">
        <route edges="{edges}"/>
    </vehicle>"#,
            id = v.id,
            lane = v.lane,
            pos = v.pos,
            edges = v.route.join(" "),
        );
    }
    for f in &traffic.flows {
        let _ = writeln!(
            out,
            r#"    <flow id="{id}" type="car" route="{id}_routes" begin="0" end="{MAX_DURATION_S}" vehsPerHour="{rate:.1}" departLane="{lane}" departPos="base" departSpeed="max"/>"#,
            id = f.id,
            rate = f.vehicles_per_hour,
            lane = f.lane,
        );
    }
    out.push_str("</routes>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_output_value_gets_its_own_plain_file_name() {
        let mut taken = BTreeMap::new();
        let mut name = |value: &str| {
            let file = output_file_name(value, &taken);
            taken.insert(value.to_string(), file.clone());
            file
        };
        assert_eq!(name("loops.xml"), "loops.xml");
        assert_eq!(name("/tmp/x/loops.xml"), "1-loops.xml");
        assert_eq!(name("1-loops.xml"), "1-1-loops.xml");
        assert_eq!(name("C:\\out\\edge data.xml"), "edge_data.xml");
        assert_eq!(name("../"), "output.xml");
        assert_eq!(name(".."), "1-output.xml");
    }

    #[test]
    fn committed_route_files_match_the_code() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo_networks");
        for case in PaperCase::ALL {
            let path = dir.join(format!("{}.rou.xml", case.name()));
            let generated = paper_routes(case, &ScenarioParams::default());
            if std::env::var_os("LCSIM_BLESS").is_some() {
                std::fs::write(&path, &generated).unwrap();
            }
            let committed = std::fs::read_to_string(&path).unwrap_or_default();
            assert_eq!(
                committed,
                generated,
                "{} is stale: regenerate it with `make networks`",
                path.display()
            );
        }
    }

    #[test]
    fn paper_routes_place_table_two_gaps() {
        let p = ScenarioParams::default();
        let xml = paper_routes(PaperCase::High, &p);
        // ego front 202.25; preceding front 202.25 + 35 + 4.5; leader 202.25 + 5 + 4.5;
        // follower 202.25 - 4.5 - 20
        assert!(xml.contains(r#"id="ego" type="ego_type" route="motorway" depart="0" departLane="0" departPos="202.250" departSpeed="15.000""#), "{xml}");
        assert!(xml.contains(r#"<vType id="ego_type" length="4.500" width="1.800" desiredMaxSpeed="15.000" speedDev="0" sigma="0.000""#), "{xml}");
        assert!(xml.contains(r#"departLane="0" departPos="241.750" departSpeed="10.000""#));
        assert!(xml.contains(r#"departLane="1" departPos="211.750" departSpeed="14.000""#));
        assert!(xml.contains(r#"departLane="1" departPos="177.750" departSpeed="12.000""#));
    }

    /// Schemathesis found it: a tiny in-range value (5e-324) printed in full is a number
    /// SUMO cannot parse, so the run failed after it was accepted. Every number in a route
    /// file lcsim writes is short, whatever the parameters.
    #[test]
    fn route_files_state_every_number_briefly() {
        let mut p = ScenarioParams {
            vehicle_length: 1.0,
            vehicle_width: 0.5,
            driver_sigma: 5e-324,
            ..ScenarioParams::default()
        };
        p.follower_speed = 1e-300;
        let files = [
            paper_routes(PaperCase::Medium, &p),
            seeded_routes(&SeededTraffic::generate(7, p.vehicle_length), &p),
        ];
        for xml in files {
            for value in xml.split('"').skip(1).step_by(2) {
                assert!(value.len() <= 16, "{value:.40}... in {xml}");
            }
        }
    }

    #[test]
    fn paper_cases_serialise_by_name() {
        for case in PaperCase::ALL {
            let json = serde_json::to_string(&case).unwrap();
            assert_eq!(json, format!("\"{}\"", case.name()));
        }
    }

    fn spec(scenario: Scenario, driver: DriverSpec, seed: u32, duration_s: f64) -> RunSpec {
        RunSpec {
            scenario,
            driver,
            seed,
            duration_s,
            params: crate::params::Params::default(),
            fleet: Vec::new(),
            penetration: 0.0,
            fleet_aggressiveness: None,
            threads: 0,
            fleet_summaries_only: false,
            fcd_export: Default::default(),
        }
    }

    #[test]
    fn prepare_refuses_bad_runs_before_sumo() {
        let dir = tempfile::tempdir().unwrap();
        let run_dir = dir.path().join("run");
        let mut s = spec(Scenario::paper(PaperCase::Medium), DriverSpec::Sumo, 1, 0.0);
        let err = prepare(&s, &run_dir).unwrap_err().to_string();
        assert!(err.contains("duration"), "{err}");
        s.duration_s = 5.0;
        s.params.cosim.step_length = -1.0;
        let err = prepare(&s, &run_dir).unwrap_err().to_string();
        assert!(err.contains("cosim.step_length"), "{err}");
        assert!(!run_dir.exists(), "nothing written for a refused run");
    }

    #[test]
    fn prepare_writes_a_complete_run_directory() {
        let dir = tempfile::tempdir().unwrap();
        let s = spec(
            Scenario::Paper {
                case: PaperCase::Low,
                network: Network::ThreeLane,
            },
            DriverSpec::LaneKeeping { speed: None },
            42,
            1.0,
        );
        let run = prepare(&s, &dir.path().join("a/b")).unwrap();
        assert!(run.sim.ego_external);
        let cfg = std::fs::read_to_string(&run.sim.sumocfg).unwrap();
        assert!(
            cfg.contains(r#"<seed value="42"/>"#) && cfg.contains(r#"<step-length value="0.05"/>"#)
        );
        let net = std::fs::read_to_string(run.run_dir.join(NET_FILE)).unwrap();
        assert!(net.contains(r#"lane id="e0_2""#), "three lanes expected");
        assert_eq!(run.fcd_path, Some(run.run_dir.join(FCD_FILE)));
        assert!(cfg.contains(r#"<fcd-output value="fcd.xml"/>"#));
    }
}
