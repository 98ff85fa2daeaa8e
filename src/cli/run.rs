//! `lcsim run`: one run of a scenario, in SUMO or in the constant-speed world.

use super::common::{print_json, CliError};
use lcsim::record::Summary;
use lcsim::run::{execute, Run, RunError, RunOutcome, RunRequest, WorldKind};
#[cfg(feature = "sumo")]
use lcsim::sumo::{CosimError, FailureKind, Pool, PoolConfig};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// `lcsim run`'s flags: the run request the API takes too, and where the result goes.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub request: RunRequest,
    /// Write result.json (and SUMO's fcd.xml and input files) into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: RunArgs) -> Result<(), CliError> {
    let run = args
        .request
        .validate()
        .map_err(|e| CliError::Usage(format!("--{}: {}", flag_of(&e.field), e.message)))?;

    let show = std::io::stderr().is_terminal() && !args.json;
    let outcome = execute_run(&run, args.out.as_deref(), show)?;
    if args.json {
        return print_json(&outcome.result.summary);
    }
    print_summary(&run, &outcome.result.summary);
    for f in &outcome.result.fleet {
        let s = &f.summary;
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "  fleet     {}: {:?}, departure {} s, collisions {}, min TTC {} s, rho_e {}{}",
            f.id,
            s.decision,
            opt(s.t_lane_departure),
            s.collisions,
            opt(s.min_ttc_s),
            opt(s.rho_e),
            f.failure
                .as_ref()
                .map_or(String::new(), |e| format!(" (its driver failed {e})"))
        );
    }
    if let Some(dir) = &args.out {
        println!("  written   {}", dir.join("result.json").display());
    }
    Ok(())
}

/// Execute a validated run, its SUMO files in `out` (or a temporary directory removed
/// afterwards), with a progress bar on stderr when `show`; writes `out/result.json`.
pub(super) fn execute_run(
    run: &Run,
    out: Option<&Path>,
    show: bool,
) -> Result<RunOutcome, CliError> {
    let temp;
    let run_dir = match out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::Usage(format!("cannot create --out {}: {e}", dir.display()))
            })?;
            dir.to_path_buf()
        }
        None => {
            temp = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
            temp.path().to_path_buf()
        }
    };
    #[cfg(feature = "sumo")]
    let pool = match run.world {
        WorldKind::Sumo => {
            let mut config =
                PoolConfig::from_current_exe().map_err(|e| CliError::Internal(e.to_string()))?;
            // The worker may write only into this run's directory.
            config.write_dir = Some(run_dir.clone());
            Some(Pool::new(config))
        }
        WorldKind::Kinematic => None,
    };
    #[cfg(not(feature = "sumo"))]
    let pool = None;

    let total = run.spec.duration_s;
    let mut last_shown = f64::NEG_INFINITY;
    let outcome = execute(
        run,
        pool.as_ref(),
        &run_dir,
        &mut |p| {
            if !show || p.t - last_shown < 0.5 {
                return;
            }
            last_shown = p.t;
            let done = ((p.t / total).clamp(0.0, 1.0) * 30.0) as usize;
            eprint!(
                "\r  [{}{}] t = {:5.1} / {total:.1} s",
                "#".repeat(done),
                ".".repeat(30 - done),
                p.t
            );
            let _ = std::io::stderr().flush();
        },
        &AtomicBool::new(false),
    );
    if show {
        eprintln!();
    }
    let write = |outcome: &RunOutcome| -> Result<(), CliError> {
        let Some(dir) = out else { return Ok(()) };
        let path = dir.join("result.json");
        let text =
            serde_json::to_vec(&outcome.result).map_err(|e| CliError::Internal(e.to_string()))?;
        std::fs::write(&path, text)
            .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))
    };
    match outcome {
        Ok(outcome) => {
            write(&outcome)?;
            Ok(outcome)
        }
        // A run that failed at a step keeps its record: the trace up to the failure.
        Err(RunError::Failed(failed)) => {
            write(&failed)?;
            let failure = failed
                .result
                .failure
                .as_ref()
                .map_or_else(|| "at a step".to_string(), |f| f.to_string());
            Err(CliError::RunFailed(match out {
                Some(dir) => format!(
                    "{failure}; its trace up to the failure is in {}",
                    dir.join("result.json").display()
                ),
                None => format!("{failure} (--out DIR keeps its trace)"),
            }))
        }
        Err(e) => Err(run_error(e)),
    }
}

/// The command-line flag of a request field (`duration_s` is `--duration`; a parameter
/// key is set in the `--params` file).
pub(super) fn flag_of(field: &str) -> String {
    match field {
        "duration_s" => "duration".into(),
        f if f.starts_with("params") => format!("params ({f})"),
        f => f.replace('_', "-"),
    }
}

fn run_error(e: RunError) -> CliError {
    match e {
        RunError::Invalid(e) => CliError::Usage(format!("--{}: {}", flag_of(&e.field), e.message)),
        // The run's own inputs (files, ego id) were refused: the user's to fix.
        #[cfg(feature = "sumo")]
        RunError::Sumo(CosimError::Run {
            kind: FailureKind::Config | FailureKind::Sumo,
            ..
        }) => CliError::Usage(e.to_string()),
        RunError::NoSumo => CliError::Usage(format!(
            "{}: this lcsim was built without the `sumo` feature; use --world kinematic",
            RunError::NoSumo
        )),
        other => CliError::Internal(other.to_string()),
    }
}

fn print_summary(run: &Run, s: &Summary) {
    let opt = |v: Option<f64>, unit: &str| v.map_or("-".to_string(), |v| format!("{v:.2} {unit}"));
    println!(
        "{}: {} in the {} world, seed {}",
        run.spec.scenario.name(),
        run.controller.name(),
        match run.world {
            WorldKind::Sumo => "SUMO",
            WorldKind::Kinematic => "constant-speed",
        },
        run.spec.seed
    );
    if let (Some(rho), Some(level)) = (s.rho_e, s.level) {
        println!("  rho_e     {rho:.4} ({level})");
    }
    println!("  decision  {:?}", s.decision);
    println!(
        "  intention {} at x = {}",
        opt(s.t_intention, "s"),
        opt(s.x_intention, "m")
    );
    println!("  decided   {}", opt(s.t_decision, "s"));
    println!(
        "  departure {}   done {}",
        opt(s.t_lane_departure, "s"),
        opt(s.t_lane_change_done, "s")
    );
    if let Some(t) = s.t_arrived {
        println!("  arrived   {t:.2} s (the end of the ego's route)");
    }
    println!(
        "  safety    collisions {}, min gap {}, min TTC {}",
        s.collisions,
        opt(s.min_gap_m, "m"),
        opt(s.min_ttc_s, "s")
    );
    println!(
        "  comfort   |r| {:.3} rad/s, |dr/dt| {:.3} rad/s^2, |a_y| {:.2} m/s^2",
        s.max_abs_yaw_rate, s.max_abs_yaw_accel, s.max_abs_lat_accel
    );
    if let Some(e) = s.max_sync_error_m {
        println!(
            "  sync      max {:.2e} m between the controller and SUMO",
            e
        );
    }
    println!(
        "  compute   p50 {:.0} us, p99 {:.0} us per step",
        s.step_time_us.p50, s.step_time_us.p99
    );
}
