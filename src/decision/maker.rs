//! The decision maker, stepped every control period (0.05 s in lcsim).
//!
//! It turns Section III's equations into a small state machine:
//! - an *encounter* starts when a preceding vehicle appears (or a different one does):
//!   its gap and the speeds then are point A of Fig. 5, from which d_s, d_B and d_C follow;
//! - rho_e is estimated once per run, at the first encounter (Remark 3.1: from the initial
//!   speed and the initial field), unless the run fixes it;
//! - `LC_intention` holds while the ego closes in on the preceding car and U >= U_B
//!   (gap <= d_B), until the ego's centre crosses into the target lane;
//! - `LC_safety` holds while P(LC) > 1 - P(LC) (Eq. (7));
//! - a lane change is decided when both hold, and then carried through until the ego is
//!   settled in the target lane (the paper has no abort; the motion layer's corridor
//!   check is the safety net);
//! - lcsim's additions (`lane_change.*`, each switchable off; `params/paper-literal.toml`
//!   switches them all off): an overtaking intention also needs the target lane to be
//!   faster than the own lane by `speed_gain_margin` (the *incentive*); a gap is accepted
//!   only if the follower would not have to brake harder than `follower_decel_safe`
//!   (*politeness*, [`follower_braking`]); and a lane change whose gap closes
//!   (P(LC) < `abort_p_lc`, or the follower would brake harder than
//!   `abort_follower_decel`) before the ego's centre has crossed the lane line is
//!   *aborted* back to its lane, with no new lane change for `abort_hold`. A return to
//!   the preferred lane and a lane that ends need no incentive (they are made for the
//!   road's rule, not for speed); a change the road or the route needs grows bolder as
//!   its deadline nears (`urgency`: rho_e raised toward 1 for the gap acceptance and the
//!   lead headway, the follower's braking judged toward [`follower_braking_to_match`]
//!   and allowed toward `abort_follower_decel`);
//! - lane keeping is decided once U >= U_C (gap <= d_C) without an accepted gap, and held
//!   for the rest of the encounter;
//! - `LK_safety` is 1 when lane keeping is the decision and it is safe: the ego is not
//!   closing in on a preceding car (Table II's low case, 9 m/s behind 10 m/s), or it has
//!   reached point C without an acceptable gap and now follows.

use super::dpf::longitudinal_potential;
use super::fuzzy::{self, Aggressiveness, Level};
use super::gap::{
    assess, follower_braking, follower_braking_krauss, follower_braking_to_match, lead_gap_ahead,
    lead_headway, GapAssessment, GapRejection, GapSide,
};
use super::thresholds::ThresholdGaps;
use crate::params::{LaneChangeParams, Params};
use serde::{Deserialize, Serialize};

/// Another vehicle as the decision core sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    /// A stable identifier (SUMO's vehicle id); a new id starts a new encounter.
    pub id: String,
    /// Bumper-to-bumper gap to the ego (m): ahead for the preceding car and the leader,
    /// behind for the follower. May be <= 0 when the vehicles overlap longitudinally.
    pub gap: f64,
    /// Speed along the road (m/s).
    pub speed: f64,
    /// Acceleration along the road (m/s^2): the change of its speed over the last period
    /// (0 when it was not seen then). The look-ahead of the gap acceptance uses it.
    #[serde(default)]
    pub accel: f64,
}

/// One step's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionInput {
    /// Simulation time (s).
    pub t: f64,
    /// The ego's speed along the road (m/s).
    pub ego_speed: f64,
    /// Index of the lane under the ego's centre (0 = rightmost).
    pub ego_lane: usize,
    /// Lateral offset of the ego's centre from the centre of `ego_lane` (m, left positive).
    pub ego_lateral_offset: f64,
    /// The lane the leader and follower belong to. While a lane change is under way the
    /// caller must pass the lane of [`DecisionOutput::drive_lane`]; otherwise its choice
    /// (left if there is one). `None` when there is no adjacent lane.
    pub target_lane: Option<usize>,
    /// Why `target_lane` is the target: an overtaking candidate, for which the paper's
    /// intention (Eq. 1-4) decides, or a lane the road's rules call for (lcsim's addition).
    #[serde(default)]
    pub target_reason: TargetReason,
    /// The speed the ego would drive on a free road (m/s): the speed of a lane without
    /// a vehicle ahead, for the incentive.
    pub desired_speed: f64,
    /// The vehicle ahead in the ego's lane.
    pub preceding: Option<Neighbour>,
    /// The nearest vehicle ahead in the target lane.
    pub leader: Option<Neighbour>,
    /// The nearest vehicle behind in the target lane.
    pub follower: Option<Neighbour>,
    /// How pressing a change the road or the route needs is, in [0, 1]: 0 with time to
    /// spare, 1 at its deadline (lcsim's addition, see `decision.urgency_time`). The gap
    /// acceptance then judges as a more aggressive driver would, rho_e raised toward 1 by
    /// this share; the politeness limits (the new follower's braking) stay as they are.
    #[serde(default)]
    pub urgency: f64,
}

/// Why a lane is the target of a lane change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetReason {
    /// To pass the preceding car: the paper's intention (past point B) must hold.
    #[default]
    Overtake,
    /// Back to the lane the rule prefers (keep-right: the right lane, once it is free): no
    /// intention needed, the gap acceptance still decides (lcsim's addition).
    ReturnToPreferredLane,
    /// The ego's lane ends ahead: the change is needed, the gap acceptance still decides
    /// (lcsim's addition).
    LaneEnds,
    /// The ego is on an acceleration lane: it must join the main line before the lane
    /// ends; the gap acceptance still decides (lcsim's addition).
    AccelerationLane,
    /// The ego's lane goes on, but not along its route (an exit, a diverge): the change is
    /// needed, the gap acceptance still decides (lcsim's addition).
    Route,
}

/// The manoeuvre the motion layer should execute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// Stay in the current lane.
    LaneKeep,
    /// Move to the target lane.
    LaneChange,
}

/// Where the state machine is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "phase")]
pub enum Phase {
    /// Lane keeping, no decision locked.
    Cruising,
    /// Lane keeping decided at point C for the current encounter.
    KeepingLane,
    /// A lane change from `from` to `to`, decided at `since` (s).
    ChangingLanes {
        /// Lane the ego leaves.
        from: usize,
        /// Lane the ego moves into.
        to: usize,
        /// Simulation time at which the change was decided (s).
        since: f64,
    },
}

/// One step's output: the decision and every quantity behind it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionOutput {
    /// Simulation time (s).
    pub t: f64,
    /// Why the target lane was the target (see [`TargetReason`]); `None` without one.
    #[serde(default)]
    pub target_reason: Option<TargetReason>,
    /// The manoeuvre decided this step.
    pub decision: Decision,
    /// The lane the ego should drive in (the target lane during a lane change).
    pub drive_lane: usize,
    /// State of the state machine after this step.
    pub phase: Phase,
    /// LC_intention: the ego closes in and the gap is at or below d_B (U >= U_B).
    pub lc_intention: bool,
    /// LC_safety: the target-lane gap is accepted, P(LC) > 1 - P(LC) of Eq. (7).
    pub lc_safety: bool,
    /// LK_safety: lane keeping is decided and safe to hold.
    pub lk_safety: bool,
    /// rho_e; `None` until the first encounter (no preceding car seen yet).
    pub rho_e: Option<f64>,
    /// The aggressiveness level of rho_e; `None` until the first encounter.
    pub level: Option<Level>,
    /// The preceding car's field on the ego, Eq. (3); `None` without a preceding car.
    pub u: Option<f64>,
    /// U_B of Eq. (4), the intention threshold of the current encounter.
    pub u_b: Option<f64>,
    /// U_C of Eq. (5), the lane-keeping threshold of the current encounter.
    pub u_c: Option<f64>,
    /// The current gap to the preceding car (m).
    pub d_pe: Option<f64>,
    /// Points A, S, B, C of the current encounter.
    pub thresholds: Option<ThresholdGaps>,
    /// Eq. (6)-(9); `None` without a target lane.
    pub gap_acceptance: Option<GapAssessment>,
    /// True on the step at which a lane change completed (settled in the target lane).
    pub lane_change_completed: bool,
    /// The incentive holds: the target lane is worth an overtaking (always true for a
    /// return, a lane that ends, or with `lane_change.incentive` off).
    #[serde(default = "yes")]
    pub lc_incentive: bool,
    /// The target lane's speed minus the own lane's (m/s), the incentive's measure.
    #[serde(default)]
    pub speed_gain: Option<f64>,
    /// The braking the target lane's follower would need (m/s^2, [`follower_braking`]).
    #[serde(default)]
    pub follower_braking: Option<f64>,
    /// The ego's time headway to the target lane's leader shortly after the decision (s,
    /// [`lead_headway`]).
    #[serde(default)]
    pub lead_headway: Option<f64>,
    /// Which check turned the target gap down, if one did.
    #[serde(default)]
    pub gap_rejected_by: Option<GapRejection>,
    /// True on the step a lane change was aborted (its gap closed before the lane line).
    #[serde(default)]
    pub lane_change_aborted: bool,
}

fn yes() -> bool {
    true
}

impl DecisionOutput {
    /// True at the step a lane change was decided.
    pub fn lane_change_started(&self) -> bool {
        matches!(self.phase, Phase::ChangingLanes { since, .. } if since == self.t)
    }
}

/// Input the decision core refuses: a non-finite or negative quantity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid decision input: {field} = {value} ({reason})")]
pub struct InputError {
    /// Name of the offending input field.
    pub field: &'static str,
    /// The value that was refused.
    pub value: f64,
    /// Why it was refused (e.g. "must be finite").
    pub reason: &'static str,
}

#[derive(Debug, Clone)]
struct Encounter {
    preceding_id: String,
    gaps: ThresholdGaps,
}

/// The stateful decision maker of one ego.
#[derive(Debug, Clone)]
pub struct DecisionMaker {
    params: Params,
    fixed_rho: Option<f64>,
    aggressiveness: Option<Aggressiveness>,
    encounter: Option<Encounter>,
    phase: Phase,
    /// When the last lane change was aborted (s).
    aborted_at: Option<f64>,
}

impl DecisionMaker {
    /// A decision maker with the run's parameters; `fixed_rho` replaces the fuzzy
    /// estimate (clamped to [0, 1]).
    pub fn new(params: Params, fixed_rho: Option<f64>) -> Self {
        let fixed_rho = fixed_rho.map(|r| r.clamp(0.0, 1.0));
        DecisionMaker {
            aggressiveness: fixed_rho.map(|rho_e| Aggressiveness {
                rho_e,
                level: fuzzy::level_of(&params.aggressiveness, rho_e),
                output_strength: [0.0; 3],
            }),
            params,
            fixed_rho,
            encounter: None,
            phase: Phase::Cruising,
            aborted_at: None,
        }
    }

    /// The road numbers its lanes anew (where lanes are added or dropped on the right, the
    /// same lane has another index): lane `i` is now lane `i + shift`. A lane change under
    /// way keeps its lanes; a lane it left that no longer exists becomes the target lane
    /// (the ego is past it, in the lane it moved into: the line counts as crossed).
    pub fn renumber_lanes(&mut self, shift: i32) {
        if let Phase::ChangingLanes { from, to, since } = self.phase {
            let moved = |lane: usize| usize::try_from(lane as i64 + i64::from(shift)).ok();
            if let Some(to) = moved(to) {
                self.phase = Phase::ChangingLanes {
                    from: moved(from).unwrap_or(to),
                    to,
                    since,
                };
            }
        }
    }

    /// The aggressiveness in use, once known.
    pub fn aggressiveness(&self) -> Option<Aggressiveness> {
        self.aggressiveness
    }

    /// Where the state machine is.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Drop a lane change in progress: the motion layer found no safe corridor into the
    /// target lane (Section IV-A), so the ego keeps (or, if it has crossed already, stays
    /// in) the lane it is in, and the decision is taken afresh at the next step.
    pub fn cancel_lane_change(&mut self) {
        if matches!(self.phase, Phase::ChangingLanes { .. }) {
            self.phase = Phase::Cruising;
        }
    }

    /// Whether the run fixed rho_e instead of estimating it.
    pub fn rho_is_fixed(&self) -> bool {
        self.fixed_rho.is_some()
    }

    /// The gap acceptance (Eq. 6-9) of a candidate lane with this leader and follower, at
    /// the ego's aggressiveness (0.5 before it is estimated): how the pilot ranks the
    /// adjacent lanes when both are allowed.
    pub fn assess_gap(
        &self,
        ego_speed: f64,
        leader: Option<&Neighbour>,
        follower: Option<&Neighbour>,
    ) -> GapAssessment {
        let side = |n: Option<&Neighbour>| {
            n.map(|n| GapSide {
                gap: n.gap,
                speed: n.speed,
            })
        };
        assess(
            &self.params.gap_acceptance,
            &self.params.dpf,
            self.aggressiveness.map_or(0.5, |a| a.rho_e),
            ego_speed,
            side(leader),
            side(follower),
        )
    }

    /// Advance one control period.
    pub fn step(&mut self, input: &DecisionInput) -> Result<DecisionOutput, InputError> {
        validate(input)?;
        let completed = self.complete_settled_change(input);
        self.follow_encounter(input);
        let rho_e = self.aggressiveness.map(|a| a.rho_e);
        let field = self.field_reading(input);
        let urgency = urgency_of(input);
        let gap = judge_target_gap(&self.params, rho_e, urgency, input);
        let (speed_gain, lc_incentive) = incentive(&self.params.lane_change, input);

        // A target the road's rules call for (a return to the preferred lane, a lane that
        // ends) needs no intention: only the gap acceptance decides (lcsim's addition; the
        // paper's overtaking keeps its Eq. 1-4 intention).
        let forced = input.target_reason != TargetReason::Overtake && input.target_lane.is_some();
        let lc_intention = self.intention(input, field.past_b && lc_incentive, forced);
        let aborted = self.abort_if_gap_closed(input, &gap);
        self.transition(input, lc_intention && gap.lc_safety, forced, field.past_c);

        let (decision, drive_lane) = match self.phase {
            Phase::ChangingLanes { to, .. } => (Decision::LaneChange, to),
            _ => (Decision::LaneKeep, input.ego_lane),
        };
        let lk_safety = decision == Decision::LaneKeep
            && (!field.closing_in || self.phase == Phase::KeepingLane);

        Ok(DecisionOutput {
            t: input.t,
            target_reason: input.target_lane.map(|_| input.target_reason),
            decision,
            drive_lane,
            phase: self.phase,
            lc_intention,
            lc_safety: gap.lc_safety,
            lk_safety,
            rho_e,
            level: self.aggressiveness.map(|a| a.level),
            u: field.u,
            u_b: field.u_b,
            u_c: field.u_c,
            d_pe: input.preceding.as_ref().map(|pre| pre.gap),
            thresholds: self.encounter.as_ref().map(|e| e.gaps),
            gap_acceptance: gap.acceptance,
            lane_change_completed: completed,
            lc_incentive,
            speed_gain,
            follower_braking: gap.follower_braking,
            lead_headway: gap.lead_headway,
            gap_rejected_by: gap.rejected_by,
            lane_change_aborted: aborted,
        })
    }

    /// End a lane change in progress once the ego has settled in the target lane; true
    /// when it did.
    fn complete_settled_change(&mut self, input: &DecisionInput) -> bool {
        if let Phase::ChangingLanes { to, .. } = self.phase {
            if input.ego_lane == to
                && input.ego_lateral_offset.abs() <= self.params.decision.settle_tolerance
            {
                self.phase = Phase::Cruising;
                self.encounter = None;
                return true;
            }
        }
        false
    }

    /// Start a new encounter when the preceding car appears or changes (estimating rho_e
    /// at the first), end it when there is none; lane keeping decided for the old
    /// encounter is released.
    fn follow_encounter(&mut self, input: &DecisionInput) {
        let p = &self.params;
        match &input.preceding {
            Some(pre)
                if self
                    .encounter
                    .as_ref()
                    .is_none_or(|e| e.preceding_id != pre.id) =>
            {
                let agg = *self.aggressiveness.get_or_insert_with(|| {
                    let u0 = longitudinal_potential(&p.dpf, input.ego_speed - pre.speed, pre.gap);
                    fuzzy::estimate(&p.aggressiveness, u0, input.ego_speed)
                });
                self.encounter = Some(Encounter {
                    preceding_id: pre.id.clone(),
                    gaps: ThresholdGaps::new(
                        &p.thresholds,
                        &p.decision,
                        pre.gap,
                        input.ego_speed,
                        pre.speed,
                        agg.rho_e,
                    ),
                });
                if self.phase == Phase::KeepingLane {
                    self.phase = Phase::Cruising;
                }
            }
            Some(_) => {}
            None => {
                self.encounter = None;
                if self.phase == Phase::KeepingLane {
                    self.phase = Phase::Cruising;
                }
            }
        }
    }

    /// The preceding car's field U (Eq. 3) against the encounter's U_B and U_C (Eq. 4-5).
    fn field_reading(&self, input: &DecisionInput) -> FieldReading {
        let p = &self.params;
        let closing = input
            .preceding
            .as_ref()
            .map(|pre| input.ego_speed - pre.speed);
        let (u, u_b, u_c) = match (&input.preceding, &self.encounter, closing) {
            (Some(pre), Some(enc), Some(c)) => (
                Some(longitudinal_potential(&p.dpf, c, pre.gap.max(0.0))),
                Some(enc.gaps.u_b(&p.dpf, c)),
                Some(enc.gaps.u_c(&p.dpf, c)),
            ),
            _ => (None, None, None),
        };
        let closing_in = closing.is_some_and(|c| c > 0.0);
        let past = |threshold: Option<f64>| {
            closing_in && matches!((u, threshold), (Some(u), Some(t)) if u >= t)
        };
        FieldReading {
            u,
            u_b,
            u_c,
            closing_in,
            past_b: past(u_b),
            past_c: past(u_c),
        }
    }

    /// LC_intention: during a lane change, until the ego's centre has crossed the lane
    /// line; otherwise `wanted` (past point B, with the incentive) or `forced` (a target
    /// the road's rules call for).
    fn intention(&self, input: &DecisionInput, wanted: bool, forced: bool) -> bool {
        match self.phase {
            // The intention lasts until the ego's centre has crossed the lane line.
            // (A lane left behind that the road no longer has is `to` itself: crossed.)
            Phase::ChangingLanes { from, to, .. } => from != to && input.ego_lane == from,
            _ => wanted || forced,
        }
    }

    /// Abort (lcsim's addition): the gap closed before the ego crossed the lane line.
    /// True when the lane change in progress was aborted.
    fn abort_if_gap_closed(&mut self, input: &DecisionInput, gap: &GapJudgement) -> bool {
        let lc = &self.params.lane_change;
        if let Phase::ChangingLanes { from, to, .. } = self.phase {
            let closed = gap.acceptance.is_some_and(|g| g.p_lc < lc.abort_p_lc)
                || gap
                    .follower_braking
                    .is_some_and(|b| b > lc.abort_follower_decel);
            if lc.abort && from != to && input.ego_lane == from && closed {
                self.phase = Phase::Cruising;
                self.aborted_at = Some(input.t);
                return true;
            }
        }
        false
    }

    /// The state machine's transition out of lane keeping: a lane change when it is
    /// `wanted` (intention and safety) and no abort holds it back (once lane keeping is
    /// locked, only a `forced` one); otherwise lane keeping is locked at point C.
    fn transition(&mut self, input: &DecisionInput, wanted: bool, forced: bool, past_c: bool) {
        let holding = self
            .aborted_at
            .is_some_and(|t| input.t - t < self.params.lane_change.abort_hold);
        match (self.phase, input.target_lane) {
            (Phase::Cruising | Phase::KeepingLane, Some(to))
                if wanted
                    && !holding
                    && to != input.ego_lane
                    && (self.phase == Phase::Cruising || forced) =>
            {
                self.phase = Phase::ChangingLanes {
                    from: input.ego_lane,
                    to,
                    since: input.t,
                };
            }
            (Phase::Cruising, _) if past_c => self.phase = Phase::KeepingLane,
            _ => {}
        }
    }
}

/// The preceding car's field against the current encounter's thresholds.
struct FieldReading {
    /// U of Eq. (3); none without a preceding car.
    u: Option<f64>,
    /// U_B of Eq. (4).
    u_b: Option<f64>,
    /// U_C of Eq. (5).
    u_c: Option<f64>,
    /// The ego is faster than the preceding car.
    closing_in: bool,
    /// Closing in with U >= U_B.
    past_b: bool,
    /// Closing in with U >= U_C.
    past_c: bool,
}

/// The target lane's gap as the paper's acceptance and lcsim's checks judge it.
struct GapJudgement {
    /// Eq. (6)-(9); none without a target lane.
    acceptance: Option<GapAssessment>,
    /// The braking the target lane's follower would need now (m/s^2).
    follower_braking: Option<f64>,
    /// The ego's time headway to the target lane's leader (s).
    lead_headway: Option<f64>,
    rejected_by: Option<GapRejection>,
    /// LC_safety.
    lc_safety: bool,
}

/// How pressing the target is, in [0, 1]: an overtaking is never urgent.
fn urgency_of(input: &DecisionInput) -> f64 {
    // A change the road or the route needs grows bolder as its deadline nears.
    if input.target_reason == TargetReason::Overtake {
        0.0
    } else {
        input.urgency.clamp(0.0, 1.0)
    }
}

/// The target gap: the paper's acceptance at rho_e raised by `urgency`, then lcsim's
/// politeness (the new follower's braking, the headway to the new leader) and look-ahead.
fn judge_target_gap(
    p: &Params,
    rho_e: Option<f64>,
    urgency: f64,
    input: &DecisionInput,
) -> GapJudgement {
    let rho = rho_e.unwrap_or(0.5);
    let urgent_rho = rho + (1.0 - rho) * urgency;
    let acceptance = input.target_lane.map(|_| {
        let side = |n: &Option<Neighbour>| {
            n.as_ref().map(|n| GapSide {
                gap: n.gap,
                speed: n.speed,
            })
        };
        assess(
            &p.gap_acceptance,
            &p.dpf,
            urgent_rho,
            input.ego_speed,
            side(&input.leader),
            side(&input.follower),
        )
    });
    // Politeness (lcsim's addition): the new follower's braking.
    let lc = &p.lane_change;
    let braking = input
        .follower
        .as_ref()
        .filter(|_| input.target_lane.is_some())
        .map(|f| estimate_follower_braking(lc, urgency, f.speed, input.ego_speed, f.gap));
    // The limit rises with urgency from follower_decel_safe to abort_follower_decel
    // (the braking at which a change under way is given up).
    let urgent_extra = urgency * (lc.abort_follower_decel - lc.follower_decel_safe).max(0.0);
    let braking_limit = lc.follower_decel_safe + urgent_extra;
    let ahead = look_ahead(lc, urgency, urgent_extra, input);
    let closing = ahead.is_some_and(|(min_gap, _)| min_gap < lc.follower_min_gap);
    let braking_ahead = match (braking, ahead.and_then(|a| a.1)) {
        (Some(now), Some(then)) => Some(now.max(then)),
        (now, then) => now.or(then),
    };
    let impolite = lc.politeness && braking_ahead.is_some_and(|b| b > braking_limit);
    let headway = input
        .leader
        .as_ref()
        .filter(|_| input.target_lane.is_some())
        .map(|l| lead_headway(l.gap, l.speed, input.ego_speed, lc.lead_headway_horizon));
    let required_headway = lc.lead_headway_min * (1.0 - urgent_rho);
    let tailgating = lc.politeness && headway.is_some_and(|h| h < required_headway);
    let rejected_by = acceptance.and_then(|g| gap_rejection(&g, impolite, tailgating, closing));
    GapJudgement {
        acceptance,
        follower_braking: braking,
        lead_headway: headway,
        rejected_by,
        lc_safety: acceptance.is_some() && rejected_by.is_none(),
    }
}

/// A follower faster than the ego by no more than this holds its distance rather than
/// closes in (m/s): SUMO's speed noise (sigma) at motorway speeds.
const HOLDING_SPEED_MPS: f64 = 0.5;

/// The braking the target lane's follower would need (m/s^2), at speed `v_f` with the
/// ego at `v_e` cutting in `gap` ahead of it.
fn estimate_follower_braking(
    lc: &LaneChangeParams,
    urgency: f64,
    v_f: f64,
    v_e: f64,
    gap: f64,
) -> f64 {
    // The follower brakes as the harder of the IDM (MOBIL's estimate) and SUMO's Krauss
    // would make it. An urgent change is judged on the IDM alone, toward what avoiding
    // the ego takes: Krauss's all-or-nothing 4.5 m/s^2 aborted the changes to an exit
    // again and again until the exit was missed (seed:exit:99, tests/journeys.rs).
    let idm = follower_braking(lc, v_f, v_e, gap);
    if urgency <= 0.0 {
        return idm.max(follower_braking_krauss(lc, v_f, v_e, gap));
    }
    // An urgent change asks of the follower, in proportion, only the braking
    // that avoiding the ego takes.
    let to_match = follower_braking_to_match(lc, v_f, v_e, gap);
    // A follower holding the ego's speed, or slower, is judged by what avoiding the ego
    // takes alone: the IDM's interaction term brakes it for a gap below its desired one
    // even with nothing closing, which kept an ego beside a car of SUMO's that held 4.7 m
    // behind it at its speed (it will not pass on the right) until the exit was missed
    // (`lcsim run --scenario seed:exit:1`, tests/journeys.rs).
    let holding = v_f <= v_e + HOLDING_SPEED_MPS;
    if holding || !(idm.is_finite() && to_match.is_finite()) {
        idm.min(to_match)
    } else {
        idm.min((1.0 - urgency) * idm + urgency * to_match)
    }
}

/// The look-ahead (lcsim's addition): the gaps as they will be during the change, as
/// (the smallest gap to the new leader, the new follower's braking then); none when it
/// is off or there is no target lane.
fn look_ahead(
    lc: &LaneChangeParams,
    urgency: f64,
    urgent_extra: f64,
    input: &DecisionInput,
) -> Option<(f64, Option<f64>)> {
    // The ego may brake harder with urgency, as the follower may.
    (lc.lookahead && input.target_lane.is_some()).then(|| {
        let ego_decel = lc.lookahead_ego_decel + urgent_extra;
        let lead = lead_gap_ahead(
            input.leader.as_ref().map(|l| (l.gap, l.speed, l.accel)),
            input.ego_speed,
            ego_decel,
            lc.lookahead_time,
        );
        // The follower keeps accelerating if it is (braking is taken as constant
        // speed: it may end any moment); the ego is where the lead look-ahead puts it.
        // Not for an urgent change: there the follower's braking is judged toward what
        // avoiding the ego takes (`follower_braking_to_match`), and judged 2.5 s on as
        // well it kept a merging ego waiting at the end of its acceleration lane until
        // it merged from a standstill (seed:merge:4, tests/journeys.rs).
        let braking_then = input.follower.as_ref().filter(|_| urgency <= 0.0).map(|f| {
            let (h, a_f) = (lc.lookahead_time, f.accel.max(0.0));
            let v_f = f.speed.max(0.0) + a_f * h;
            let gap = f.gap + lead.ego_travel - (f.speed.max(0.0) * h + 0.5 * a_f * h * h);
            estimate_follower_braking(lc, urgency, v_f, lead.ego_speed, gap)
        });
        (lead.min_gap, braking_then)
    })
}

/// Which check turns the gap down, in the order they are reported: the paper's
/// acceptance first.
fn gap_rejection(
    g: &GapAssessment,
    impolite: bool,
    tailgating: bool,
    closing: bool,
) -> Option<GapRejection> {
    if !g.accept {
        Some(if g.p_lead <= g.p_lag {
            GapRejection::LeadGap
        } else {
            GapRejection::LagGap
        })
    } else if impolite {
        Some(GapRejection::FollowerBraking)
    } else if tailgating {
        Some(GapRejection::LeadHeadway)
    } else if closing {
        Some(GapRejection::LeadClosing)
    } else {
        None
    }
}

/// The incentive (lcsim's addition), as (the target lane's speed minus the own lane's,
/// whether it holds): each lane's speed is its vehicle ahead's (the desired speed on a
/// free lane, or past the lookahead), at most the desired speed.
fn incentive(lc: &LaneChangeParams, input: &DecisionInput) -> (Option<f64>, bool) {
    let lane_speed = |n: &Option<Neighbour>| {
        let far = lc.incentive_lookahead_time * input.ego_speed;
        n.as_ref()
            .filter(|n| n.gap <= far)
            .map_or(input.desired_speed, |n| n.speed.min(input.desired_speed))
    };
    let speed_gain = input
        .target_lane
        .map(|_| lane_speed(&input.leader) - lane_speed(&input.preceding));
    let lc_incentive = !lc.incentive
        || input.target_reason != TargetReason::Overtake
        || speed_gain.is_some_and(|g| g >= lc.speed_gain_margin);
    (speed_gain, lc_incentive)
}

fn validate(input: &DecisionInput) -> Result<(), InputError> {
    let check = |field, value: f64, non_negative: bool| {
        if !value.is_finite() {
            Err(InputError {
                field,
                value,
                reason: "must be finite",
            })
        } else if non_negative && value < 0.0 {
            Err(InputError {
                field,
                value,
                reason: "must be >= 0",
            })
        } else {
            Ok(())
        }
    };
    check("t", input.t, false)?;
    check("ego_speed", input.ego_speed, true)?;
    check("ego_lateral_offset", input.ego_lateral_offset, false)?;
    check("desired_speed", input.desired_speed, true)?;
    check("urgency", input.urgency, true)?;
    for (name, n) in [
        ("preceding", &input.preceding),
        ("leader", &input.leader),
        ("follower", &input.follower),
    ] {
        if let Some(n) = n {
            check(name, n.gap, false)?;
            check(name, n.speed, true)?;
        }
    }
    Ok(())
}
