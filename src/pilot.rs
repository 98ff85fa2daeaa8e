//! The ego's driver: the decision core (Section III) and the motion controller (Section IV)
//! together, one call per control period.
//!
//! Every world (the constant-speed one and SUMO) drives the ego through a [`Pilot`] (inside
//! `world::drivers`), so a
//! run's behaviour depends on the world only through what the world reports: the ego's
//! state and the other vehicles' poses and speeds.

use crate::decision::{
    thresholds::safe_distance, Decision, DecisionInput, DecisionMaker, DecisionOutput, InputError,
    Neighbour, Phase,
};
use crate::geometry::Vehicle;
use crate::motion::{
    ControlOutput, Controller, ControllerKind, EgoState, Fallback, Input, Manoeuvre, MotionConfig,
    Obstacle, Road,
};
use crate::params::Params;

/// What the pilot sees at one step.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Simulation time (s).
    pub t: f64,
    /// The ego's model state (the pilot's own, see `world::drivers`).
    pub ego: EgoState,
    /// The road in the pilot's frame.
    pub road: Road,
    /// Every other vehicle the world reports.
    pub others: &'a [Vehicle],
}

/// What the pilot decided and commanded at one step.
#[derive(Debug, Clone)]
pub struct PilotStep {
    /// The decision and every quantity behind it.
    pub decision: DecisionOutput,
    /// The controller's output: the input to apply, the corridor, fallbacks.
    pub control: ControlOutput,
    /// The vehicle ahead in the ego's lane, with its bumper-to-bumper gap.
    pub preceding: Option<Neighbour>,
    /// The nearest vehicle ahead in the target lane.
    pub leader: Option<Neighbour>,
    /// The nearest vehicle behind in the target lane.
    pub follower: Option<Neighbour>,
    /// The speed the controller was asked to track (m/s).
    pub v_target: f64,
}

/// The decision maker and the controller of one ego, with their memories.
#[derive(Debug, Clone)]
pub struct Pilot {
    decision: DecisionMaker,
    controller: Controller,
    params: Params,
    /// The speed the ego cruises at when nothing constrains it: its initial speed.
    desired_speed: Option<f64>,
    u_prev: Input,
    obstacles: Vec<Obstacle>,
    ids: Vec<usize>,
}

impl Pilot {
    /// A pilot with `kind` of controller; `fixed_rho` replaces the fuzzy estimate of rho_e.
    pub fn new(params: Params, kind: ControllerKind, fixed_rho: Option<f64>) -> Self {
        Pilot {
            decision: DecisionMaker::new(params.clone(), fixed_rho),
            controller: Controller::new(kind, MotionConfig::from_params(&params)),
            params,
            desired_speed: None,
            u_prev: Input::default(),
            obstacles: Vec::new(),
            ids: Vec::new(),
        }
    }

    /// The ego's length and width (m).
    pub fn ego_size(&self) -> (f64, f64) {
        (self.params.vehicle.length, self.params.vehicle.width)
    }

    /// One control period: neighbours, decision, manoeuvre, control.
    pub fn step(&mut self, obs: &Observation<'_>) -> Result<PilotStep, InputError> {
        let road = obs.road;
        let ego = obs.ego;
        let (ego_length, _) = self.ego_size();
        let desired = *self.desired_speed.get_or_insert(ego.vx.max(0.0));
        let lane = road.lane_of(ego.y);

        // The vehicles within perception range become the controller's obstacles.
        let range = self.params.decision.perception_range;
        self.obstacles.clear();
        self.ids.clear();
        for (i, o) in obs.others.iter().enumerate() {
            if (o.x - ego.x).abs() <= range && o.x.is_finite() && o.y.is_finite() {
                self.obstacles.push(Obstacle {
                    x: o.x,
                    y: o.y,
                    psi: o.psi,
                    length: o.length,
                    width: o.width,
                    speed: o.speed,
                });
                self.ids.push(i);
            }
        }

        // Nearest vehicle ahead of / behind the ego in a lane, by obstacle index.
        let nearest = |lane: usize, ahead: bool| -> Option<(usize, f64)> {
            self.obstacles
                .iter()
                .enumerate()
                .filter(|(_, o)| road.lane_of(o.y) == lane && (o.x > ego.x) == ahead)
                .map(|(k, o)| (k, (o.x - ego.x).abs() - 0.5 * (o.length + ego_length)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
        };
        let neighbour = |found: Option<(usize, f64)>| {
            found.map(|(k, gap)| Neighbour {
                id: obs.others[self.ids[k]].id.clone(),
                gap,
                speed: self.obstacles[k].speed,
            })
        };

        let target_lane = match self.decision.phase() {
            Phase::ChangingLanes { to, .. } => Some(to),
            _ if lane + 1 < road.lane_count => Some(lane + 1),
            _ if lane > 0 => Some(lane - 1),
            _ => None,
        };
        let preceding = nearest(lane, true);
        let leader = target_lane.and_then(|t| nearest(t, true));
        let follower = target_lane.and_then(|t| nearest(t, false));

        let input = DecisionInput {
            t: obs.t,
            ego_speed: ego.vx.max(0.0),
            ego_lane: lane,
            ego_lateral_offset: ego.y - road.lane_centre(lane),
            target_lane,
            preceding: neighbour(preceding),
            leader: neighbour(leader),
            follower: neighbour(follower),
        };
        let decision = self.decision.step(&input)?;

        let (manoeuvre, v_target) = match decision.phase {
            Phase::ChangingLanes { from, to, .. } => (
                Manoeuvre::LaneChange {
                    from_lane: from,
                    to_lane: to,
                    leader: leader.map(|l| l.0),
                },
                leader.map_or(desired, |l| self.obstacles[l.0].speed),
            ),
            phase => {
                // Follow the preceding car once lane keeping is locked at point C, or
                // whenever it is nearer than the minimal safe gap of Eq. (2) at the
                // current speeds (a safety net the paper's constant-speed set-up never
                // needs); otherwise cruise at the desired speed.
                let follow = preceding.map(|(k, gap)| (self.obstacles[k].speed, gap));
                let v = match follow {
                    Some((v_p, _)) if phase == Phase::KeepingLane => v_p.min(desired),
                    Some((v_p, gap))
                        if gap < safe_distance(&self.params.thresholds, ego.vx, v_p) =>
                    {
                        v_p.min(desired)
                    }
                    _ => desired,
                };
                (
                    Manoeuvre::LaneKeep {
                        lane,
                        preceding: preceding.map(|p| p.0),
                    },
                    v,
                )
            }
        };

        let control = self.controller.step(
            &ego,
            &self.u_prev,
            &self.obstacles,
            &road,
            &manoeuvre,
            v_target,
        );
        if matches!(control.fallback, Some(Fallback::NoCorridor(_)))
            && decision.decision == Decision::LaneChange
        {
            // No safe corridor into the target lane: the decision falls back to lane
            // keeping (Section IV-A), and is taken afresh at the next step.
            self.decision.cancel_lane_change();
        }
        self.u_prev = control.input;

        Ok(PilotStep {
            preceding: input.preceding,
            leader: input.leader,
            follower: input.follower,
            decision,
            control,
            v_target,
        })
    }
}
