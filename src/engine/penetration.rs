//! A penetration study: the same traffic seeds of one SUMO scenario with a growing share
//! of its vehicles driven by lcsim, and with SUMO's own models (LC2013, SL2015) driving
//! everyone, gathered into one [`PenetrationReport`] of traffic measures. Its runs go
//! through the one-run seam of [`super::sweep::run_jobs`], so the local pool and a Ray
//! cluster execute them alike.

use super::sweep::run_jobs;
use super::{validate_jobs, Engine, EngineError};
use crate::record::penetration::{PenetrationReport, PenetrationRun};
use crate::run::{ControllerChoice, RunJob, RunRequest, WorldKind};
use std::path::Path;
use std::sync::Mutex;
use std::time::SystemTime;

/// SUMO's own models, the rows where lcsim drives nobody.
pub const SUMO_MODELS: [ControllerChoice; 2] =
    [ControllerChoice::Sumo, ControllerChoice::SumoSl2015];

/// The seeds, the shares, lcsim's controllers and the request every run shares (a
/// scenario of its own, `sumocfg`, with its ego).
#[derive(Debug, Clone, PartialEq)]
pub struct PenetrationStudy {
    /// The seeds (SUMO's seed of the scenario, and the draw of who is driven), in order.
    pub seeds: Vec<u64>,
    /// The shares of the other vehicles lcsim drives, each in [0, 1].
    pub shares: Vec<f64>,
    /// lcsim's controllers (SUMO's models are the study's own 0 % rows).
    pub controllers: Vec<ControllerChoice>,
    /// Everything else of every run; its `seed`, `controller` and `penetration` are set
    /// per run.
    pub base: RunRequest,
}

impl PenetrationStudy {
    /// Every run: per seed, SUMO's models at 0 %, then each of lcsim's controllers at
    /// each share (at 0 % it drives the scenario's ego alone).
    pub fn jobs(&self) -> Vec<RunJob> {
        let mut jobs = Vec::new();
        for &seed in &self.seeds {
            let job = |controller, penetration| RunJob {
                request: RunRequest {
                    seed,
                    controller,
                    penetration,
                    world: WorldKind::Sumo,
                    ..self.base.clone()
                },
                keep_trace: false,
            };
            if self.shares.contains(&0.0) {
                jobs.extend(SUMO_MODELS.iter().map(|&m| job(m, 0.0)));
            }
            for &controller in &self.controllers {
                jobs.extend(self.shares.iter().map(|&share| job(controller, share)));
            }
        }
        jobs
    }

    /// Check the study, run it on `engine` (the local run files beneath `scratch`), and
    /// gather its report; `on_done` once per finished run, from the engine's threads.
    pub fn run(
        &self,
        engine: &Engine,
        scratch: &Path,
        scenario_name: &str,
        on_done: &(dyn Fn(&PenetrationRun) + Sync),
    ) -> Result<PenetrationReport, EngineError> {
        if self.controllers.iter().any(|c| c.is_sumo()) || self.controllers.is_empty() {
            return Err(EngineError::Usage(
                "a penetration study compares lcsim's controllers (cdt-apf-mpc, apf-mpc) with \
                 SUMO's LC2013 and SL2015, which are its own 0 % rows: give --controllers \
                 without sumo or sumo-sl2015"
                    .into(),
            ));
        }
        if self.base.sumocfg.is_none() {
            return Err(EngineError::Usage(
                "a penetration study runs a SUMO scenario of its own (`sumocfg`)".into(),
            ));
        }
        let jobs = self.jobs();
        let runs = validate_jobs(&jobs)
            .map_err(|(_, e)| EngineError::Usage(format!("{}: {}", e.field, e.message)))?;
        let gathered = Mutex::new(Vec::with_capacity(jobs.len()));
        run_jobs(engine, &jobs, &runs, scratch, &|i, started, outcome| {
            let request = &jobs[i].request;
            let wall_s = SystemTime::now()
                .duration_since(started)
                .map_or(0.0, |d| d.as_secs_f64());
            let (traffic, error) = match outcome {
                Ok(o) => {
                    let missing =
                        o.result.traffic.is_none().then(|| {
                            "the run left no traffic measures (no FCD output)".to_string()
                        });
                    (o.result.traffic, missing)
                }
                Err(e) => (None, Some(e.to_string())),
            };
            let run = PenetrationRun {
                seed: request.seed,
                controller: request.controller,
                share: request.penetration,
                traffic,
                error,
                wall_s,
            };
            on_done(&run);
            gathered.lock().unwrap_or_else(|p| p.into_inner()).push(run);
        })?;
        Ok(PenetrationReport::new(
            self.seeds.clone(),
            self.base.duration_s,
            scenario_name.to_string(),
            gathered.into_inner().unwrap_or_else(|p| p.into_inner()),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_seed_runs_sumos_models_at_zero_and_lcsim_at_every_share() {
        let study = PenetrationStudy {
            seeds: vec![3, 4],
            shares: vec![0.0, 0.5],
            controllers: vec![ControllerChoice::CdtApfMpc],
            base: RunRequest {
                duration_s: 7.0,
                ..RunRequest::default()
            },
        };
        let cells: Vec<(u64, ControllerChoice, f64, f64)> = study
            .jobs()
            .iter()
            .map(|j| {
                let r = &j.request;
                (r.seed, r.controller, r.penetration, r.duration_s)
            })
            .collect();
        use ControllerChoice::*;
        assert_eq!(
            cells,
            vec![
                (3, Sumo, 0.0, 7.0),
                (3, SumoSl2015, 0.0, 7.0),
                (3, CdtApfMpc, 0.0, 7.0),
                (3, CdtApfMpc, 0.5, 7.0),
                (4, Sumo, 0.0, 7.0),
                (4, SumoSl2015, 0.0, 7.0),
                (4, CdtApfMpc, 0.0, 7.0),
                (4, CdtApfMpc, 0.5, 7.0),
            ]
        );
    }
}
