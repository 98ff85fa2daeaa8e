//! `lcsim params` and `lcsim calibrate`.

use super::common::{print_json, CliError, ParamsOpt};
use lcsim::params::Params;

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
    /// Print JSON instead of a TOML snippet.
    #[arg(long)]
    pub json: bool,
}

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
