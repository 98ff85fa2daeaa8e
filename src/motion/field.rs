//! The repulsive potential field of Eq. (10) on a pair of bounds, and the attractive
//! speed field of the APF-MPC baseline (Section V-B).
//!
//! Eq. (10): P^r = exp((-r_low + d_c + w/2) h) + exp((-r_up + d_c + w/2) h), summed over
//! the lower and upper bound, r_i the minimum distance from (x, y) to bound i. On the
//! channel (a piecewise-linear outline) r_i is the signed Euclidean distance to the
//! bound's polyline ([`Corridor::distances`]), so it depends on x as well as y and a bound
//! rising ahead of the ego is felt before the ego is level with it; on a band (the road
//! edges, a lane) or the free-space bound it is the lateral distance. Positive inside.
//!
//! Far outside a bound the exponent is capped at `field.exponent_cap` and the field
//! continues linearly (value and slope match at the cap), so the QP data stay finite
//! while the push keeps its direction.

use super::corridor::{BoundDistance, Corridor};
use crate::params::FieldParams;

/// Where the repulsive field's bounds come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Bounds<'a> {
    /// The CDT corridor (CDT-APF-MPC), read as a fixed snapshot.
    Corridor(&'a Corridor),
    /// The CDT corridor read along the horizon: target region moving at `frame_speed`,
    /// other vehicles at their own speeds ([`Corridor::bounds_at_time`]).
    CorridorInTime {
        /// The corridor snapshot.
        corridor: &'a Corridor,
        /// Speed of the target region along x (m/s), usually the target vehicle's.
        frame_speed: f64,
    },
    /// Fixed lateral bounds, e.g. the road edges (APF-MPC) or one lane (fallback).
    Band {
        /// Lower (right) bound (m).
        y_low: f64,
        /// Upper (left) bound (m).
        y_up: f64,
    },
}

impl Bounds<'_> {
    /// (y_low, y_up) at x, `t` seconds into the horizon.
    pub fn at(&self, x: f64, t: f64) -> (f64, f64) {
        match self {
            Bounds::Corridor(c) => c.bounds_at(x),
            Bounds::CorridorInTime {
                corridor,
                frame_speed,
            } => corridor.bounds_at_time(x, t, *frame_speed),
            Bounds::Band { y_low, y_up } => (*y_low, *y_up),
        }
    }

    /// (r_low, r_up) with their gradients at (x, y), `t` seconds into the horizon.
    pub fn distances(&self, x: f64, y: f64, t: f64) -> (BoundDistance, BoundDistance) {
        match self {
            Bounds::Corridor(c) => c.distances(x, y),
            Bounds::CorridorInTime {
                corridor,
                frame_speed,
            } => corridor.distances_at_time(x, y, t, *frame_speed),
            Bounds::Band { y_low, y_up } => (
                BoundDistance {
                    r: y - y_low,
                    dx: 0.0,
                    dy: 1.0,
                },
                BoundDistance {
                    r: y_up - y,
                    dx: 0.0,
                    dy: -1.0,
                },
            ),
        }
    }
}

/// Eq. (10) and its gradient at one point: P^r, dP^r/dx, dP^r/dy (the repulsive force is
/// minus the gradient).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FieldValue {
    /// P^r.
    pub p: f64,
    /// dP^r/dx.
    pub dx: f64,
    /// dP^r/dy.
    pub dy: f64,
}

/// exp(a) below the cap, continued linearly above it; returns (value, d/da).
fn capped_exp(a: f64, cap: f64) -> (f64, f64) {
    if a <= cap {
        let e = a.exp();
        (e, e)
    } else {
        let e = cap.exp();
        (e * (1.0 + (a - cap)), e)
    }
}

/// Eq. (10) at lateral position `y` between `y_low` and `y_up` for an ego of width `w`:
/// the field P^r and its slope dP^r/dy.
pub fn repulsive(fp: &FieldParams, w: f64, y_low: f64, y_up: f64, y: f64) -> (f64, f64) {
    let offset = fp.d_c + 0.5 * w;
    let r_low = y - y_low;
    let r_up = y_up - y;
    let (e_low, de_low) = capped_exp((-r_low + offset) * fp.h, fp.exponent_cap);
    let (e_up, de_up) = capped_exp((-r_up + offset) * fp.h, fp.exponent_cap);
    // d(-r_low)/dy = -1, d(-r_up)/dy = +1.
    (e_low + e_up, fp.h * (de_up - de_low))
}

/// Eq. (10) from the two signed distances: P^r and its gradient.
pub fn repulsive_from(
    fp: &FieldParams,
    w: f64,
    low: BoundDistance,
    up: BoundDistance,
) -> FieldValue {
    let offset = fp.d_c + 0.5 * w;
    let (e_low, de_low) = capped_exp((-low.r + offset) * fp.h, fp.exponent_cap);
    let (e_up, de_up) = capped_exp((-up.r + offset) * fp.h, fp.exponent_cap);
    FieldValue {
        p: e_low + e_up,
        dx: -fp.h * (de_low * low.dx + de_up * up.dx),
        dy: -fp.h * (de_low * low.dy + de_up * up.dy),
    }
}

/// Eq. (10) at (x, y), `t` seconds into the horizon, on `bounds`.
pub fn repulsive_at(
    fp: &FieldParams,
    w: f64,
    bounds: &Bounds<'_>,
    x: f64,
    y: f64,
    t: f64,
) -> FieldValue {
    let (low, up) = bounds.distances(x, y, t);
    repulsive_from(fp, w, low, up)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fp() -> FieldParams {
        FieldParams::default()
    }

    #[test]
    fn field_at_hand_checked_points() {
        // Bounds -1.75 .. 5.25, w = 1.8, d_c = 0.3, h = 2: offset 1.2.
        // At y = 3.5: r_up = 1.75 -> e^{(-1.75 + 1.2) 2} = e^{-1.1} = 0.332871;
        // r_low = 5.25 -> e^{-8.1} = 3.0354e-4.
        let (p, dp) = repulsive(&fp(), 1.8, -1.75, 5.25, 3.5);
        assert!((p - (0.332871 + 3.0354e-4)).abs() < 1e-6, "{p}");
        assert!((dp - 2.0 * (0.332871 - 3.0354e-4)).abs() < 1e-5, "{dp}");
        // Midway the two halves are equal and the slope vanishes.
        let (_, dp_mid) = repulsive(&fp(), 1.8, -1.75, 5.25, 1.75);
        assert!(dp_mid.abs() < 1e-12);
    }

    #[test]
    fn slope_matches_finite_difference_and_points_inward() {
        let f = fp();
        for &y in &[-3.0, -1.0, 0.0, 1.0, 2.5, 4.9, 6.0, 9.0] {
            let (_, dp) = repulsive(&f, 1.8, -1.75, 5.25, y);
            let e = 1e-6;
            let num = (repulsive(&f, 1.8, -1.75, 5.25, y + e).0
                - repulsive(&f, 1.8, -1.75, 5.25, y - e).0)
                / (2.0 * e);
            assert!(
                (dp - num).abs() < 1e-4 * (1.0 + num.abs()),
                "y {y}: {dp} vs {num}"
            );
            if y < 1.75 {
                assert!(
                    dp < 0.0,
                    "below the middle the field falls towards the middle"
                );
            } else {
                assert!(dp > 0.0);
            }
        }
    }

    #[test]
    fn capped_far_outside_but_still_growing() {
        let f = fp();
        let (p1, _) = repulsive(&f, 1.8, 0.0, 3.5, -20.0);
        let (p2, _) = repulsive(&f, 1.8, 0.0, 3.5, -30.0);
        assert!(p1.is_finite() && p2 > p1);
        assert!(p2 < 1e6);
    }
}
