//! The 3-DOF dynamic bicycle of Eq. (11) with linear tyres, and its discretisation.
//!
//! Eq. (11) lists five equations; the sixth, psi' = r, is implied by r being the yaw rate
//! and is added here. Tyre forces are linear in the slip angles,
//! alpha_f = delta_f - atan((v_y + l_f r) / v_x), alpha_r = -atan((v_y - l_r r) / v_x),
//! F_cf = C_f alpha_f, F_cr = C_r alpha_r, with C per tyre (Eq. (11)'s factor 2 counts the
//! two tyres of an axle). The paper does not say what happens at standstill: we floor v_x
//! in the slip angles at `speed_floor` and do not let braking drive v_x below zero.
//!
//! Discretisation: classic RK4 over T_s, split into as many equal sub-steps as the
//! stiffness of the lateral dynamics needs. Their fastest eigenvalue grows like 1/v_x
//! (about 2 (C_f + C_r) / (m v_x) + 2 (l_f^2 C_f + l_r^2 C_r) / (I_z v_x)); RK4 is stable
//! for |lambda h| below about 2.78, and we keep |lambda h| <= 2 per sub-step.

use crate::params::VehicleParams;
use serde::{Deserialize, Serialize};

/// Number of states.
pub const NX: usize = 6;
/// Number of inputs.
pub const NU: usize = 2;

/// The ego's state, Eq. (11): position of the centre of mass, yaw, body-frame velocities
/// and yaw rate. SI units, yaw in rad CCW from +x.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EgoState {
    /// Longitudinal position of the centre of mass (m).
    pub x: f64,
    /// Lateral position of the centre of mass (m, left positive).
    pub y: f64,
    /// Yaw angle psi (rad, CCW from +x).
    pub psi: f64,
    /// Longitudinal body-frame velocity v_x (m/s).
    pub vx: f64,
    /// Lateral body-frame velocity v_y (m/s).
    pub vy: f64,
    /// Yaw rate r (rad/s).
    pub r: f64,
}

impl EgoState {
    /// Driving straight along +x at speed `v`.
    pub fn straight(x: f64, y: f64, v: f64) -> Self {
        Self {
            x,
            y,
            psi: 0.0,
            vx: v,
            vy: 0.0,
            r: 0.0,
        }
    }

    /// As a vector [x, y, psi, v_x, v_y, r].
    pub fn to_array(&self) -> [f64; NX] {
        [self.x, self.y, self.psi, self.vx, self.vy, self.r]
    }

    /// From a vector [x, y, psi, v_x, v_y, r].
    pub fn from_array(s: &[f64; NX]) -> Self {
        Self {
            x: s[0],
            y: s[1],
            psi: s[2],
            vx: s[3],
            vy: s[4],
            r: s[5],
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// The inputs u = [delta_f, a_x]: front steering angle (rad) and longitudinal
/// acceleration (m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Input {
    /// Front steering angle delta_f (rad).
    pub delta_f: f64,
    /// Longitudinal acceleration a_x (m/s^2).
    pub a_x: f64,
}

impl Input {
    /// An input from delta_f (rad) and a_x (m/s^2).
    pub fn new(delta_f: f64, a_x: f64) -> Self {
        Self { delta_f, a_x }
    }

    /// As a vector [delta_f, a_x].
    pub fn to_array(&self) -> [f64; NU] {
        [self.delta_f, self.a_x]
    }

    /// From a vector [delta_f, a_x].
    pub fn from_array(u: &[f64; NU]) -> Self {
        Self {
            delta_f: u[0],
            a_x: u[1],
        }
    }
}

/// The lateral tyre forces (per tyre) F_cf, F_cr of the linear tyre model.
pub fn tyre_forces(p: &VehicleParams, s: &[f64; NX], delta_f: f64) -> (f64, f64) {
    let vx = s[3].max(p.speed_floor);
    let (vy, r) = (s[4], s[5]);
    let alpha_f = delta_f - ((vy + p.l_f * r) / vx).atan();
    let alpha_r = -((vy - p.l_r * r) / vx).atan();
    (p.c_f * alpha_f, p.c_r * alpha_r)
}

/// Eq. (11): the time derivative of [x, y, psi, v_x, v_y, r], on a reference line of
/// curvature `kappa` (1/m, positive = left turn).
///
/// With `kappa` = 0 this is Eq. (11) in Cartesian coordinates. Otherwise (x, y, psi) are the
/// road frame's (s, d, heading relative to the road, see [`crate::road`]), and the position
/// equations are the exact Frenet kinematics: s' = (v_x cos psi - v_y sin psi) / (1 - kappa d),
/// d' = v_x sin psi + v_y cos psi, psi' = r - kappa s'. The body dynamics (v_x, v_y, r) do
/// not depend on the frame. This is the "curvature terms" choice: the cores plan on the
/// unrolled road with the bend's effect on the relative heading predicted, so that a bend
/// needs no offset to hold the lane centre.
pub fn derivative(p: &VehicleParams, s: &[f64; NX], u: &[f64; NU], kappa: f64) -> [f64; NX] {
    let (d, psi, vx, vy, r) = (s[1], s[2], s[3], s[4], s[5]);
    let delta = u[0];
    // No reverse gear: braking stops the car, it does not drive it backwards.
    let a_x = if vx <= 0.0 { u[1].max(0.0) } else { u[1] };
    let (f_cf, f_cr) = tyre_forces(p, s, delta);
    let (sp, cp) = psi.sin_cos();
    // 1 - kappa d stays well above 0 on any road lcsim accepts (|d| of a few lanes, radii of
    // tens of metres at least); the floor only keeps a wild prediction finite.
    let s_dot = (vx * cp - vy * sp) / (1.0 - kappa * d).max(0.1);
    [
        s_dot,
        vx * sp + vy * cp,
        r - kappa * s_dot,
        r * vy + a_x,
        -r * vx + 2.0 / p.mass * (f_cf * delta.cos() + f_cr),
        2.0 / p.yaw_inertia * (p.l_f * f_cf - p.l_r * f_cr),
    ]
}

/// Yaw acceleration dr/dt at (s, u) (the fourth term of Eq. (12) penalises it).
pub fn yaw_acceleration(p: &VehicleParams, s: &[f64; NX], u: &[f64; NU]) -> f64 {
    derivative(p, s, u, 0.0)[5]
}

/// Lateral acceleration of the centre of mass in the body frame, v_y' + r v_x.
pub fn lateral_acceleration(p: &VehicleParams, s: &[f64; NX], u: &[f64; NU]) -> f64 {
    derivative(p, s, u, 0.0)[4] + s[5] * s[3]
}

/// RK4 sub-steps needed over `ts` at the speed of `s` (see the module doc).
pub fn substeps(p: &VehicleParams, s: &[f64; NX], ts: f64) -> usize {
    let v = s[3].max(p.speed_floor);
    let lambda = 2.0 * (p.c_f + p.c_r) / (p.mass * v)
        + 2.0 * (p.l_f * p.l_f * p.c_f + p.l_r * p.l_r * p.c_r) / (p.yaw_inertia * v);
    let n = (lambda * ts / 2.0).ceil();
    if n.is_finite() {
        (n as usize).clamp(1, 64)
    } else {
        64
    }
}

/// One RK4 step of length `h`.
fn rk4(p: &VehicleParams, s: &[f64; NX], u: &[f64; NU], h: f64, kappa: f64) -> [f64; NX] {
    let add = |a: &[f64; NX], k: &[f64; NX], f: f64| -> [f64; NX] {
        let mut out = *a;
        for i in 0..NX {
            out[i] += f * k[i];
        }
        out
    };
    let k1 = derivative(p, s, u, kappa);
    let k2 = derivative(p, &add(s, &k1, 0.5 * h), u, kappa);
    let k3 = derivative(p, &add(s, &k2, 0.5 * h), u, kappa);
    let k4 = derivative(p, &add(s, &k3, h), u, kappa);
    let mut out = *s;
    for i in 0..NX {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// x_{k+1} = f^d(x_k, u_k) over `ts` with a fixed number of RK4 sub-steps.
pub fn step_with(
    p: &VehicleParams,
    s: &[f64; NX],
    u: &[f64; NU],
    ts: f64,
    n: usize,
    kappa: f64,
) -> [f64; NX] {
    let h = ts / n as f64;
    let mut x = *s;
    for _ in 0..n {
        x = rk4(p, &x, u, h, kappa);
    }
    if x[3] < 0.0 {
        // Braking within a step can overshoot zero speed slightly: the car stops.
        x[3] = 0.0;
    }
    x
}

/// x_{k+1} = f^d(x_k, u_k): the discretised Eq. (11) over `ts` (curvature as in [`derivative`]).
pub fn step(p: &VehicleParams, s: &[f64; NX], u: &[f64; NU], ts: f64, kappa: f64) -> [f64; NX] {
    step_with(p, s, u, ts, substeps(p, s, ts), kappa)
}

/// The discrete map and its Jacobians A = df^d/dx, B = df^d/du at (s, u), by forward
/// differences (step 1e-7 relative, error about 1e-7: ample for Gauss-Newton) with the
/// sub-step count frozen at the nominal point.
pub fn linearise(
    p: &VehicleParams,
    s: &[f64; NX],
    u: &[f64; NU],
    ts: f64,
    kappa: f64,
) -> ([f64; NX], [[f64; NX]; NX], [[f64; NU]; NX]) {
    let n = substeps(p, s, ts);
    let f0 = step_with(p, s, u, ts, n, kappa);
    let mut a = [[0.0; NX]; NX];
    let mut b = [[0.0; NU]; NX];
    for j in 0..NX {
        let e = 1e-7 * (1.0 + s[j].abs());
        let mut sp = *s;
        sp[j] += e;
        let fp = step_with(p, &sp, u, ts, n, kappa);
        for i in 0..NX {
            a[i][j] = (fp[i] - f0[i]) / e;
        }
    }
    for j in 0..NU {
        let e = 1e-7 * (1.0 + u[j].abs());
        let mut up = *u;
        up[j] += e;
        let fp = step_with(p, s, &up, ts, n, kappa);
        for i in 0..NX {
            b[i][j] = (fp[i] - f0[i]) / e;
        }
    }
    (f0, a, b)
}

/// The understeer gradient K = m / L (l_r / (2 C_f) - l_f / (2 C_r)) of the linear
/// bicycle with axle stiffnesses 2 C_f, 2 C_r, in rad per m/s^2 of lateral acceleration:
/// in steady state delta = L / R + K a_y, so r / delta = v / (L + K v^2).
pub fn understeer_gradient(p: &VehicleParams) -> f64 {
    let l = p.l_f + p.l_r;
    p.mass / l * (p.l_r / (2.0 * p.c_f) - p.l_f / (2.0 * p.c_r))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> VehicleParams {
        VehicleParams::default()
    }

    #[test]
    fn straight_line_at_constant_speed_moves_v_ts_per_step() {
        let p = car();
        let mut s = EgoState::straight(0.0, 0.0, 13.0).to_array();
        for _ in 0..100 {
            s = step(&p, &s, &[0.0, 0.0], 0.05, 0.0);
        }
        // 100 steps of 0.05 s at 13 m/s: 65 m, nothing else moves.
        assert!((s[0] - 65.0).abs() < 1e-9, "x = {}", s[0]);
        for (i, v) in [(1, 0.0), (2, 0.0), (3, 13.0), (4, 0.0), (5, 0.0)] {
            assert!((s[i] - v).abs() < 1e-12, "state {i} = {}", s[i]);
        }
    }

    #[test]
    fn constant_acceleration_integrates_exactly() {
        let p = car();
        let mut s = EgoState::straight(0.0, 0.0, 10.0).to_array();
        for _ in 0..20 {
            s = step(&p, &s, &[0.0, 2.0], 0.05, 0.0);
        }
        // 1 s at 2 m/s^2 from 10 m/s: v = 12 m/s, x = 10 + 1 = 11 m (RK4 is exact here).
        assert!((s[3] - 12.0).abs() < 1e-12);
        assert!((s[0] - 11.0).abs() < 1e-9);
    }

    #[test]
    fn braking_stops_the_car_without_reversing() {
        let p = car();
        let mut s = EgoState::straight(0.0, 0.0, 1.0).to_array();
        for _ in 0..40 {
            s = step(&p, &s, &[0.0, -5.0], 0.05, 0.0);
        }
        assert_eq!(s[3], 0.0);
        // From 1 m/s at 5 m/s^2 it stops within 0.1 m (v^2 / 2a) and stays there.
        assert!(s[0] > 0.09 && s[0] <= 0.1 + 1e-9, "x = {}", s[0]);
    }

    #[test]
    fn steady_state_yaw_rate_matches_the_linear_bicycle_gain() {
        // By hand, defaults m = 1500, l_f = 1.2, l_r = 1.6 (L = 2.8), C = 80 kN/rad per
        // tyre (axle 160 kN/rad):
        //   K = m / L (l_r - l_f) / 160000 = 535.714 * 0.4 / 160000 = 1.33929e-3 rad s^2/m
        //   at v = 20 m/s: K v^2 = 0.535714, r/delta = 20 / (2.8 + 0.535714) = 5.99572 1/s.
        // With delta = 0.01 rad: r = 0.0599572 rad/s. The nonlinear model (atan slip
        // angles, cos delta) differs from the linear gain only at second order in delta.
        let p = car();
        assert!((understeer_gradient(&p) - 1.33929e-3).abs() < 1e-8);
        // At 10 m/s: K v^2 = 0.133929, r/delta = 10 / 2.933929 = 3.40840 1/s.
        for (v, expected) in [(20.0, 5.99572), (10.0, 3.40840)] {
            let mut s = EgoState::straight(0.0, 0.0, v).to_array();
            let delta = 0.01;
            for _ in 0..200 {
                s = step(&p, &s, &[delta, 0.0], 0.05, 0.0);
                // Hold the speed: with a_x = 0 the r v_y term of Eq. (11) changes v_x.
                s[3] = v;
            }
            let gain = s[5] / delta;
            assert!((gain - expected).abs() < 2e-3, "v {v}: gain {gain}");
            // Settled: the yaw acceleration has died out.
            let ra = yaw_acceleration(&p, &s, &[delta, 0.0]);
            assert!(ra.abs() < 1e-4, "v {v}: yaw acceleration {ra}");
            // Steady lateral acceleration is v r.
            let ay = lateral_acceleration(&p, &s, &[delta, 0.0]);
            assert!((ay - v * s[5]).abs() < 1e-4, "a_y {ay}");
        }
    }

    #[test]
    fn low_speed_steps_stay_bounded() {
        // Forward Euler at 0.05 s diverges below a few m/s; sub-stepped RK4 must not.
        let p = car();
        let mut s = [0.0, 0.0, 0.0, 1.0, 0.3, 0.5];
        for _ in 0..200 {
            s = step(&p, &s, &[0.3, 0.0], 0.05, 0.0);
            assert!(s.iter().all(|v| v.is_finite()));
        }
        assert!(s[4].abs() < 5.0 && s[5].abs() < 5.0, "{s:?}");
        assert!(substeps(&p, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0], 0.05) > 1);
        assert_eq!(substeps(&p, &[0.0, 0.0, 0.0, 13.0, 0.0, 0.0], 0.05), 1);
    }

    #[test]
    fn jacobians_match_one_sided_perturbations() {
        let p = car();
        let s = [1.0, 0.5, 0.05, 13.0, 0.2, 0.1];
        let u = [0.03, 1.0];
        let (f0, a, b) = linearise(&p, &s, &u, 0.05, 0.0);
        assert_eq!(f0, step(&p, &s, &u, 0.05, 0.0));
        let ds = [0.0, 0.01, 0.002, 0.05, -0.01, 0.005];
        let du = [0.002, -0.1];
        let mut sp = s;
        let mut up = u;
        for i in 0..NX {
            sp[i] += ds[i];
        }
        for i in 0..NU {
            up[i] += du[i];
        }
        let f1 = step(&p, &sp, &up, 0.05, 0.0);
        for i in 0..NX {
            let lin: f64 = f0[i]
                + (0..NX).map(|j| a[i][j] * ds[j]).sum::<f64>()
                + (0..NU).map(|j| b[i][j] * du[j]).sum::<f64>();
            assert!((lin - f1[i]).abs() < 1e-4, "row {i}: {lin} vs {}", f1[i]);
        }
    }

    #[test]
    fn holding_the_steady_state_steer_on_a_bend_keeps_the_road_frame_pose() {
        // On a left bend of radius R, the steady-state cornering of the linear bicycle
        // (delta = L / R + K a_y) keeps d and the relative heading constant in the road frame
        // (up to the body slip, which settles too).
        let p = VehicleParams::default();
        let (r_bend, v) = (400.0, 20.0);
        let kappa = 1.0 / r_bend;
        let delta = (p.l_f + p.l_r) * kappa + understeer_gradient(&p) * v * v * kappa;
        let mut s = [0.0, 0.0, 0.0, v, 0.0, v * kappa];
        let mut last = s;
        for _ in 0..400 {
            last = s;
            s = step(&p, &s, &[delta, 0.0], 0.05, kappa);
        }
        // after 20 s the pose in the road frame no longer moves
        assert!((s[1] - last[1]).abs() < 1e-4, "d drifts: {s:?}");
        assert!(
            (s[2] - last[2]).abs() < 1e-5,
            "relative heading drifts: {s:?}"
        );
        assert!(s[1].abs() < 0.5, "d stays near the start: {s:?}");
        assert!((s[5] - v * kappa).abs() < 1e-4, "yaw rate = v / R: {s:?}");
        // the same steer on a straight frame turns the car off its lane
        let mut c = [0.0, 0.0, 0.0, v, 0.0, v * kappa];
        for _ in 0..400 {
            c = step(&p, &c, &[delta, 0.0], 0.05, 0.0);
        }
        assert!(c[2] > 0.9, "{c:?}");
    }
}
