//! The `lcsim` command line. Each subcommand lives in its own file; this module holds the
//! argument types and the error-to-exit-code mapping (2 for the user's mistakes, 1 for
//! lcsim's own faults).

mod estimate;
mod params_cmd;
mod run;
mod serve;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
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
    /// Refit the fuzzy breakpoints so Table II gives the paper's rho_e under these parameters.
    Calibrate(params_cmd::CalibrateArgs),
    /// Run a scenario (Table II or your own SUMO files) and summarise it.
    Run(Box<run::RunArgs>),
    /// A co-simulation worker process, started by lcsim's own pool (src/sumo/pool.rs).
    #[cfg(feature = "sumo")]
    #[command(hide = true)]
    Worker,
    /// Run the REST/JSON co-simulation server (runs, sweeps, results, live progress).
    Serve(serve::ServeArgs),
}

/// Options shared by the commands that take a parameter set.
#[derive(Debug, clap::Args)]
pub struct ParamsOpt {
    /// A (partial) TOML parameter file over the defaults; unknown keys are an error.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
}

impl ParamsOpt {
    pub fn load(&self) -> Result<lcsim::params::Params, CliError> {
        match &self.params {
            Some(path) => Ok(lcsim::params::Params::from_toml_file(path)?),
            None => Ok(lcsim::params::Params::default()),
        }
    }
}

/// Why a command failed, and so which exit code it returns.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The user's input is wrong (exit code 2).
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Params(#[from] lcsim::params::ParamsError),
    /// lcsim's own fault (exit code 1).
    #[error("internal error: {0}")]
    Internal(String),
}

impl CliError {
    fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Usage(_) | CliError::Params(_) => ExitCode::from(2),
            CliError::Internal(_) => ExitCode::from(1),
        }
    }
}

/// Parse the arguments, run the command, map its error to an exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Estimate(args) => estimate::run(args),
        Command::Params(args) => params_cmd::run_params(args),
        Command::Calibrate(args) => params_cmd::run_calibrate(args),
        Command::Run(args) => run::run(*args),
        #[cfg(feature = "sumo")]
        Command::Worker => return lcsim::sumo::worker::worker_main(),
        Command::Serve(args) => serve::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            err.exit_code()
        }
    }
}

/// Check that a command-line quantity is a finite number within its range.
pub fn check_quantity(
    name: &str,
    value: f64,
    min: f64,
    min_inclusive: bool,
) -> Result<f64, CliError> {
    let ok = value.is_finite()
        && if min_inclusive {
            value >= min
        } else {
            value > min
        };
    if ok {
        Ok(value)
    } else {
        let bound = if min_inclusive { ">=" } else { ">" };
        Err(CliError::Usage(format!(
            "--{name} must be a finite number {bound} {min}, got {value}"
        )))
    }
}

/// Serialise `value` as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<(), CliError> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| CliError::Internal(e.to_string()))?;
    println!("{text}");
    Ok(())
}
