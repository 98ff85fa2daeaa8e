//! `lcsim bench-fleet`: what a step costs against the number of egos. The shipped dense
//! three-lane motorway (about 270 vehicles on the road at the takeover) with a share of
//! them driven by lcsim so that about N are egos, one run per N, each on this machine's
//! cores; from each run's stage times (`result.json`'s `times`): the mean wall time of a
//! step, its drivers' and SUMO's parts, and the real-time factor. Measure with a release
//! build (`cargo run --release -- bench-fleet`): the figures are this machine's.

use super::common::{write_file, CliError};
use super::run::execute_run;
use lcsim::run::{ControllerChoice, RunRequest};
use lcsim::world::config_scenario::{DENSE_THREE_LANE_EGO, DENSE_THREE_LANE_FLOWS};
use lcsim::world::ScenarioFiles;
use serde::Serialize;
use std::path::PathBuf;

/// `lcsim bench-fleet`'s flags.
#[derive(Debug, clap::Args)]
pub struct BenchFleetArgs {
    /// The numbers of egos to measure, comma-separated (each at least 1: the main ego).
    #[arg(long, value_delimiter = ',', default_value = "1,10,50,100,200")]
    pub egos: Vec<usize>,
    /// Simulated seconds per run, from the takeover.
    #[arg(long = "duration", default_value_t = 20.0)]
    pub duration_s: f64,
    /// Threads the egos' decisions run on (0: this machine's cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// The traffic seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the table as DIR/bench-fleet.json and DIR/bench-fleet.md.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// One measured run.
#[derive(Debug, Clone, Serialize)]
struct BenchRow {
    /// The egos asked for.
    target: usize,
    /// The share of the other vehicles that was given to lcsim for it.
    penetration: f64,
    /// The egos lcsim drove (the main one included).
    egos: usize,
    /// Steps measured.
    steps: usize,
    /// Mean wall time of a step (ms), and of its drivers' and SUMO's parts.
    step_ms: f64,
    drivers_ms: f64,
    world_ms: f64,
    /// Simulated over wall time of the steps.
    real_time_factor: f64,
    /// SUMO's start and warm-up to the takeover (s), not counted in the steps.
    start_s: f64,
}

fn request(
    args: &BenchFleetArgs,
    controller: ControllerChoice,
    penetration: f64,
    duration_s: f64,
) -> RunRequest {
    RunRequest {
        sumocfg: Some(ScenarioFiles::dense_three_lane()),
        ego: Some(DENSE_THREE_LANE_EGO.to_string()),
        random_departures: DENSE_THREE_LANE_FLOWS
            .iter()
            .map(|f| f.to_string())
            .collect(),
        controller,
        penetration,
        seed: args.seed,
        duration_s,
        threads: args.threads,
        fleet_summaries_only: true,
        ..RunRequest::default()
    }
}

pub fn run(args: BenchFleetArgs) -> Result<(), CliError> {
    if args.egos.is_empty() || args.egos.contains(&0) {
        return Err(CliError::Usage(
            "--egos: give counts of at least 1 (the main ego)".into(),
        ));
    }
    let validate = |r: RunRequest| {
        r.validate()
            .map_err(|e| CliError::Usage(format!("{}: {}", e.field, e.message)))
    };
    // How many vehicles share the road with the ego at the takeover: a short run with
    // SUMO driving everyone, its traffic measures' vehicle count.
    let probe = execute_run(
        &validate(request(&args, ControllerChoice::Sumo, 0.0, 1.0))?,
        None,
        false,
    )?;
    let others = probe
        .result
        .traffic
        .as_ref()
        .map_or(0, |t| t.all.vehicles.saturating_sub(1))
        .max(1);
    eprintln!(
        "{others} vehicles besides the ego at the takeover (seed {})",
        args.seed
    );
    let mut rows = Vec::new();
    for &target in &args.egos {
        let penetration = ((target - 1) as f64 / others as f64).min(1.0);
        let outcome = execute_run(
            &validate(request(
                &args,
                ControllerChoice::CdtApfMpc,
                penetration,
                args.duration_s,
            ))?,
            None,
            false,
        )?;
        let times = outcome.result.times.unwrap_or_default();
        let per = |s: f64| 1e3 * s / times.steps.max(1) as f64;
        let row = BenchRow {
            target,
            penetration,
            egos: outcome.result.fleet.len() + 1,
            steps: times.steps,
            step_ms: per(times.steps_s),
            drivers_ms: per(times.drivers_s),
            world_ms: per(times.world_s),
            real_time_factor: times.steps as f64 * outcome.result.params.cosim.step_length
                / times.steps_s.max(1e-9),
            start_s: times.start_s,
        };
        eprintln!(
            "  {} egos: {:.2} ms per step, {:.1}x real time",
            row.egos, row.step_ms, row.real_time_factor
        );
        rows.push(row);
    }
    let md = markdown(&args, &rows);
    print!("{md}");
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Usage(format!("cannot create --out {}: {e}", dir.display())))?;
        let json =
            serde_json::to_vec_pretty(&rows).map_err(|e| CliError::Internal(e.to_string()))?;
        write_file(dir, "bench-fleet.json", &json)?;
        write_file(dir, "bench-fleet.md", md.as_bytes())?;
    }
    Ok(())
}

fn markdown(args: &BenchFleetArgs, rows: &[BenchRow]) -> String {
    let threads = match args.threads {
        0 => format!(
            "{} threads (the cores)",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        ),
        n => format!("{n} threads"),
    };
    let mut md = format!(
        "Dense three-lane motorway, seed {}, {:.0} s per run, {threads}:\n\n\
         | egos | share | step (ms) | drivers (ms) | SUMO and bridge (ms) | real-time factor | warm-up (s) |\n\
         | --- | --- | --- | --- | --- | --- | --- |\n",
        args.seed, args.duration_s
    );
    for r in rows {
        md.push_str(&format!(
            "| {} | {:.0} % | {:.2} | {:.2} | {:.2} | {:.1}x | {:.1} |\n",
            r.egos,
            100.0 * r.penetration,
            r.step_ms,
            r.drivers_ms,
            r.world_ms,
            r.real_time_factor,
            r.start_s
        ));
    }
    md
}
