//! `lcsim plot`: the paper's figures of a `result.json` as SVG and PNG files (see
//! `lcsim::plot`).

use super::common::CliError;
use lcsim::plot::{write_figures, ImageFormat, PlotError, PlotRun};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The run's result.json (from `lcsim run --out DIR`).
    #[arg(long, value_name = "RESULT.json")]
    pub run: PathBuf,
    /// Write the figures into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Other runs' result.json files (one or more): adds Fig. 10 (the run against the
    /// first of them: both trajectories, lateral repulsive forces along x and yaw rates)
    /// and fig9-levels (Fig. 9 of the run
    /// and every one of them side by side, ordered by rho_e: e.g. a sweep over
    /// aggressiveness).
    #[arg(long, value_name = "OTHER.json", num_args = 1..)]
    pub compare: Vec<PathBuf>,
    /// The files written of each figure: svg, png (the SVG rendered at twice its size,
    /// needs a system font such as Debian's fonts-dejavu-core) or both.
    #[arg(long, value_enum, default_value_t)]
    pub format: ImageFormat,
}

fn plot_error(e: PlotError) -> CliError {
    match e {
        PlotError::Input { .. } => CliError::Usage(e.to_string()),
        PlotError::Output(m) => CliError::Usage(format!("cannot write the figures: {m}")),
    }
}

pub fn run(args: PlotArgs) -> Result<(), CliError> {
    let run = PlotRun::load(&args.run).map_err(plot_error)?;
    let others = args
        .compare
        .iter()
        .map(|p| PlotRun::load(p))
        .collect::<Result<Vec<_>, _>>()
        .map_err(plot_error)?;
    for path in write_figures(&run, &others, &args.out, args.format).map_err(plot_error)? {
        println!("  written   {}", path.display());
    }
    Ok(())
}
