//! `lcsim report --seeds A..B`: every traffic seed under every controller, in SUMO, on the
//! worker pool; the figures per controller as `report.json` and `report.md`.

use super::common::{write_file, CliError};
use lcsim::engine::matrix::SeedMatrix;
use lcsim::engine::{Engine, RayTarget};
use lcsim::params::Params;
use lcsim::pilot::LaneRule;
use lcsim::record::SeedReport;
use lcsim::run::{ControllerChoice, RunRequest, WorldKind};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The seed matrix both `lcsim report` and `lcsim regress` run.
#[derive(Debug, clap::Args)]
pub struct SeedMatrixArgs {
    /// The traffic seeds: `A..B` (B excluded) or `A..=B`.
    #[arg(long, value_parser = parse_seed_range)]
    pub seeds: SeedRange,
    /// The controllers, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cdt-apf-mpc")]
    pub controllers: Vec<ControllerChoice>,
    /// Simulated seconds per run.
    #[arg(long = "duration", default_value_t = 30.0)]
    pub duration_s: f64,
    /// Which adjacent lanes the ego may change into (as `lcsim run --lane-rule`).
    #[arg(long, value_enum, default_value_t)]
    pub lane_rule: LaneRule,
    #[command(flatten)]
    pub engine: EngineArgs,
    /// A (partial) TOML parameter file over the defaults, for every run (for `regress`:
    /// the change under test).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Your own SUMO scenario as the seed family instead of the traffic seeds: seed N runs
    /// this `.sumocfg` (and the files it names) under SUMO's seed N. Needs `--ego`.
    #[arg(long, value_name = "FILE", requires = "ego")]
    pub sumocfg: Option<PathBuf>,
    /// The ego's id in the scenario of `--sumocfg`.
    #[arg(long, requires = "sumocfg")]
    pub ego: Option<String>,
    /// Flows of the `--sumocfg` scenario whose departures SUMO draws at random (Poisson at
    /// the flow's rate), so that each seed also varies when they depart.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "FLOW,...",
        requires = "sumocfg"
    )]
    pub random_departures: Vec<String>,
}

/// Where runs execute: the flags `report`, `regress` and `sweep` share.
#[derive(Debug, clap::Args)]
pub struct EngineArgs {
    /// Worker processes (SUMO simulations at once); with `--engine ray`, per task (each
    /// task reserves as many CPUs on its node).
    #[arg(long, default_value_t = 2)]
    pub workers: usize,
    /// Where the runs execute: `local`, this machine's worker pool, or `ray`, the Ray
    /// cluster at `--address` (each task runs `lcsim batch` on a node; docs/ray.md).
    #[arg(long, value_enum, default_value_t)]
    pub engine: MatrixEngine,
    /// The Ray cluster for `--engine ray`: `HOST:PORT` of the head's GCS (port 6379 by
    /// default), `ray://HOST:PORT` (Ray Client, port 10001 by default), or `auto`.
    #[arg(long, value_name = "ADDR")]
    pub address: Option<String>,
    /// Runs per Ray task (`--engine ray`): large enough that a task's start (a Ray lease,
    /// an `lcsim batch` process, its SUMO workers) is small against its runs, small
    /// enough that the cluster's cores stay busy to the end and a lost node costs little.
    #[arg(long, default_value_t = DEFAULT_RUNS_PER_TASK)]
    pub runs_per_task: usize,
}

impl EngineArgs {
    /// The flags checked, as the engine they name.
    pub fn engine(&self) -> Result<Engine, CliError> {
        if self.workers == 0 || self.workers > 64 {
            return Err(CliError::Usage("--workers must be in 1..=64".into()));
        }
        if self.runs_per_task == 0 || self.runs_per_task > MAX_RUNS_PER_TASK {
            return Err(CliError::Usage(format!(
                "--runs-per-task must be in 1..={MAX_RUNS_PER_TASK}"
            )));
        }
        match (self.engine, &self.address) {
            (MatrixEngine::Ray, None) => Err(CliError::Usage(
                "--engine ray needs --address HOST:PORT (the Ray head's GCS), ray://HOST:PORT \
                 or auto"
                    .into(),
            )),
            (MatrixEngine::Local, Some(_)) => Err(CliError::Usage(
                "--address is for --engine ray (the default engine is local)".into(),
            )),
            (MatrixEngine::Local, None) => Ok(Engine::Local {
                workers: self.workers,
            }),
            (MatrixEngine::Ray, Some(address)) => Ok(Engine::Ray(RayTarget {
                address: address.clone(),
                runs_per_task: self.runs_per_task,
                workers: self.workers,
            })),
        }
    }
}

/// Where a seed matrix runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum MatrixEngine {
    /// This machine's worker pool.
    #[default]
    Local,
    /// A Ray cluster (`--address`).
    Ray,
}

/// Runs per Ray task unless `--runs-per-task` says otherwise (README, "Scale-out on Ray").
const DEFAULT_RUNS_PER_TASK: usize = 10;
/// The most runs per task.
const MAX_RUNS_PER_TASK: usize = 10_000;

/// `lcsim report`'s flags.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub matrix: SeedMatrixArgs,
    /// Write report.json and report.md into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Keep every run's directory (result.json, SUMO's files and fcd.xml) under
    /// DIR/runs/CONTROLLER/seed-N, e.g. to check them with other tools.
    #[arg(long)]
    pub keep_runs: bool,
    /// A penetration study instead of the seed matrix: these shares (comma-separated, in
    /// [0, 1]) of the other vehicles driven by lcsim's controller, each seed also under
    /// SUMO's LC2013 and SL2015 with nobody driven by lcsim (the 0 % rows); a table and a
    /// figure of each traffic measure against the share. Runs `--sumocfg` (with `--ego`),
    /// or the shipped dense three-lane motorway with random departures of its flows; SUMO's
    /// vehicles change lanes (`cosim.traffic_lane_changes = true`).
    #[arg(long, value_delimiter = ',', value_name = "SHARE,...", num_args = 1..)]
    pub penetration: Vec<f64>,
    /// Threads each run of a penetration study decides its egos on (0: this machine's
    /// cores); 1 keeps the workers' runs from competing for the cores.
    #[arg(long, default_value_t = 1, requires = "penetration")]
    pub threads: usize,
}

/// A range of seeds.
#[derive(Debug, Clone, Copy)]
pub struct SeedRange {
    start: u64,
    end_exclusive: u64,
}

/// The most seeds one report runs.
const MAX_SEEDS: u64 = 100_000;

pub(super) fn parse_seed_range(text: &str) -> Result<SeedRange, String> {
    let bad = || format!("`{text}`: give A..B (B excluded) or A..=B, with A < B");
    let (a, b, inclusive) = if let Some((a, b)) = text.split_once("..=") {
        (a, b, true)
    } else if let Some((a, b)) = text.split_once("..") {
        (a, b, false)
    } else {
        return Err(bad());
    };
    let (a, b): (u64, u64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
    let end = if inclusive {
        b.checked_add(1).ok_or_else(bad)?
    } else {
        b
    };
    if end <= a {
        return Err(bad());
    }
    if end - a > MAX_SEEDS {
        return Err(format!("`{text}`: at most {MAX_SEEDS} seeds per report"));
    }
    Ok(SeedRange {
        start: a,
        end_exclusive: end,
    })
}

pub fn run(args: ReportArgs) -> Result<(), CliError> {
    if !args.penetration.is_empty() {
        return run_penetration(&args);
    }
    let (report, _, wall, md) = run_matrix(&args.matrix, &args.out, args.keep_runs)?;
    print!("{md}");
    let engine = args.matrix.engine.engine()?.describe();
    println!(
        "\n{} runs in {wall:.0} s ({:.0} runs/min, {engine}); written {}",
        report.runs.len(),
        report.runs.len() as f64 / wall * 60.0,
        args.out.join("report.md").display()
    );
    Ok(())
}

/// Write the report as DIR/report.json, DIR/report.md (and .html) and its figures as
/// DIR/plots/*.svg (linked from the Markdown); returns the Markdown.
fn write_report(dir: &std::path::Path, report: &SeedReport) -> Result<String, CliError> {
    let svgs =
        lcsim::plot::seed_report_svgs(report).map_err(|e| CliError::Internal(e.to_string()))?;
    let title = format!(
        "lcsim report: traffic seeds {}..={}",
        report.seeds.first().copied().unwrap_or(0),
        report.seeds.last().copied().unwrap_or(0)
    );
    write_report_files(
        dir,
        "report",
        report,
        report.markdown(),
        "Every lane change's measures, as distribution functions per controller",
        svgs,
        &title,
    )
}

/// Write a report as DIR/STEM.json, its Markdown `md` followed by `figures_intro` and a
/// link to each figure as DIR/STEM.md and DIR/STEM.html, and the figures (file name, SVG)
/// into DIR/plots; returns the Markdown written.
fn write_report_files(
    dir: &std::path::Path,
    stem: &str,
    report: &impl serde::Serialize,
    mut md: String,
    figures_intro: &str,
    svgs: Vec<(String, String)>,
    title: &str,
) -> Result<String, CliError> {
    let json = serde_json::to_vec_pretty(report).map_err(|e| CliError::Internal(e.to_string()))?;
    write_file(dir, &format!("{stem}.json"), &json)?;
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", plots.display())))?;
    md.push_str(&format!("\n{figures_intro}:\n\n"));
    for (name, svg) in svgs {
        write_file(&plots, &name, svg.as_bytes())?;
        md.push_str(&format!("![{name}](plots/{name})\n"));
    }
    write_file(dir, &format!("{stem}.md"), md.as_bytes())?;
    write_file(
        dir,
        &format!("{stem}.html"),
        lcsim::record::html_page(title, &md).as_bytes(),
    )?;
    Ok(md)
}

impl SeedRange {
    /// The seeds, in order.
    pub fn seeds(&self) -> Vec<u64> {
        (self.start..self.end_exclusive).collect()
    }
}

impl SeedMatrixArgs {
    /// The matrix the flags describe, and the parameter set its runs use (the defaults,
    /// or the file's overrides over them).
    pub fn matrix(&self) -> Result<(SeedMatrix, Params), CliError> {
        let loaded = match &self.params {
            Some(path) => Params::from_toml_file(path)?,
            None => Params::default(),
        };
        let params = match &self.params {
            Some(_) => {
                Some(serde_json::to_value(&loaded).map_err(|e| CliError::Internal(e.to_string()))?)
            }
            None => None,
        };
        let sumocfg = match &self.sumocfg {
            Some(path) => Some(
                lcsim::run::read_scenario_files(&path.to_string_lossy())
                    .map_err(|e| CliError::Usage(format!("--sumocfg: {e}")))?,
            ),
            None => None,
        };
        let matrix = SeedMatrix {
            seeds: self.seeds.seeds(),
            controllers: self.controllers.clone(),
            base: RunRequest {
                world: WorldKind::Sumo,
                duration_s: self.duration_s,
                lane_rule: self.lane_rule,
                params,
                sumocfg,
                ego: self.ego.clone(),
                random_departures: self.random_departures.clone(),
                ..RunRequest::default()
            },
        };
        Ok((matrix, loaded))
    }
}

/// Run every seed under every controller on the chosen engine, the local engine's run
/// directories under `out` (kept there with `keep_runs`), and write the report there
/// (see [`write_report`]): the report, the parameters used, the wall time, the report's
/// Markdown. Both engines give the same report (all but the timing fields).
pub(super) fn run_matrix(
    args: &SeedMatrixArgs,
    out: &std::path::Path,
    keep_runs: bool,
) -> Result<(SeedReport, Params, f64, String), CliError> {
    let engine = args.engine.engine()?;
    let (matrix, params) = args.matrix()?;
    // Check every request before the first run, so a mistake costs nothing.
    let plan = matrix.plan()?;
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::Usage(format!("cannot create --out {}: {e}", out.display())))?;
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let run_root = if keep_runs && matches!(engine, Engine::Local { .. }) {
        let kept = out.join("runs");
        std::fs::create_dir_all(&kept)
            .map_err(|e| CliError::Usage(format!("cannot create {}: {e}", kept.display())))?;
        kept.canonicalize()
            .map_err(|e| CliError::Internal(e.to_string()))?
    } else {
        scratch.path().to_path_buf()
    };
    let progress = MatrixProgress::new(matrix.seeds.len() * matrix.controllers.len());
    let report = matrix.run(&plan, &engine, &run_root, keep_runs, &|_| progress.tick())?;
    let wall = progress.finish();
    let md = write_report(out, &report)?;
    Ok((report, params, wall, md))
}

/// The progress and ETA lines of a seed matrix on stderr, whichever engine runs it: one
/// line rewritten in place on a terminal, else a line every 50 runs and at the end.
pub struct MatrixProgress {
    total: usize,
    done: AtomicUsize,
    started: Instant,
    terminal: bool,
}

impl MatrixProgress {
    /// Progress over `total` runs, starting now.
    pub fn new(total: usize) -> Self {
        MatrixProgress {
            total,
            done: AtomicUsize::new(0),
            started: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
        }
    }

    /// One more run finished.
    pub fn tick(&self) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let elapsed = self.started.elapsed().as_secs_f64();
        let eta = elapsed / n as f64 * self.total.saturating_sub(n) as f64;
        if self.terminal {
            eprint!(
                "\r  {n}/{} runs, {elapsed:.0} s, about {eta:.0} s left   ",
                self.total
            );
            let _ = std::io::stderr().flush();
        } else if n % 50 == 0 || n == self.total {
            eprintln!(
                "  {n}/{} runs, {elapsed:.0} s, about {eta:.0} s left",
                self.total
            );
        }
    }

    /// End the in-place line; the wall time since the start (s).
    pub fn finish(&self) -> f64 {
        if self.terminal {
            eprintln!();
        }
        self.started.elapsed().as_secs_f64()
    }
}

/// `lcsim report --penetration`: the study on the chosen engine, written as
/// DIR/penetration.json, penetration.md (and .html) and DIR/plots/penetration-*.svg.
fn run_penetration(args: &ReportArgs) -> Result<(), CliError> {
    let m = &args.matrix;
    let engine = m.engine.engine()?;
    if args.keep_runs {
        return Err(CliError::Usage(
            "--keep-runs is for the seed matrix; a penetration study keeps its report".into(),
        ));
    }
    let mut shares = args.penetration.clone();
    if let Some(bad) = shares.iter().find(|s| !(0.0..=1.0).contains(*s)) {
        return Err(CliError::Usage(format!(
            "--penetration: each share is in [0, 1]; got {bad}"
        )));
    }
    shares.sort_by(f64::total_cmp);
    shares.dedup();
    let (matrix, loaded) = m.matrix()?;
    let (sumocfg, ego, random_departures, name) = match (&m.sumocfg, matrix.base.sumocfg) {
        (Some(path), Some(files)) => (
            files,
            m.ego.clone(),
            m.random_departures.clone(),
            path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into(),
            ),
        ),
        _ => (
            lcsim::world::ScenarioFiles::dense_three_lane(),
            Some(lcsim::world::config_scenario::DENSE_THREE_LANE_EGO.to_string()),
            lcsim::world::config_scenario::DENSE_THREE_LANE_FLOWS
                .iter()
                .map(|f| f.to_string())
                .collect(),
            "dense_three_lane.sumocfg".to_string(),
        ),
    };
    // SUMO's vehicles change lanes in a study: LC2013 and SL2015 are what it compares
    // with (a run's default keeps them in their lanes, for Table II's set-up).
    let mut params = loaded;
    params.cosim.traffic_lane_changes = true;
    let params = serde_json::to_value(&params).map_err(|e| CliError::Internal(e.to_string()))?;
    let study = lcsim::engine::penetration::PenetrationStudy {
        seeds: m.seeds.seeds(),
        shares,
        controllers: m.controllers.clone(),
        base: RunRequest {
            sumocfg: Some(sumocfg),
            ego,
            random_departures,
            threads: args.threads,
            fleet_summaries_only: true,
            params: Some(params),
            ..matrix.base
        },
    };
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create --out {}: {e}", args.out.display())))?;
    let scratch = tempfile::tempdir().map_err(|e| CliError::Internal(e.to_string()))?;
    let progress = MatrixProgress::new(study.jobs().len());
    let report = study.run(&engine, scratch.path(), &name, &|_| progress.tick())?;
    let wall = progress.finish();
    let md = write_penetration_report(&args.out, &report)?;
    print!("{md}");
    println!(
        "\n{} runs in {wall:.0} s ({:.0} runs/min, {}); written {}",
        report.runs.len(),
        report.runs.len() as f64 / wall * 60.0,
        engine.describe(),
        args.out.join("penetration.md").display()
    );
    Ok(())
}

/// Write a penetration study as DIR/penetration.json, DIR/penetration.md, its page
/// DIR/penetration.html and its figures DIR/plots/penetration-*.svg; returns the Markdown.
fn write_penetration_report(
    dir: &std::path::Path,
    report: &lcsim::record::penetration::PenetrationReport,
) -> Result<String, CliError> {
    let svgs =
        lcsim::plot::penetration_svgs(report).map_err(|e| CliError::Internal(e.to_string()))?;
    write_report_files(
        dir,
        "penetration",
        report,
        report.markdown(),
        "Each measure against the share, mean and 95 % interval over the seeds",
        svgs,
        &format!("lcsim penetration study: {}", report.scenario),
    )
}
