//! lcsim's additions to the paper, each switchable off for the paper-literal behaviour
//! (`params/paper-literal.toml` switches all of them off): comfort limits on the MPC's
//! plan, and the lane-change incentive, politeness and abort of the decision. The paper
//! has none of them; issue 11 measured why a motorway needs them (lateral acceleration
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
        /// Linear (exact-penalty) weight on each limit's slack
        slack_weight_linear: f64 = 1000.0, unit = "1/unit of the limit", range = ParamRange::above(0.0, 1e9),
            source = "chosen: larger than any gradient of the other cost terms at a limit (a few hundred), so the slack is zero whenever the limits can be kept";
        /// Quadratic weight on each limit's slack (keeps the QP strictly convex in it)
        slack_weight_quadratic: f64 = 1000.0, unit = "1/unit^2", range = ParamRange::above(0.0, 1e9),
            source = "chosen: the same order as the linear weight";
    }
}
