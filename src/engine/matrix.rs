//! A seed matrix: every traffic seed (`seed:N`) under every controller, all other settings
//! those of one base request, run on the local worker pool or on a Ray cluster and
//! gathered into one [`SeedReport`]. `lcsim report` writes it; `lcsim regress` gates it.
//!
//! Each cell is a [`RunJob`] whose request is the base request with the seed's scenario
//! and the cell's controller, so whatever a single run takes (lane rule, aggressiveness,
//! parameters, duration, ...) reaches every run of the matrix unchanged. Both engines give
//! the same report, all but the timing fields: on Ray each task runs `lcsim batch` on its
//! node (see [`super::batch`]), which executes the same jobs the same way.

use super::{
    for_each_on_threads, keep_or_remove, recorded_result, validate_jobs, worker_pool, Engine,
    EngineError, RayTarget,
};
use crate::cluster::{self, Mode};
use crate::record::{SeedReport, SeedRun};
use crate::run::{execute, ControllerChoice, Run, RunJob, RunRequest, WorldKind};
use crate::world::Scenario;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;
use std::time::Instant;

/// A matrix's jobs and the runs they validated into, in the same order: checked before
/// anything is created or started ([`SeedMatrix::plan`]), run by [`SeedMatrix::run`].
#[derive(Debug, Clone)]
pub struct MatrixPlan {
    jobs: Vec<RunJob>,
    runs: Vec<Run>,
}

/// The traffic seeds, the controllers, and the request every run shares.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedMatrix {
    /// The traffic seeds, in order.
    pub seeds: Vec<u64>,
    /// The controllers, in the order the report shows them.
    pub controllers: Vec<ControllerChoice>,
    /// Everything else of every run; its `scenario` and `controller` are replaced per
    /// cell, its `world` is SUMO's (traffic seeds need SUMO traffic).
    pub base: RunRequest,
}

impl SeedMatrix {
    /// The jobs, seed by seed, each seed under every controller in turn. A base request
    /// with a user's scenario (`sumocfg`) makes its own seed family: seed N is that
    /// scenario under SUMO's seed N; otherwise seed N is the traffic seed `seed:N`.
    pub fn jobs(&self) -> Vec<RunJob> {
        self.seeds
            .iter()
            .flat_map(|&seed| {
                self.controllers.iter().map(move |&controller| RunJob {
                    request: match self.base.sumocfg {
                        Some(_) => RunRequest {
                            seed,
                            controller,
                            world: WorldKind::Sumo,
                            ..self.base.clone()
                        },
                        None => RunRequest {
                            scenario: Some(Scenario::Seeded { seed }.name()),
                            controller,
                            world: WorldKind::Sumo,
                            ..self.base.clone()
                        },
                    },
                    keep_trace: false,
                })
            })
            .collect()
    }

    /// Every job validated, before the first run starts (so a mistake costs nothing).
    pub fn plan(&self) -> Result<MatrixPlan, EngineError> {
        let jobs = self.jobs();
        let runs = validate_jobs(&jobs)
            .map_err(|(_, e)| EngineError::Usage(format!("{}: {}", e.field, e.message)))?;
        Ok(MatrixPlan { jobs, runs })
    }

    /// Run the matrix (`plan`, from [`Self::plan`]) on `engine`; `on_done` is called once per finished run (from the
    /// engine's threads, in completion order), e.g. to show progress. The local engine's
    /// run directories go beneath `run_root`: kept as `run_root/CONTROLLER/seed-N` with
    /// `keep_runs`, else removed after each run.
    pub fn run(
        &self,
        plan: &MatrixPlan,
        engine: &Engine,
        run_root: &Path,
        keep_runs: bool,
        on_done: &(dyn Fn(&SeedRun) + Sync),
    ) -> Result<SeedReport, EngineError> {
        let MatrixPlan { jobs, runs } = plan;
        let mut finished = match engine {
            Engine::Local { workers } => {
                let gathered = Mutex::new(Vec::with_capacity(jobs.len()));
                run_locally(jobs, runs, *workers, run_root, keep_runs, &|run| {
                    on_done(&run);
                    gathered.lock().unwrap_or_else(|p| p.into_inner()).push(run);
                })?;
                gathered.into_inner().unwrap_or_else(|p| p.into_inner())
            }
            Engine::Ray(_) if keep_runs => {
                return Err(EngineError::Usage(
                    "--keep-runs needs --engine local (Ray's runs stay on its nodes)".into(),
                ))
            }
            Engine::Ray(target) => run_on_ray(jobs, target, on_done)?,
        };
        // By seed, then by the controller's name (the order reports have always had).
        finished.sort_by(|a, b| (a.seed, a.controller.name()).cmp(&(b.seed, b.controller.name())));
        Ok(SeedReport::new(
            self.seeds.clone(),
            self.base.duration_s,
            self.base.lane_rule,
            &self.controllers,
            finished,
        ))
    }
}

/// The seed a matrix job runs: N of the traffic seed `seed:N`, or SUMO's seed for a
/// user's scenario.
pub fn traffic_seed(job: &RunJob) -> Result<u64, EngineError> {
    if job.request.sumocfg.is_some() {
        return Ok(job.request.seed);
    }
    let name = job.request.scenario.as_deref().unwrap_or("");
    match Scenario::from_name(name) {
        Ok(Scenario::Seeded { seed }) => Ok(seed),
        _ => Err(EngineError::Usage(format!(
            "a seed-matrix job runs a traffic seed `seed:N`, not `{name}`"
        ))),
    }
}

/// Execute `jobs` (validated into `runs`, in the same order) on a pool of `workers`
/// worker processes; `on_done` once per finished run, from the pool's threads.
pub fn run_locally(
    jobs: &[RunJob],
    runs: &[Run],
    workers: usize,
    run_root: &Path,
    keep_runs: bool,
    on_done: &(dyn Fn(SeedRun) + Sync),
) -> Result<(), EngineError> {
    let seeds = jobs
        .iter()
        .map(traffic_seed)
        .collect::<Result<Vec<u64>, _>>()?;
    let pool = worker_pool(workers, run_root)?;
    let never = AtomicBool::new(false);
    for_each_on_threads(jobs.len().min(runs.len()), workers, |i| {
        let (seed, run) = (seeds[i], &runs[i]);
        let dir = if keep_runs {
            run_root
                .join(run.controller.name())
                .join(format!("seed-{seed}"))
        } else {
            run_root.join(format!("{i}"))
        };
        // A kept run directory keeps SUMO's whole FCD (what `--keep-runs` promises).
        let kept;
        let run = if keep_runs {
            let mut whole = run.clone();
            whole.spec.fcd_export = crate::world::FcdExport::Full;
            kept = whole;
            &kept
        } else {
            run
        };
        let t0 = Instant::now();
        let outcome = execute(run, Some(&pool), &dir, &mut |_| {}, &never);
        // A run that failed at a step keeps its record too.
        keep_or_remove(&dir, recorded_result(&outcome), keep_runs);
        let (summary, error) = match outcome {
            Ok(o) => (Some(o.result.summary), None),
            Err(e) => (None, Some(e.to_string())),
        };
        on_done(SeedRun {
            seed,
            controller: run.controller,
            summary,
            error,
            wall_s: t0.elapsed().as_secs_f64(),
        });
    });
    Ok(())
}

/// Run `jobs` on the cluster: the driver `ray/lcsim_ray.py` in matrix mode, one Ray task
/// per `runs_per_task` jobs, each `lcsim batch` on some node; the driver streams each
/// finished run back as a JSON line. This side refuses a run it did not ask for or gets
/// twice, and fails when one is missing. One `SeedRun` per job, in no particular order.
///
/// Cancelling: lcsim holds the driver's stdin; when lcsim ends (Ctrl-C, SIGTERM) it
/// closes and the driver cancels the cluster's tasks. Nothing is written to disk for the
/// driver, so a killed lcsim leaves nothing behind.
fn run_on_ray(
    jobs: &[RunJob],
    target: &RayTarget,
    on_done: &(dyn Fn(&SeedRun) + Sync),
) -> Result<Vec<SeedRun>, EngineError> {
    let cluster_error = |e: cluster::ClusterError| match e {
        cluster::ClusterError::Setup(m) => EngineError::Usage(format!("--engine ray: {m}")),
        cluster::ClusterError::Io(m) => EngineError::Internal(m),
    };
    let tasks: Vec<&[RunJob]> = jobs.chunks(target.runs_per_task.max(1)).collect();
    let spec = serde_json::json!({
        "lcsim": cluster::node_binary().map_err(cluster_error)?,
        "workers": target.workers,
        "ship": cluster::ship_binary(),
        "tasks": tasks,
    });
    let cluster::Driver {
        mut child,
        stdin,
        stdout,
    } = cluster::start(&target.address, Mode::Matrix, &spec).map_err(cluster_error)?;

    // Each job's key, and whether its run has arrived.
    let mut expected: HashMap<(u64, ControllerChoice), bool> = HashMap::new();
    for job in jobs {
        let key = (traffic_seed(job)?, job.request.controller);
        expected.insert(key, false);
    }
    let mut runs = Vec::with_capacity(jobs.len());
    let mut problem = None;
    for line in BufReader::new(stdout).lines() {
        let line =
            line.map_err(|e| EngineError::Internal(format!("reading the Ray driver: {e}")))?;
        let run: SeedRun = match serde_json::from_str(&line) {
            Ok(run) => run,
            Err(e) => {
                problem.get_or_insert(format!("the Ray driver sent `{line}`: {e}"));
                continue;
            }
        };
        match expected.get_mut(&(run.seed, run.controller)) {
            Some(seen @ false) => *seen = true,
            // The driver deduplicates; a second copy here would count a run twice.
            Some(true) => {
                problem.get_or_insert(format!(
                    "seed {} under {} came back twice",
                    run.seed, run.controller
                ));
                continue;
            }
            None => {
                problem.get_or_insert(format!(
                    "seed {} under {} was not asked for",
                    run.seed, run.controller
                ));
                continue;
            }
        }
        on_done(&run);
        runs.push(run);
    }
    drop(stdin);
    let status = child
        .wait()
        .map_err(|e| EngineError::Internal(format!("waiting for the Ray driver: {e}")))?;
    match status.code() {
        Some(0) => {}
        code => {
            return Err(match cluster::exit_reason(code, &target.address) {
                Some(reason) => EngineError::Usage(format!("--engine ray: {reason}")),
                None => EngineError::Internal(format!(
                    "the Ray driver failed ({status}) after {} of {} runs",
                    runs.len(),
                    jobs.len()
                )),
            })
        }
    }
    if let Some(problem) = problem {
        return Err(EngineError::Internal(problem));
    }
    if runs.len() != jobs.len() {
        return Err(EngineError::Internal(format!(
            "the Ray cluster returned {} of {} runs",
            runs.len(),
            jobs.len()
        )));
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pilot::LaneRule;
    use crate::run::AggressivenessChoice;
    use crate::server::api::SweepRequest;
    use serde_json::{json, Value};

    /// A single run with every field away from its default. Written without `..`, so a
    /// new field of `RunRequest` does not compile here until it is given a value.
    fn single_run() -> RunRequest {
        RunRequest {
            scenario: Some("seed:12".into()),
            // A sweep's and a matrix's runs name their scenario; they carry no files.
            net: None,
            routes: None,
            sumocfg: None,
            ego: None,
            egos: vec!["ego2".into()],
            penetration: 0.3,
            fleet_aggressiveness: Some(crate::world::FleetAggressiveness::Beta {
                alpha: 2.0,
                beta: 5.0,
            }),
            threads: 2,
            fleet_summaries_only: true,
            random_departures: vec!["main".into()],
            world: WorldKind::Sumo,
            controller: ControllerChoice::ApfMpc,
            aggressiveness: AggressivenessChoice::Fixed(0.3),
            lane_rule: LaneRule::Free,
            seed: 7,
            duration_s: 12.5,
            params: Some(json!({"mpc": {"horizon": 12}})),
        }
    }

    /// The fields a sweep lists (one value per run) or a matrix varies, and those that
    /// only a single run can carry.
    const LISTED: [(&str, &str); 5] = [
        ("scenario", "scenarios"),
        ("controller", "controllers"),
        ("aggressiveness", "aggressiveness"),
        ("seed", "seeds"),
        ("penetration", "penetrations"),
    ];
    const FILES: [&str; 4] = ["net", "routes", "sumocfg", "ego"];

    #[test]
    fn every_setting_of_a_single_run_reaches_the_sweep_and_the_matrix_runs() {
        let single = single_run();
        let fields = serde_json::to_value(&single).unwrap();
        let defaults = serde_json::to_value(RunRequest::default()).unwrap();
        let fields = fields.as_object().unwrap();
        for (key, value) in fields {
            // The world's default is SUMO, the only world a matrix runs; the sweep is
            // checked under both worlds below.
            if !FILES.contains(&key.as_str()) && key != "world" {
                assert_ne!(
                    value, &defaults[key],
                    "give `{key}` a value other than its default in single_run()"
                );
            }
        }

        // The sweep: every field copied under its own name (deny_unknown_fields refuses
        // one the sweep does not have), the listed ones as one-element lists.
        for world in [WorldKind::Kinematic, WorldKind::Sumo] {
            let single = RunRequest {
                world,
                ..single.clone()
            };
            let mut sweep = serde_json::Map::new();
            for (key, value) in serde_json::to_value(&single).unwrap().as_object().unwrap() {
                if FILES.contains(&key.as_str()) {
                    continue;
                }
                match LISTED.iter().find(|(single, _)| single == key) {
                    Some((_, list)) => sweep.insert(list.to_string(), json!([value])),
                    None => sweep.insert(key.clone(), value.clone()),
                };
            }
            let sweep: SweepRequest = serde_json::from_value(Value::Object(sweep))
                .unwrap_or_else(|e| panic!("a setting of a single run is not a sweep's: {e}"));
            let runs = sweep.expand().unwrap();
            assert_eq!(runs, vec![single], "a sweep's run lost a setting");
        }

        // The matrix: the base request with the seed's scenario and the cell's controller.
        let matrix = SeedMatrix {
            seeds: vec![12],
            controllers: vec![ControllerChoice::ApfMpc],
            base: RunRequest {
                scenario: None,
                controller: ControllerChoice::default(),
                ..single.clone()
            },
        };
        let jobs = matrix.jobs();
        assert_eq!(jobs.len(), 1);
        assert_eq!(jobs[0].request, single, "a matrix run lost a setting");
        assert_eq!(traffic_seed(&jobs[0]), Ok(12));
        // And a job travels to a node and back unchanged.
        let shipped: RunJob =
            serde_json::from_str(&serde_json::to_string(&jobs[0]).unwrap()).unwrap();
        assert_eq!(shipped, jobs[0]);
    }
}
