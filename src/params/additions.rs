//! lcsim's additions to the paper, each switchable off for the paper-literal behaviour
//! (`params/paper-literal.toml` switches all of them off): comfort limits on the MPC's
//! plan, and the lane-change incentive, politeness and abort of the decision. The paper
//! has none of them; the traffic-seed runs (`lcsim report`, tests/seeds.rs) measured why a motorway needs them (lateral acceleration
//! of 9-10 m/s^2 at 29 m/s, lane changes into slower lanes, followers braking at 6 m/s^2).

use super::ParamRange;
use crate::param_section;

param_section! {
    /// Comfort limits the MPC keeps along its plan (lcsim's addition).
    ///
    /// Soft constraints on the predicted lateral acceleration, yaw rate and lateral jerk:
    /// |q_k| <= limit + s with one slack s >= 0 per quantity and an exact (linear) plus a
    /// quadratic penalty on s, so the QP stays feasible when the current state already
    /// breaks a limit and the limits hold whenever they can.
    pub struct ComfortParams {
        /// Keep the comfort limits (false: the paper's MPC, no such constraints)
        enabled: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on, since the paper's cost alone steers at the same peak yaw rate at every speed (measured: 9.4 m/s^2 lateral at 30 m/s)";
        /// Largest planned |a_y|, the lateral acceleration of the centre of mass
        lateral_accel_max: f64 = 3.0, unit = "m/s^2", range = ParamRange::above(0.0, 15.0),
            source = "chosen: under nuPlan's comfort check (4.89 m/s^2, nuplan-devkit ego_lat_acceleration) with room for the tracking error, and inside the linear range of the tyre model (slip angles about 1 deg)";
        /// Largest planned |r|, the yaw rate
        yaw_rate_max: f64 = 0.95, unit = "rad/s", range = ParamRange::above(0.0, 5.0),
            source = "chosen: nuPlan's comfort check (ego_yaw_rate 0.95 rad/s); binds only below about 3 m/s, where the lateral limit does not";
        /// Largest planned |d a_y / dt|, the lateral jerk (difference of consecutive stages)
        lateral_jerk_max: f64 = 8.0, unit = "m/s^3", range = ParamRange::above(0.0, 100.0),
            source = "chosen: about nuPlan's jerk limit (8.37 m/s^3, longitudinal; it has no lateral one). Measured on free-road lane changes at 10-33 m/s: 5 made the linearised limit fight the approach envelope below 15 m/s (0.3 m overshoot, 7.5 s to settle at 10 m/s), 8 and 15 did not; the executed peak jerk is 4-12 m/s^3 (the limit is soft and linearised)";
        /// Lateral deceleration the approach envelope plans with: the ego's lateral speed toward the target lane's centre stays below sqrt(2 approach_decel e), e the distance still to go
        approach_decel: f64 = 1.5, unit = "m/s^2", range = ParamRange::above(0.0, 15.0),
            source = "chosen: half of lateral_accel_max, so that the jerk-limited turn-in toward the lane centre still fits under the lateral limit; measured overshoot without it up to 1 m at 30 m/s";
        /// Lateral speed the approach envelope allows at the lane centre itself (keeps it smooth there)
        approach_speed_floor: f64 = 0.3, unit = "m/s", range = ParamRange::above(0.0, 10.0),
            source = "chosen: well below a lane change's lateral speeds (2-3 m/s), above the lane-keeping corrections";
        /// Linear (exact-penalty) weight on each limit's relative violation (the slack)
        slack_weight_linear: f64 = 10000.0, unit = "1", range = ParamRange::above(0.0, 1e9),
            source = "chosen: an exact penalty must outweigh the other terms' pull at a limit; 1000 let a keep-right return at 30 m/s plan through the lateral limit (5.05 m/s^2 executed, seed 73), 1e4 and 1e5 kept it (3.5)";
        /// Quadratic weight on each limit's relative violation (keeps the QP strictly convex in it)
        slack_weight_quadratic: f64 = 10000.0, unit = "1", range = ParamRange::above(0.0, 1e9),
            source = "chosen: the same as the linear weight";
        /// How many comfort rows (about 80 at H_p = 10, the lane-change floor's included) a screened QP holds when the QP without them breaks a limit: those that bind or break, then the nearest to their limits; the answer is the full QP's whatever the number (see motion::mpc::QpWorkspace), only the time changes
        screened_rows: usize = 16, unit = "1", range = ParamRange::closed(1.0, 1000.0),
            source = "measured (Table II lane change, closed loop, debug build on a loaded machine): p95 of the control step 204 us with 16, 224 with 24, 497 with 8 (more rounds); every row in every QP made the median step 342 us against 57 without the limits";
    }
}

param_section! {
    /// The lane-change decision's additions (lcsim's): an incentive (the target lane must
    /// be faster), politeness to the target lane's follower, and the abort of a lane change
    /// whose gap closes before the ego has crossed the lane line.
    pub struct LaneChangeParams {
        /// Overtake only into a lane that is faster than the own lane by speed_gain_margin (MOBIL's advantage term, on speeds); false: the paper's intention alone decides
        incentive: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on; without it the ego changed back behind the slower car it had left (measured on the traffic seeds, `lcsim report`)";
        /// How much faster the target lane must be: its leader's speed (or the desired speed on a free lane) against the preceding car's
        speed_gain_margin: f64 = 1.0, unit = "m/s", range = ParamRange::closed(0.0, 20.0),
            source = "chosen: MOBIL's switching threshold (0.1-0.2 m/s^2 of acceleration advantage, Kesting, Treiber and Helbing 2007) held for about 5-10 s of the manoeuvre";
        /// A leader farther ahead than this time at the ego's speed does not slow the lane (it counts as free road)
        incentive_lookahead_time: f64 = 6.0, unit = "s", range = ParamRange::above(0.0, 60.0),
            source = "chosen: as decision.keep_right_headway";
        /// Reject a gap whose follower would have to brake harder than follower_decel_safe (MOBIL's safety criterion); false: the paper's gap acceptance alone decides
        politeness: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on; without it aggressive egos cut in 5-6 m ahead of followers, which SUMO braked at up to 6 m/s^2 (measured on the traffic seeds, `lcsim report`)";
        /// b_safe, the hardest braking the ego may cause the target lane's follower
        follower_decel_safe: f64 = 3.0, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: under MOBIL's b_safe = 4 m/s^2 (Kesting et al. 2007), so that SUMO's followers stay below 4 m/s^2";
        /// The follower's time headway T in the IDM estimate of its braking
        follower_time_headway: f64 = 1.0, unit = "s", range = ParamRange::above(0.0, 10.0),
            source = "chosen: SUMO's default tau (1 s) for its car-following models";
        /// The follower's standstill gap s_0 in the IDM estimate
        follower_min_gap: f64 = 2.5, unit = "m", range = ParamRange::closed(0.0, 20.0),
            source = "chosen: SUMO's default minGap (2.5 m)";
        /// The follower's maximum acceleration a in the IDM estimate
        follower_accel: f64 = 2.6, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: SUMO's default accel for passenger cars (2.6 m/s^2)";
        /// The follower's comfortable deceleration b in the IDM estimate
        follower_decel: f64 = 4.5, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: SUMO's default decel for passenger cars (4.5 m/s^2)";
        /// Reject a gap whose leader the ego would follow too closely: the time headway to the new leader lead_headway_horizon after the decision (at constant speeds) must be at least lead_headway_min (1 - rho_e), personalised like the paper's critical gaps (Eq. (6): beta (1 - rho_e)); lcsim's, part of politeness
        lead_headway_min: f64 = 0.6, unit = "s", range = ParamRange::closed(0.0, 10.0),
            source = "chosen: a floor, not a comfort headway (ACC systems keep 0.8 s and more, ISO 15622). Eq. (6)-(9) alone accepted 4.5 m lead gaps at 27 m/s (0.17 s) in seeded runs; the paper's Table II gaps are the personalised small gaps it is about and pass (medium: 0.38 s against 0.29 s required at rho_e 0.51; high: 0.27 s against 0.17 s at 0.72)";
        /// See lead_headway_min
        lead_headway_horizon: f64 = 0.0, unit = "s", range = ParamRange::closed(0.0, 10.0),
            source = "chosen: 0, the headway at the decision; with 2 s (the lateral part of a lane change) Table II's aggressive ego, 1 m/s faster than its leader, keeps its lane";
        /// Judge a gap also by what it will be during the lane change: the ego must be able to fall in behind the new leader braking at no more than lookahead_ego_decel (the leader keeping its present deceleration) without coming closer than follower_min_gap, and the new follower's braking (politeness) is estimated both now and lookahead_time on (the follower keeping its present acceleration, the ego its look-ahead speed); false: the gaps as they are at the decision
        lookahead: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on; at the decision alone the acceptance took lead gaps that were closing at 8 m/s behind a braking leader and ended in collisions on 3 of 2000 traffic seeds (seeds 794, 1324, 1600; `lcsim report --seeds 0..2000`)";
        /// How far ahead the look-ahead judges the new follower's braking
        lookahead_time: f64 = 2.5, unit = "s", range = ParamRange::closed(0.0, 10.0),
            source = "measured: the median lane change lasts 2.45 s (`lcsim report --seeds 0..500`, CDT-APF-MPC)";
        /// The hardest braking the look-ahead lets the ego plan to fall in behind its new leader
        lookahead_ego_decel: f64 = 3.0, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: as follower_decel_safe: the ego asks of itself no more braking than of its new follower";
        /// Abort a lane change whose gap closes before the ego's centre has crossed the lane line; false: the paper (no abort)
        abort: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: on; the paper has no abort";
        /// The gap has closed when P(LC) of Eq. (9) falls below this (the acceptance needs 0.5: the gap must have become clearly worse, not flicker at the threshold)
        abort_p_lc: f64 = 0.25, unit = "1", range = ParamRange::closed(0.0, 0.5),
            source = "chosen: half the acceptance threshold";
        /// ... or when the follower would have to brake harder than this
        abort_follower_decel: f64 = 4.0, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: 1 m/s^2 over follower_decel_safe, as abort_p_lc is under the acceptance";
        /// After an abort, no new lane change starts for this long
        abort_hold: f64 = 3.0, unit = "s", range = ParamRange::closed(0.0, 60.0),
            source = "chosen: about the time the ego needs to settle back in its lane";
    }
}
