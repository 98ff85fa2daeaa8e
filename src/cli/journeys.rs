//! `lcsim journeys --seeds A..B`: the journey seeds of every family (`seed:merge:N`,
//! `seed:exit:N`, `seed:through:N`, on the shipped OSM motorway) driven by lcsim's
//! controller and by SUMO's own LC2013 on the same route files, side by side: how many
//! journeys each completed, failures, collisions and the lane changes' safety and comfort.

use super::common::CliError;
use super::report::SeedRange;
use lcsim::engine::journeys::{run_journeys, JOURNEY_CONTROLLERS};
use lcsim::world::journeys::{JourneyFamily, JourneyFigures};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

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

pub fn run(args: JourneysArgs) -> Result<(), CliError> {
    if args.workers == 0 {
        return Err(CliError::Usage("--workers must be at least 1".into()));
    }
    let seeds = args.seeds.seeds();
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let root = args
        .out
        .clone()
        .unwrap_or_else(|| scratch.path().to_path_buf());
    std::fs::create_dir_all(&root)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", root.display())))?;
    let total = seeds.len() * JourneyFamily::ALL.len() * JOURNEY_CONTROLLERS.len();
    let done = AtomicUsize::new(0);
    let show = std::io::stderr().is_terminal();
    let rows = run_journeys(&seeds, args.workers, &root, args.out.is_some(), &|| {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        if show {
            eprint!("\r  {n} / {total} runs");
            let _ = std::io::stderr().flush();
        }
    });
    if show {
        eprintln!();
    }
    let rows = rows?;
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
