//! `lcsim plot`: the paper's figures of a `result.json` as SVG files (see `lcsim::plot`).

use super::common::CliError;
use lcsim::plot::{write_figures, PlotError, PlotRun};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The run's result.json (from `lcsim run --out DIR`).
    #[arg(long, value_name = "RESULT.json")]
    pub run: PathBuf,
    /// Write the figures into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A second run's result.json: adds Fig. 10 (both trajectories and yaw rates).
    #[arg(long, value_name = "OTHER.json")]
    pub compare: Option<PathBuf>,
}

fn plot_error(e: PlotError) -> CliError {
    match e {
        PlotError::Input { .. } => CliError::Usage(e.to_string()),
        PlotError::Output(m) => CliError::Usage(format!("cannot write the figures: {m}")),
    }
}

pub fn run(args: PlotArgs) -> Result<(), CliError> {
    let run = PlotRun::load(&args.run).map_err(plot_error)?;
    let other = args
        .compare
        .as_deref()
        .map(PlotRun::load)
        .transpose()
        .map_err(plot_error)?;
    for path in write_figures(&run, other.as_ref(), &args.out).map_err(plot_error)? {
        println!("  written   {}", path.display());
    }
    Ok(())
}
