//! Parameter sections of the motion core (paper Section IV, bounds of Section V-A).
//! Same conventions as `sections.rs`: "paper" is `spec/paper.md`, "chosen" gives the
//! reason, "notes" is the project's measured notes (`shared/notes/mpc-and-cdt.md`).

use super::{require, ParamRange, ParamsError};
use crate::param_section;

param_section! {
    /// The ego's 3-DOF dynamic bicycle, Eq. (11), with linear tyres.
    ///
    /// Cornering stiffnesses are per tyre: Eq. (11) multiplies the tyre force by 2 (two tyres
    /// per axle), so the axle stiffness is 2 c_f and 2 c_r.
    pub struct VehicleParams {
        /// m, mass of the ego
        mass: f64 = 1500.0, unit = "kg", range = ParamRange::above(0.0, 50_000.0),
            source = "chosen: mid-size passenger car, the set of the project's reference NMPC (notes); same order as Rajamani, Vehicle Dynamics and Control (2nd ed. 2012), sedan example m = 1573 kg";
        /// I_z, yaw moment of inertia
        yaw_inertia: f64 = 2500.0, unit = "kg m^2", range = ParamRange::above(0.0, 1e6),
            source = "chosen: with mass (notes' reference set; Rajamani's sedan has 2873 kg m^2)";
        /// l_f, distance from the centre of mass to the front axle
        l_f: f64 = 1.2, unit = "m", range = ParamRange::above(0.0, 10.0),
            source = "chosen: with mass (notes' reference set; wheelbase 2.8 m)";
        /// l_r, distance from the centre of mass to the rear axle
        l_r: f64 = 1.6, unit = "m", range = ParamRange::above(0.0, 10.0),
            source = "chosen: with mass (notes' reference set); l_r > l_f with equal stiffnesses gives a mildly understeering car";
        /// C_f, cornering stiffness of one front tyre (F_cf = C_f alpha_f)
        c_f: f64 = 80000.0, unit = "N/rad", range = ParamRange::above(0.0, 1e7),
            source = "chosen: 80 kN/rad per tyre, the value of the notes' reference set and of Rajamani's sedan example (per tyre, as Eq. (11)'s factor 2 implies)";
        /// C_r, cornering stiffness of one rear tyre (F_cr = C_r alpha_r)
        c_r: f64 = 80000.0, unit = "N/rad", range = ParamRange::above(0.0, 1e7),
            source = "chosen: as c_f";
        /// Length of the ego's body, for collision checks and the target region
        length: f64 = 4.5, unit = "m", range = ParamRange::above(0.0, 20.0),
            source = "chosen: the project's Table II geometry (4.5 m x 1.8 m for every car)";
        /// w, width of the ego's body (also the w of Eq. (10))
        width: f64 = 1.8, unit = "m", range = ParamRange::above(0.0, 3.5),
            source = "chosen: the project's Table II geometry; Eq. (10) uses the vehicle width w";
        /// Lowest longitudinal speed used in the tyre slip angles (they divide by v_x)
        speed_floor: f64 = 1.0, unit = "m/s", range = ParamRange::above(0.0, 10.0),
            source = "chosen: keeps the slip angles finite at standstill; below about 1 m/s a dynamic bicycle is not meaningful anyway (Autoware floors at 0.01, Apollo at 0.1; we also sub-step RK4)";
    }
}

param_section! {
    /// The MPC of Eq. (12)-(13): horizons, bounds, weights and the solver settings.
    pub struct MpcParams {
        /// T_s, sampling time of the controller and of the prediction
        ts: f64 = 0.05, unit = "s", range = ParamRange::closed(0.001, 1.0),
            source = "paper: Section V-A";
        /// H_p, prediction horizon in steps
        hp: usize = 10, unit = "1", range = ParamRange::closed(1.0, 200.0),
            source = "paper: Section V-A";
        /// H_c, control horizon in steps (inputs held after it)
        hc: usize = 5, unit = "1", range = ParamRange::closed(1.0, 200.0),
            source = "paper: Section V-A";
        /// Bound on |delta_f|, the front steering angle
        steer_max_deg: f64 = 30.0, unit = "deg", range = ParamRange::open(0.0, 90.0),
            source = "paper: Section V-A (-30 deg <= delta_f <= 30 deg)";
        /// Lower bound of a_x
        accel_min: f64 = -5.0, unit = "m/s^2", range = ParamRange::below(-20.0, 0.0),
            source = "paper: Section V-A";
        /// Upper bound of a_x
        accel_max: f64 = 5.0, unit = "m/s^2", range = ParamRange::above(0.0, 20.0),
            source = "paper: Section V-A";
        /// R, weight of the squared potential field ||P^r||^2 (first term of Eq. (12))
        weight_field: f64 = 1.0, unit = "1", range = ParamRange::closed(0.0, 1e6),
            source = "chosen: notes' reference NMPC (R = 1); the field is dimensionless. The one term the two controllers read on different bounds (the channel, the road edges): at 1, the slope of the channel's field cost at the Table II decision instant is about three quarters of the lateral pull's (tests/channel.rs)";
        /// W, weight of the squared lateral error to the target lane centre
        weight_lateral: f64 = 3.0, unit = "1/m^2", range = ParamRange::closed(0.0, 1e6),
            source = "chosen (a weight sweep, README Fig. 10): pulls the ego to the target lane's centre; 3 leaves the lane change's pace to the field (W = 10 made the pull dominate both controllers' fields, so both changed lanes alike); the road edges' field then rests the baseline 0.07 m off centre (the notes' W = 1 left 0.13 m)";
        /// H, weight of the squared speed error to v_target
        weight_speed: f64 = 1.0, unit = "s^2/m^2", range = ParamRange::closed(0.0, 1e6),
            source = "chosen: 1 m/s of speed error costs a tenth of 1 m of lateral error, so the lateral manoeuvre leads";
        /// N, weight of the squared yaw acceleration dr/dt
        weight_yaw_accel: f64 = 3.0, unit = "s^4", range = ParamRange::closed(0.0, 1e6),
            source = "chosen (a weight sweep, README Fig. 10): damps dr/dt (the paper's comfort term); with W = 3 and W_psi = 200, N = 3 kept both controllers' peak lateral acceleration under 4 m/s^2 on Table II, while N = 30 made the baseline's loop unstable (the notes: a large N alone destabilises the 0.5 s horizon)";
        /// Q for delta_f, weight of the squared steering angle (last term of Eq. (12))
        weight_steer: f64 = 1.0, unit = "1/rad^2", range = ParamRange::above(0.0, 1e6),
            source = "chosen: small against W (3 deg of steer costs about 0.003), it only keeps the QP's Hessian positive definite";
        /// Q for a_x, weight of the squared longitudinal acceleration
        weight_accel: f64 = 0.1, unit = "s^4/m^2", range = ParamRange::above(0.0, 1e6),
            source = "chosen: 1 m/s^2 costs as much as 0.3 m/s of speed error, a gentle speed response";
        /// Added (not in Eq. (12)): weight of the squared heading psi (road along +x)
        weight_heading: f64 = 200.0, unit = "1/rad^2", range = ParamRange::closed(0.0, 1e6),
            source = "chosen (a weight sweep, README Fig. 10): damps the heading a 0.5 s horizon otherwise lets build up (the notes: without it the loop overshoots and oscillates), but also penalises the heading a lane change needs: 500 (the notes' reference NMPC) held both controllers to the same slow pace, below 150 the baseline overshot into collisions at N >= 10";
        /// SQP (Gauss-Newton) iterations per control step; 1 is the real-time iteration
        sqp_iterations: usize = 1, unit = "1", range = ParamRange::closed(1.0, 20.0),
            source = "chosen: real-time iteration as acados/openpilot; the plan is refined across steps";
        /// Clarabel's gap and feasibility tolerance
        qp_tolerance: f64 = 1e-6, unit = "1", range = ParamRange::above(0.0, 1.0),
            source = "notes: 1e-6 with the deviation form converged in 5-7 iterations";
        /// Clarabel's iteration limit
        qp_max_iter: usize = 30, unit = "1", range = ParamRange::closed(1.0, 1000.0),
            source = "notes: 5-7 iterations are typical, 30 leaves a wide margin";
        /// Deceleration of the safe braking fallback (used when no previous plan exists)
        fallback_decel: f64 = 2.0, unit = "m/s^2", range = ParamRange::above(0.0, 20.0),
            source = "chosen: a firm but comfortable brake, well inside the 5 m/s^2 bound";
        /// CDT-APF-MPC keeps a floor to every vehicle ahead in the lanes a lane change touches (the target lane, and any lane the ego's body still overlaps a vehicle in): over the horizon the gap to it (bumper to bumper, the vehicle at its speed) stays at least floor_standstill_gap + floor_time_gap v_x + (v_x - v)^2 / (2 floor_decel), or, when it is smaller already, does not shrink below that shortfall; a constraint with the comfort limits' exact penalty (needs comfort.enabled); false: no floor, the paper's MPC. The APF-MPC baseline never has it
        lane_change_floor: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen (lcsim's addition): the decision's look-ahead judges a gap at the start; the floor keeps the controller from closing in on a leader that brakes during the change (`lcsim report --seeds 0..2000` had collisions behind braking leaders without either)";
        /// See lane_change_floor: the time gap at the ego's speed
        floor_time_gap: f64 = 0.5, unit = "s", range = ParamRange::closed(0.0, 5.0),
            source = "chosen: under the decision's lead_headway_min (0.6 s at rho_e = 0), so that a gap the decision accepts is not refused by the controller, and SUMO's own minimum (its tau of 1 s) halved";
        /// See lane_change_floor: the standstill gap
        floor_standstill_gap: f64 = 2.0, unit = "m", range = ParamRange::closed(0.0, 20.0),
            source = "chosen: under SUMO's minGap (2.5 m), which its cars keep to the ego";
        /// See lane_change_floor: the braking with which the ego must be able to come down to the vehicle's speed within the gap
        floor_decel: f64 = 3.0, unit = "m/s^2", range = ParamRange::above(0.0, 10.0),
            source = "chosen: as lane_change.lookahead_ego_decel, the braking the decision's look-ahead plans the ego with";
    }
}

impl MpcParams {
    pub(crate) fn check(&self) -> Result<(), ParamsError> {
        // Each value's range is checked with its declaration (ts: below a millisecond the
        // 0.5 s horizon would need thousands of stages, above a second the bicycle model's
        // RK4 step is no longer accurate at motorway speeds); here, across fields.
        require(self.hp >= self.hc, "mpc.hp", "must be >= mpc.hc")
    }
}

param_section! {
    /// The CDT safe corridor of Section IV-A.
    pub struct CorridorParams {
        /// Longitudinal margin added in front of and behind every other vehicle's box
        margin_long: f64 = 1.0, unit = "m", range = ParamRange::closed(0.0, 50.0),
            source = "chosen: about 0.1 s at motorway closing speeds; keeps the corridor's end off the bumpers";
        /// Lateral margin added on both sides of every other vehicle's box
        margin_lat: f64 = 0.2, unit = "m", range = ParamRange::closed(0.0, 1.75),
            source = "chosen: covers a vehicle drifting 0.2 m inside its lane; the field adds d_c on top";
        /// Spacing of the vertical rays that sample the corridor bounds
        sample_spacing: f64 = 0.5, unit = "m", range = ParamRange::closed(0.05, 10.0),
            source = "chosen: about one prediction step at 10 m/s (0.05 s), finer than any box";
        /// Longest corridor: the target point is at most this far ahead of the ego
        max_length: f64 = 60.0, unit = "m", range = ParamRange::above(0.0, 500.0),
            source = "chosen: about 4 s at motorway speed, well past the 0.5 s horizon";
        /// Read the corridor along the horizon in time: its target region moves on with the target (leader/preceding) vehicle and the other vehicles' boxes move at their speeds; false reads the snapshot as fixed in the road
        moving_target: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "chosen: the target region is defined relative to a moving vehicle; read as a fixed snapshot, a short gap (Table II: F_p 3 m ahead) puts most of the 0.5 s horizon past F_p and the field then demands an impossible lateral jump";
        /// The field's bounds are the outline of the triangle branch T_s .. T_f (the channel, piecewise linear); false: the free interval between the obstacles at each x (vertical rays, piecewise constant; the earlier bound, kept for comparison)
        channel: bool = true, unit = "1", range = ParamRange::FLAG,
            source = "paper: Section IV-A, the safe area is the sequence of triangles from the start point to the target region and its boundary is the field's bound (Fig. 8b-d)";
        /// The driving region starts this far behind the ego (so the follower is in the triangulation)
        region_behind: f64 = 30.0, unit = "m", range = ParamRange::closed(0.0, 200.0),
            source = "chosen: Table II's follower is 20 m behind, about 25 m at the decision instant; the paper regards all surrounding vehicles as obstacles";
        /// The driving region ends this far past the target point (so the leader or preceding car is in it)
        region_ahead: f64 = 10.0, unit = "m", range = ParamRange::closed(0.0, 200.0),
            source = "chosen: the target point is d_o + half a car behind that car's rear, so 10 m holds its whole grown box";
        /// Record the triangulation and the branch in the trace every this many steps (the outline every step)
        trace_every: usize = 10, unit = "1", range = ParamRange::closed(1.0, 10000.0),
            source = "chosen: twice a second at 0.05 s steps is enough to draw Fig. 8b-d and keeps result.json small";
        /// Target point distance ahead of the ego when there is no leader/preceding vehicle: at least this, and at least free_lookahead_time at the ego's speed (at most max_length)
        free_lookahead: f64 = 30.0, unit = "m", range = ParamRange::above(0.0, 500.0),
            source = "chosen: about 2 s at 15 m/s, past the horizon so the corridor covers the whole prediction";
        /// See free_lookahead: the funnel toward a free target lane is this long in time at the ego's speed
        free_lookahead_time: f64 = 2.0, unit = "s", range = ParamRange::closed(0.0, 60.0),
            source = "measured: with 30 m alone a return to the right lane at 29 m/s had 1 s to cross the lane, so the field pushed the ego back and the MPC braked at 5 m/s^2 as the change began, the follower's estimated braking jumped past the abort threshold and the change was given up (`lcsim report --seeds 0..300 --keep-runs`: all 29 aborts so, seed 101 among them)";
    }
}

impl CorridorParams {
    pub(crate) fn check(&self) -> Result<(), ParamsError> {
        require(
            self.free_lookahead <= self.max_length,
            "corridor.free_lookahead",
            "must not exceed corridor.max_length",
        )
    }
}

param_section! {
    /// The repulsive field of Eq. (10) and the baseline's attractive field (Section V-B).
    pub struct FieldParams {
        /// d_c, safety margin of Eq. (10)
        d_c: f64 = 0.3, unit = "m", range = ParamRange::closed(0.0, 10.0),
            source = "chosen: notes' reference NMPC (d_c = 0.3)";
        /// h, steepness of Eq. (10)
        h: f64 = 2.0, unit = "1/m", range = ParamRange::above(0.0, 100.0),
            source = "chosen: notes' reference NMPC (h = 2): the field doubles every 0.35 m closer";
        /// Cap on the exponent of Eq. (10) (keeps the QP data finite far outside a bound)
        exponent_cap: f64 = 8.0, unit = "1", range = ParamRange::above(0.0, 30.0),
            source = "chosen: e^8 = 3000 dwarfs every other cost term, and its square stays well inside double precision for the solver";
        /// APF-MPC baseline: weight of the attractive field (v_x - v_target)^2 towards the target vehicle's speed
        apf_attractive_weight: f64 = 1.0, unit = "s^2/m^2", range = ParamRange::closed(0.0, 1e6),
            source = "chosen: equal to mpc.weight_speed, so the two controllers differ only in their repulsive field";
    }
}

#[cfg(test)]
mod tests {
    use crate::params::Params;

    #[test]
    fn motion_sections_reject_out_of_range_values_by_key() {
        for (doc, key) in [
            ("[mpc]\nhp = 3\nhc = 5\n", "mpc.hp"),
            ("[mpc]\nsteer_max_deg = 95.0\n", "mpc.steer_max_deg"),
            ("[vehicle]\nc_f = 0.0\n", "vehicle.c_f"),
            (
                "[corridor]\nsample_spacing = 0.0\n",
                "corridor.sample_spacing",
            ),
            ("[field]\nh = -1.0\n", "field.h"),
        ] {
            let err = Params::from_toml_str(doc, "test").unwrap_err();
            assert!(err.to_string().contains(key), "{doc}: {err}");
        }
        let p = Params::from_toml_str(
            "[mpc]\nsqp_iterations = 3\n[corridor]\nmoving_target = false\n",
            "test",
        )
        .unwrap();
        assert_eq!(p.mpc.sqp_iterations, 3);
        assert!(!p.corridor.moving_target);
        assert_eq!(p.vehicle, Params::default().vehicle);
    }
}
