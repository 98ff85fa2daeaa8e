//! `lcsim journeys --seeds A..B`: the journey seeds of every family (`seed:merge:N`,
//! `seed:exit:N`, `seed:through:N`, on the shipped OSM motorway) driven by lcsim's
//! controller and by SUMO's own LC2013 on the same route files, side by side: how many
//! journeys each completed, failures, collisions and the lane changes' safety and comfort.

use super::common::CliError;
use super::report::SeedRange;
use lcsim::engine::{for_each_on_threads, worker_pool};
use lcsim::run::{execute, ControllerChoice, RunError, RunRequest, WorldKind};
use lcsim::world::journeys::{JourneyFamily, JourneyFigures};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// `lcsim journeys`' flags.
#[derive(Debug, clap::Args)]
pub struct JourneysArgs {
    /// The journey seeds of each family: `A..B` (B excluded) or `A..=B`.
    #[arg(long, value_parser = super::report::parse_seed_range)]
    pub seeds: SeedRange,
    /// SUMO worker processes.
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Write each run's result.json under DIR/FAMILY/CONTROLLER/seed-N.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the figures as JSON instead of the Markdown table.
    #[arg(long)]
    pub json: bool,
}

/// The controllers compared: lcsim's and SUMO's LC2013.
const CONTROLLERS: [ControllerChoice; 2] = [ControllerChoice::CdtApfMpc, ControllerChoice::Sumo];

pub fn run(args: JourneysArgs) -> Result<(), CliError> {
    if args.workers == 0 {
        return Err(CliError::Usage("--workers must be at least 1".into()));
    }
    let seeds = args.seeds.seeds();
    let mut jobs = Vec::new();
    for family in JourneyFamily::ALL {
        for controller in CONTROLLERS {
            for &seed in &seeds {
                jobs.push((family, controller, seed));
            }
        }
    }
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let root = args
        .out
        .clone()
        .unwrap_or_else(|| scratch.path().to_path_buf());
    std::fs::create_dir_all(&root)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", root.display())))?;
    let pool = worker_pool(args.workers, &root)?;
    let figures: Vec<Mutex<JourneyFigures>> = JourneyFamily::ALL
        .iter()
        .flat_map(|&f| CONTROLLERS.map(|c| Mutex::new(JourneyFigures::new(f, c))))
        .collect();
    let done = AtomicUsize::new(0);
    let errors = Mutex::new(Vec::<String>::new());
    let show = std::io::stderr().is_terminal();
    let never = AtomicBool::new(false);
    for_each_on_threads(jobs.len(), args.workers, |i| {
        let (family, controller, seed) = jobs[i];
        let request = RunRequest {
            scenario: Some(format!("seed:{}:{seed}", family.name())),
            world: WorldKind::Sumo,
            controller,
            duration_s: family.duration_s(),
            ..RunRequest::default()
        };
        let dir = root
            .join(family.name())
            .join(controller.name())
            .join(format!("seed-{seed}"));
        let outcome = match request.validate() {
            Ok(run) => execute(&run, Some(&pool), &dir, &mut |_| {}, &never),
            Err(e) => Err(RunError::Invalid(e)),
        };
        let result = match &outcome {
            Ok(o) => Some(&o.result),
            Err(RunError::Failed(o)) => Some(&o.result),
            Err(e) => {
                let mut errors = errors.lock().unwrap_or_else(|p| p.into_inner());
                errors.push(format!(
                    "{}:{seed} ({}): {e}",
                    family.name(),
                    controller.name()
                ));
                None
            }
        };
        if let Some(r) = result {
            let k = JourneyFamily::ALL
                .iter()
                .position(|f| *f == family)
                .unwrap_or(0)
                * CONTROLLERS.len()
                + CONTROLLERS
                    .iter()
                    .position(|c| *c == controller)
                    .unwrap_or(0);
            figures[k]
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .add(seed, &r.trace, r.end);
            if args.out.is_some() {
                if let Ok(text) = serde_json::to_vec(r) {
                    let _ = std::fs::write(dir.join("result.json"), text);
                }
            } else {
                let _ = std::fs::remove_dir_all(&dir);
            }
        }
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        if show {
            eprint!("\r  {n} / {} runs", jobs.len());
            let _ = std::io::stderr().flush();
        }
    });
    if show {
        eprintln!();
    }
    let errors = errors.into_inner().unwrap_or_else(|p| p.into_inner());
    if !errors.is_empty() {
        return Err(CliError::Internal(format!(
            "{} runs did not run: {}",
            errors.len(),
            errors.join("; ")
        )));
    }
    let rows: Vec<JourneyFigures> = figures
        .into_iter()
        .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
        .collect();
    if args.json {
        let text =
            serde_json::to_string_pretty(&rows).map_err(|e| CliError::Internal(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{}", JourneyFigures::markdown(&rows));
    }
    // What broke a target, lcsim's controller only (SUMO's own runs are the reference).
    for row in rows.iter().filter(|r| !r.controller.is_sumo()) {
        for miss in &row.misses {
            eprintln!("{}: {miss}", row.family.name());
        }
    }
    Ok(())
}
