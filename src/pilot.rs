//! The ego's driver: the decision core (Section III) and the motion controller (Section IV)
//! together, one call per control period.
//!
//! Every world (the constant-speed one and SUMO) drives the ego through a [`Pilot`] (inside
//! `world::drivers`), so a
//! run's behaviour depends on the world only through what the world reports: the ego's
//! state and the other vehicles' poses and speeds.

use crate::decision::{
    thresholds::safe_distance, Decision, DecisionInput, DecisionMaker, DecisionOutput, InputError,
    Neighbour, Phase, TargetReason,
};
use crate::geometry::{in_the_way_across, Vehicle};
use crate::motion::{
    ControlOutput, Controller, ControllerKind, EgoState, Fallback, Input, Manoeuvre, MotionConfig,
    Obstacle, Road,
};
use crate::params::Params;
use crate::road::{LaneEndKind, RoadLayout, RouteLanes};
use serde::{Deserialize, Serialize};

/// How far beside a lane a vehicle's centre may be and still count as in it (m): the
/// frame's polyline approximations put a vehicle on the road's edge a few centimetres out;
/// a vehicle on a ramp that has not joined yet is metres out.
const LANE_TOLERANCE_M: f64 = 0.5;

/// The ego stops this far before the end of a lane it could not leave (m, front bumper):
/// room for the front bumper to move over into the next lane when the change starts from
/// a standstill (tests/journeys.rs saw 1 m overrun: SUMO places a car by its front bumper).
const LANE_END_MARGIN_M: f64 = 6.0;

/// How much more a target-lane gap ahead of the ego costs to line up with than one as far
/// behind (1): speeding up past a car is slower and riskier than dropping behind it, and
/// without the bias a car exactly alongside leaves the two gaps tied (tests/journeys.rs saw
/// an ego ride beside the exit lane's car to the diverge).
const GAP_AHEAD_COST: f64 = 2.0;

/// How much cheaper than the gap the ego is lining up with another gap must be to take
/// its place (m of the cost below): without it two gaps of nearly equal cost, one ahead and
/// one behind, swapped at every step and the ego's acceleration flipped between +5 and -5
/// m/s^2 beside the car between them until it passed its exit (`lcsim run --scenario
/// seed:exit:99`).
const GAP_SWITCH_MARGIN_M: f64 = 10.0;

/// The share of `decision.gap_align_headway`'s margins the gap the ego is lining up with
/// must keep to stay a candidate (1): a gap about as long as the margins at the ego's speed
/// (which they depend on) was in at one speed and out at the next, and the ego's
/// acceleration flipped between +5 and -5 m/s^2 at every step (`lcsim run --scenario
/// seed:exit:99`).
const GAP_KEEP_SHARE: f64 = 0.8;

/// How long the MPC's speed tracking lags a falling speed cap (s): tests/journeys.rs saw
/// an ego overrun the end of an acceleration lane by a few decimetres without it.
const LANE_END_LAG_S: f64 = 0.5;

/// The slowest speed the urgency's time horizon is measured at (m/s): an ego waiting at
/// the end of an acceleration lane is at its most urgent, not at none.
const URGENCY_MIN_SPEED_MPS: f64 = 5.0;

/// How far below its speed the ego's free-road target is set while it slows to its desired
/// speed, per m/s^2 of the wanted deceleration (s): about the time the MPC's speed tracking
/// takes to close a step in its target.
const CRUISE_EASE_S: f64 = 0.5;

/// A vehicle's acceleration is its change of speed since it was last seen if that was at
/// most this long ago (s): a few co-simulation periods.
const ACCEL_MAX_AGE_S: f64 = 0.2;

/// Which adjacent lanes the ego may change into on a road with several lanes (Remark 5.1:
/// the decision evaluates both adjacent lanes where they exist).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Serialize,
    Deserialize,
    clap::ValueEnum,
    utoipa::ToSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum LaneRule {
    /// Right-hand traffic: overtake on the left only; return to the right lane when it is
    /// free and a lane change there is safe.
    #[default]
    KeepRight,
    /// The mirror of keep-right (left-hand traffic).
    KeepLeft,
    /// Either side: of the adjacent lanes, the one with the higher P(LC) (Eq. 9).
    Free,
}

impl LaneRule {
    /// Every rule.
    pub const ALL: [LaneRule; 3] = [LaneRule::KeepRight, LaneRule::KeepLeft, LaneRule::Free];

    /// The rule's name in requests, flags and records (`keep-right`, `keep-left`, `free`).
    pub fn name(self) -> &'static str {
        match self {
            LaneRule::KeepRight => "keep-right",
            LaneRule::KeepLeft => "keep-left",
            LaneRule::Free => "free",
        }
    }
}

/// Which adjacent lanes exist where the ego is and go on for a lane change's length, and
/// whether the ego's own lane ends ahead or leaves the route: what the road's layout tells
/// the pilot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaneAvailability {
    /// The lane to the left exists, continues, and does not strand the ego off its route.
    pub left: bool,
    /// The lane to the right exists, continues, and does not strand the ego off its route.
    pub right: bool,
    /// Distance to where the ego's own lane stops serving its route (m), when that is near
    /// enough for the changes still needed: `decision.lane_end_lookahead` per change.
    pub own_lane_ends_in: Option<f64>,
    /// What the route asks of the ego's lane.
    #[serde(default)]
    pub route: RouteLanes,
    /// A lower speed limit ahead within `decision.lane_end_lookahead`: the distance to it
    /// (m) and its ratio to the limit here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_limit_ahead: Option<(f64, f64)>,
}

impl LaneAvailability {
    /// What `layout` offers an ego at `s` in `lane` driving at `speed`.
    pub fn at(layout: &RoadLayout, params: &Params, s: f64, lane: usize, speed: f64) -> Self {
        let length = speed.max(1.0) * params.decision.lane_check_time;
        let lookahead = params.decision.lane_end_lookahead;
        // A lane the route needs the ego out of soon: within the look-ahead per change.
        let pressing = |r: &RouteLanes| {
            r.changes > 0
                && r.lane_end
                    .is_some_and(|d| d <= lookahead * r.changes as f64)
        };
        let route = layout.route_lanes(s, lane);
        // A discretionary change must not take the ego into a lane from which its route
        // would become pressing while it is not pressing already.
        let keeps_route = |l: usize| {
            let r = layout.route_lanes(s, l);
            !pressing(&r) || r.changes < route.changes.max(1) || route.toward == Some(l)
        };
        // A lane that brings the ego closer to its route's lanes is open to it even where
        // it does not go on for a whole lane change (the lane between the main line's left
        // lane and an exit lane ends at the diverge, but the exit lane begins before).
        let usable = |l: usize| {
            route.toward == Some(l) || (layout.lane_continues(s, l, length) && keeps_route(l))
        };
        LaneAvailability {
            left: usable(lane + 1),
            right: lane > 0 && usable(lane - 1),
            own_lane_ends_in: if pressing(&route) {
                route.lane_end
            } else {
                // a lane that ends without the route needing a change (the route's own
                // lanes all end there) still ends
                layout
                    .lane_ends_within(s, lane, lookahead)
                    .filter(|_| route.changes > 0)
            },
            route,
            lower_limit_ahead: layout.lower_limit_ahead(s, lookahead),
        }
    }
}

/// The target-lane gap the ego lines up with before a change its route needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenGap {
    /// The vehicle that will be behind the ego (None: nobody within perception range).
    pub follower: Option<String>,
    /// The vehicle that will be ahead of it.
    pub leader: Option<String>,
    /// The speed the ego aims at to line up with the gap's middle (m/s).
    pub v_align: f64,
}

/// One adjacent lane the pilot considered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneOption {
    /// The lane (0 = rightmost).
    pub lane: usize,
    /// P(LC) of its gap (Eq. 9).
    pub p_lc: f64,
    /// Whether the rule lets the ego change into it now.
    pub allowed: bool,
}

/// Which lane the pilot made the target, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneChoice {
    /// The rule in force.
    pub rule: LaneRule,
    /// The adjacent lanes that exist and continue.
    pub options: Vec<LaneOption>,
    /// The target lane handed to the decision.
    pub target: Option<usize>,
    /// Why that lane.
    pub reason: TargetReason,
    /// For a change the road or the route needs: the distance left to make it (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadline: Option<f64>,
    /// For such a change: the gap the ego lines up with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<ChosenGap>,
}

/// What the pilot sees at one step.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Simulation time (s).
    pub t: f64,
    /// The ego's model state (the pilot's own, see `world::drivers`).
    pub ego: EgoState,
    /// The road in the pilot's frame.
    pub road: Road,
    /// Which adjacent lanes exist ahead.
    pub lanes: LaneAvailability,
    /// Every other vehicle the world reports.
    pub others: &'a [Vehicle],
    /// The speed the ego's driver wants here (m/s), if the world says (SUMO: the vehicle's
    /// type, speed factor and the lane's limit); None: the ego's speed at its first step.
    pub desired_speed: Option<f64>,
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
    /// The desired speed in force at this step (m/s).
    pub desired_speed: f64,
    /// How the target lane was chosen (`None` while a lane change is under way).
    pub lane_choice: Option<LaneChoice>,
}

/// The decision maker and the controller of one ego, with their memories.
#[derive(Debug, Clone)]
pub struct Pilot {
    decision: DecisionMaker,
    controller: Controller,
    params: Params,
    /// The speed the ego cruises at when nothing constrains it and the world does not say:
    /// its initial speed.
    initial_speed: Option<f64>,
    u_prev: Input,
    obstacles: Vec<Obstacle>,
    ids: Vec<usize>,
    /// Every vehicle's (time, speed) when last seen, for the obstacles' accelerations.
    last_seen: std::collections::HashMap<String, (f64, f64)>,
    lane_rule: LaneRule,
    /// Why the lane change under way was started.
    change_reason: TargetReason,
    /// The right edge of the road at the previous step (m), to follow the road's lane
    /// numbering from section to section.
    previous_right_edge: Option<f64>,
    /// The id of the leader of the last lane change: once the ego is behind it in its new
    /// lane it is the ego's target vehicle (Section IV-C: the target is the leader or the
    /// preceding car), whose speed the ego tracks.
    changed_behind: Option<String>,
    /// The (follower, leader) ids of the gap the ego was lining up with at the previous
    /// step, which it keeps unless another is clearly better (`GAP_SWITCH_MARGIN_M`).
    lined_up: Option<(Option<String>, Option<String>)>,
}

impl Pilot {
    /// A pilot with `kind` of controller; `fixed_rho` replaces the fuzzy estimate of rho_e.
    pub fn new(
        params: Params,
        kind: ControllerKind,
        fixed_rho: Option<f64>,
        lane_rule: LaneRule,
    ) -> Self {
        Pilot {
            decision: DecisionMaker::new(params.clone(), fixed_rho),
            controller: Controller::new(kind, MotionConfig::from_params(&params)),
            params,
            initial_speed: None,
            u_prev: Input::default(),
            obstacles: Vec::new(),
            ids: Vec::new(),
            last_seen: std::collections::HashMap::new(),
            lane_rule,
            change_reason: TargetReason::Overtake,
            changed_behind: None,
            previous_right_edge: None,
            lined_up: None,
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
        let initial = *self.initial_speed.get_or_insert(ego.vx.max(0.0));
        let desired = obs.desired_speed.map_or(initial, |v| v.max(0.0));
        // The free-road speed target: the desired speed, but down to it from a higher speed
        // (after following a faster leader) at `decision.limit_decel`, not at the MPC's
        // full braking, which a follower then has to match.
        // The lowest speed target any slowing down is given (m/s): see `CRUISE_EASE_S`.
        let eased = ego.vx - self.params.decision.limit_decel * CRUISE_EASE_S;
        let cruise = if desired < ego.vx {
            desired.max(eased)
        } else {
            desired
        };
        let lane = road.lane_of(ego.y);
        // Lanes are numbered from the right edge of each section: where it moves by whole
        // lanes (an acceleration lane begins or ends), a lane change under way is
        // renumbered with it.
        if let Some(previous) = self.previous_right_edge.replace(road.y_min) {
            let shift = ((previous - road.y_min) / road.lane_width).round() as i32;
            if shift != 0 {
                self.decision.renumber_lanes(shift);
            }
        }

        // The vehicles within perception range become the controller's obstacles.
        let range = self.params.decision.perception_range;
        self.obstacles.clear();
        self.ids.clear();
        for (i, o) in obs.others.iter().enumerate() {
            if (o.x - ego.x).abs() <= range && o.x.is_finite() && o.y.is_finite() {
                // Seen one period ago (not after a gap in sight, whose difference would
                // be no acceleration): the change of speed over it.
                let accel = self
                    .last_seen
                    .get(&o.id)
                    .filter(|(t, _)| obs.t > *t && obs.t - *t <= ACCEL_MAX_AGE_S)
                    .map_or(0.0, |(t, v)| (o.speed - v) / (obs.t - t));
                self.obstacles.push(Obstacle {
                    x: o.x,
                    y: o.y,
                    psi: o.psi,
                    length: o.length,
                    width: o.width,
                    speed: o.speed,
                    accel,
                });
                self.ids.push(i);
            }
        }
        self.last_seen.clear();
        self.last_seen
            .extend(obs.others.iter().map(|o| (o.id.clone(), (obs.t, o.speed))));

        // Nearest vehicle ahead of / behind the ego in a lane, by obstacle index.
        let nearest = |lane: usize, ahead: bool| -> Option<(usize, f64)> {
            self.obstacles
                .iter()
                .enumerate()
                .filter(|(_, o)| {
                    road.lane_at(o.y, LANE_TOLERANCE_M) == Some(lane) && (o.x > ego.x) == ahead
                })
                .map(|(k, o)| (k, (o.x - ego.x).abs() - 0.5 * (o.length + ego_length)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
        };
        let neighbour = |found: Option<(usize, f64)>| {
            found.map(|(k, gap)| Neighbour {
                id: obs.others[self.ids[k]].id.clone(),
                gap,
                speed: self.obstacles[k].speed,
                accel: self.obstacles[k].accel,
            })
        };

        let preceding = nearest(lane, true);
        let (target_lane, target_reason, lane_choice) = match self.decision.phase() {
            Phase::ChangingLanes { to, .. } => (Some(to), self.change_reason, None),
            _ => {
                let choice = self.choose_lane(
                    obs,
                    lane,
                    desired,
                    preceding.map(|p| (p.1, self.obstacles[p.0].speed)),
                    &|l| (neighbour(nearest(l, true)), neighbour(nearest(l, false))),
                );
                (choice.target, choice.reason, Some(choice))
            }
        };
        self.lined_up = lane_choice
            .as_ref()
            .and_then(|c| c.gap.as_ref())
            .map(|g| (g.follower.clone(), g.leader.clone()));
        let leader = target_lane.and_then(|t| nearest(t, true));
        let follower = target_lane.and_then(|t| nearest(t, false));

        // How near the deadline of a change the road or route needs is, per change still
        // needed, against `decision.urgency_time` at the ego's speed.
        let urgency = obs.lanes.own_lane_ends_in.map_or(0.0, |d| {
            let per_change = d / obs.lanes.route.changes.max(1) as f64;
            let horizon = self.params.decision.urgency_time * ego.vx.max(URGENCY_MIN_SPEED_MPS);
            (1.0 - per_change / horizon).clamp(0.0, 1.0)
        });
        let input = DecisionInput {
            urgency,
            t: obs.t,
            ego_speed: ego.vx.max(0.0),
            ego_lane: lane,
            ego_lateral_offset: ego.y - road.lane_centre(lane),
            target_lane,
            target_reason,
            desired_speed: desired,
            preceding: neighbour(preceding),
            leader: neighbour(leader),
            follower: neighbour(follower),
        };
        let decision = self.decision.step(&input)?;
        if decision.lane_change_started() {
            self.change_reason = target_reason;
        }

        let id_of = |k: usize| obs.others[self.ids[k]].id.clone();
        // The fastest the ego may go to be at `v_end` by `distance` (m, from its centre)
        // less `margin`, braking at `decel`. The speed tracking lags the cap: leave it the
        // distance the ego covers meanwhile.
        let braking_cap = |distance: f64, margin: f64, v_end: f64, decel: f64| {
            let lag = LANE_END_LAG_S * ego.vx.max(0.0);
            let room = (distance - 0.5 * ego_length - margin - lag).max(0.0);
            (v_end * v_end + 2.0 * decel * room).sqrt()
        };
        // A lower limit ahead (an exit ramp's 80 km/h), lane change or not: be down to the
        // desired speed there where it begins, braking gently (`decision.limit_decel`).
        let limit_cap = obs
            .lanes
            .lower_limit_ahead
            .map_or(f64::INFINITY, |(distance, ratio)| {
                braking_cap(
                    distance,
                    0.0,
                    desired * ratio,
                    self.params.decision.limit_decel,
                )
            });
        // The speed to track behind a slower vehicle `gap` ahead at `v_l`: eased down as
        // the cruise is, but never faster than the ego can still come down to v_l from
        // within the gap at the floor's braking, less its standstill gap and time gap
        // (`mpc.floor_*`). Tracking v_l as a step had the MPC brake at its 5 m/s^2 bound
        // for a leader 46 m ahead in the exit's deceleration lane, and the ego's new
        // follower at 6.5 m/s^2 (`lcsim run --scenario seed:exit:25`).
        let follow = |v_l: f64, gap: f64| {
            let m = &self.params.mpc;
            let room = gap - m.floor_standstill_gap - m.floor_time_gap * ego.vx.max(0.0);
            let v_brake = (v_l.max(0.0).powi(2) + 2.0 * m.floor_decel * room.max(0.0)).sqrt();
            v_l.max(eased.min(v_brake))
        };
        let (manoeuvre, v_target) = match decision.phase {
            Phase::ChangingLanes { from, to, .. } => {
                self.changed_behind = leader.map(|l| id_of(l.0));
                // Until the ego's body is clear of it sideways, a slower car ahead in its
                // way (the car ahead in the lane it leaves, or any other it still overlaps
                // across the road, with the margin the lane-change record's TTC uses)
                // bounds the speed: no faster than keeps the time to collision with it at
                // `decision.lane_change_ttc_floor`. Speeding up to the new leader must not
                // run into the car the ego is leaving, whether or not its centre has
                // crossed the lane line.
                let ttc_floor = self.params.decision.lane_change_ttc_floor;
                let ego_width = self.params.vehicle.width;
                let still_behind = self
                    .obstacles
                    .iter()
                    .filter(|o| o.x > ego.x && in_the_way_across(o.y - ego.y, ego_width, o.width))
                    .map(|o| {
                        let gap = (o.x - ego.x) - 0.5 * (o.length + ego_length);
                        // Within the standstill gap SUMO's cars keep, not closer at all: a
                        // changing ego queued 0.2 m behind a stopped car crept into it
                        // (seed:exit:99, tests/journeys.rs).
                        if gap < self.params.lane_change.follower_min_gap {
                            o.speed
                        } else {
                            o.speed + gap / ttc_floor
                        }
                    })
                    .fold(f64::INFINITY, f64::min);
                (
                    Manoeuvre::LaneChange {
                        from_lane: from,
                        to_lane: to,
                        leader: leader.map(|l| l.0),
                    },
                    leader
                        .map_or(cruise, |(k, gap)| follow(self.obstacles[k].speed, gap))
                        .min(limit_cap)
                        .min(still_behind),
                )
            }
            phase => {
                // Follow the preceding car once lane keeping is locked at point C, or
                // whenever it is nearer than the minimal safe gap of Eq. (2) at the
                // current speeds (a safety net the paper's constant-speed set-up never
                // needs); otherwise cruise at the desired speed.
                let ahead = preceding.map(|(k, gap)| (self.obstacles[k].speed, gap));
                // After a lane change the leader it was made behind is the target vehicle
                // while it stays the car ahead.
                let behind_leader = preceding
                    .is_some_and(|(k, _)| self.changed_behind.as_deref() == Some(&id_of(k)));
                if !behind_leader {
                    self.changed_behind = None;
                }
                // Not yet following a slower car ahead (cruising toward it, or waiting
                // past point B for a gap), the ego still closes in on a braking curve
                // (`decision.follow_time_gap`): cruising on until the MPC's constraints
                // stop it brakes at the 5 m/s^2 bound and coasts, over and over, in dense
                // traffic.
                let keep_time_gap = |v_p: f64, gap: f64| {
                    let m = &self.params.mpc;
                    let room = gap
                        - m.floor_standstill_gap
                        - self.params.decision.follow_time_gap * ego.vx.max(0.0);
                    (v_p.max(0.0).powi(2) + 2.0 * m.floor_decel * room.max(0.0)).sqrt()
                };
                let v = match ahead {
                    Some((v_p, gap)) if behind_leader => follow(v_p, gap),
                    Some((v_p, gap)) if phase == Phase::KeepingLane => follow(v_p, gap).min(cruise),
                    Some((v_p, gap))
                        if gap < safe_distance(&self.params.thresholds, ego.vx, v_p) =>
                    {
                        follow(v_p, gap).min(cruise)
                    }
                    Some((v_p, gap)) if v_p < cruise => cruise.min(keep_time_gap(v_p, gap)),
                    _ => cruise,
                };
                // A change the road or route needs and that has not started: line up with
                // a gap (faster or slower, never past the car ahead's limit above), and
                // never drive past the end of the lane.
                // Slowing down to line up is eased as the cruise is: the MPC tracks a step
                // in its target speed at its 5 m/s^2 bound, and a follower in the ego's
                // lane would brake as hard (`lcsim run --scenario seed:exit:99`).
                let v = match lane_choice.as_ref().and_then(|c| c.gap.as_ref()) {
                    Some(gap) => v.min(gap.v_align.max(eased)),
                    None => v,
                };
                // A lane that goes on off the route (a missed exit) is driven on, not
                // stopped in: stopping on a motorway lane is the greater danger.
                let lane_stops = matches!(
                    obs.lanes.route.kind,
                    Some(LaneEndKind::LaneEnds | LaneEndKind::AccelerationLane)
                ) || obs.lanes.route.changes == 0;
                let v = v.min(limit_cap);
                let v = match obs.lanes.own_lane_ends_in.filter(|_| lane_stops) {
                    Some(end) => v.min(braking_cap(
                        end,
                        LANE_END_MARGIN_M,
                        0.0,
                        self.params.decision.lane_end_decel,
                    )),
                    None => v,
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
            desired_speed: desired,
            lane_choice,
        })
    }

    /// The target lane under the pilot's rule (see [`LaneRule`]): a lane whose end is near
    /// comes first, then a return to the preferred lane, then the overtaking side(s).
    fn choose_lane(
        &self,
        obs: &Observation<'_>,
        lane: usize,
        desired: f64,
        preceding: Option<(f64, f64)>,
        neighbours: &dyn Fn(usize) -> (Option<Neighbour>, Option<Neighbour>),
    ) -> LaneChoice {
        let v = obs.ego.vx.max(0.0);
        let p_lc = |l: usize| {
            let (leader, follower) = neighbours(l);
            self.decision
                .assess_gap(v, leader.as_ref(), follower.as_ref())
                .p_lc
        };
        let left = obs.lanes.left.then_some(lane + 1);
        let right = obs.lanes.right.then(|| lane - 1);
        let (overtake_side, preferred) = match self.lane_rule {
            LaneRule::KeepRight => ([left, None], right),
            LaneRule::KeepLeft => ([right, None], left),
            LaneRule::Free => ([left, right], None),
        };
        let mut options: Vec<LaneOption> = [left, right]
            .into_iter()
            .flatten()
            .map(|l| LaneOption {
                lane: l,
                p_lc: p_lc(l),
                allowed: false,
            })
            .collect();
        let best_of = |lanes: &[Option<usize>], options: &[LaneOption]| {
            options
                .iter()
                .filter(|o| lanes.contains(&Some(o.lane)))
                .max_by(|a, b| a.p_lc.total_cmp(&b.p_lc))
                .map(|o| o.lane)
        };

        let headway = self.params.decision.keep_right_headway * v;
        let free = |l: usize| match neighbours(l).0 {
            None => true,
            Some(n) => n.gap >= headway && n.speed >= v - 0.5,
        };
        // Passing the preceding car on the preferred side is not a return but an overtaking
        // on the wrong side: only return when nothing slower than the ego wants to drive is
        // close ahead (the ego may already have slowed down behind it).
        let not_passing =
            preceding.is_none_or(|(gap, speed)| speed >= desired.max(v) - 0.5 || gap >= headway);

        let route = obs.lanes.route;
        let needed = obs.lanes.own_lane_ends_in.is_some();
        let (target, reason, allowed): (Option<usize>, TargetReason, Vec<usize>) = if needed {
            let reason = match route.kind {
                Some(LaneEndKind::AccelerationLane) => TargetReason::AccelerationLane,
                Some(LaneEndKind::Route) => TargetReason::Route,
                _ => TargetReason::LaneEnds,
            };
            // The side the route needs; without one (a plain lane drop the route does
            // not care about) the better of the two.
            let toward = route
                .toward
                .filter(|&l| Some(l) == left || Some(l) == right)
                .or_else(|| {
                    route
                        .toward
                        .is_none()
                        .then(|| best_of(&[left, right], &options))
                        .flatten()
                });
            (toward, reason, toward.into_iter().collect())
        } else if let Some(p) = preferred.filter(|&p| free(p) && not_passing) {
            (Some(p), TargetReason::ReturnToPreferredLane, vec![p])
        } else {
            (
                best_of(&overtake_side, &options),
                TargetReason::Overtake,
                overtake_side.into_iter().flatten().collect(),
            )
        };
        for o in &mut options {
            o.allowed = allowed.contains(&o.lane);
        }
        let gap = match target {
            Some(t) if needed => Some(self.line_up(obs, t, desired)),
            _ => None,
        };
        LaneChoice {
            rule: self.lane_rule,
            options,
            target,
            reason,
            deadline: needed.then_some(obs.lanes.own_lane_ends_in).flatten(),
            gap,
        }
    }

    /// The gap of lane `target` the ego lines up with, and the speed that brings it there:
    /// of the gaps between the lane's vehicles within perception range (and the open ends)
    /// that leave `decision.gap_align_headway` each side of the ego, the one whose middle
    /// is nearest; the ego aims at the gap's speed plus `decision.gap_align_gain` per metre
    /// it is behind the middle (less when it is ahead), by at most
    /// `decision.gap_align_max_offset`, as LC2013 speeds up or slows down to reach a gap.
    /// The gap it lined up with at the previous step is kept unless another is clearly
    /// better (`GAP_SWITCH_MARGIN_M`, `GAP_KEEP_SHARE`).
    fn line_up(&self, obs: &Observation<'_>, target: usize, desired: f64) -> ChosenGap {
        let ego = obs.ego;
        let (ego_length, _) = self.ego_size();
        let dp = &self.params.decision;
        let v = ego.vx.max(0.0);
        let mut lane: Vec<&Vehicle> = obs
            .others
            .iter()
            .filter(|o| {
                (o.x - ego.x).abs() <= dp.perception_range
                    && obs.road.lane_at(o.y, LANE_TOLERANCE_M) == Some(target)
            })
            .collect();
        lane.sort_by(|a, b| a.x.total_cmp(&b.x));
        // (follower, leader) pairs in order along the lane, the open ends included.
        let mut best: Option<(f64, ChosenGap)> = None;
        for k in 0..=lane.len() {
            let follower = k.checked_sub(1).map(|i| lane[i]);
            let leader = lane.get(k).copied();
            let rear = follower.map_or(f64::NEG_INFINITY, |f| f.x + 0.5 * f.length);
            let front = leader.map_or(f64::INFINITY, |l| l.x - 0.5 * l.length);
            let v_gap = match (follower, leader) {
                (Some(f), Some(l)) => 0.5 * (f.speed + l.speed),
                (Some(f), None) => f.speed.max(v),
                (None, Some(l)) => l.speed.min(v),
                (None, None) => v,
            };
            // The headway is kept at the speed the ego will have in the gap, not at its
            // own: a margin that moved with the ego's speed put a gap in and out of reach
            // as the ego sped up and slowed down to line up with it.
            let margin = 2.0 + dp.gap_align_headway * v_gap;
            let ids = (follower.map(|f| f.id.clone()), leader.map(|l| l.id.clone()));
            let kept = self.lined_up.as_ref() == Some(&ids);
            let share = if kept { GAP_KEEP_SHARE } else { 1.0 };
            if front - rear < ego_length + 2.0 * share * margin {
                continue;
            }
            // Where the ego's centre would sit: the middle, or one margin off the open end.
            let middle = match (follower, leader) {
                (Some(_), Some(_)) => 0.5 * (rear + front),
                (Some(_), None) => (rear + margin + 0.5 * ego_length).max(ego.x),
                (None, Some(_)) => (front - margin - 0.5 * ego_length).min(ego.x),
                (None, None) => ego.x,
            };
            let distance = middle - ego.x;
            let offset = (dp.gap_align_gain * distance)
                .clamp(-dp.gap_align_max_offset, dp.gap_align_max_offset);
            let v_align = (v_gap + offset).clamp(0.0, desired.max(0.0));
            // A gap ahead costs more than one as far behind: falling back behind a car
            // alongside breaks the tie that would hold the ego beside it at its speed.
            let cost = if distance > 0.0 {
                GAP_AHEAD_COST * distance
            } else {
                -distance
            };
            let cost = if kept {
                cost - GAP_SWITCH_MARGIN_M
            } else {
                cost
            };
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((
                    cost,
                    ChosenGap {
                        follower: ids.0,
                        leader: ids.1,
                        v_align,
                    },
                ));
            }
        }
        best.map(|(_, g)| g).unwrap_or(ChosenGap {
            follower: None,
            leader: None,
            v_align: v.min(desired),
        })
    }
}
