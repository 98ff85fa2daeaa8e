//! Fuzzy estimation of the driver's aggressiveness rho_e (Section III-B, Table I).
//!
//! Mamdani inference: fuzzify the two inputs (the initial potential energy U0 and the
//! ego's initial speed v_e0, Remark 3.1), fire the 20 rules of Table I with `min` for
//! "and" scaled by the rule weight, clip each rule's output term (min implication),
//! aggregate with `max`, and defuzzify by the centroid (COG) over [0, 1].
//!
//! The paper does not give the membership breakpoints (its Fig. 4 is a picture); the
//! shipped ones were calibrated with [`calibrate`] so that Table II gives the paper's
//! three reported values of rho_e. `lcsim calibrate` redoes the fit for other DPF
//! parameters.

use crate::params::AggressivenessParams;
use serde::{Deserialize, Serialize};

/// The three aggressiveness levels (types A, B, C of Section III-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Type A: cautious, prefers to stay in its lane.
    Low,
    /// Type B: normal, changes lanes when the risk is low.
    Medium,
    /// Type C: aggressive, accepts risk for speed and shorter travel time.
    High,
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Level::Low => "low",
            Level::Medium => "medium",
            Level::High => "high",
        })
    }
}

/// The result of one fuzzy inference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Aggressiveness {
    /// rho_e in [0, 1], the centroid of the aggregated output.
    pub rho_e: f64,
    /// The output term in which rho_e has the highest membership.
    pub level: Level,
    /// Firing strength reaching each output term (L, M, H) after `max` aggregation.
    pub output_strength: [f64; 3],
}

/// Term indices of the two inputs, in the order of their centres.
const VS: usize = 0; // potential field: very small .. very large
const S: usize = 1;
const M: usize = 2;
const L: usize = 3;
const VL: usize = 4;
const V_VL: usize = 0; // velocity: very low .. very high
const V_L: usize = 1;
const V_M: usize = 2;
const V_H: usize = 3;
const V_VH: usize = 4;
const OUT_L: usize = 0;
const OUT_M: usize = 1;
const OUT_H: usize = 2;

/// Table I: (potential-field term, velocity term, output term), in the table's order.
pub const RULES: [(usize, usize, usize); 20] = [
    (VS, V_VL, OUT_L),
    (VS, V_L, OUT_L),
    (VS, V_M, OUT_M),
    (VS, V_H, OUT_M),
    (VS, V_VH, OUT_M),
    (S, V_VL, OUT_L),
    (S, V_L, OUT_M),
    (S, V_M, OUT_M),
    (S, V_H, OUT_M),
    (S, V_VH, OUT_H),
    (M, V_L, OUT_M),
    (M, V_M, OUT_M),
    (M, V_H, OUT_M),
    (M, V_VH, OUT_H),
    (L, V_L, OUT_M),
    (L, V_H, OUT_H),
    (L, V_VH, OUT_H),
    (VL, V_L, OUT_H),
    (VL, V_H, OUT_H),
    (VL, V_VH, OUT_H),
];

/// Z-shaped spline membership: 1 up to `a`, 0 from `b`, smooth in between.
pub fn z_shaped(x: f64, a: f64, b: f64) -> f64 {
    if x <= a {
        1.0
    } else if x >= b {
        0.0
    } else if x <= 0.5 * (a + b) {
        let t = (x - a) / (b - a);
        1.0 - 2.0 * t * t
    } else {
        let t = (x - b) / (b - a);
        2.0 * t * t
    }
}

/// S-shaped spline membership: the mirror of [`z_shaped`].
pub fn s_shaped(x: f64, a: f64, b: f64) -> f64 {
    1.0 - z_shaped(x, a, b)
}

/// Triangular membership with feet `a`, `c` and peak `b` (a shoulder when `a == b` or `b == c`).
pub fn triangular(x: f64, [a, b, c]: [f64; 3]) -> f64 {
    if x == b {
        1.0
    } else if x <= a || x >= c {
        0.0
    } else if x < b {
        (x - a) / (b - a)
    } else {
        (c - x) / (c - b)
    }
}

/// Memberships of `x` in the five terms built on the increasing centres `c`.
pub fn five_terms(x: f64, c: &[f64; 5]) -> [f64; 5] {
    [
        z_shaped(x, c[0], c[1]),
        triangular(x, [c[0], c[1], c[2]]),
        triangular(x, [c[1], c[2], c[3]]),
        triangular(x, [c[2], c[3], c[4]]),
        s_shaped(x, c[3], c[4]),
    ]
}

/// Estimate rho_e from the initial potential energy `u0` (Eq. (3)) and the ego's
/// initial speed `v0` (m/s).
pub fn estimate(p: &AggressivenessParams, u0: f64, v0: f64) -> Aggressiveness {
    let field = five_terms(u0, &p.field_centres);
    let speed = five_terms(v0, &p.velocity_centres);
    let mut strength = [0.0f64; 3];
    for (rule, &(f, v, out)) in RULES.iter().enumerate() {
        let fired = p.rule_weights[rule] * field[f].min(speed[v]);
        strength[out] = strength[out].max(fired);
    }
    let outputs = [p.output_low, p.output_medium, p.output_high];
    // Centroid of the aggregated set over [0, 1] by the midpoint rule.
    let n = p.centroid_samples;
    let (mut moment, mut area) = (0.0, 0.0);
    for i in 0..n {
        let x = (i as f64 + 0.5) / n as f64;
        let mu = (0..3)
            .map(|k| strength[k].min(triangular(x, outputs[k])))
            .fold(0.0, f64::max);
        moment += mu * x;
        area += mu;
    }
    // No rule fires only for inputs Table I leaves uncovered (e.g. a medium field at a very
    // low speed); like MATLAB's evalfis we then return the middle of the output range.
    let rho_e = if area > 0.0 { moment / area } else { 0.5 };
    Aggressiveness {
        rho_e,
        level: level_of(p, rho_e),
        output_strength: strength,
    }
}

/// The output term in which `rho_e` has the highest membership (ties go to the calmer term).
pub fn level_of(p: &AggressivenessParams, rho_e: f64) -> Level {
    let m = [
        triangular(rho_e, p.output_low),
        triangular(rho_e, p.output_medium),
        triangular(rho_e, p.output_high),
    ];
    if m[0] >= m[1] && m[0] >= m[2] {
        Level::Low
    } else if m[1] >= m[2] {
        Level::Medium
    } else {
        Level::High
    }
}

/// One calibration target: the inputs of a case and the rho_e it should give.
#[derive(Debug, Clone, Copy)]
pub struct CalibrationCase {
    /// U0, the preceding car's initial field on the ego, Eq. (3) (dimensionless).
    pub u0: f64,
    /// v_e0, the ego's initial speed (m/s).
    pub v0: f64,
    /// The rho_e this case should give, in [0, 1].
    pub rho_e: f64,
}

/// The outcome of [`calibrate`].
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Fitted centres of the five potential-field terms VS .. VL (dimensionless).
    pub field_centres: [f64; 5],
    /// Fitted centres of the five velocity terms VL .. VH (m/s).
    pub velocity_centres: [f64; 5],
    /// Largest |rho_e - target| over the cases with the returned breakpoints.
    pub max_error: f64,
}

/// Fit the membership breakpoints so that the cases give their target rho_e.
///
/// Three unknowns, as many as the paper gives values: the offset and the spacing of the
/// evenly spaced potential-field centres, and the spacing of the velocity centres (the
/// first velocity centre and the output terms stay as given). Nelder-Mead on the sum of
/// squared errors, started from the breakpoints in `p`.
pub fn calibrate(p: &AggressivenessParams, cases: &[CalibrationCase]) -> Calibration {
    let v0 = p.velocity_centres[0];
    let build = |x: &[f64; 3]| -> Option<([f64; 5], [f64; 5])> {
        if x[1] <= 0.0 || x[2] <= 0.0 {
            return None;
        }
        let field = std::array::from_fn(|i| x[0] + i as f64 * x[1]);
        let speed = std::array::from_fn(|i| v0 + i as f64 * x[2]);
        Some((field, speed))
    };
    let cost = |x: &[f64; 3]| -> f64 {
        let Some((field, speed)) = build(x) else {
            return f64::INFINITY;
        };
        let trial = AggressivenessParams {
            field_centres: field,
            velocity_centres: speed,
            ..p.clone()
        };
        cases
            .iter()
            .map(|c| (estimate(&trial, c.u0, c.v0).rho_e - c.rho_e).powi(2))
            .sum()
    };
    let f = &p.field_centres;
    let start = [
        f[0],
        (f[4] - f[0]) / 4.0,
        (p.velocity_centres[4] - v0) / 4.0,
    ];
    let step = [0.25 * start[1], 0.25 * start[1], 0.25 * start[2]];
    let best = nelder_mead(cost, start, step, 2000, 1e-24);
    let (field_centres, velocity_centres) = build(&best).unwrap_or((*f, p.velocity_centres));
    let fitted = AggressivenessParams {
        field_centres,
        velocity_centres,
        ..p.clone()
    };
    let max_error = cases
        .iter()
        .map(|c| (estimate(&fitted, c.u0, c.v0).rho_e - c.rho_e).abs())
        .fold(0.0, f64::max);
    Calibration {
        field_centres,
        velocity_centres,
        max_error,
    }
}

/// A plain Nelder-Mead simplex minimiser in three dimensions (reflection 1, expansion 2,
/// contraction and shrink 1/2), stopped after `max_iter` or when the simplex's cost
/// spread falls below `tol`.
fn nelder_mead(
    f: impl Fn(&[f64; 3]) -> f64,
    x0: [f64; 3],
    step: [f64; 3],
    max_iter: usize,
    tol: f64,
) -> [f64; 3] {
    let mut pts: Vec<([f64; 3], f64)> = (0..4)
        .map(|i| {
            let mut x = x0;
            if i > 0 {
                x[i - 1] += step[i - 1];
            }
            (x, f(&x))
        })
        .collect();
    let along = |a: &[f64; 3], b: &[f64; 3], t: f64| -> [f64; 3] {
        std::array::from_fn(|j| a[j] + t * (b[j] - a[j]))
    };
    for _ in 0..max_iter {
        pts.sort_by(|a, b| a.1.total_cmp(&b.1));
        if pts[3].1 - pts[0].1 < tol {
            break;
        }
        let centroid: [f64; 3] =
            std::array::from_fn(|j| pts[..3].iter().map(|p| p.0[j]).sum::<f64>() / 3.0);
        let worst = pts[3].0;
        let reflected = along(&centroid, &worst, -1.0);
        let fr = f(&reflected);
        if fr < pts[0].1 {
            let expanded = along(&centroid, &worst, -2.0);
            let fe = f(&expanded);
            pts[3] = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < pts[2].1 {
            pts[3] = (reflected, fr);
        } else {
            let contracted = along(&centroid, &worst, 0.5);
            let fc = f(&contracted);
            if fc < pts[3].1 {
                pts[3] = (contracted, fc);
            } else {
                let best = pts[0].0;
                for p in pts.iter_mut().skip(1) {
                    p.0 = along(&best, &p.0, 0.5);
                    p.1 = f(&p.0);
                }
            }
        }
    }
    pts.sort_by(|a, b| a.1.total_cmp(&b.1));
    pts[0].0
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn memberships_have_the_textbook_shapes() {
        assert_eq!(z_shaped(0.0, 1.0, 3.0), 1.0);
        assert_eq!(z_shaped(2.0, 1.0, 3.0), 0.5);
        assert_eq!(z_shaped(1.5, 1.0, 3.0), 1.0 - 2.0 * 0.0625);
        assert_eq!(z_shaped(3.0, 1.0, 3.0), 0.0);
        assert_eq!(s_shaped(2.5, 1.0, 3.0), 1.0 - 2.0 * 0.0625);
        assert_eq!(triangular(0.25, [0.0, 0.5, 1.0]), 0.5);
        assert_eq!(
            triangular(0.0, [0.0, 0.0, 0.5]),
            1.0,
            "left shoulder peaks at its foot"
        );
        assert_eq!(triangular(1.0, [0.5, 1.0, 1.0]), 1.0, "right shoulder");
    }

    /// The five terms form a partition of unity between the outer centres, since the
    /// spline shoulders meet the neighbouring triangles' straight flanks at 1/2.
    #[test]
    fn five_terms_cover_the_universe() {
        let c = [0.0, 1.0, 2.0, 3.0, 4.0];
        for i in 0..=400 {
            let x = -1.0 + i as f64 * 0.015;
            let m = five_terms(x, &c);
            let peak = m.iter().cloned().fold(0.0, f64::max);
            assert!(peak >= 0.5 - 1e-12, "x = {x}: {m:?}");
            assert!(m.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }

    /// Hand-computed centroid: with only rule 1 firing fully (VS and VL), the aggregate is
    /// the whole low triangle [0, 0, 0.5], whose centroid is 0.5 / 3.
    #[test]
    fn centroid_of_a_single_full_triangle() {
        let p = AggressivenessParams::default();
        let a = estimate(&p, -10.0, 0.0);
        assert_eq!(a.output_strength, [1.0, 0.0, 0.0]);
        assert!((a.rho_e - 0.5 / 3.0).abs() < 1e-6, "{}", a.rho_e);
        assert_eq!(a.level, Level::Low);
        // Rule 20 (VL and VH -> H): centroid of [0.5, 1, 1] is (0.5 + 1 + 1) / 3.
        let a = estimate(&p, 10.0, 100.0);
        assert!((a.rho_e - 2.5 / 3.0).abs() < 1e-6, "{}", a.rho_e);
        assert_eq!(a.level, Level::High);
    }

    #[test]
    fn uncovered_inputs_fall_back_to_the_middle() {
        // Medium field at a very low speed: Table I has no (M, VL) rule.
        let p = AggressivenessParams::default();
        let mid = p.field_centres[2];
        let a = estimate(&p, mid, p.velocity_centres[0] - 1.0);
        assert_eq!(a.output_strength, [0.0; 3]);
        assert_eq!(a.rho_e, 0.5);
    }

    #[test]
    fn levels_cut_at_thirds() {
        let p = AggressivenessParams::default();
        assert_eq!(level_of(&p, 0.30), Level::Low);
        assert_eq!(level_of(&p, 0.34), Level::Medium);
        assert_eq!(level_of(&p, 0.66), Level::Medium);
        assert_eq!(level_of(&p, 0.67), Level::High);
    }

    proptest! {
        #[test]
        fn rho_stays_in_unit_interval(u0 in -5.0f64..5.0, v0 in 0.0f64..60.0) {
            let a = estimate(&AggressivenessParams::default(), u0, v0);
            prop_assert!((0.0..=1.0).contains(&a.rho_e));
        }
    }
}
