//! The `lcsim` command line. Each subcommand lives in its own file; this module holds the
//! command table and maps errors to exit codes (2 for the user's mistakes, 1 for lcsim's
//! own faults); `common` holds what the subcommands share.

#[cfg(feature = "sumo")]
mod batch;
#[cfg(feature = "sumo")]
mod bench;
mod common;
mod compare;
mod estimate;
mod export;
mod fit;
#[cfg(feature = "sumo")]
mod journeys;
mod params_cmd;
mod plot;
#[cfg(feature = "sumo")]
mod profile;
#[cfg(feature = "sumo")]
mod regress;
#[cfg(feature = "sumo")]
mod report;
mod run;
mod serve;
#[cfg(feature = "sumo")]
mod sweep;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "lcsim",
    version,
    about = "Safe and personalised autonomous lane changes, co-simulated with SUMO"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Estimate the aggressiveness rho_e and the personalised thresholds of one situation.
    Estimate(estimate::EstimateArgs),
    /// Print the parameter set (defaults, or with a file's overrides) as TOML, Markdown or JSON.
    Params(params_cmd::ParamsArgs),
    /// Refit the fuzzy breakpoints so Table II gives the paper's rho_e under these parameters,
    /// or (--tracks) fit the decision's parameters to recorded drivers.
    Calibrate(params_cmd::CalibrateArgs),
    /// Run a scenario (Table II or your own SUMO files) and summarise it.
    Run(Box<run::RunArgs>),
    /// A co-simulation worker process, started by lcsim's own pool (src/sumo/pool.rs).
    #[cfg(feature = "sumo")]
    #[command(hide = true)]
    Worker,
    /// Run a JSON list of jobs (`run::RunJob`) on this machine's worker pool and print each
    /// finished run as a JSON line: what a Ray task runs on a node (docs/ray.md).
    #[cfg(feature = "sumo")]
    #[command(hide = true)]
    Batch(batch::BatchArgs),
    /// Run the REST/JSON co-simulation server and its web page (runs, sweeps, results,
    /// live progress, figures).
    Serve(serve::ServeArgs),
    /// Write the paper's figures of a run (result.json) as SVG files.
    Plot(plot::PlotArgs),
    /// Write a run (result.json) as a recording of the drone datasets' format (highD).
    Export(export::ExportArgs),
    /// Run one scenario under several controllers and write the Fig. 10 table (JSON and
    /// Markdown).
    Compare(Box<compare::CompareArgs>),
    /// Run traffic seeds (seed:N) under one or more controllers in SUMO and report
    /// collisions, lane changes and their comfort and safety measures per controller.
    #[cfg(feature = "sumo")]
    Report(report::ReportArgs),
    /// Drive the journey seeds (seed:merge:N, seed:exit:N, seed:through:N on the OSM
    /// motorway) with lcsim's controller and with SUMO's LC2013; print the table.
    #[cfg(feature = "sumo")]
    Journeys(journeys::JourneysArgs),
    /// Run a sweep (the body of `POST /api/sweeps`: scenarios x controllers x
    /// aggressiveness x seeds) here or on a Ray cluster; write the sweep's view as JSON.
    #[cfg(feature = "sumo")]
    Sweep(sweep::SweepArgs),
    /// The traffic-seed regression gate: run seeds and compare them with a committed
    /// baseline, seed by seed and over the set; exit 3 on a regression.
    #[cfg(feature = "sumo")]
    Regress(regress::RegressArgs),
    /// Measure a step's wall time against the number of egos on the shipped dense
    /// three-lane motorway (use a release build); print the table.
    #[cfg(feature = "sumo")]
    BenchFleet(bench::BenchFleetArgs),
    /// Where the time of a batch of pooled runs goes, stage by stage, as the server spends
    /// it (use a release build); print the table.
    #[cfg(feature = "sumo")]
    Profile(profile::ProfileArgs),
}

/// Parse the arguments, run the command, map its error to an exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Estimate(args) => estimate::run(args),
        Command::Params(args) => params_cmd::run_params(args),
        Command::Calibrate(args) if args.tracks.is_some() => fit::run(args),
        Command::Calibrate(args) => params_cmd::run_calibrate(args),
        Command::Run(args) => run::run(*args),
        #[cfg(feature = "sumo")]
        Command::Worker => return lcsim::sumo::worker::worker_main(),
        #[cfg(feature = "sumo")]
        Command::Batch(args) => batch::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Export(args) => export::run(args),
        Command::Compare(args) => compare::run(*args),
        #[cfg(feature = "sumo")]
        Command::Report(args) => report::run(args),
        #[cfg(feature = "sumo")]
        Command::Journeys(args) => journeys::run(args),
        #[cfg(feature = "sumo")]
        Command::Sweep(args) => sweep::run(args),
        #[cfg(feature = "sumo")]
        Command::BenchFleet(args) => bench::run(args),
        #[cfg(feature = "sumo")]
        Command::Profile(args) => profile::run(args),
        #[cfg(feature = "sumo")]
        Command::Regress(args) => match regress::run(args) {
            Ok(Some(code)) => return ExitCode::from(code),
            Ok(None) => Ok(()),
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            common::exit_code(&err)
        }
    }
}
