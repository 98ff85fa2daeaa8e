//! The parameter sections. Each field: default, unit, and where the value comes from.
//! "paper" means `spec/paper.md`; "chosen" means the paper leaves it open and the reason
//! follows; "calibrated" means fitted so that the paper's reported results come out.

use super::{require, require_increasing, ParamRange, ParamsError};
use crate::param_section;

param_section! {
    /// Dynamic potential field, Eq. (1) and its longitudinal form Eq. (3).
    pub struct DpfParams {
        /// alpha, peak of the velocity part U_delta
        alpha: f64 = 1.0, unit = "1", range = ParamRange::above(0.0, 1000.0),
            source = "chosen: U is a dimensionless index; only its ratio to the fuzzy breakpoints and to kappa matters, and both are set against this scale";
        /// A_f, peak of the distance part U_rd
        a_f: f64 = 1.0, unit = "1", range = ParamRange::above(0.0, 1000.0),
            source = "chosen: as alpha (so A = alpha * A_f = 1 in Eq. (3))";
        /// a in eta(dv) = a sign(dv)|dv|, the von Mises concentration per unit speed difference
        a: f64 = 1.0, unit = "s/m", range = ParamRange::above(0.0, 10.0),
            source = "chosen: a 3 m/s closing speed (Table II, medium) gives eta = 3, a clearly skewed but not degenerate von Mises shape";
        /// sigma_x, longitudinal convergence coefficient
        sigma_x: f64 = 25.0, unit = "m", range = ParamRange::above(0.0, 1000.0),
            source = "chosen: at Table II's 35 m the field keeps exp(-35^2/(2*25^2)) = 38% of its peak, so it is felt over the whole approach";
        /// sigma_y, lateral convergence coefficient (2-D form, Eq. (1))
        sigma_y: f64 = 1.75, unit = "m", range = ParamRange::above(0.0, 100.0),
            source = "chosen: half the 3.5 m lane width of Section V-A, so the field of a vehicle fades across one lane";
        /// b, shape exponent of U_rd (1 = Gaussian)
        b: f64 = 1.0, unit = "1", range = ParamRange::above(0.0, 10.0),
            source = "chosen: Gaussian decay; the paper gives no value";
        /// I, the constant subtracted in U_delta's numerator
        i_const: f64 = 1.0, unit = "1", range = ParamRange::closed(0.0, 100.0),
            source = "chosen: with I = 1 the field vanishes at equal speeds and changes sign with the closing speed, matching Section III-A (a slower ego feels no push to change lanes)";
    }
}

param_section! {
    /// Fuzzy estimation of the aggressiveness rho_e (Section III-B, Table I).
    ///
    /// Each input has five terms given by five increasing centres c0..c4: term 0 is a
    /// Z-shaped (falling spline) membership from c0 to c1, terms 1-3 are triangles
    /// (c[k-1], c[k], c[k+1]), term 4 is an S-shaped (rising spline) membership from c3 to
    /// c4. The output terms are triangles on [0, 1].
    pub struct AggressivenessParams {
        /// Centres of the potential-field terms VS, S, M, L, VL (input: U0 = U(v_e0 - v_p0, d_pe0))
        field_centres: [f64; 5] = [-0.031246, 0.098951, 0.229148, 0.359345, 0.489542], unit = "1", range = ParamRange::closed(-1000.0, 1000.0),
            source = "calibrated: evenly spaced; offset and spacing fitted with the velocity spacing so that Table II gives the paper's rho_e (13 m/s: 0.5139, 15 m/s: 0.7163, 9 m/s: 0.2969) under the DPF defaults; `lcsim calibrate` redoes the fit";
        /// Centres of the velocity terms VL, L, M, H, VH (input: the ego's initial speed v_e0)
        velocity_centres: [f64; 5] = [5.0, 7.993011, 10.986022, 13.979034, 16.972045], unit = "m/s", range = ParamRange::closed(0.0, 50.0),
            source = "calibrated: evenly spaced from 5 m/s (chosen), spacing fitted with field_centres (see there)";
        /// Output term L (low aggressiveness) as a triangle [left, peak, right]
        output_low: [f64; 3] = [0.0, 0.0, 0.5], unit = "1", range = ParamRange::closed(0.0, 1.0),
            source = "chosen: the three output triangles cross at 1/3 and 2/3, so the level read off rho_e is low below 1/3, high above 2/3";
        /// Output term M (medium) as a triangle [left, peak, right]
        output_medium: [f64; 3] = [0.25, 0.5, 0.75], unit = "1", range = ParamRange::closed(0.0, 1.0),
            source = "chosen: see output_low";
        /// Output term H (high) as a triangle [left, peak, right]
        output_high: [f64; 3] = [0.5, 1.0, 1.0], unit = "1", range = ParamRange::closed(0.0, 1.0),
            source = "chosen: see output_low";
        /// Weights of the 20 rules of Table I, in the table's order
        rule_weights: [f64; 20] = [1.0; 20], unit = "1", range = ParamRange::closed(0.0, 1.0),
            source = "paper: Table I (all 1)";
        /// Samples of the output universe [0, 1] for the centroid (COG) integral
        centroid_samples: usize = 2001, unit = "1", range = ParamRange::closed(11.0, 1_000_001.0),
            source = "chosen: the midpoint rule's error is then below 1e-6, far under the 1e-4 digits the paper reports";
    }
}

impl AggressivenessParams {
    pub(crate) fn check(&self) -> Result<(), ParamsError> {
        // Each value's range is checked with its declaration; here, the order within.
        require_increasing(&self.field_centres, "aggressiveness.field_centres")?;
        require_increasing(&self.velocity_centres, "aggressiveness.velocity_centres")?;
        for (key, tri) in [
            ("aggressiveness.output_low", &self.output_low),
            ("aggressiveness.output_medium", &self.output_medium),
            ("aggressiveness.output_high", &self.output_high),
        ] {
            require(
                tri[0] <= tri[1] && tri[1] <= tri[2] && tri[0] < tri[2],
                key,
                "a triangle needs left <= peak <= right and left < right",
            )?;
        }
        Ok(())
    }
}

param_section! {
    /// Personalised thresholds: minimal safe distance d_s, Eq. (2); intention threshold
    /// U_B, Eq. (4); lane-keeping threshold U_C, Eq. (5).
    pub struct ThresholdParams {
        /// t_r, reaction time of the automated ego
        t_r: f64 = 0.1, unit = "s", range = ParamRange::closed(0.0, 10.0),
            source = "paper: Section III-C (0.1 s for an automated vehicle)";
        /// t_i, build-up time of the deceleration
        t_i: f64 = 0.15, unit = "s", range = ParamRange::closed(0.0, 10.0),
            source = "paper gives 0.1-0.2 s; the midpoint is used";
        /// d_o, clearance left after the ego has slowed to the preceding car's speed
        d_o: f64 = 2.0, unit = "m", range = ParamRange::closed(0.0, 100.0),
            source = "paper: Section III-C";
        /// a_max, maximum deceleration of the ego and the preceding car
        a_max: f64 = 5.0, unit = "m/s^2", range = ParamRange::above(0.0, 20.0),
            source = "chosen: the ego's braking bound a_x >= -5 m/s^2 of Section V-A";
        /// beta_i, personalisation coefficient of the thresholds in Eq. (4)-(5)
        beta_i: f64 = 1.25, unit = "1", range = ParamRange::closed(0.0, 10.0),
            source = "calibrated: places point B for Table II medium (rho_e 0.5139) where the paper reports the intention, at x of about 35 m";
    }
}

param_section! {
    /// Probabilistic lead/lag gap acceptance, Eq. (6)-(9): ln G = eta + kappa U + beta (1 - rho_e).
    pub struct GapAcceptanceParams {
        /// eta_l, constant of the lead critical gap (ln of metres)
        eta_l: f64 = 1.127, unit = "ln(m)", range = ParamRange::closed(-10.0, 10.0),
            source = "published analogue: MIT lead critical-gap constant (Toledo 2003, as in OpenTrafficSim's ToledoLaneChangeParameters)";
        /// kappa_l, weight of the leader's field in the lead critical gap
        kappa_l: f64 = 0.3, unit = "1", range = ParamRange::closed(-10.0, 10.0),
            source = "chosen (no published analogue): a field of 0.2 (1 m/s closing at 4 m) widens the gap by 6%";
        /// beta_l, weight of cautiousness (1 - rho_e) in the lead critical gap
        beta_l: f64 = 0.4, unit = "1", range = ParamRange::closed(0.0, 10.0),
            source = "chosen (no published analogue): the most cautious driver needs a 1.5x larger lead gap than the most aggressive";
        /// sigma_l, standard deviation of ln G_l
        sigma_l: f64 = 1.217, unit = "ln(m)", range = ParamRange::above(0.0, 10.0),
            source = "published analogue: MIT lead model (Toledo 2003)";
        /// eta_f, constant of the lag critical gap (ln of metres)
        eta_f: f64 = 0.968, unit = "ln(m)", range = ParamRange::closed(-10.0, 10.0),
            source = "published analogue: MIT lag critical-gap constant (Toledo 2003)";
        /// kappa_f, weight of the follower's field in the lag critical gap
        kappa_f: f64 = 0.3, unit = "1", range = ParamRange::closed(-10.0, 10.0),
            source = "chosen (no published analogue): as kappa_l";
        /// beta_f, weight of cautiousness (1 - rho_e) in the lag critical gap
        beta_f: f64 = 0.4, unit = "1", range = ParamRange::closed(0.0, 10.0),
            source = "chosen (no published analogue): as beta_l";
        /// sigma_f, standard deviation of ln G_f
        sigma_f: f64 = 0.622, unit = "ln(m)", range = ParamRange::above(0.0, 10.0),
            source = "published analogue: MIT lag model (Toledo 2003)";
    }
}

param_section! {
    /// The decision maker's own settings (how the equations are stepped in time).
    pub struct DecisionParams {
        /// Lateral distance from the target lane's centre within which a lane change counts as completed
        settle_tolerance: f64 = 0.2, unit = "m", range = ParamRange::above(0.0, 1.75),
            source = "chosen: about 6% of the 3.5 m lane width; below SUMO's own lateral resolution that users notice";
        /// Vehicles farther ahead or behind the ego than this are not perceived
        perception_range: f64 = 150.0, unit = "m", range = ParamRange::above(0.0, 2000.0),
            source = "chosen: well beyond Table II's 35 m; farther vehicles neither feel the field (sigma_x = 25 m gives exp(-18) at 150 m) nor matter to a 0.5 s horizon";
        /// A target lane must exist ahead for the distance the ego covers in this time (the lane change's length), or it is not a candidate
        lane_check_time: f64 = 6.0, unit = "s", range = ParamRange::above(0.0, 60.0),
            source = "chosen: Table II's lane changes settle within 5-6.6 s of the decision (README); lanes that end sooner would strand the ego";
        /// The ego changes out of a lane that ends within this distance (a lane drop) without waiting for the intention
        lane_end_lookahead: f64 = 300.0, unit = "m", range = ParamRange::above(0.0, 5000.0),
            source = "chosen (lcsim's addition, the paper has no lane drops): about 10 s at motorway speed, the order of distance at which SUMO's LC2013 makes its strategic changes urgent";
        /// Braking the ego plans with to stop at the end of a lane it has not yet left (an acceleration lane with no gap, the last metres before a diverge)
        lane_end_decel: f64 = 4.5, unit = "m/s^2", range = ParamRange::above(0.0, 9.0),
            source = "chosen (lcsim's addition): SUMO's default passenger-car decel, with which SUMO's own car-following stops a car at the end of its lane; lower values make the ego brake on most of a 95 m acceleration lane, too slow for the main line's gaps (tests/journeys.rs)";
        /// During a lane change, a slower vehicle ahead that the ego's body still overlaps across the road (within 0.5 m) is closed on no faster than leaves this time to collision
        lane_change_ttc_floor: f64 = 2.5, unit = "s", range = ParamRange::above(0.0, 20.0),
            source = "chosen (lcsim's addition): over the 1.5 s the lane-change record's TTC must keep, with room for the MPC's lag in tracking a speed (`lcsim report --seeds 0..2000`: speeding up toward the new leader before the ego had cleared the car it left gave TTCs of 0.83-0.89 s, seeds 367, 445, 1051)";
        /// Deceleration the ego plans with to be down to a lower speed limit ahead (an exit ramp's) where it begins
        limit_decel: f64 = 1.5, unit = "m/s^2", range = ParamRange::above(0.0, 9.0),
            source = "chosen (lcsim's addition): a comfortable brake that its followers can match without braking hard themselves; SUMO's car-following brakes later, at its decel of 4.5 m/s^2 (tests/journeys.rs compares the mean speeds)";
        /// A change the road or the route needs grows urgent over the last urgency_time (at the ego's speed, at least 5 m/s) per change still needed before its deadline: the gap acceptance then judges with rho_e raised toward 1 in proportion
        urgency_time: f64 = 8.0, unit = "s", range = ParamRange::above(0.0, 60.0),
            source = "chosen (lcsim's addition): about the length of a 95 m acceleration lane at ramp speed plus the lane change; SUMO's LC2013 likewise lets urgency lower what it demands of a gap as the lane's end nears";
        /// How fast the ego closes on the middle of the target-lane gap it lines up with before a lane change the route needs: speed offset per metre of distance to it
        gap_align_gain: f64 = 0.25, unit = "1/s", range = ParamRange::above(0.0, 10.0),
            source = "chosen (lcsim's addition): a 4 s time constant, slower than the MPC's speed tracking so the ego does not surge; LC2013 lines up by speeding up or slowing down likewise";
        /// The most the ego's speed differs from the gap's while it lines up with it
        gap_align_max_offset: f64 = 4.0, unit = "m/s", range = ParamRange::above(0.0, 20.0),
            source = "chosen (lcsim's addition): an ego 60 m ahead of the middle of a gap behind it otherwise aimed 15 m/s below the gap's speed and braked at the controller's 5 m/s^2 bound (`lcsim run --scenario seed:exit:99`); 4 m/s drops back 30 m in under 10 s, as LC2013 lines up without braking hard";
        /// A target-lane gap is lined up with only if it leaves this time headway (at the gap's speed, plus 2 m) ahead of and behind the ego
        gap_align_headway: f64 = 1.0, unit = "s", range = ParamRange::above(0.0, 10.0),
            source = "chosen (lcsim's addition): half the 2 s rule; the gap acceptance (Eq. 6-9) and politeness still decide whether the ego enters it";
        /// Under keep-right (keep-left) the preferred lane counts as free when no vehicle in it is ahead within this time headway at the ego's speed, nor slower than the ego
        keep_right_headway: f64 = 6.0, unit = "s", range = ParamRange::above(0.0, 60.0),
            source = "chosen (lcsim's addition): three times the 2 s rule, so that a return is not followed at once by a new overtaking";
        /// Behind a slower car it is not yet following (cruising toward it, or past point B waiting for a gap to overtake), the ego closes in no faster than it can still brake at mpc.floor_decel to the car's speed within the gap less mpc.floor_standstill_gap and this time gap at its speed
        follow_time_gap: f64 = 0.0, unit = "s", range = ParamRange::closed(0.0, 5.0),
            source = "chosen (lcsim's addition, the paper's ego changes lanes before it is this close): cruising at the desired speed until the MPC's constraints stop it had the egos of dense traffic alternate between braking at 5 m/s^2 and coasting (`lcsim run --sumocfg sumo_networks/dense_three_lane.sumocfg --ego ego --penetration 0.1 --seed 1 --duration 20`: 19.0 harsh-braking stretches per ego veh-km, 0.4 with this braking curve, 0 with 0.3 s); 0 s leaves Table II and the traffic seeds 0..20 as they were, 0.3 s already delays seed 11's decision by 0.45 s (`lcsim regress --seeds 0..20`)";
        /// Keep point C at or above point S (d_C >= d_s) even for a very aggressive ego
        clamp_c_to_s: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: Section III-C requires C above S, but Eq. (5) puts C below S once exp(beta_i rho_e)/e > 1; the clamp keeps the paper's intent";
    }
}
