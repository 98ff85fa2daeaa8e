//! The simulation loop: the one place where a world, a driver and the record meet.

use super::drivers::{DriverError, DriverStep, EgoDriver};
use super::{EgoCommand, Snapshot, World};
use crate::geometry::wrap_angle;
use crate::motion::{EgoState, Input};
use crate::params::Params;
use crate::record::{
    CommandedPose, CorridorSample, EgoSample, EndReason, FailedPart, FieldSample, StepFailure,
    TraceStep,
};
use crate::road::RoadLayout;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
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
    /// When the ego arrived at the end of its route (s), if it did.
    #[serde(default)]
    pub t_arrived: Option<f64>,
    /// What failed, at which step and where, when the run failed after its start (the
    /// trace holds every step up to and including the one that failed).
    #[serde(default)]
    pub failure: Option<StepFailure>,
    /// The world's time when the run's clock started (s; SUMO's time at the ego's
    /// departure, after the warm-up), where the world has its own clock.
    #[serde(default)]
    pub takeover_time: Option<f64>,
    /// The other egos lcsim drove (the fleet), in the order they were taken over.
    #[serde(default)]
    pub fleet: Vec<FleetOutcome>,
    /// Where the run's wall time went, by stage.
    pub times: crate::record::StageTimes,
}

/// One fleet ego's part of a run: its own record from its departure.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FleetOutcome {
    /// Its vehicle id.
    pub id: String,
    /// Who drove it (`cdt-apf-mpc`, `apf-mpc`, `sumo`, ...).
    #[serde(default)]
    pub driver: String,
    /// The rho_e it drove with, when fixed (by its files' `lcsim.rho_e`, the fleet's
    /// distribution, or the run's `aggressiveness`); None: its own estimate.
    #[serde(default)]
    pub fixed_rho_e: Option<f64>,
    /// The lane rule it drove by (the pilot's only).
    #[serde(default)]
    pub lane_rule: Option<crate::pilot::LaneRule>,
    /// One record per step it was driven, from its takeover.
    pub trace: Vec<TraceStep>,
    /// Why its record ended: the run's duration, its arrival, or its driver's failure.
    pub end: EndReason,
    /// When it arrived at its route's end (s), if it did.
    pub t_arrived: Option<f64>,
    /// What its driver refused, when it failed (the run goes on without it).
    pub failure: Option<String>,
    /// Its summary, made where the trace was recorded when the trace is not kept
    /// (`RunSpec::fleet_summaries_only`); None: summarise `trace`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub summary: Option<crate::record::Summary>,
}

impl FleetOutcome {
    /// Its summary: the one made with its trace, or its trace's.
    pub fn summarised(&self) -> crate::record::Summary {
        self.summary.clone().unwrap_or_else(|| {
            let mut summary = crate::record::summarise(&self.trace);
            summary.t_arrived = self.t_arrived;
            summary.end = Some(self.end);
            summary
        })
    }

    /// Keep its summary only, its trace dropped.
    pub fn into_summary_only(mut self) -> FleetOutcome {
        self.summary = Some(self.summarised());
        self.trace = Vec::new();
        self
    }
}

/// A fleet ego as the loop drives it.
struct FleetEgo {
    driver: Box<dyn EgoDriver>,
    outcome: FleetOutcome,
    previous_psi: Option<f64>,
    /// Whether the loop still drives it (not arrived, not failed).
    driven: bool,
    /// The step its last record was made at.
    recorded_at: Option<usize>,
    /// This step's view of the world, while its driver is to decide on it.
    view: Option<Snapshot>,
    /// This step's decision (or refusal) and its wall time (us).
    decided: Option<(Result<DriverStep, DriverError>, f64)>,
}

/// The run ends as arrived once the ego's front bumper would pass within this distance of
/// its route's end in the next step (m): SUMO removes a vehicle whose front reaches the
/// end of its last edge, and a pose placed beyond that end is on no lane.
const ARRIVAL_MARGIN_M: f64 = 0.5;

/// Why the loop produced no outcome. A failure after the start is not an error of the
/// loop: the outcome ends as [`EndReason::Failed`] and keeps its trace.
#[derive(Debug, thiserror::Error)]
pub enum LoopError<E: std::error::Error> {
    /// The world did not start (SUMO refused a file, the ego never departed, ...).
    #[error(transparent)]
    World(E),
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
///
/// The run ends when the duration is simulated, when the ego arrives at its route's end
/// (the world removed it, or it is about to pass the road's last metre), or when the
/// driver or the world fails at a step: then the outcome records the failure and keeps
/// the trace up to it.
pub fn simulate<W: World>(
    world: &mut W,
    driver: &mut dyn EgoDriver,
    params: &Params,
    duration: f64,
    on_step: &mut dyn FnMut(&TraceStep, usize) -> ControlFlow<()>,
) -> Result<Outcome, LoopError<W::Error>> {
    simulate_fleet(world, driver, &|_, _| None, 1, params, duration, on_step)
}

/// [`simulate`] with a fleet: every other ego the world reports ([`World::fleet`]) gets
/// its own driver from `fleet_driver` (given its id and what the scenario says of its
/// driver) when it first appears and its own record ([`Outcome::fleet`]); each step the
/// fleet's drivers see the state the ego's driver sees, and their commands go to the world
/// with the ego's, in the order the world lists the fleet. A fleet ego about to arrive is
/// left to the world; one whose driver fails is left to the world from then on, its record
/// ending with the failure.
///
/// The drivers of one step (the ego's and the fleet's) decide on up to `threads` threads
/// (0: one per core; 1: this thread alone). Each driver sees only its own view and state,
/// and the records and commands are gathered in the world's order, so the outcome does not
/// depend on `threads` (only the recorded wall times do).
#[allow(clippy::too_many_arguments)]
pub fn simulate_fleet<W: World>(
    world: &mut W,
    driver: &mut dyn EgoDriver,
    fleet_driver: &FleetDriverFactory<'_>,
    threads: usize,
    params: &Params,
    duration: f64,
    on_step: &mut dyn FnMut(&TraceStep, usize) -> ControlFlow<()>,
) -> Result<Outcome, LoopError<W::Error>> {
    let world = Closing(world);
    let dt = params.cosim.step_length;
    let mut steps = crate::record::Progress::total_steps(duration, dt);
    let started = Instant::now();
    let mut current = world.0.start().map_err(LoopError::World)?;
    let mut times = crate::record::StageTimes {
        start_s: started.elapsed().as_secs_f64(),
        ..Default::default()
    };
    if let Some(left) = world.0.time_left() {
        steps = steps.min(crate::record::Progress::total_steps(left.max(0.0), dt));
    }
    let mut outcome = Outcome {
        // Grown as the run goes: a run the ego leaves early never holds the full reservation.
        trace: Vec::with_capacity(steps.min(4096)),
        end: EndReason::Duration,
        collisions: Vec::new(),
        max_sync_error: 0.0,
        sync_violations: 0,
        road: Some(current.road.as_ref().clone()),
        t_arrived: None,
        failure: None,
        takeover_time: world.0.takeover_time(),
        fleet: Vec::new(),
        times: Default::default(),
    };
    let mut fleet: Vec<FleetEgo> = Vec::new();
    // Each fleet ego's place in `fleet`, by id: hundreds of egos are found each step.
    let mut fleet_index: HashMap<String, usize> = HashMap::new();
    // Built when the first fleet ego joins: a run without a fleet starts no thread.
    let mut pool: Option<rayon::ThreadPool> = None;
    let mut previous_psi: Option<f64> = None;
    // Whether `on_step` stopped the run; every other end (duration, arrival, a failure
    // recorded in `outcome`) leaves the block with false and gathers the fleet below.
    let stopped = 'run: {
        for index in 0..steps {
            if about_to_arrive(&current, dt) {
                outcome.end = EndReason::Arrived;
                outcome.t_arrived = Some(current.t);
                break;
            }
            let step_started = Instant::now();
            let order = take_fleet_views(
                world.0.fleet(),
                (&mut fleet, &mut fleet_index),
                fleet_driver,
                params,
                dt,
            );
            let mut decide_ego = || {
                let started = Instant::now();
                let step = driver.step(&current, dt);
                (step, started.elapsed().as_secs_f64() * 1e6)
            };
            let (ego_step, step_time_us) = if order.is_empty() || threads == 1 {
                decide_fleet(&mut fleet, dt, false);
                decide_ego()
            } else {
                if pool.is_none() {
                    pool = Some(
                        rayon::ThreadPoolBuilder::new()
                            .num_threads(threads)
                            .thread_name(|k| format!("lcsim-fleet-{k}"))
                            .build()
                            .expect("a thread pool for the fleet's drivers"),
                    );
                }
                let pool = pool.as_ref().expect("built above");
                pool.install(|| rayon::join(decide_ego, || decide_fleet(&mut fleet, dt, true)).0)
            };
            times.drivers_s += step_started.elapsed().as_secs_f64();
            let commands = record_fleet(&order, &mut fleet, params, index, dt);
            world.0.command_fleet(commands);
            let step = match ego_step {
                Ok(step) => step,
                Err(reason) => {
                    outcome.fail(
                        FailedPart::Driver,
                        reason.to_string(),
                        index,
                        &current,
                        None,
                    );
                    break 'run false;
                }
            };
            if let Err(reason) = check_command(&step.command) {
                outcome.fail(
                    FailedPart::Driver,
                    reason.to_string(),
                    index,
                    &current,
                    Some(step.command),
                );
                break 'run false;
            }
            let world_started = Instant::now();
            let stepped = world.0.step(&step.command);
            times.world_s += world_started.elapsed().as_secs_f64();
            times.steps += 1;
            let next = match stepped {
                Ok(next) => next,
                Err(e) => {
                    // The step's decision is kept: it is what led to the failure.
                    let full = true;
                    let record = record(&current, &step, step_time_us, dt, previous_psi, full);
                    outcome.trace.push(record);
                    let command = Some(step.command);
                    outcome.fail(FailedPart::World, e.to_string(), index, &current, command);
                    break 'run false;
                }
            };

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
                // The fleet's records of this step get the collisions the step led to, too.
                for f in fleet.iter_mut().filter(|f| f.recorded_at == Some(index)) {
                    if let Some(last) = f.outcome.trace.last_mut() {
                        last.collisions = next
                            .collisions
                            .iter()
                            .filter_map(|c| c.partner_of(&f.outcome.id).map(str::to_string))
                            .collect();
                    }
                }
            }
            let flow = on_step(&record, index);
            outcome.trace.push(record);
            match next {
                None => {
                    outcome.end = EndReason::Arrived;
                    outcome.t_arrived = Some(current.t + dt);
                    break;
                }
                Some(_) if flow.is_break() => break 'run true,
                Some(next) => current = next,
            }
        }
        false
    };
    if stopped {
        return Err(LoopError::Stopped);
    }
    outcome.fleet = fleet.into_iter().map(|f| f.outcome).collect();
    outcome.times = times.finished(started);
    Ok(outcome)
}

/// Makes a fleet ego's driver spec, given its id and what its scenario says of its
/// driver; None leaves the ego to the world.
pub type FleetDriverFactory<'a> =
    dyn Fn(&str, &super::FleetMarks) -> Option<super::DriverSpec> + 'a;

/// Hand each fleet ego of `views` its view of this step (new ones get a driver from
/// `fleet_driver`, and their place in `index`; one about to arrive is left to the world).
/// Returns the fleet's indices of those to decide, in the world's order.
fn take_fleet_views(
    views: Vec<super::FleetView>,
    (fleet, index): (&mut Vec<FleetEgo>, &mut HashMap<String, usize>),
    fleet_driver: &FleetDriverFactory<'_>,
    params: &Params,
    dt: f64,
) -> Vec<usize> {
    let mut order = Vec::with_capacity(views.len());
    for super::FleetView {
        snapshot: view,
        marks,
    } in views
    {
        let id = &view.ego.id;
        let at = match index.get(id) {
            Some(&at) => at,
            None => {
                let Some(spec) = fleet_driver(id, &marks) else {
                    continue;
                };
                fleet.push(FleetEgo {
                    driver: spec.build(params),
                    outcome: FleetOutcome {
                        id: id.clone(),
                        driver: spec.name(),
                        fixed_rho_e: spec.fixed_rho(),
                        lane_rule: spec.lane_rule(),
                        trace: Vec::new(),
                        end: EndReason::Duration,
                        t_arrived: None,
                        failure: None,
                        summary: None,
                    },
                    previous_psi: None,
                    driven: true,
                    recorded_at: None,
                    view: None,
                    decided: None,
                });
                index.insert(id.clone(), fleet.len() - 1);
                fleet.len() - 1
            }
        };
        let ego = &mut fleet[at];
        if !ego.driven {
            continue;
        }
        if about_to_arrive(&view, dt) {
            ego.driven = false;
            ego.outcome.end = EndReason::Arrived;
            ego.outcome.t_arrived = Some(view.t);
            continue;
        }
        ego.view = Some(view);
        order.push(at);
    }
    order
}

/// Every fleet ego with a view decides on it: on the current thread pool's threads when
/// `parallel`, else one after the other.
fn decide_fleet(fleet: &mut [FleetEgo], dt: f64, parallel: bool) {
    use rayon::prelude::*;
    let decide = |ego: &mut FleetEgo| {
        if let Some(view) = &ego.view {
            let started = Instant::now();
            let step = ego
                .driver
                .step(view, dt)
                .and_then(|s| check_command(&s.command).map(|_| s));
            ego.decided = Some((step, started.elapsed().as_secs_f64() * 1e6));
        }
    };
    if parallel {
        // One task per ego: a step's MPC solves take milliseconds, far above a task's cost.
        fleet.par_iter_mut().with_max_len(1).for_each(decide);
    } else {
        fleet.iter_mut().for_each(decide);
    }
}

/// Record the decisions of the fleet egos `order` lists (in that order) and return their
/// commands for the world; a driver that refused ends its ego's record.
fn record_fleet(
    order: &[usize],
    fleet: &mut [FleetEgo],
    params: &Params,
    index: usize,
    dt: f64,
) -> Vec<(String, EgoCommand)> {
    let mut commands = Vec::with_capacity(order.len());
    for &at in order {
        let ego = &mut fleet[at];
        let (Some(view), Some((step, step_time_us))) = (ego.view.take(), ego.decided.take()) else {
            continue;
        };
        match step {
            Ok(step) => {
                let full = index % params.corridor.trace_every.max(1) == 0;
                let record = record(&view, &step, step_time_us, dt, ego.previous_psi, full);
                ego.previous_psi = Some(view.ego.psi);
                ego.outcome.trace.push(record);
                ego.recorded_at = Some(index);
                commands.push((ego.outcome.id.clone(), step.command));
            }
            Err(reason) => {
                ego.driven = false;
                ego.outcome.end = EndReason::Failed;
                ego.outcome.failure = Some(format!("at t = {:.2} s: {reason}", view.t));
            }
        }
    }
    commands
}

impl Outcome {
    /// End as failed at step `index`, which started from `state`.
    fn fail(
        &mut self,
        part: FailedPart,
        message: String,
        index: usize,
        state: &Snapshot,
        command: Option<EgoCommand>,
    ) {
        let e = &state.ego;
        let pose = state.road.to_road(e.x, e.y, e.psi);
        self.end = EndReason::Failed;
        self.failure = Some(StepFailure {
            part,
            message,
            step: index,
            t: state.t,
            x: e.x,
            y: e.y,
            s: pose.s,
            d: pose.d,
            sumo_lane: state.sumo_lane.as_ref().map(|l| l.id.clone()),
            command: match command {
                Some(EgoCommand::Pose { x, y, psi, speed }) => {
                    Some(CommandedPose { x, y, psi, speed })
                }
                _ => None,
            },
        });
    }
}

/// Whether the ego's front bumper passes its route's end (less the margin) within the
/// next step at its current speed.
fn about_to_arrive(state: &Snapshot, dt: f64) -> bool {
    let Some(end) = state.road.route_end else {
        return false;
    };
    let e = &state.ego;
    let front = state.road.to_road(e.x, e.y, e.psi).s + 0.5 * e.length;
    front + e.speed.max(0.0) * dt >= end - ARRIVAL_MARGIN_M
}

fn check_command(command: &EgoCommand) -> Result<(), DriverError> {
    match *command {
        EgoCommand::Pose { x, y, psi, speed }
            if ![x, y, psi, speed].iter().all(|v| v.is_finite()) || speed < 0.0 =>
        {
            Err(DriverError::InvalidCommand { x, y, psi, speed })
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
        desired_speed: pilot.map(|p| p.desired_speed),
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
