//! `lcsim export`: a run written in a recording format of the drone datasets, so that tools
//! made for them read lcsim's runs (see `lcsim::record::highd`).

use super::common::CliError;
use lcsim::record::highd::export_run;
use lcsim::record::RunResult;
use std::path::{Path, PathBuf};

/// The formats a run can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// highD: `NN_recordingMeta.csv`, `NN_tracksMeta.csv`, `NN_tracks.csv` (and
    /// `NN_lcsimIds.csv`: the recording's ids as lcsim's vehicle ids, the egos marked).
    Highd,
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The run's result.json (from `lcsim run --out DIR`), with its trace; or a seed
    /// report's directory (`lcsim report --keep-runs --out DIR`), each of its kept runs
    /// then one recording.
    #[arg(value_name = "RESULT.json|REPORT_DIR")]
    pub run: PathBuf,
    /// The format to write.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// Write the files into this directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The recording's number (the files' `NN_` prefix and `recordingMeta`'s id); a
    /// report's runs are numbered from it on.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=9999))]
    pub recording: u32,
    /// The ego's vehicle id in the run's scenario (the built-in scenarios' and seeds' is
    /// `ego`).
    #[arg(long, default_value = "ego")]
    pub ego: String,
}

pub fn run(args: ExportArgs) -> Result<(), CliError> {
    let ExportFormat::Highd = args.format;
    if args.run.is_dir() {
        return export_report(&args);
    }
    export_one(&args.run, &args.ego, args.recording, &args.out)
}

/// One result.json as recording `recording` in `out`.
fn export_one(run: &Path, ego: &str, recording: u32, out: &Path) -> Result<(), CliError> {
    let usage = |m: String| CliError::Usage(format!("{}: {m}", run.display()));
    let text = std::fs::read_to_string(run).map_err(|e| usage(e.to_string()))?;
    let result: RunResult =
        serde_json::from_str(&text).map_err(|e| usage(format!("not an lcsim result.json: {e}")))?;
    let export = export_run(&result, ego, recording).map_err(|e| usage(e.to_string()))?;
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", out.display())))?;
    for (name, body) in &export.files {
        let path = out.join(name);
        std::fs::write(&path, body)
            .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))?;
    }
    println!(
        "wrote recording {recording:02} ({} vehicles, {} rows) into {}",
        export.vehicles,
        export.rows,
        out.display()
    );
    Ok(())
}

/// A seed report's kept runs (`DIR/runs/CONTROLLER/seed-N/result.json`), in the order of
/// controller and seed, as consecutive recordings, with `recordings.csv` saying which is
/// which.
fn export_report(args: &ExportArgs) -> Result<(), CliError> {
    let runs_dir = args.run.join("runs");
    let usage = |m: String| CliError::Usage(format!("{}: {m}", args.run.display()));
    let no_runs = || {
        usage("no kept runs in it (runs/CONTROLLER/seed-N/result.json): make the report with `lcsim report --keep-runs`".into())
    };
    let mut runs: Vec<(String, u64, PathBuf)> = Vec::new();
    for controller in std::fs::read_dir(&runs_dir)
        .map_err(|_| no_runs())?
        .flatten()
    {
        let name = controller.file_name().to_string_lossy().into_owned();
        let Ok(seeds) = std::fs::read_dir(controller.path()) else {
            continue;
        };
        for seed in seeds.flatten() {
            let dir = seed.file_name().to_string_lossy().into_owned();
            let result = seed.path().join("result.json");
            if let Some(n) = dir.strip_prefix("seed-").and_then(|n| n.parse().ok()) {
                if result.is_file() {
                    runs.push((name.clone(), n, result));
                }
            }
        }
    }
    if runs.is_empty() {
        return Err(no_runs());
    }
    runs.sort();
    let mut index = String::from("recording,controller,seed,result\n");
    for (k, (controller, seed, result)) in runs.iter().enumerate() {
        let recording = args.recording + k as u32;
        export_one(result, &args.ego, recording, &args.out)?;
        index.push_str(&format!(
            "{recording},{controller},{seed},{}\n",
            result.display()
        ));
    }
    let path = args.out.join("recordings.csv");
    std::fs::write(&path, index)
        .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))?;
    println!("wrote {} recordings and {}", runs.len(), path.display());
    Ok(())
}
