//! `lcsim export`: a run written in a recording format of the drone datasets, so that tools
//! made for them read lcsim's runs (see `lcsim::record::highd`).

use super::common::CliError;
use lcsim::record::highd::export_run;
use lcsim::record::RunResult;
use std::path::PathBuf;

/// The formats a run can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// highD: `NN_recordingMeta.csv`, `NN_tracksMeta.csv`, `NN_tracks.csv` (and
    /// `NN_lcsimIds.csv`: the recording's ids as lcsim's vehicle ids, the egos marked).
    Highd,
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The run's result.json (from `lcsim run --out DIR`), with its trace.
    #[arg(value_name = "RESULT.json")]
    pub run: PathBuf,
    /// The format to write.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Write the files into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The recording's number (the files' `NN_` prefix and `recordingMeta`'s id).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=9999))]
    pub recording: u32,
    /// The ego's vehicle id in the run's scenario (the built-in scenarios' and seeds' is
    /// `ego`).
    #[arg(long, default_value = "ego")]
    pub ego: String,
}

pub fn run(args: ExportArgs) -> Result<(), CliError> {
    let usage = |m: String| CliError::Usage(format!("{}: {m}", args.run.display()));
    let text = std::fs::read_to_string(&args.run).map_err(|e| usage(e.to_string()))?;
    let result: RunResult =
        serde_json::from_str(&text).map_err(|e| usage(format!("not an lcsim result.json: {e}")))?;
    let ExportFormat::Highd = args.format;
    let export =
        export_run(&result, &args.ego, args.recording).map_err(|e| usage(e.to_string()))?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", args.out.display())))?;
    for (name, body) in &export.files {
        let path = args.out.join(name);
        std::fs::write(&path, body)
            .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))?;
    }
    println!(
        "wrote recording {:02} ({} vehicles, {} rows) into {}",
        args.recording,
        export.vehicles,
        export.rows,
        args.out.display()
    );
    Ok(())
}
