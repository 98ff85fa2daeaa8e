//! `lcsim params` and `lcsim calibrate`.

use super::common::{print_json, CliError, ParamsOpt};
use lcsim::params::Params;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ParamsArgs {
    #[command(flatten)]
    pub params: ParamsOpt,
    /// Output format.
    #[arg(long, value_enum, default_value = "toml")]
    pub format: ParamsFormat,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ParamsFormat {
    /// The commented default file (`params/default.toml`); the defaults only.
    Toml,
    /// The parameter table of `docs/parameters.md`; the defaults only.
    Markdown,
    /// The effective parameter set (defaults plus `--params`) as JSON.
    Json,
}

/// The recorded-trajectory formats `lcsim calibrate --tracks` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TracksFormat {
    /// A directory of highD recordings (`NN_tracks.csv` with its meta files).
    Highd,
    /// One NGSIM trajectory file.
    Ngsim,
}

pub fn run_params(args: ParamsArgs) -> Result<(), CliError> {
    match args.format {
        ParamsFormat::Toml | ParamsFormat::Markdown if args.params.params.is_some() => {
            Err(CliError::Usage(
                "--params only applies to --format json (toml and markdown document the defaults)"
                    .into(),
            ))
        }
        ParamsFormat::Toml => {
            print!("{}", Params::default_toml());
            Ok(())
        }
        ParamsFormat::Markdown => {
            print!("{}", Params::markdown_table());
            Ok(())
        }
        ParamsFormat::Json => print_json(&args.params.load()?),
    }
}

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub params: ParamsOpt,
    /// Print JSON instead of a TOML snippet (with --tracks: the fit report).
    #[arg(long)]
    pub json: bool,
    /// Fit to recorded drivers instead: a directory of highD recordings
    /// (`NN_recordingMeta.csv`, `NN_tracksMeta.csv`, `NN_tracks.csv`), or an NGSIM file
    /// with --tracks-format ngsim; the --params set is the start.
    #[arg(long, value_name = "DIR")]
    pub tracks: Option<PathBuf>,
    /// With --tracks: a parameter to fit (repeatable): `section.name`, an array's element
    /// `section.name[i]`, or `section.*` (its numbers). Default: thresholds.beta_i,
    /// gap_acceptance.eta_l and gap_acceptance.eta_f.
    #[arg(long = "fit", value_name = "KEY", requires = "tracks")]
    pub fit: Vec<String>,
    /// With --tracks: the dataset's format. `ngsim`: --tracks is one trajectory file of
    /// the NGSIM US-101 / I-80 release (CSV with its header).
    #[arg(long, value_enum, default_value = "highd", requires = "tracks")]
    pub tracks_format: TracksFormat,
    /// With --tracks: the recordings to read (repeatable); default every one in DIR.
    #[arg(long, value_name = "N", requires = "tracks")]
    pub recording: Vec<u32>,
    /// With --tracks: only the vehicles of this role in `NN_lcsimIds.csv` (a recording
    /// `lcsim export` wrote): `ego`, `fleet` or `traffic` (repeatable).
    #[arg(long, value_name = "ROLE", requires = "tracks")]
    pub role: Vec<String>,
    /// With --tracks: write the fitted parameter set here (a file `lcsim run --params`
    /// takes).
    #[arg(long, value_name = "FILE", requires = "tracks")]
    pub out: Option<PathBuf>,
    /// With --tracks: write the fit report here as JSON.
    #[arg(long, value_name = "FILE", requires = "tracks")]
    pub report: Option<PathBuf>,
}

/// `lcsim calibrate` without `--tracks` (with it: `super::fit`).
pub fn run_calibrate(args: CalibrateArgs) -> Result<(), CliError> {
    let params = args.params.load()?;
    let fit = lcsim::decision::calibrate_to_paper(&params);
    if args.json {
        return print_json(&fit);
    }
    let list = |v: &[f64; 5]| {
        v.iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "# Fitted so that Table II gives rho_e 0.5139 / 0.7163 / 0.2969 (max error {:.1e}).",
        fit.max_error
    );
    println!("[aggressiveness]");
    println!("field_centres = [{}]", list(&fit.field_centres));
    println!("velocity_centres = [{}]", list(&fit.velocity_centres));
    Ok(())
}
