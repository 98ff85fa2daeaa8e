//! Recorded drivers: how lane changes and decision events are read from recorded
//! trajectories (highD and its kin), and how the decision's parameters are fitted to them
//! (`lcsim calibrate --tracks`). None of it is the paper's: the paper has no recordings.

use super::ParamRange;
use crate::param_section;

param_section! {
    /// Lane changes and decision events of recorded vehicles, and the fit of the decision
    /// to them.
    pub struct RecordingParams {
        /// Lateral speed toward the new lane above which a lane change is under way (its start)
        start_lateral_speed: f64 = 0.1, unit = "m/s", range = ParamRange::above(0.0, 5.0),
            source = "chosen: a tenth of a lane change's lateral speed (0.5-1 m/s); lcsim's egos keeping their lane stay below it (tests/highd.rs finds their changes where their traces have them)";
        /// Longest a lane change may take from its start to the crossing of the marking
        max_manoeuvre: f64 = 5.0, unit = "s", range = ParamRange::above(0.0, 30.0),
            source = "chosen: lcsim's egos take about 1.2 s from the start to the crossing (the dense-scenario runs of tests/driver_fit.rs); a human driver's change may take several times as long";
        /// Least time in the old and in the new lane for a crossing to be a lane change (a shorter visit is a wobble across the line)
        min_hold: f64 = 1.0, unit = "s", range = ParamRange::closed(0.0, 30.0),
            source = "chosen: longer than a vehicle's centre takes to drift back across a marking it touched";
        /// Time after the crossing still counted as the lane change (no decision events)
        settle_time: f64 = 1.0, unit = "s", range = ParamRange::closed(0.0, 30.0),
            source = "chosen: the second half of a lateral manoeuvre; the decision's own settling (decision.settle_tolerance) ends it if later";
        /// How long a decision precedes the start of the lateral motion it commands: a change's decision is dated this much before its start
        decision_lead: f64 = 0.15, unit = "s", range = ParamRange::closed(0.0, 5.0),
            source = "measured: three frames at 20 Hz from the decision to a lateral speed above 0.1 m/s in every left change of lcsim's own egos (`lcsim run --sumocfg sumo_networks/dense_three_lane.sumocfg --penetration 0.18 --seed 5`, exported); a recorded driver's is unknown and taken alike";
        /// Time between a vehicle's decision events that did not start a change
        event_period: f64 = 0.5, unit = "s", range = ParamRange::above(0.0, 60.0),
            source = "chosen: ten of the decision's periods; at its own 0.05 s neighbouring events would be near copies";
        /// Probability of a lane change the model cannot explain, and of none where it expects one (a lapse)
        lapse: f64 = 0.005, unit = "1", range = ParamRange::open(0.0, 0.5),
            source = "chosen: keeps one odd event from deciding a fit (a log-likelihood of ln 0.005 = -5.3 at worst)";
        /// Smallest spread of the gap at which a recorded intention starts around d_B (tau_gap)
        noise_gap_min: f64 = 0.05, unit = "m", range = ParamRange::above(0.0, 100.0),
            source = "chosen: about a frame's travel at a closing speed of 1 m/s (0.04-0.05 m at 20-25 Hz)";
        /// Smallest spread of the gap acceptance around P(LC) = 1/2 (tau_p, logit units)
        noise_logit_min: f64 = 0.02, unit = "1", range = ParamRange::above(0.0, 100.0),
            source = "chosen: P(LC) of 0.505 against 0.495 then still tells apart (a deterministic driver is this sharp)";
        /// Parameter points a fit screens on a grid before its simplex (each with nine decision noises)
        fit_screening_points: usize = 120, unit = "1", range = ParamRange::closed(1.0, 1_000_000.0),
            source = "chosen: 120 points for one parameter, ten an axis for two, four for three (the identifiability test's eta_l lies beyond plateaus a simplex from the defaults does not leave)";
        /// Nelder-Mead runs of a fit, each from the best point so far with a simplex half the size
        fit_restarts: usize = 3, unit = "1", range = ParamRange::closed(1.0, 100.0),
            source = "chosen: a simplex can stall on the likelihood's plateaus; restarting it from its best point, smaller each time, is the usual remedy";
        /// Likelihood evaluations one Nelder-Mead run may take
        fit_evaluations: usize = 400, unit = "1", range = ParamRange::closed(10.0, 1_000_000.0),
            source = "chosen: a run stops earlier once its simplex's likelihoods agree to 1e-9; ample for the few parameters (and two noises) a fit takes";
        /// Lane changes a recorded driver needs for its own rho_e to be fitted
        min_changes_per_driver: usize = 2, unit = "1", range = ParamRange::closed(1.0, 1000.0),
            source = "chosen: one change bounds rho_e from one side only";
    }
}
