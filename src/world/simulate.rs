//! The simulation loop: the one place where a world, a driver and the record meet.

use super::drivers::{DriverStep, EgoDriver};
use super::{EgoCommand, Snapshot, World};
use crate::geometry::wrap_angle;
use crate::motion::{EgoState, Input};
use crate::params::Params;
use crate::record::{CorridorSample, EgoSample, EndReason, FieldSample, TraceStep};
use crate::road::RoadLayout;
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::time::Instant;

/// A finished loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Outcome {
    /// One record per step.
    pub trace: Vec<TraceStep>,
    /// Why the loop ended.
    pub end: EndReason,
    /// Every collision the world reported (all vehicles), in time order: one entry per step
    /// and pair for as long as two vehicles overlap.
    pub collisions: Vec<super::Collision>,
    /// Largest sync error over the run (m; 0 when the ego was never commanded).
    pub max_sync_error: f64,
    /// Steps whose sync error exceeded `cosim.sync_tolerance`.
    pub sync_violations: u64,
    /// The road the run drove on: frame, lane layout and lane shapes (network coordinates).
    #[serde(default)]
    pub road: Option<RoadLayout>,
}

/// Why the loop stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LoopError<E: std::error::Error> {
    /// The world failed (SUMO refused a file, crashed, ...).
    #[error(transparent)]
    World(E),
    /// The driver failed or commanded something unusable.
    #[error("at t = {t:.2} s the driver failed: {reason}")]
    Driver {
        /// Simulation time of the step (s).
        t: f64,
        /// What went wrong.
        reason: String,
    },
    /// The caller stopped the run (`on_step` returned `Break`).
    #[error("stopped by the caller")]
    Stopped,
}

/// Closes its world when dropped: whatever way the loop ends, SUMO writes its outputs.
struct Closing<'w, W: World>(&'w mut W);

impl<W: World> Drop for Closing<'_, W> {
    fn drop(&mut self) {
        self.0.close();
    }
}

/// Run `driver` in `world` for `duration` seconds of simulated time (steps of
/// `cosim.step_length`). `on_step` sees every record and its 0-based step index as it is
/// made, and may stop the run. The world is closed whatever the outcome.
pub fn simulate<W: World>(
    world: &mut W,
    driver: &mut dyn EgoDriver,
    params: &Params,
    duration: f64,
    on_step: &mut dyn FnMut(&TraceStep, usize) -> ControlFlow<()>,
) -> Result<Outcome, LoopError<W::Error>> {
    let world = Closing(world);
    let dt = params.cosim.step_length;
    let steps = crate::record::Progress::total_steps(duration, dt);
    let mut current = world.0.start().map_err(LoopError::World)?;
    let mut outcome = Outcome {
        // Grown as the run goes: a run the ego leaves early never holds the full reservation.
        trace: Vec::with_capacity(steps.min(4096)),
        end: EndReason::Duration,
        collisions: Vec::new(),
        max_sync_error: 0.0,
        sync_violations: 0,
        road: Some(current.road.as_ref().clone()),
    };
    let mut previous_psi: Option<f64> = None;
    for index in 0..steps {
        let started = Instant::now();
        let step = driver
            .step(&current, dt)
            .map_err(|reason| LoopError::Driver {
                t: current.t,
                reason,
            })?;
        let step_time_us = started.elapsed().as_secs_f64() * 1e6;
        check_command(&step.command, current.t)?;
        let next = world.0.step(&step.command).map_err(LoopError::World)?;

        // The triangulation every `trace_every` steps, and at each change of the decision
        // (so the instant a lane change starts always has its triangles, as Fig. 8 draws).
        let decision = |d: Option<&crate::decision::DecisionOutput>| d.map(|d| d.decision);
        let changed = decision(step.pilot.as_ref().map(|p| &p.decision))
            != decision(outcome.trace.last().and_then(|s| s.decision.as_ref()));
        let full = index % params.corridor.trace_every.max(1) == 0 || changed;
        let mut record = record(&current, &step, step_time_us, dt, previous_psi, full);
        previous_psi = Some(current.ego.psi);
        if let Some(next) = &next {
            if let EgoCommand::Pose { x, y, psi, .. } = step.command {
                let error = (next.ego.x - x).hypot(next.ego.y - y);
                record.sync_error_m = Some(error);
                record.sync_yaw_error_rad = Some(wrap_angle(next.ego.psi - psi).abs());
                outcome.max_sync_error = outcome.max_sync_error.max(error);
                if error > params.cosim.sync_tolerance {
                    outcome.sync_violations += 1;
                }
            }
            record.collisions = next
                .collisions
                .iter()
                .filter_map(|c| c.partner_of(&current.ego.id).map(str::to_string))
                .collect();
            outcome.collisions.extend(next.collisions.iter().cloned());
        }
        let flow = on_step(&record, index);
        outcome.trace.push(record);
        match next {
            None => {
                outcome.end = EndReason::EgoLeft;
                break;
            }
            Some(_) if flow.is_break() => return Err(LoopError::Stopped),
            Some(next) => current = next,
        }
    }
    Ok(outcome)
}

fn check_command<E: std::error::Error>(command: &EgoCommand, t: f64) -> Result<(), LoopError<E>> {
    match *command {
        EgoCommand::Pose { x, y, psi, speed }
            if ![x, y, psi, speed].iter().all(|v| v.is_finite()) || speed < 0.0 =>
        {
            Err(LoopError::Driver {
                t,
                reason: format!(
                    "it commanded an invalid pose (x {x}, y {y}, psi {psi}, speed {speed})"
                ),
            })
        }
        _ => Ok(()),
    }
}

/// The record of one step, taken at the state the driver was handed.
fn record(
    state: &Snapshot,
    step: &DriverStep,
    step_time_us: f64,
    dt: f64,
    previous_psi: Option<f64>,
    full_corridor: bool,
) -> TraceStep {
    let e = &state.ego;
    // Drivers that own the ego's dynamics report their model state; for the others the
    // world's pose is the state (no lateral slip; yaw rate from the heading's difference).
    let (model, input) = step.model.unwrap_or_else(|| {
        let r = previous_psi.map_or(0.0, |p| wrap_angle(e.psi - p) / dt);
        (
            EgoState {
                x: e.x,
                y: e.y,
                psi: e.psi,
                vx: e.speed,
                vy: 0.0,
                r,
            },
            Input::default(),
        )
    });
    let road = state.road.to_road(model.x, model.y, model.psi);
    let ego = EgoSample {
        lane: state.road.lane_of(road.s, road.d),
        road,
        state: model,
        input,
        length: e.length,
        width: e.width,
    };
    let pilot = step.pilot.as_ref();
    TraceStep {
        t: state.t,
        ego,
        others: state.others.clone(),
        decision: pilot.map(|p| p.decision.clone()),
        preceding: pilot.and_then(|p| p.preceding.clone()),
        leader: pilot.and_then(|p| p.leader.clone()),
        follower: pilot.and_then(|p| p.follower.clone()),
        lane_choice: pilot.and_then(|p| p.lane_choice.clone()),
        corridor: pilot
            .and_then(|p| p.control.corridor.as_ref())
            .map(|c| CorridorSample {
                x: c.samples.iter().map(|s| s.x).collect(),
                lower: c.samples.iter().map(|s| s.y_low).collect(),
                upper: c.samples.iter().map(|s| s.y_up).collect(),
                bound: Some(c.bound),
                channel_refused: c.channel_refused.clone(),
                triangles: if full_corridor {
                    c.triangles.clone()
                } else {
                    Vec::new()
                },
                mesh: if full_corridor {
                    c.mesh.clone()
                } else {
                    Vec::new()
                },
            }),
        plan: pilot
            .map(|p| p.control.predicted.iter().map(|s| [s.x, s.y]).collect())
            .unwrap_or_default(),
        field: pilot.and_then(|p| p.control.field).map(|f| FieldSample {
            value: f.p,
            force_x: -f.dx,
            force_y: -f.dy,
        }),
        controller_fallback: pilot
            .and_then(|p| p.control.fallback.as_ref())
            .map(|f| format!("{f:?}")),
        step_time_us,
        sync_error_m: None,
        sync_yaw_error_rad: None,
        sumo_lane: state.sumo_lane.clone(),
        collisions: Vec::new(),
    }
}
