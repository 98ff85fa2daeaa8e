//! The MPC of Eq. (12)-(13) as a Gauss-Newton SQP, condensed onto the input increments,
//! solved by Clarabel. Shared by both controllers; they differ only in [`CostSpec`].
//!
//! Decision variables. Eq. (13c) writes u_k = Delta u_k + u_{k-1} for k < H_c; after H_c
//! the input is held (u_k = u_{H_c-1}). Around a guess (the shifted previous plan) we
//! solve for z, the deviation of the H_c increments from the guess's increments, so z = 0
//! is the guess (the "deviation form": at tolerance 1e-6 Clarabel's relative gap test
//! stops early on the absolute form). u_k = ubar_k + T_k z with T_k = [I .. I 0 .. 0]
//! (min(k, H_c - 1) + 1 identities).
//!
//! Condensing. The guess is simulated with the nonlinear model, each step linearised
//! (RK4, central differences), and the state sensitivities S_k = d x_k / d z propagated,
//! S_{k+1} = A_k S_k + B_k T_k. The states are eliminated: 2 H_c variables, 4 H_c rows.
//!
//! Cost. Every term of Eq. (12) is a squared residual rho_i(z); Gauss-Newton keeps
//! rho_i ~ rho_i(0) + J_i z, so the QP is min 1/2 z' (J'J) z + (J' rho)' z, convex even
//! where the field is not. Residuals, stages k = 1..H_p:
//! 1. sqrt(R) P^r(x_k, y_k), Eq. (10) on the controller's bounds (its Jacobian row
//!    dP/dx S_k^x + dP/dy S_k^y: on the channel r_i is a distance to a sloped segment);
//! 2. sqrt(W) (y_k - y_target);
//! 3. sqrt(H) (v_x,k - v_target) (for APF-MPC, the attractive field with its own weight);
//! 4. sqrt(N) (r_k - r_{k-1}) / T_s: dr/dt of Eq. (12) as the difference of the predicted
//!    yaw rates (r_0 is the measured one), linear in the states;
//! 5. added, not in Eq. (12): sqrt(W_psi) psi_k. With only the paper's terms a 0.5 s
//!    horizon lets the heading build up unchecked and the loop overshoots and oscillates
//!    (notes: measured with a reference NMPC); a heading penalty damps it;
//!
//! and for k = 0..H_c-1: 6. sqrt(Q_delta) delta_k, sqrt(Q_a) a_x,k (the input size).
//! Constraints: Eq. (13d), u_min <= u_k <= u_max for k < H_c (the held inputs equal
//! u_{H_c-1}, so they satisfy them too).
//!
//! Comfort limits (lcsim's addition, `comfort.*`; off, the QP is exactly the above): the
//! lateral acceleration a_y,k = a_y(x_k, u_k) (k = 0..H_p-1), the yaw rate r_k (k =
//! 1..H_p) and the lateral jerk (a_y,k - a_y,k-1) / T_s (k = 1..H_p-1), each linearised
//! like the residuals (a_y's gradient by central differences), are kept within
//! +-limit (1 + s) with one slack s >= 0 per quantity (a relative violation), appended to z
//! and penalised by w_1 s + 1/2 w_2 s^2. The linear term is an exact penalty: s stays 0 whenever the
//! limits can be kept. Without the limits the paper's cost steers at about the same peak
//! yaw rate at every speed, so the lateral acceleration grows with speed (9.4 m/s^2 at
//! 30 m/s); with them a lane change lengthens with speed instead.

use super::field::{repulsive_at, Bounds, FieldValue};
use super::model::{self, EgoState, Input, NU, NX};
use super::MotionConfig;
use crate::params::ComfortParams;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// What distinguishes the two controllers: the field's bounds and the speed term.
#[derive(Debug, Clone)]
pub struct CostSpec<'a> {
    /// Bounds of the repulsive field, Eq. (10).
    pub bounds: Bounds<'a>,
    /// y_target, the centre of the target lane.
    pub y_target: f64,
    /// v_target, the target vehicle's speed.
    pub v_target: f64,
    /// Weight of the speed residual (H, or the baseline's attractive-field weight).
    pub weight_speed: f64,
    /// Curvature of the road the prediction runs on (1/m), held over the horizon (see
    /// [`model::derivative`]).
    pub road_curvature: f64,
    /// a_y under the input applied over the last period (m/s^2): the start of the lateral
    /// jerk limit's differences. `None` leaves the first stage's jerk free.
    pub lateral_accel_prev: Option<f64>,
    /// The vehicles ahead the lane-change floor keeps its gap to (`mpc.lane_change_floor`;
    /// empty: no floor).
    pub floor: &'a [FloorLeader],
}

/// A vehicle ahead that the lane-change floor keeps a gap to, in the ego's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorLeader {
    /// Where the ego's centre would touch it at t = 0: its rear bumper's x less half the
    /// ego's length (m).
    pub x_contact: f64,
    /// Its speed along the road (m/s).
    pub speed: f64,
    /// Its braking (m/s^2, <= 0), held over the horizon until it stops; a vehicle speeding
    /// up is taken at constant speed.
    pub accel: f64,
}

impl FloorLeader {
    /// Where the ego's centre would touch it at time `t` (m), and its speed then (m/s).
    fn at(&self, t: f64) -> (f64, f64) {
        let a = self.accel.min(0.0);
        let v = self.speed.max(0.0);
        // Stopped before t: where it stopped.
        let t = if a < 0.0 { t.min(v / -a) } else { t };
        (self.x_contact + v * t + 0.5 * a * t * t, v + a * t)
    }
}

/// The floor row's value when there is no vehicle to keep a floor to (m): far inside,
/// never screened in.
const FLOOR_INACTIVE: f64 = -1e3;

/// The lane-change floor at a predicted state (time `t`; the vehicles ahead at their
/// speeds and braking, [`FloorLeader::at`]): how far the gap to the most binding vehicle
/// falls short of `floor_standstill_gap + floor_time_gap v_x + (v_x -
/// v)^2 / (2 floor_decel)`, less the shortfall it has at t = 0 already (a gap smaller
/// than the floor is held, not opened at any braking), and its gradient. Returns (h,
/// dh/dz); the row is h <= 0.
fn floor_row(
    cfg: &MotionConfig,
    leaders: &[FloorLeader],
    x0: &EgoState,
    s: &[f64; NX],
    sens: &[f64],
    t: f64,
) -> (f64, Vec<f64>) {
    let nz = sens.len() / NX;
    let m = &cfg.mpc;
    let shortfall = |x: f64, vx: f64, l: &FloorLeader, t: f64| {
        let (contact, speed) = l.at(t);
        let gap = contact - x;
        let closing = (vx - speed).max(0.0);
        m.floor_standstill_gap
            + m.floor_time_gap * vx.max(0.0)
            + closing * closing / (2.0 * m.floor_decel)
            - gap
    };
    let binding = leaders
        .iter()
        .map(|l| {
            let held = shortfall(x0.x, x0.vx, l, 0.0).max(0.0);
            (shortfall(s[0], s[3], l, t) - held, l)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match binding {
        None => (FLOOR_INACTIVE, vec![0.0; nz]),
        Some((h, l)) => {
            let closing = (s[3] - l.at(t).1).max(0.0);
            let per_vx = m.floor_time_gap + closing / m.floor_decel;
            let grad = (0..nz)
                .map(|c| sens[c] + per_vx * sens[3 * nz + c])
                .collect();
            (h, grad)
        }
    }
}

impl CostSpec<'_> {
    /// Eq. (10) at stage k's predicted position (time k T_s): P^r and its gradient.
    pub fn field(&self, cfg: &MotionConfig, k: usize, x: f64, y: f64) -> FieldValue {
        let t = k as f64 * cfg.mpc.ts;
        repulsive_at(&cfg.field, cfg.vehicle.width, &self.bounds, x, y, t)
    }
}

/// The QP of one SQP iteration: min 1/2 z'Pz + q'z s.t. A z <= b.
#[derive(Debug, Clone)]
pub struct QpData {
    /// Hessian P = J'J of the Gauss-Newton least-squares cost in the input increments z.
    pub p: DMatrix<f64>,
    /// Gradient q = J'rho of that cost at z = 0.
    pub q: DVector<f64>,
    /// Constraint matrix A: the input bounds over the control horizon, then the comfort
    /// rows (if on) and the slacks' signs.
    pub a: DMatrix<f64>,
    /// Right-hand side b.
    pub b: DVector<f64>,
    /// Rows of A from this one on are comfort rows or slack signs: their sparsity pattern
    /// is kept whole (zeros included), so Clarabel can update A in place.
    pub dense_from_row: usize,
    /// The last this many rows of A are the slacks' signs (-s <= 0); the comfort rows lie
    /// between `dense_from_row` and them.
    pub slack_rows: usize,
    /// For each comfort row (from `dense_from_row` on), the row of the same limit one
    /// stage earlier: where that limit will be at the next control step, whose horizon
    /// starts one period later (None for the first stage).
    pub comfort_row_one_stage_earlier: Vec<Option<usize>>,
    /// Sum of squared residuals at z = 0.
    pub cost0: f64,
}

/// How the QP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum QpStatus {
    /// Clarabel converged to the requested accuracy.
    Solved,
    /// Clarabel converged to its reduced accuracy; the solution is used.
    AlmostSolved,
    /// Any other Clarabel outcome (iteration limit, numerical trouble, infeasible...).
    Failed,
}

/// Result of [`solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcSolution {
    /// u_0 .. u_{H_c - 1}.
    pub inputs: Vec<Input>,
    /// x_0 .. x_{H_p}, simulated with the nonlinear model.
    pub predicted: Vec<EgoState>,
    /// Status of the last QP.
    pub status: QpStatus,
    /// Interior-point iterations, summed over the SQP iterations.
    pub qp_iterations: u32,
    /// SQP iterations done.
    pub sqp_iterations: u32,
    /// Sum of squared residuals of the final plan.
    pub cost: f64,
}

/// Why [`solve`] could not produce a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcFailure {
    /// Clarabel's status, as text.
    pub status: String,
    /// Interior-point iterations spent.
    pub qp_iterations: u32,
}

/// Input bounds (lower, upper) as arrays.
pub fn input_bounds(cfg: &MotionConfig) -> ([f64; NU], [f64; NU]) {
    let d = cfg.mpc.steer_max_deg.to_radians();
    ([-d, cfg.mpc.accel_min], [d, cfg.mpc.accel_max])
}

/// Clip an input into the bounds (non-finite components become 0).
pub fn clip_input(cfg: &MotionConfig, u: &Input) -> Input {
    let (lo, hi) = input_bounds(cfg);
    let c = |v: f64, i: usize| {
        if v.is_finite() {
            v.clamp(lo[i], hi[i])
        } else {
            0.0_f64.clamp(lo[i], hi[i])
        }
    };
    Input::new(c(u.delta_f, 0), c(u.a_x, 1))
}

/// Input applied at stage k (held after the control horizon).
fn stage_input(inputs: &[[f64; NU]], k: usize) -> [f64; NU] {
    inputs[k.min(inputs.len() - 1)]
}

/// Simulate x_0 .. x_{H_p} under the plan with the nonlinear model.
pub fn simulate(
    cfg: &MotionConfig,
    x0: &EgoState,
    inputs: &[Input],
    road_curvature: f64,
) -> Vec<EgoState> {
    let u: Vec<[f64; NU]> = inputs.iter().map(|u| u.to_array()).collect();
    let mut s = x0.to_array();
    let mut out = vec![*x0];
    for k in 0..cfg.mpc.hp {
        s = model::step(
            &cfg.vehicle,
            &s,
            &stage_input(&u, k),
            cfg.mpc.ts,
            road_curvature,
        );
        out.push(EgoState::from_array(&s));
    }
    out
}

/// Residual weights' square roots, in the order of the module doc.
struct RootWeights {
    field: f64,
    lateral: f64,
    speed: f64,
    yaw: f64,
    heading: f64,
    steer: f64,
    accel: f64,
}

impl RootWeights {
    fn new(cfg: &MotionConfig, cost: &CostSpec<'_>) -> Self {
        let m = &cfg.mpc;
        Self {
            field: m.weight_field.sqrt(),
            lateral: m.weight_lateral.sqrt(),
            speed: cost.weight_speed.max(0.0).sqrt(),
            yaw: m.weight_yaw_accel.sqrt() / m.ts,
            heading: m.weight_heading.sqrt(),
            steer: m.weight_steer.sqrt(),
            accel: m.weight_accel.sqrt(),
        }
    }
}

/// All residuals of the plan `inputs` (H_c entries) from `x0`, in the module doc's order.
pub fn residuals(
    cfg: &MotionConfig,
    cost: &CostSpec<'_>,
    x0: &EgoState,
    inputs: &[Input],
) -> Vec<f64> {
    let w = RootWeights::new(cfg, cost);
    let traj = simulate(cfg, x0, inputs, cost.road_curvature);
    let mut out = Vec::with_capacity(5 * cfg.mpc.hp + 2 * inputs.len());
    for k in 1..=cfg.mpc.hp {
        let s = &traj[k];
        out.push(w.field * cost.field(cfg, k, s.x, s.y).p);
        out.push(w.lateral * (s.y - cost.y_target));
        out.push(w.speed * (s.vx - cost.v_target));
        out.push(w.yaw * (s.r - traj[k - 1].r));
        out.push(w.heading * s.psi);
    }
    for u in inputs {
        out.push(w.steer * u.delta_f);
        out.push(w.accel * u.a_x);
    }
    out
}

/// a_y(x_k, u_k) and its gradient in z: d a_y / d x S_k + d a_y / d u T_k (central
/// differences of [`model::lateral_acceleration`]; `sens` is S_k row-major, stage k's
/// input moves with increments 0..=`last_inc`).
fn lateral_accel_row(
    cfg: &MotionConfig,
    s: &[f64; NX],
    u: &[f64; NU],
    sens: &[f64],
    last_inc: usize,
) -> (f64, Vec<f64>) {
    let nz = sens.len() / NX;
    let vp = &cfg.vehicle;
    let value = model::lateral_acceleration(vp, s, u);
    let mut grad = vec![0.0; nz];
    // Only v_x, v_y, r and the steering move a_y (Eq. (11)'s tyre forces).
    for i in 3..NX {
        let h = 1e-6 * s[i].abs().max(1.0);
        let (mut up, mut down) = (*s, *s);
        up[i] += h;
        down[i] -= h;
        let d = (model::lateral_acceleration(vp, &up, u)
            - model::lateral_acceleration(vp, &down, u))
            / (2.0 * h);
        for (g, v) in grad.iter_mut().zip(&sens[i * nz..(i + 1) * nz]) {
            *g += d * v;
        }
    }
    for j in 0..NU {
        let h = 1e-6;
        let (mut up, mut down) = (*u, *u);
        up[j] += h;
        down[j] -= h;
        let d = (model::lateral_acceleration(vp, s, &up)
            - model::lateral_acceleration(vp, s, &down))
            / (2.0 * h);
        for inc in 0..=last_inc {
            grad[NU * inc + j] += d;
        }
    }
    (value, grad)
}

/// The lateral approach envelope at a predicted state:
/// h = sigma v_d - sqrt(2 a_env |e| + v_0^2) <= 0, with e = y_target - d the distance still to go, sigma its sign and v_d =
/// v_x sin psi + v_y cos psi the lateral speed over the road. It keeps the speed toward the
/// target lane's centre low enough to stop there at `comfort.approach_decel`: the 0.5 s
/// horizon cannot see that far, and under the lateral acceleration limit the ego would
/// otherwise overshoot the centre by up to 1 m at 30 m/s (measured). v_0 =
/// `comfort.approach_speed_floor` keeps h smooth at e = 0. Returns (h, dh/dz).
fn approach_row(cfg: &MotionConfig, y_target: f64, s: &[f64; NX], sens: &[f64]) -> (f64, Vec<f64>) {
    let nz = sens.len() / NX;
    let c = &cfg.comfort;
    let (psi, vx, vy) = (s[2], s[3], s[4]);
    let (sp, cp) = psi.sin_cos();
    let e = y_target - s[1];
    let sigma = if e >= 0.0 { 1.0 } else { -1.0 };
    let v_d = vx * sp + vy * cp;
    let root = (2.0 * c.approach_decel * e.abs() + c.approach_speed_floor.powi(2)).sqrt();
    let h = sigma * v_d - root;
    // d root / d d = -sigma a_env / root (|e| shrinks as d moves toward the target).
    let d_d = c.approach_decel * sigma / root;
    let d_psi = sigma * (vx * cp - vy * sp);
    let d_vx = sigma * sp;
    let d_vy = sigma * cp;
    let grad = (0..nz)
        .map(|col| {
            let sv = |i: usize| sens[i * nz + col];
            d_d * sv(1) + d_psi * sv(2) + d_vx * sv(3) + d_vy * sv(4)
        })
        .collect();
    (h, grad)
}

/// Linearise around the guess (H_c inputs, within bounds) and build the condensed QP.
/// Also returns the Gauss-Newton Jacobian of the residuals (rows as in [`residuals`]).
pub fn assemble(
    cfg: &MotionConfig,
    cost: &CostSpec<'_>,
    x0: &EgoState,
    guess: &[Input],
) -> (QpData, DMatrix<f64>, DVector<f64>) {
    let hc = guess.len();
    let nz = NU * hc;
    let w = RootWeights::new(cfg, cost);
    let u: Vec<[f64; NU]> = guess.iter().map(|u| u.to_array()).collect();
    let (mut jac, mut rho, along) = linearise_guess(cfg, cost, x0, &u, &w);
    input_size_rows(&w, &u, 5 * cfg.mpc.hp, &mut jac, &mut rho);

    let c = &cfg.comfort;
    let comfort = c.enabled;
    let limits = comfort_limits(c, &along);
    let n_slack = if comfort { limits.len() } else { 0 };
    let n_comfort_rows: usize = limits
        .iter()
        .map(|l| l.rows.len() * if l.both_signs { 2 } else { 1 })
        .sum::<usize>()
        + n_slack;
    let nvar = nz + n_slack;
    let (p, q) = gauss_newton_cost(&jac, &rho, n_slack, c);

    let mut a = DMatrix::<f64>::zeros(2 * nz + n_comfort_rows, nvar);
    let mut bvec = DVector::<f64>::zeros(2 * nz + n_comfort_rows);
    input_bound_rows(cfg, &u, &mut a, &mut bvec);
    let one_stage_earlier = if comfort {
        comfort_rows(&limits, nz, &mut a, &mut bvec)
    } else {
        Vec::new()
    };
    let cost0 = rho.norm_squared();
    (
        QpData {
            p,
            q,
            a,
            b: bvec,
            dense_from_row: 2 * nz,
            slack_rows: n_slack,
            comfort_row_one_stage_earlier: one_stage_earlier,
            cost0,
        },
        jac,
        rho,
    )
}

/// A quantity linearised at one stage: (value at z = 0, gradient in z).
type LinearisedValue = (f64, Vec<f64>);

/// The comfort quantities along the guess, one entry per stage (empty with the comfort
/// limits off).
#[derive(Default)]
struct ComfortQuantities {
    lat_accel: Vec<LinearisedValue>,
    yaw_rate: Vec<LinearisedValue>,
    jerk: Vec<LinearisedValue>,
    approach: Vec<LinearisedValue>,
    floor: Vec<LinearisedValue>,
}

/// One stage x_{k+1} of the guess (k = 0..H_p-1) with its sensitivities S_{k+1}.
struct PredictedStage<'a> {
    k: usize,
    s: &'a [f64; NX],
    /// S_{k+1}, NX x nz row-major.
    sens: &'a [f64],
    nz: usize,
}

impl PredictedStage<'_> {
    /// d x_i / d z_c.
    fn sv(&self, i: usize, c: usize) -> f64 {
        self.sens[i * self.nz + c]
    }
}

/// Simulate the guess with the nonlinear model, linearising each step to propagate the
/// sensitivities S_k, and fill the stage residuals (terms 1-5 of the module doc) and
/// their Jacobian rows; with the comfort limits on, also the comfort quantities along
/// the way. The Jacobian and residual vector have the input-size rows too, still zero.
fn linearise_guess(
    cfg: &MotionConfig,
    cost: &CostSpec<'_>,
    x0: &EgoState,
    u: &[[f64; NU]],
    w: &RootWeights,
) -> (DMatrix<f64>, DVector<f64>, ComfortQuantities) {
    let hp = cfg.mpc.hp;
    let hc = u.len();
    let nz = NU * hc;
    // T_k as a selector: stage k's input moves with increments 0..=min(k, hc-1).
    let last_inc = |k: usize| k.min(hc - 1);

    let nres = 5 * hp + NU * hc;
    let mut jac = DMatrix::<f64>::zeros(nres, nz);
    let mut rho = DVector::<f64>::zeros(nres);

    // Sensitivities S_k (NX x nz, row-major), propagated along the guess.
    let mut sens = vec![0.0; NX * nz];
    let mut next_sens = vec![0.0; NX * nz];
    let mut s = x0.to_array();
    let mut r_prev = x0.r;
    let mut r_prev_row = vec![0.0; nz];
    let comfort = cfg.comfort.enabled;
    let mut along = ComfortQuantities::default();
    for k in 0..hp {
        let uk = stage_input(u, k);
        if comfort {
            along
                .lat_accel
                .push(lateral_accel_row(cfg, &s, &uk, &sens, last_inc(k)));
        }
        let (next, a, b) = model::linearise(&cfg.vehicle, &s, &uk, cfg.mpc.ts, cost.road_curvature);
        propagate_sensitivities(&a, &b, &sens, &mut next_sens, last_inc(k));
        std::mem::swap(&mut sens, &mut next_sens);
        s = next;

        let stage = PredictedStage {
            k,
            s: &s,
            sens: &sens,
            nz,
        };
        field_rows(cfg, cost, w, &stage, &mut jac, &mut rho);
        tracking_rows(cost, w, &stage, (r_prev, &r_prev_row), &mut jac, &mut rho);
        r_prev = s[5];
        r_prev_row.copy_from_slice(&sens[5 * nz..6 * nz]);
        if comfort {
            along.yaw_rate.push((s[5], r_prev_row.clone()));
            along
                .approach
                .push(approach_row(cfg, cost.y_target, &s, &sens));
            let t = (k + 1) as f64 * cfg.mpc.ts;
            along
                .floor
                .push(floor_row(cfg, cost.floor, x0, &s, &sens, t));
        }
    }
    along.jerk = lateral_jerk(cfg, cost.lateral_accel_prev, &along.lat_accel);
    (jac, rho, along)
}

/// S_{k+1} = A S_k + B T_k (row-major, NX x nz), stage k's input moving with the
/// increments 0..=`last_inc`.
fn propagate_sensitivities(
    a: &[[f64; NX]; NX],
    b: &[[f64; NU]; NX],
    sens: &[f64],
    next_sens: &mut [f64],
    last_inc: usize,
) {
    let nz = sens.len() / NX;
    for i in 0..NX {
        let row = &mut next_sens[i * nz..(i + 1) * nz];
        row.fill(0.0);
        for j in 0..NX {
            let aij = a[i][j];
            if aij != 0.0 {
                for (r, v) in row.iter_mut().zip(&sens[j * nz..(j + 1) * nz]) {
                    *r += aij * v;
                }
            }
        }
        for inc in 0..=last_inc {
            for j in 0..NU {
                row[NU * inc + j] += b[i][j];
            }
        }
    }
}

/// The field term (1.) of a stage: sqrt(R) P^r and its Jacobian row.
fn field_rows(
    cfg: &MotionConfig,
    cost: &CostSpec<'_>,
    w: &RootWeights,
    stage: &PredictedStage<'_>,
    jac: &mut DMatrix<f64>,
    rho: &mut DVector<f64>,
) {
    let (row0, s) = (5 * stage.k, stage.s);
    let f = cost.field(cfg, stage.k + 1, s[0], s[1]);
    rho[row0] = w.field * f.p;
    for c in 0..stage.nz {
        // r_i depends on x too (the distance to a sloped bound): both derivatives.
        jac[(row0, c)] = w.field * (f.dx * stage.sv(0, c) + f.dy * stage.sv(1, c));
    }
}

/// The tracking terms (2.-5.) of a stage: lateral position, speed, yaw acceleration
/// (against the previous stage's yaw rate and its gradient, `r_prev`) and heading, with
/// their Jacobian rows.
fn tracking_rows(
    cost: &CostSpec<'_>,
    w: &RootWeights,
    stage: &PredictedStage<'_>,
    r_prev: (f64, &[f64]),
    jac: &mut DMatrix<f64>,
    rho: &mut DVector<f64>,
) {
    let (row0, s) = (5 * stage.k, stage.s);
    let (r_prev, r_prev_row) = r_prev;
    rho[row0 + 1] = w.lateral * (s[1] - cost.y_target);
    rho[row0 + 2] = w.speed * (s[3] - cost.v_target);
    rho[row0 + 3] = w.yaw * (s[5] - r_prev);
    rho[row0 + 4] = w.heading * s[2];
    for c in 0..stage.nz {
        jac[(row0 + 1, c)] = w.lateral * stage.sv(1, c);
        jac[(row0 + 2, c)] = w.speed * stage.sv(3, c);
        jac[(row0 + 3, c)] = w.yaw * (stage.sv(5, c) - r_prev_row[c]);
        jac[(row0 + 4, c)] = w.heading * stage.sv(2, c);
    }
}

/// The input-size terms (6.), sqrt(Q_delta) delta_k and sqrt(Q_a) a_x,k, in the rows from
/// `base` on.
fn input_size_rows(
    w: &RootWeights,
    u: &[[f64; NU]],
    base: usize,
    jac: &mut DMatrix<f64>,
    rho: &mut DVector<f64>,
) {
    for k in 0..u.len() {
        rho[base + NU * k] = w.steer * u[k][0];
        rho[base + NU * k + 1] = w.accel * u[k][1];
        for inc in 0..=k {
            jac[(base + NU * k, NU * inc)] = w.steer;
            jac[(base + NU * k + 1, NU * inc + 1)] = w.accel;
        }
    }
}

/// The lateral jerk (a_y,k - a_y,k-1) / T_s along the horizon, from `prev` (the a_y of
/// the last period, when known) on.
fn lateral_jerk(
    cfg: &MotionConfig,
    prev: Option<f64>,
    lat_accel: &[LinearisedValue],
) -> Vec<LinearisedValue> {
    let mut jerk: Vec<LinearisedValue> = Vec::new();
    if let (Some(prev), Some((a0, g0))) = (prev, lat_accel.first()) {
        if prev.is_finite() {
            let grad = g0.iter().map(|g| g / cfg.mpc.ts).collect();
            jerk.push(((a0 - prev) / cfg.mpc.ts, grad));
        }
    }
    jerk.extend(lat_accel.windows(2).map(|w| {
        let grad = w[1]
            .1
            .iter()
            .zip(&w[0].1)
            .map(|(a, b)| (a - b) / cfg.mpc.ts);
        ((w[1].0 - w[0].0) / cfg.mpc.ts, grad.collect())
    }));
    jerk
}

/// One comfort limit's rows: each stage's `rows` entry kept within `limit`, on both sides
/// or (`both_signs` false) as h <= `limit`, divided by `scale`.
struct ComfortLimit<'a> {
    limit: f64,
    scale: f64,
    rows: &'a [LinearisedValue],
    both_signs: bool,
}

/// The comfort limits, each with its slack. Each row is divided by its scale, so the
/// slacks are relative violations and the QP stays well conditioned without Clarabel's
/// equilibration. The approach and floor rows are one-sided (h <= 0, see `approach_row`
/// and `floor_row`); the floor's are in metres.
fn comfort_limits<'a>(c: &ComfortParams, along: &'a ComfortQuantities) -> [ComfortLimit<'a>; 5] {
    let limit =
        |limit: f64, scale: f64, rows: &'a [LinearisedValue], both_signs: bool| ComfortLimit {
            limit,
            scale,
            rows,
            both_signs,
        };
    [
        limit(
            c.lateral_accel_max,
            c.lateral_accel_max,
            &along.lat_accel,
            true,
        ),
        limit(c.yaw_rate_max, c.yaw_rate_max, &along.yaw_rate, true),
        limit(c.lateral_jerk_max, c.lateral_jerk_max, &along.jerk, true),
        limit(0.0, 1.0, &along.approach, false),
        limit(0.0, 1.0, &along.floor, false),
    ]
}

/// The QP's cost: P = J'J and q = J'rho over the increments, then each slack's quadratic
/// and linear weight.
fn gauss_newton_cost(
    jac: &DMatrix<f64>,
    rho: &DVector<f64>,
    n_slack: usize,
    c: &ComfortParams,
) -> (DMatrix<f64>, DVector<f64>) {
    let nz = jac.ncols();
    let nvar = nz + n_slack;
    let mut p = DMatrix::<f64>::zeros(nvar, nvar);
    p.view_mut((0, 0), (nz, nz))
        .copy_from(&(jac.transpose() * jac));
    let mut q = DVector::<f64>::zeros(nvar);
    q.rows_mut(0, nz).copy_from(&(jac.transpose() * rho));
    for i in 0..n_slack {
        p[(nz + i, nz + i)] = c.slack_weight_quadratic;
        q[nz + i] = c.slack_weight_linear;
    }
    (p, q)
}

/// Bounds: T_k z <= u_max - ubar_k and -T_k z <= ubar_k - u_min, k < H_c (the first 2 nz
/// rows).
fn input_bound_rows(
    cfg: &MotionConfig,
    u: &[[f64; NU]],
    a: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
) {
    let nz = NU * u.len();
    let (lo, hi) = input_bounds(cfg);
    for (k, uk) in u.iter().enumerate() {
        for j in 0..NU {
            let row = NU * k + j;
            for inc in 0..=k {
                a[(row, NU * inc + j)] = 1.0;
                a[(nz + row, NU * inc + j)] = -1.0;
            }
            b[row] = hi[j] - uk[j];
            b[nz + row] = uk[j] - lo[j];
        }
    }
}

/// Comfort: +-(value + grad z) - s <= limit, then -s <= 0, in the rows after the bounds
/// (limit i's slack is variable nz + i). Returns, for each comfort row, the row of the
/// same limit one stage earlier.
fn comfort_rows(
    limits: &[ComfortLimit<'_>],
    nz: usize,
    a: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
) -> Vec<Option<usize>> {
    let mut row = 2 * nz;
    let mut one_stage_earlier = Vec::new();
    for (i, l) in limits.iter().enumerate() {
        let signs: &[f64] = if l.both_signs { &[1.0, -1.0] } else { &[1.0] };
        for (stage, (value, grad)) in l.rows.iter().enumerate() {
            for sign in signs {
                one_stage_earlier.push((stage > 0).then(|| row - signs.len()));
                for (col, g) in grad.iter().enumerate() {
                    a[(row, col)] = sign * g / l.scale;
                }
                a[(row, nz + i)] = -1.0;
                b[row] = (l.limit - sign * value) / l.scale;
                row += 1;
            }
        }
    }
    for i in 0..limits.len() {
        a[(row, nz + i)] = -1.0;
        row += 1;
    }
    debug_assert_eq!(row, a.nrows());
    one_stage_earlier
}

/// `m` in Clarabel's format. `upper_only`: P's whole upper triangle; otherwise A without
/// its zeros above row `dense_from`, all entries from it on.
fn dense_to_csc(m: &DMatrix<f64>, upper_only: bool, dense_from: usize) -> CscMatrix<f64> {
    let (nr, nc) = m.shape();
    let mut colptr = Vec::with_capacity(nc + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..nc {
        let rows = if upper_only { c + 1 } else { nr };
        for r in 0..rows {
            let v = m[(r, c)];
            // P keeps its whole upper triangle (a fixed pattern for the updates); A
            // drops zeros, its pattern depends only on H_c.
            if upper_only || v != 0.0 || r >= dense_from {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nr, nc, colptr, rowval, nzval)
}

/// Clarabel's settings for the MPC's QPs (the notes' fast set: no presolve, no
/// equilibration, no iterative refinement; one thread).
fn settings(cfg: &MotionConfig) -> DefaultSettings<f64> {
    DefaultSettings::<f64> {
        verbose: false,
        max_iter: cfg.mpc.qp_max_iter as u32,
        tol_gap_abs: cfg.mpc.qp_tolerance,
        tol_gap_rel: cfg.mpc.qp_tolerance,
        tol_feas: cfg.mpc.qp_tolerance,
        presolve_enable: false,
        equilibrate_enable: false,
        iterative_refinement_enable: false,
        input_sparse_dropzeros: false,
        max_threads: 1,
        ..DefaultSettings::default()
    }
}

/// A Clarabel solver kept between control steps and refreshed with the new P, q, A and b
/// (the pattern is fixed by H_c and the row count). Clarabel has no warm start, so a
/// refreshed solve gives the same answer as a new solver; it only saves the set-up.
#[derive(Default)]
struct SolverSlot {
    solver: Option<DefaultSolver<f64>>,
    /// (variables, rows, tolerance, iteration limit) the solver was built for.
    key: Option<(usize, usize, f64, usize)>,
    /// The constraints' multipliers at the last solution (one per row, >= 0).
    duals: Vec<f64>,
}

impl SolverSlot {
    /// Solve min 1/2 z'Pz + q'z s.t. A z <= b (P upper triangle, A with its dense rows
    /// from `dense_from` on, both already in Clarabel's format).
    fn solve(
        &mut self,
        cfg: &MotionConfig,
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
    ) -> (DVector<f64>, QpStatus, u32, String) {
        let nz = q.len();
        let key = (nz, b.len(), cfg.mpc.qp_tolerance, cfg.mpc.qp_max_iter);
        let refreshed = match (&mut self.solver, self.key == Some(key)) {
            (Some(solver), true) => solver
                .update_P(&p.nzval)
                .and_then(|_| solver.update_A(&a.nzval))
                .and_then(|_| solver.update_q(&q.to_vec()))
                .and_then(|_| solver.update_b(&b.to_vec()))
                .is_ok(),
            _ => false,
        };
        if !refreshed {
            let cones = [SupportedConeT::NonnegativeConeT(b.len())];
            match DefaultSolver::new(p, q, a, b, &cones, settings(cfg)) {
                Ok(s) => {
                    self.solver = Some(s);
                    self.key = Some(key);
                }
                Err(e) => {
                    self.solver = None;
                    self.key = None;
                    return (DVector::zeros(nz), QpStatus::Failed, 0, format!("{e:?}"));
                }
            }
        }
        let solver = self.solver.as_mut().expect("built above");
        solver.solve();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            _ => QpStatus::Failed,
        };
        let z = DVector::from_column_slice(&sol.x);
        let status = if z.iter().all(|v| v.is_finite()) {
            status
        } else {
            QpStatus::Failed
        };
        self.duals.clear();
        self.duals.extend_from_slice(&sol.z);
        let out = (z, status, sol.iterations, format!("{:?}", sol.status));
        if status == QpStatus::Failed {
            // Start the next step from a fresh solver.
            self.solver = None;
            self.key = None;
        }
        out
    }
}

/// How far (in the rows' relative units: 1 is the whole limit) a solution may pass a
/// comfort row that was left out of the screened QP before it is solved again with it:
/// 1e-4 of a limit (0.3 mm/s^2 of 3 m/s^2) is far below anything the loop can feel and
/// above Clarabel's own feasibility tolerance, so noise does not trigger a second solve.
const SCREEN_TOLERANCE: f64 = 1e-4;

/// Screened solves before the full QP is solved instead.
const SCREEN_ROUNDS: usize = 3;

/// The QP solver of the control loop: Clarabel kept between steps, and the comfort rows
/// screened. Most of the about 70 comfort rows are far from their limits at any step, and
/// Clarabel's time grows with the rows and, through the slacks' exact penalty, its
/// iterations (measured: 11 against 5). So each QP is first solved without the comfort
/// rows and slacks; a solution that keeps every comfort row is the full QP's (the slacks'
/// optimum is 0 then). Otherwise the rows it breaks, filled up to
/// `comfort.screened_rows` with the rows nearest their limits, are added with the slacks
/// and the QP solved again, and again with the rows the new solution breaks (keeping the
/// ones that bind). Each of these QPs is a relaxation of the full one, so the first
/// solution that keeps every row is the full QP's; after [`SCREEN_ROUNDS`] rounds, or
/// when more rows bind than fit, the full QP is solved. The answer is the full QP's in
/// every case, to the solver's tolerance.
#[derive(Default)]
pub struct QpWorkspace {
    plain: SolverSlot,
    hard: SolverSlot,
    screened: SolverSlot,
    full: SolverSlot,
    /// The comfort rows that bound at the last solution (row indices of the full QP),
    /// empty when none did: the limits that bind at one step mostly bind at the next, so
    /// a step after one with binding rows starts from them and skips the plain solve.
    binding: Vec<usize>,
}

impl Clone for QpWorkspace {
    /// A clone starts without a solver (it is rebuilt on first use).
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for QpWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QpWorkspace")
            .field("plain", &self.plain.key)
            .field("hard", &self.hard.key)
            .field("screened", &self.screened.key)
            .field("full", &self.full.key)
            .finish()
    }
}

impl QpWorkspace {
    /// Solve one condensed QP: (z, status, iterations over every solve, Clarabel's status
    /// as text).
    pub fn solve(
        &mut self,
        cfg: &MotionConfig,
        qp: &QpData,
    ) -> (DVector<f64>, QpStatus, u32, String) {
        let nvar = qp.q.len();
        if !qp.is_finite() {
            return (
                DVector::zeros(nvar),
                QpStatus::Failed,
                0,
                "non-finite QP data".into(),
            );
        }
        let first = qp.dense_from_row;
        let end = qp.a.nrows() - qp.slack_rows;
        let p = dense_to_csc(&qp.p, true, 0);
        let q: Vec<f64> = qp.q.iter().copied().collect();
        if end == first {
            return solve_whole(&mut self.full, cfg, qp, &p, &q);
        }
        let n = nvar - qp.slack_rows;
        let screen = ScreenedQp {
            qp,
            p_inputs: dense_to_csc(&qp.p.view((0, 0), (n, n)).into_owned(), true, 0),
            p,
            q,
            first,
            end,
            n,
            nvar,
            keep: cfg.comfort.screened_rows,
        };
        let last_binding = screen.with_earlier_stages(std::mem::take(&mut self.binding));
        let mut iterations = 0;
        let mut z = DVector::zeros(nvar);
        if last_binding.is_empty() {
            let (z_plain, status, it, text) = self.solve_plain(cfg, &screen);
            iterations += it;
            if status != QpStatus::Failed {
                z = z_plain.resize_vertically(nvar, 0.0);
                if (first..end).all(|r| screen.excess(&z, r) <= SCREEN_TOLERANCE) {
                    return (z, status, iterations, text);
                }
            }
        }
        if let Some((z, status)) =
            self.solve_screened(cfg, &screen, &z, &last_binding, &mut iterations)
        {
            return (z, status, iterations, format!("{status:?}"));
        }
        let (z, status, it, text) = solve_whole(&mut self.full, cfg, qp, &screen.p, &screen.q);
        if status != QpStatus::Failed {
            self.binding = (first..end)
                .filter(|&r| screen.excess(&z, r) > -SCREEN_TOLERANCE)
                .collect();
        }
        (z, status, iterations + it, text)
    }

    /// The QP without the comfort rows and their slacks.
    fn solve_plain(
        &mut self,
        cfg: &MotionConfig,
        screen: &ScreenedQp<'_>,
    ) -> (DVector<f64>, QpStatus, u32, String) {
        let (qp, first, n) = (screen.qp, screen.first, screen.n);
        let a = dense_to_csc(&qp.a.view((0, 0), (first, n)).into_owned(), false, first);
        let b: Vec<f64> = qp.b.rows(0, first).iter().copied().collect();
        self.plain
            .solve(cfg, &screen.p_inputs, &screen.q[..n], &a, &b)
    }

    /// The screening rounds, starting from `z` (the plain solution, or the guess z = 0)
    /// and the rows that bound last: the first solution that keeps every comfort row, and
    /// the rows that bind at it kept for the next step; none after [`SCREEN_ROUNDS`]
    /// rounds, when more rows bind than fit, or when a solve fails.
    fn solve_screened(
        &mut self,
        cfg: &MotionConfig,
        screen: &ScreenedQp<'_>,
        z: &DVector<f64>,
        last_binding: &[usize],
        iterations: &mut u32,
    ) -> Option<(DVector<f64>, QpStatus)> {
        let mut chosen = screen.next_rows(z, last_binding);
        for _ in 0..SCREEN_ROUNDS {
            let rows_now = chosen.take()?;
            let (z, status) = self.solve_with_rows(cfg, screen, &rows_now, iterations)?;
            let broken = (screen.first..screen.end).any(|r| {
                rows_now.binary_search(&r).is_err() && screen.excess(&z, r) > SCREEN_TOLERANCE
            });
            let binding: Vec<usize> = rows_now
                .iter()
                .copied()
                .filter(|&r| screen.excess(&z, r) > -SCREEN_TOLERANCE)
                .collect();
            if !broken {
                self.binding = binding;
                return Some((z, status));
            }
            chosen = screen.next_rows(&z, &binding);
        }
        None
    }

    /// One screening round: the QP with the comfort rows `rows_now` only, first as hard
    /// limits, then with the slacks; none when the latter fails.
    fn solve_with_rows(
        &mut self,
        cfg: &MotionConfig,
        screen: &ScreenedQp<'_>,
        rows_now: &[usize],
        iterations: &mut u32,
    ) -> Option<(DVector<f64>, QpStatus)> {
        let (qp, first, n) = (screen.qp, screen.first, screen.n);
        let rows: Vec<usize> = (0..first).chain(rows_now.iter().copied()).collect();
        let b: Vec<f64> = rows.iter().map(|&r| qp.b[r]).collect();
        // First as hard limits, without the slacks: when that QP is feasible and no
        // limit's multipliers add up to more than the slacks' linear weight, its
        // solution with zero slacks meets the soft QP's optimality conditions (the
        // exact penalty), and it takes a third of the soft QP's iterations (measured).
        let (z_hard, status, it, _) = {
            let a = qp.a.select_rows(&rows).columns(0, n).into_owned();
            let a = dense_to_csc(&a, false, first);
            self.hard
                .solve(cfg, &screen.p_inputs, &screen.q[..n], &a, &b)
        };
        *iterations += it;
        if status != QpStatus::Failed && self.hard_limits_within_penalty(cfg, screen, rows_now) {
            return Some((z_hard.resize_vertically(screen.nvar, 0.0), status));
        }
        let rows: Vec<usize> = rows
            .iter()
            .copied()
            .chain(screen.end..qp.a.nrows())
            .collect();
        let a = dense_to_csc(&qp.a.select_rows(&rows), false, first);
        let b: Vec<f64> = rows.iter().map(|&r| qp.b[r]).collect();
        let (z, status, it, _) = self.screened.solve(cfg, &screen.p, &screen.q, &a, &b);
        *iterations += it;
        (status != QpStatus::Failed).then_some((z, status))
    }

    /// Whether the hard-limit solve's multipliers, summed per limit over the rows
    /// `rows_now`, stay within the slacks' linear weight.
    fn hard_limits_within_penalty(
        &self,
        cfg: &MotionConfig,
        screen: &ScreenedQp<'_>,
        rows_now: &[usize],
    ) -> bool {
        let mut weight = vec![0.0; screen.qp.slack_rows];
        for (k, &r) in rows_now.iter().enumerate() {
            if let Some(i) = screen.slack_of(r) {
                weight[i] += self
                    .hard
                    .duals
                    .get(screen.first + k)
                    .copied()
                    .unwrap_or(0.0);
            }
        }
        weight.iter().all(|w| *w <= cfg.comfort.slack_weight_linear)
    }
}

/// The whole QP, comfort rows and slacks included.
fn solve_whole(
    slot: &mut SolverSlot,
    cfg: &MotionConfig,
    qp: &QpData,
    p: &CscMatrix<f64>,
    q: &[f64],
) -> (DVector<f64>, QpStatus, u32, String) {
    let a = dense_to_csc(&qp.a, false, qp.dense_from_row);
    let b: Vec<f64> = qp.b.iter().copied().collect();
    slot.solve(cfg, p, q, &a, &b)
}

impl QpData {
    /// Whether every entry of P, q, A and b is finite.
    fn is_finite(&self) -> bool {
        self.p
            .iter()
            .chain(self.q.iter())
            .chain(self.a.iter())
            .chain(self.b.iter())
            .all(|v| v.is_finite())
    }
}

/// A QP with comfort rows, prepared for the screened solves.
struct ScreenedQp<'a> {
    qp: &'a QpData,
    p: CscMatrix<f64>,
    /// P over the inputs alone (the QP without the slacks).
    p_inputs: CscMatrix<f64>,
    q: Vec<f64>,
    /// The comfort rows are `first..end`; the slacks' signs follow them.
    first: usize,
    end: usize,
    /// The inputs' count (the slacks' columns follow them), and all variables'.
    n: usize,
    nvar: usize,
    /// `comfort.screened_rows`.
    keep: usize,
}

impl ScreenedQp<'_> {
    /// How far `z` passes comfort row `r` (> 0: broken).
    fn excess(&self, z: &DVector<f64>, r: usize) -> f64 {
        self.qp
            .a
            .row(r)
            .iter()
            .zip(z.iter())
            .map(|(a, x)| a * x)
            .sum::<f64>()
            - self.qp.b[r]
    }

    /// The rows that bound last, and the same limits one stage earlier (where the
    /// horizon's shift moves them).
    fn with_earlier_stages(&self, binding: Vec<usize>) -> Vec<usize> {
        let mut rows: Vec<usize> = binding
            .into_iter()
            .filter(|r| (self.first..self.end).contains(r))
            .flat_map(|r| {
                let earlier = self
                    .qp
                    .comfort_row_one_stage_earlier
                    .get(r - self.first)
                    .copied()
                    .flatten();
                std::iter::once(r).chain(earlier)
            })
            .collect();
        rows.sort_unstable();
        rows.dedup();
        rows
    }

    /// The rows to solve with next: those that bind (kept from the last solve) or are
    /// broken, filled up with the nearest; None when more than fit.
    fn next_rows(&self, z: &DVector<f64>, binding: &[usize]) -> Option<Vec<usize>> {
        let (first, end, keep) = (self.first, self.end, self.keep);
        let mut rows: Vec<usize> = binding
            .iter()
            .copied()
            .chain((first..end).filter(|&r| self.excess(z, r) > SCREEN_TOLERANCE))
            .collect();
        rows.sort_unstable();
        rows.dedup();
        if rows.len() > keep {
            return None;
        }
        let mut rest: Vec<(f64, usize)> = (first..end)
            .filter(|r| rows.binary_search(r).is_err())
            .map(|r| (self.excess(z, r), r))
            .collect();
        rest.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        rows.extend(rest.iter().take(keep - rows.len()).map(|(_, r)| *r));
        rows.sort_unstable();
        Some(rows)
    }

    /// Comfort row `r`'s slack (its column's offset after the inputs).
    fn slack_of(&self, r: usize) -> Option<usize> {
        (0..self.qp.slack_rows).find(|&i| self.qp.a[(r, self.n + i)] != 0.0)
    }
}

/// Solve one condensed QP with a new Clarabel solver: (z, status, iterations, status text).
pub fn solve_qp(cfg: &MotionConfig, qp: &QpData) -> (DVector<f64>, QpStatus, u32, String) {
    QpWorkspace::default().solve(cfg, qp)
}

/// Run the SQP from `guess` (H_c inputs): `mpc.sqp_iterations` Gauss-Newton QPs.
pub fn solve(
    cfg: &MotionConfig,
    cost: &CostSpec<'_>,
    x0: &EgoState,
    guess: &[Input],
    workspace: &mut QpWorkspace,
) -> Result<MpcSolution, MpcFailure> {
    let mut plan: Vec<Input> = guess.iter().map(|u| clip_input(cfg, u)).collect();
    let mut iterations = 0u32;
    let mut status = QpStatus::Failed;
    let mut sqp = 0u32;
    for _ in 0..cfg.mpc.sqp_iterations {
        let (qp, _, _) = assemble(cfg, cost, x0, &plan);
        let (z, st, it, text) = workspace.solve(cfg, &qp);
        iterations += it;
        sqp += 1;
        if st == QpStatus::Failed {
            return Err(MpcFailure {
                status: text,
                qp_iterations: iterations,
            });
        }
        status = st;
        let mut acc = [0.0; NU];
        for (k, u) in plan.iter_mut().enumerate() {
            acc[0] += z[NU * k];
            acc[1] += z[NU * k + 1];
            // The QP enforces the bounds to its tolerance; clip the last bit.
            *u = clip_input(cfg, &Input::new(u.delta_f + acc[0], u.a_x + acc[1]));
        }
        // The slacks (after the increments) are not part of the plan.
        if z.rows(0, NU * plan.len()).amax() < 1e-9 {
            break;
        }
    }
    let predicted = simulate(cfg, x0, &plan, cost.road_curvature);
    let cost_value = residuals(cfg, cost, x0, &plan).iter().map(|r| r * r).sum();
    Ok(MpcSolution {
        inputs: plan,
        predicted,
        status,
        qp_iterations: iterations,
        sqp_iterations: sqp,
        cost: cost_value,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's QP (no comfort rows): these tests check its algebra.
    fn cfg() -> MotionConfig {
        let mut c = MotionConfig::default();
        c.comfort.enabled = false;
        c
    }

    /// a_y_k, r_k and the approach function h_k of a plan, stage by stage, straight from the
    /// nonlinear model (independent of the linearisation in `assemble`).
    fn comfort_quantities(
        c: &MotionConfig,
        y_target: f64,
        x0: &EgoState,
        plan: &[Input],
    ) -> Vec<f64> {
        let traj = simulate(c, x0, plan, 0.0);
        let mut out = Vec::new();
        for k in 0..c.mpc.hp {
            let u = plan[k.min(plan.len() - 1)].to_array();
            out.push(model::lateral_acceleration(
                &c.vehicle,
                &traj[k].to_array(),
                &u,
            ));
        }
        for s in &traj[1..] {
            out.push(s.r);
        }
        for s in &traj[1..] {
            let e = y_target - s.y;
            let v_d = s.vx * s.psi.sin() + s.vy * s.psi.cos();
            let root = (2.0 * c.comfort.approach_decel * e.abs()
                + c.comfort.approach_speed_floor.powi(2))
            .sqrt();
            out.push(e.signum() * v_d - root);
        }
        out
    }

    #[test]
    fn comfort_rows_are_the_linearised_limits() {
        let c = MotionConfig::default();
        assert!(c.comfort.enabled);
        let cost = road_cost(3.5);
        let x0 = EgoState {
            x: 0.0,
            y: 1.0,
            psi: 0.05,
            vx: 25.0,
            vy: 0.2,
            r: 0.04,
        };
        let guess = vec![Input::new(0.01, 0.3); c.mpc.hc];
        let (qp, _, _) = assemble(&c, &cost, &x0, &guess);
        let nz = NU * c.mpc.hc;
        let hp = c.mpc.hp;
        // Rows after the 2 nz input bounds: a_y (+-, hp stages), r (+-, hp), jerk (+-, hp - 1,
        // no previous a_y given), approach (hp, one-sided), the lane-change floor (hp,
        // one-sided), then the 5 slack signs.
        let row_of = |quantity: usize, k: usize| -> usize {
            let starts = [0, 2 * hp, 4 * hp, 4 * hp + 2 * (hp - 1)];
            let width = if quantity == 3 { 1 } else { 2 };
            2 * nz + starts[quantity] + width * k
        };
        assert_eq!(qp.a.nrows(), row_of(3, hp) + hp + 5);
        let base = comfort_quantities(&c, 3.5, &x0, &guess);
        let scales = [c.comfort.lateral_accel_max, c.comfort.yaw_rate_max, 1.0];
        for col in 0..nz {
            let e = 1e-6;
            let mut zp = DVector::zeros(nz);
            zp[col] = e;
            let up = comfort_quantities(&c, 3.5, &x0, &apply(&guess, &zp));
            zp[col] = -e;
            let down = comfort_quantities(&c, 3.5, &x0, &apply(&guess, &zp));
            for (i, quantity) in [(0usize, 0usize), (hp, 1), (2 * hp, 3)] {
                for k in 0..hp {
                    let fd = (up[i + k] - down[i + k]) / (2.0 * e);
                    let scale = scales[quantity.min(2)];
                    let row = row_of(quantity, k);
                    let lin = qp.a[(row, col)] * scale;
                    assert!(
                        (fd - lin).abs() < 1e-4 * (1.0 + fd.abs()),
                        "quantity {quantity} stage {k} column {col}: {fd} vs {lin}"
                    );
                }
            }
        }
        // The right-hand sides are the limits minus the values at the guess.
        for k in 0..hp {
            let a_y = base[k];
            let b = qp.b[row_of(0, k)] * c.comfort.lateral_accel_max;
            assert!((b - (c.comfort.lateral_accel_max - a_y)).abs() < 1e-9);
            assert!((qp.b[row_of(3, k)] + base[2 * hp + k]).abs() < 1e-9);
        }
        // Each slack column has a -1 in each of its rows and in its sign row.
        assert_eq!(qp.a[(row_of(0, 0), nz)], -1.0);
        assert_eq!(qp.a[(qp.a.nrows() - 1, nz + 4)], -1.0);
        assert_eq!(qp.q[nz], c.comfort.slack_weight_linear);
    }

    fn road_cost(y_target: f64) -> CostSpec<'static> {
        CostSpec {
            bounds: Bounds::Band {
                y_low: -1.75,
                y_up: 5.25,
            },
            y_target,
            v_target: 14.0,
            weight_speed: 1.0,
            road_curvature: 0.0,
            lateral_accel_prev: None,
            floor: &[],
        }
    }

    fn apply(guess: &[Input], z: &DVector<f64>) -> Vec<Input> {
        let mut acc = [0.0; NU];
        guess
            .iter()
            .enumerate()
            .map(|(k, u)| {
                acc[0] += z[NU * k];
                acc[1] += z[NU * k + 1];
                Input::new(u.delta_f + acc[0], u.a_x + acc[1])
            })
            .collect()
    }

    /// A channel whose lower bound rises ahead of the ego (Table II part-way to the
    /// decision), read as a snapshot: the field depends on x as well as y.
    fn channel() -> super::super::Corridor {
        use super::super::{Manoeuvre, Obstacle, Road};
        let cfg = cfg();
        let settings = super::super::corridor::CorridorSettings {
            corridor: &cfg.corridor,
            vehicle: &cfg.vehicle,
            d_o: 2.0,
            refine_max_area: None,
        };
        let others = [
            Obstacle::along_road(47.0, 3.5, 4.5, 1.8, 14.0),
            Obstacle::along_road(8.0, 3.5, 4.5, 1.8, 12.0),
        ];
        let m = Manoeuvre::LaneChange {
            from_lane: 0,
            to_lane: 1,
            leader: Some(0),
        };
        let ego = EgoState::straight(30.0, 0.0, 13.0);
        super::super::Corridor::build(&ego, &others, &Road::straight(3.5, 2), &m, &settings)
            .unwrap()
    }

    #[test]
    fn gauss_newton_jacobian_matches_finite_differences_on_the_channel() {
        // The prediction runs up the channel's ramp, so dP/dx matters: without it in the
        // Jacobian the field's rows would not match.
        let c = cfg();
        let corridor = channel();
        assert_eq!(corridor.bound, super::super::corridor::BoundKind::Channel);
        let cost = CostSpec {
            bounds: Bounds::Corridor(&corridor),
            ..road_cost(3.5)
        };
        let x0 = EgoState {
            x: 30.3,
            y: 0.2,
            psi: 0.02,
            vx: 13.0,
            vy: 0.05,
            r: 0.02,
        };
        let guess = vec![Input::new(0.01, 0.2); c.mpc.hc];
        let (_, jac, rho) = assemble(&c, &cost, &x0, &guess);
        let r0 = DVector::from_vec(residuals(&c, &cost, &x0, &guess));
        assert!((&r0 - &rho).amax() < 1e-9);
        let mut dx_matters = false;
        for col in 0..NU * c.mpc.hc {
            let e = 1e-6;
            let mut zp = DVector::zeros(NU * c.mpc.hc);
            zp[col] = e;
            let rp = DVector::from_vec(residuals(&c, &cost, &x0, &apply(&guess, &zp)));
            zp[col] = -e;
            let rm = DVector::from_vec(residuals(&c, &cost, &x0, &apply(&guess, &zp)));
            let fd = (rp - rm) / (2.0 * e);
            let diff = (&fd - jac.column(col)).amax();
            assert!(diff < 1e-4 * (1.0 + fd.amax()), "column {col}: {diff}");
            dx_matters |= col % NU == 1 && fd[0].abs() > 1e-3;
        }
        // The acceleration moves the first stage only along x: its field row is dP/dx.
        assert!(dx_matters, "the test must exercise dP/dx");
    }

    #[test]
    fn gauss_newton_jacobian_matches_finite_differences_of_the_residuals() {
        let c = cfg();
        let cost = road_cost(3.5);
        let x0 = EgoState {
            x: 2.0,
            y: 0.4,
            psi: 0.03,
            vx: 13.0,
            vy: 0.1,
            r: 0.05,
        };
        let guess = vec![Input::new(0.02, 0.5); c.mpc.hc];
        let (qp, jac, rho) = assemble(&c, &cost, &x0, &guess);
        let nz = NU * c.mpc.hc;
        let r0 = DVector::from_vec(residuals(&c, &cost, &x0, &guess));
        assert!((&r0 - &rho).amax() < 1e-9, "residuals at the guess");
        for col in 0..nz {
            let e = 1e-6;
            let mut zp = DVector::zeros(nz);
            zp[col] = e;
            let rp = DVector::from_vec(residuals(&c, &cost, &x0, &apply(&guess, &zp)));
            zp[col] = -e;
            let rm = DVector::from_vec(residuals(&c, &cost, &x0, &apply(&guess, &zp)));
            let fd = (rp - rm) / (2.0 * e);
            let diff = (&fd - jac.column(col)).amax();
            assert!(diff < 1e-4 * (1.0 + fd.amax()), "column {col}: {diff}");
        }
        // The QP's gradient is the true gradient of half the sum of squares at z = 0.
        assert!((&qp.q - jac.transpose() * &rho).amax() < 1e-9);
        assert!((qp.cost0 - r0.norm_squared()).abs() < 1e-9);
    }

    #[test]
    fn clarabel_matches_the_unconstrained_kkt_solution() {
        // A mild correction (lane centre 0.5 m away): no bound is active, so the QP's
        // minimiser solves P z = -q, which we solve independently with a Cholesky factor.
        let mut c = cfg();
        c.mpc.qp_tolerance = 1e-10;
        c.mpc.qp_max_iter = 100;
        let cost = road_cost(0.5);
        let x0 = EgoState::straight(0.0, 0.0, 13.0);
        let guess = vec![Input::default(); c.mpc.hc];
        let (qp, _, _) = assemble(&c, &cost, &x0, &guess);
        let (z, status, iters, _) = solve_qp(&c, &qp);
        assert_eq!(status, QpStatus::Solved);
        assert!(iters > 0);
        let slack = &qp.b - &qp.a * &z;
        assert!(slack.min() > 1e-3, "a bound is active: {}", slack.min());
        let chol = qp.p.clone().cholesky().expect("P is positive definite");
        let z_ref = chol.solve(&(-&qp.q));
        let err = (&z - &z_ref).amax() / z_ref.amax();
        assert!(err < 1e-7, "relative error {err}: {z} vs {z_ref}");
        assert!(z_ref.amax() > 1e-4, "the test must move something");
    }

    #[test]
    fn clarabel_matches_the_kkt_solution_on_its_active_set() {
        // A lane centre 8 m away with a heavy lateral weight: the steering bound binds.
        let mut c = cfg();
        c.mpc.weight_lateral = 100.0;
        c.mpc.weight_heading = 0.0;
        // Tight tolerance for the comparison (the run-time setting is 1e-6).
        c.mpc.qp_tolerance = 1e-10;
        c.mpc.qp_max_iter = 100;
        let cost = CostSpec {
            bounds: Bounds::Band {
                y_low: -20.0,
                y_up: 20.0,
            },
            ..road_cost(8.0)
        };
        let x0 = EgoState::straight(0.0, 0.0, 13.0);
        let guess = vec![Input::default(); c.mpc.hc];
        let (qp, _, _) = assemble(&c, &cost, &x0, &guess);
        let (z, status, _, _) = solve_qp(&c, &qp);
        assert!(matches!(status, QpStatus::Solved | QpStatus::AlmostSolved));
        let slack = &qp.b - &qp.a * &z;
        let active: Vec<usize> = (0..slack.len()).filter(|&i| slack[i] < 1e-5).collect();
        assert!(!active.is_empty(), "the test needs an active bound");
        // Equality-constrained QP on the active rows: [P A'; A 0] [z; l] = [-q; b].
        let nz = qp.q.len();
        let na = active.len();
        let mut kkt = DMatrix::<f64>::zeros(nz + na, nz + na);
        let mut rhs = DVector::<f64>::zeros(nz + na);
        kkt.view_mut((0, 0), (nz, nz)).copy_from(&qp.p);
        for (r, &i) in active.iter().enumerate() {
            for j in 0..nz {
                kkt[(nz + r, j)] = qp.a[(i, j)];
                kkt[(j, nz + r)] = qp.a[(i, j)];
            }
            rhs[nz + r] = qp.b[i];
        }
        rhs.rows_mut(0, nz).copy_from(&(-&qp.q));
        let sol = kkt.lu().solve(&rhs).expect("KKT matrix is regular");
        let z_ref = sol.rows(0, nz).into_owned();
        let lambda = sol.rows(nz, na).into_owned();
        // Multipliers of the inequalities (A z <= b) must be >= 0 for optimality, and the
        // inactive rows must hold: together an optimality certificate.
        assert!(lambda.min() > -1e-6 * (1.0 + lambda.amax()), "{lambda}");
        assert!((&qp.b - &qp.a * &z_ref).min() > -1e-9);
        let f = |z: &DVector<f64>| 0.5 * z.dot(&(&qp.p * z)) + qp.q.dot(z);
        let gap = (f(&z) - f(&z_ref)) / f(&z_ref).abs();
        assert!(gap.abs() < 1e-6, "objective gap {gap}");
        let err = (&z - &z_ref).amax() / (1.0 + z_ref.amax());
        assert!(err < 1e-6, "error {err}: {z} vs {z_ref}, {status:?}");
        // And the plan does saturate the steering at 30 degrees.
        let plan = apply(&guess, &z);
        let dmax = c.mpc.steer_max_deg.to_radians();
        assert!(plan.iter().any(|u| (u.delta_f - dmax).abs() < 1e-5));
    }

    #[test]
    fn a_refreshed_solver_gives_the_same_answer_as_a_new_one() {
        let c = cfg();
        let mut ws = QpWorkspace::default();
        for (y_target, y0, guess_delta) in [(3.5, 0.0, 0.0), (0.5, 0.2, 0.01), (3.5, 1.5, -0.02)] {
            let cost = road_cost(y_target);
            let x0 = EgoState::straight(0.0, y0, 13.0);
            let guess = vec![Input::new(guess_delta, 0.0); c.mpc.hc];
            let (qp, _, _) = assemble(&c, &cost, &x0, &guess);
            let (z_ws, st_ws, _, _) = ws.solve(&c, &qp);
            let (z_new, st_new, _, _) = solve_qp(&c, &qp);
            assert_eq!(st_ws, st_new);
            assert!((&z_ws - &z_new).amax() < 1e-9, "{z_ws} vs {z_new}");
        }
        assert!(format!("{ws:?}").contains("full: Some"));
    }

    #[test]
    fn screened_comfort_rows_give_the_full_qps_answer() {
        // A hard turn-in at 30 m/s toward a lane 3.5 m away: the lateral limits bind.
        let mut full = MotionConfig::default();
        full.comfort.screened_rows = 1000;
        let cost = road_cost(3.5);
        let x0 = EgoState {
            vy: 0.5,
            r: 0.08,
            ..EgoState::straight(0.0, 0.5, 30.0)
        };
        for guess_delta in [0.0, 0.01, 0.03] {
            let guess = vec![Input::new(guess_delta, 0.0); full.mpc.hc];
            let (qp, _, _) = assemble(&full, &cost, &x0, &guess);
            let (z_full, st_full, _, _) = solve_qp(&full, &qp);
            assert_ne!(st_full, QpStatus::Failed);
            let first = qp.dense_from_row;
            let end = qp.a.nrows() - qp.slack_rows;
            let excess = |z: &DVector<f64>, r: usize| (qp.a.row(r) * z)[0] - qp.b[r];
            let binding = (first..end).filter(|&r| excess(&z_full, r) > -1e-4).count();
            assert!(
                binding >= 2,
                "no comfort row binds: the test would prove nothing"
            );
            for keep in [1, binding - 1, binding, 16] {
                let mut c = full.clone();
                c.comfort.screened_rows = keep;
                let mut ws = QpWorkspace::default();
                // Twice: the kept solver must give the same answer as the first.
                for _ in 0..2 {
                    let (z, st, _, _) = ws.solve(&c, &qp);
                    assert_ne!(st, QpStatus::Failed);
                    assert!(
                        (&z - &z_full).amax() < 1e-5,
                        "keep {keep}, guess {guess_delta}: {z} vs {z_full}"
                    );
                    for r in first..end {
                        assert!(excess(&z, r) < 1e-3, "keep {keep}: row {r} broken");
                    }
                }
            }
        }
    }

    #[test]
    fn a_solve_lowers_the_cost_and_respects_the_bounds() {
        let c = cfg();
        let cost = road_cost(3.5);
        let x0 = EgoState::straight(0.0, 0.0, 13.0);
        let guess = vec![Input::default(); c.mpc.hc];
        let before: f64 = residuals(&c, &cost, &x0, &guess)
            .iter()
            .map(|r| r * r)
            .sum();
        let mut ws = QpWorkspace::default();
        let sol = solve(&c, &cost, &x0, &guess, &mut ws).unwrap();
        assert!(sol.cost < before, "{} !< {before}", sol.cost);
        assert_eq!(sol.predicted.len(), c.mpc.hp + 1);
        assert_eq!(sol.inputs.len(), c.mpc.hc);
        let (lo, hi) = input_bounds(&c);
        for u in &sol.inputs {
            assert!(u.delta_f >= lo[0] && u.delta_f <= hi[0]);
            assert!(u.a_x >= lo[1] && u.a_x <= hi[1]);
        }
        // Steering towards +y, accelerating towards 14 m/s.
        assert!(sol.inputs[0].delta_f > 0.0 && sol.inputs[0].a_x > 0.0);
        // More SQP iterations converge further: the step shrinks.
        let mut c3 = c.clone();
        c3.mpc.sqp_iterations = 5;
        let sol3 = solve(&c3, &cost, &x0, &guess, &mut ws).unwrap();
        assert!(sol3.sqp_iterations > 1);
        assert!(sol3.cost <= sol.cost + 1e-9);
    }

    #[test]
    fn the_floor_row_is_the_linearised_shortfall() {
        let c = MotionConfig::default();
        let x0 = EgoState::straight(0.0, 0.0, 20.0);
        let leaders = [FloorLeader {
            x_contact: 12.0,
            speed: 15.0,
            accel: 0.0,
        }];
        let mut cost = road_cost(0.0);
        cost.floor = &leaders;
        let guess = vec![Input::new(0.0, 1.0); c.mpc.hc];
        let nz = NU * c.mpc.hc;
        // Rebuild one stage's row from a finite difference of the simulated states.
        let shortfall_at = |inputs: &[Input], k: usize| {
            let s = simulate(&c, &x0, inputs, 0.0)[k + 1];
            let row = |x: f64, vx: f64, t: f64| {
                let gap = 12.0 + 15.0 * t - x;
                c.mpc.floor_standstill_gap
                    + c.mpc.floor_time_gap * vx
                    + (vx - 15.0).max(0.0).powi(2) / (2.0 * c.mpc.floor_decel)
                    - gap
            };
            row(s.x, s.vx, (k + 1) as f64 * c.mpc.ts) - row(x0.x, x0.vx, 0.0).max(0.0)
        };
        let (qp, _, _) = assemble(&c, &cost, &x0, &guess);
        // The floor's rows are the last hp comfort rows before the slack signs.
        let first_floor = qp.a.nrows() - qp.slack_rows - c.mpc.hp;
        for k in [0, c.mpc.hp / 2, c.mpc.hp - 1] {
            let r = first_floor + k;
            let h = shortfall_at(&guess, k);
            assert!((qp.b[r] + h).abs() < 1e-9, "stage {k}: b {} h {h}", qp.b[r]);
            for col in 0..nz {
                let e = 1e-6;
                let mut z = DVector::zeros(nz);
                z[col] = e;
                let hp_ = shortfall_at(&apply(&guess, &z), k);
                z[col] = -e;
                let hm = shortfall_at(&apply(&guess, &z), k);
                let fd = (hp_ - hm) / (2.0 * e);
                assert!((qp.a[(r, col)] - fd).abs() < 1e-5, "stage {k} column {col}");
            }
        }
        // No leader: the rows never bind.
        let (free, _, _) = assemble(&c, &road_cost(0.0), &x0, &guess);
        assert!((first_floor..first_floor + c.mpc.hp).all(|r| free.b[r] >= -FLOOR_INACTIVE));
    }

    #[test]
    fn the_floor_holds_a_plan_that_would_close_in_on_a_slower_leader() {
        // 20 m/s toward a leader at 12 m/s whose rear is 30 m ahead of the ego's front,
        // asked for 25 m/s: without the floor the plan speeds up into the floor; with it
        // every stage keeps the gap over standstill + time gap + braking distance, so the
        // ego can still come down to the leader's speed at floor_decel after the horizon.
        let c = MotionConfig::default();
        let x0 = EgoState::straight(0.0, 0.0, 20.0);
        let (gap0, v_lead) = (30.0, 12.0);
        let leaders = [FloorLeader {
            x_contact: gap0,
            speed: v_lead,
            accel: 0.0,
        }];
        let floor_at = |vx: f64| {
            c.mpc.floor_standstill_gap
                + c.mpc.floor_time_gap * vx
                + (vx - v_lead).max(0.0).powi(2) / (2.0 * c.mpc.floor_decel)
        };
        // Not held from the start: 2 + 0.5 * 20 + 8^2 / 6 = 22.7 m < 30 m.
        assert!(floor_at(20.0) < gap0);
        let gaps = |inputs: &[Input]| -> Vec<(f64, f64)> {
            simulate(&c, &x0, inputs, 0.0)
                .iter()
                .enumerate()
                .skip(1)
                .map(|(k, s)| (gap0 + v_lead * k as f64 * c.mpc.ts - (s.x - x0.x), s.vx))
                .collect()
        };
        let mut cost = road_cost(0.0);
        cost.v_target = 25.0;
        let guess = vec![Input::default(); c.mpc.hc];
        let free = solve(&c, &cost, &x0, &guess, &mut QpWorkspace::default()).unwrap();
        cost.floor = &leaders;
        let floored = solve(&c, &cost, &x0, &guess, &mut QpWorkspace::default()).unwrap();
        let broken = |inputs: &[Input]| {
            gaps(inputs)
                .iter()
                .map(|&(gap, vx)| floor_at(vx) - gap)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        assert!(broken(&free.inputs) > 1.0, "{}", broken(&free.inputs));
        // Within the linearisation's error of one real-time iteration.
        assert!(broken(&floored.inputs) < 0.5, "{}", broken(&floored.inputs));
        let last = |inputs: &[Input]| inputs.last().unwrap().a_x;
        assert!(last(&floored.inputs) < last(&free.inputs) - 1.0);
    }

    #[test]
    fn a_braking_leader_is_predicted_to_stop_not_to_reverse() {
        let l = FloorLeader {
            x_contact: 10.0,
            speed: 4.0,
            accel: -4.0,
        };
        let (x, v) = l.at(0.5);
        assert!((x - (10.0 + 2.0 - 0.5)).abs() < 1e-12 && (v - 2.0).abs() < 1e-12);
        // Stopped after 1 s, 2 m on: it stays there.
        assert_eq!(l.at(3.0), (12.0, 0.0));
        // A vehicle speeding up is held at its speed.
        let up = FloorLeader { accel: 2.0, ..l };
        assert_eq!(up.at(1.0), (14.0, 4.0));
    }
}
