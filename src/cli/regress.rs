//! `lcsim regress --seeds A..B --baseline FILE [--update]`: the traffic-seed regression
//! gate (see `lcsim::record::regress`). Exit 0 when nothing regressed, 3 when something
//! did (1 and 2 keep their meanings: lcsim's fault, the user's mistake).

use super::common::{write_file, CliError};
use super::report::{run_matrix, SeedMatrixArgs};
use clap::ValueEnum;
use lcsim::record::regress::{compare, target_misses, Baseline, Limits, RunOrigin, Tolerances};
use lcsim::record::{html_page, ControllerChoice};
use std::path::PathBuf;

/// `lcsim regress`'s flags.
#[derive(Debug, clap::Args)]
pub struct RegressArgs {
    #[command(flatten)]
    pub matrix: SeedMatrixArgs,
    /// The committed baseline (JSON).
    #[arg(long, value_name = "FILE")]
    pub baseline: PathBuf,
    /// Write the baseline from this run instead of comparing (the only way it changes).
    #[arg(long)]
    pub update: bool,
    /// Controllers held to the targets (no collision, TTC >= 1.5 s, new followers braking
    /// at most 4 m/s^2, lateral acceleration at most 4 m/s^2) on every seed, whatever the
    /// baseline says; `--targets ''` holds none.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "cdt-apf-mpc",
        value_name = "CONTROLLERS"
    )]
    pub targets: Vec<String>,
    /// Write regress.json, regress.md and junit.xml (and the seed report) here.
    #[arg(long, value_name = "DIR", default_value = "regress-out")]
    pub out: PathBuf,
}

/// Exit code of a run whose gate found a regression.
pub const REGRESSION_EXIT: u8 = 3;

pub fn run(args: RegressArgs) -> Result<Option<u8>, CliError> {
    if args.matrix.sumocfg.is_some() {
        // A baseline names its runs by traffic seed, and a replay command is `seed:N`.
        return Err(CliError::Usage(
            "--sumocfg: the gate runs the traffic seeds; `lcsim report --sumocfg` reports a \
             scenario's seed family"
                .into(),
        ));
    }
    let baseline = if args.update {
        None
    } else {
        let text = std::fs::read(&args.baseline).map_err(|e| {
            CliError::Usage(format!(
                "cannot read --baseline {}: {e} (make one with --update)",
                args.baseline.display()
            ))
        })?;
        let b: Baseline = serde_json::from_slice(&text)
            .map_err(|e| CliError::Usage(format!("--baseline {}: {e}", args.baseline.display())))?;
        Some(b)
    };
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create --out {}: {e}", args.out.display())))?;
    if let Some(b) = &baseline {
        if (b.duration_s - args.matrix.duration_s).abs() > 1e-9 {
            return Err(CliError::Usage(format!(
                "the baseline's runs are {} s long; run with --duration {}",
                b.duration_s, b.duration_s
            )));
        }
        if b.lane_rule != args.matrix.lane_rule {
            return Err(CliError::Usage(format!(
                "the baseline's runs are under the lane rule {}; run with --lane-rule {} (or \
                 make a baseline for {} with --update)",
                b.lane_rule.name(),
                b.lane_rule.name(),
                args.matrix.lane_rule.name()
            )));
        }
    }
    // Any controller may be held; one not run this time has no runs to check.
    let held = held_controllers(&args.targets)?;
    let (report, params, wall, _) = run_matrix(&args.matrix, &args.out, false)?;

    let Some(baseline) = baseline else {
        let b = Baseline::of(&report, params, Limits::default(), Tolerances::default());
        if let Some(dir) = args.baseline.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", dir.display())))?;
        }
        std::fs::write(&args.baseline, pretty(&b)?).map_err(|e| {
            CliError::Usage(format!("cannot write {}: {e}", args.baseline.display()))
        })?;
        println!(
            "baseline written: {} ({} runs, {wall:.0} s)",
            args.baseline.display(),
            report.runs.len()
        );
        return Ok(None);
    };
    let mut result = compare(&baseline, &report, &params);
    let origin = RunOrigin {
        duration_s: args.matrix.duration_s,
        lane_rule: args.matrix.lane_rule,
        params_file: args.matrix.params.as_ref().map(|p| p.display().to_string()),
    };
    result.misses = target_misses(&report, &baseline.limits, &held, &origin);
    write_file(&args.out, "regress.json", &pretty(&result)?)?;
    let md = result.markdown();
    write_file(&args.out, "regress.md", md.as_bytes())?;
    write_file(
        &args.out,
        "regress.html",
        html_page("lcsim regress: the traffic-seed gate", &md).as_bytes(),
    )?;
    write_file(
        &args.out,
        "junit.xml",
        result.junit(&baseline.controllers).as_bytes(),
    )?;
    print!("{md}");
    println!(
        "{} runs in {wall:.0} s; written {}",
        report.runs.len(),
        args.out.join("regress.md").display()
    );
    if result.compared.is_empty() {
        return Err(CliError::Usage(
            "no seed and controller of this run is in the baseline".into(),
        ));
    }
    Ok(result.failed().then_some(REGRESSION_EXIT))
}

/// The controllers `--targets` names (`''`: none), each a controller's name.
fn held_controllers(targets: &[String]) -> Result<Vec<ControllerChoice>, CliError> {
    targets
        .iter()
        .filter(|t| !t.is_empty())
        .map(|t| {
            ControllerChoice::from_str(t, false).map_err(|_| {
                let known: Vec<&str> = ControllerChoice::value_variants()
                    .iter()
                    .map(|c| c.name())
                    .collect();
                CliError::Usage(format!(
                    "--targets {t}: not a controller (one of {})",
                    known.join(",")
                ))
            })
        })
        .collect()
}

/// Pretty JSON of `value`.
fn pretty<T: serde::Serialize>(value: &T) -> Result<Vec<u8>, CliError> {
    serde_json::to_vec_pretty(value).map_err(|e| CliError::Internal(e.to_string()))
}
