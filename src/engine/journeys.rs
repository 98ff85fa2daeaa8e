//! The journey seeds of every family (`seed:merge:N`, `seed:exit:N`, `seed:through:N`, on
//! the shipped OSM motorway) under lcsim's controller and under SUMO's own LC2013, on the
//! local worker pool: one [`JourneyFigures`] per family and controller, what `lcsim
//! journeys` tabulates.

use super::{
    for_each_on_threads, keep_or_remove, recorded_result, validate_jobs, worker_pool, EngineError,
};
use crate::record::ControllerChoice;
use crate::run::{execute, RunJob, RunRequest, WorldKind};
use crate::world::journeys::{JourneyFamily, JourneyFigures};
use crate::world::Scenario;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

/// The controllers compared: lcsim's and SUMO's LC2013 (the reference).
pub const JOURNEY_CONTROLLERS: [ControllerChoice; 2] =
    [ControllerChoice::CdtApfMpc, ControllerChoice::Sumo];

/// Every family's journeys of `seeds` under both controllers, on `workers` worker
/// processes writing beneath `root`; each run's `result.json` kept under
/// `root/FAMILY/CONTROLLER/seed-N` with `keep_results`, else its directory removed.
/// `on_done` once per finished run. The figures, family by family, lcsim's first.
pub fn run_journeys(
    seeds: &[u64],
    workers: usize,
    root: &Path,
    keep_results: bool,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<JourneyFigures>, EngineError> {
    let (mut cells, mut jobs) = (Vec::new(), Vec::new());
    for family in JourneyFamily::ALL {
        for controller in JOURNEY_CONTROLLERS {
            for &seed in seeds {
                jobs.push(RunJob {
                    request: RunRequest {
                        scenario: Some(Scenario::Journey { family, seed }.name()),
                        world: WorldKind::Sumo,
                        controller,
                        duration_s: family.duration_s(),
                        ..RunRequest::default()
                    },
                    keep_trace: true,
                });
                cells.push((family, controller, seed));
            }
        }
    }
    let runs = validate_jobs(&jobs)
        .map_err(|(_, e)| EngineError::Usage(format!("{}: {}", e.field, e.message)))?;
    let pool = worker_pool(workers, root)?;
    let figures: Vec<Mutex<JourneyFigures>> = JourneyFamily::ALL
        .iter()
        .flat_map(|&f| JOURNEY_CONTROLLERS.map(|c| Mutex::new(JourneyFigures::new(f, c))))
        .collect();
    let errors = Mutex::new(Vec::<String>::new());
    let never = AtomicBool::new(false);
    for_each_on_threads(cells.len(), workers, |i| {
        let (family, controller, seed) = &cells[i];
        let dir = root
            .join(family.name())
            .join(controller.name())
            .join(format!("seed-{seed}"));
        let outcome = execute(&runs[i], Some(&pool), &dir, &mut |_| {}, &never);
        let result = recorded_result(&outcome);
        if let (None, Err(e)) = (result, &outcome) {
            let mut errors = errors.lock().unwrap_or_else(|p| p.into_inner());
            errors.push(format!("{}:{seed} ({controller}): {e}", family.name()));
        }
        if let Some(r) = result {
            // The cells are family-major, controller-minor, as `figures` is.
            let k = i / seeds.len().max(1);
            figures[k]
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .add(*seed, &r.trace, r.end);
            keep_or_remove(&dir, Some(r), keep_results);
        }
        on_done();
    });
    let errors = errors.into_inner().unwrap_or_else(|p| p.into_inner());
    if !errors.is_empty() {
        return Err(EngineError::Internal(format!(
            "{} runs did not run: {}",
            errors.len(),
            errors.join("; ")
        )));
    }
    Ok(figures
        .into_iter()
        .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
        .collect())
}
