//! Vehicles as oriented rectangles: the one definition of a vehicle's pose and size, its
//! corners, overlap (collision), body-to-body distance and bumper-to-bumper gaps.
//!
//! Everything is in lcsim's frame: metres, the centre of the body, heading in radians
//! counter-clockwise from +x. Touching rectangles do not overlap (distance 0, no collision).

use serde::{Deserialize, Serialize};

/// Lateral clearance below which another vehicle counts as in the ego's way (m): SUMO's
/// SSM device pairs vehicles of one lane; during a lane change the ego is in the way of
/// the vehicles of both. The lane-change record measures TTC to these vehicles, and the
/// pilot holds its speed against them until the ego is clear.
pub const IN_THE_WAY_MARGIN_M: f64 = 0.5;

/// Whether two vehicles `across` apart across the road (centre to centre, m) are in each
/// other's way: less than half their widths plus [`IN_THE_WAY_MARGIN_M`].
pub fn in_the_way_across(across: f64, width: f64, other_width: f64) -> bool {
    across.abs() < 0.5 * (width + other_width) + IN_THE_WAY_MARGIN_M
}

/// A vehicle as a world reports it (every world, every trace).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// The world's id of the vehicle (SUMO's vehicle id).
    pub id: String,
    /// Centre of the body (m).
    pub x: f64,
    /// Centre of the body (m).
    pub y: f64,
    /// Heading (rad, counter-clockwise from +x).
    pub psi: f64,
    /// Speed along its heading (m/s).
    pub speed: f64,
    /// The lane the world puts the vehicle in, 0 = rightmost. SUMO: the lane under the
    /// front bumper (its reference point); the constant-speed world: the lane under the centre.
    pub lane: usize,
    /// Body length (m).
    pub length: f64,
    /// Body width (m).
    pub width: f64,
}

impl Vehicle {
    /// The vehicle's rectangle.
    pub fn footprint(&self) -> Footprint {
        Footprint::new(self.x, self.y, self.psi, self.length, self.width)
    }
}

/// A vehicle's footprint: centre (m), heading (rad, counter-clockwise from +x), size (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// Centre (m).
    pub x: f64,
    /// Centre (m).
    pub y: f64,
    /// Heading (rad).
    pub psi: f64,
    /// Length along the heading (m).
    pub length: f64,
    /// Width across the heading (m).
    pub width: f64,
}

impl Footprint {
    /// The rectangle of a body centred at (x, y) with heading `psi` and the given size.
    pub fn new(x: f64, y: f64, psi: f64, length: f64, width: f64) -> Self {
        Footprint {
            x,
            y,
            psi,
            length,
            width,
        }
    }

    /// The four corners, counter-clockwise from front-left.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.psi.sin_cos();
        let (hl, hw) = (0.5 * self.length, 0.5 * self.width);
        [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
            .map(|(a, b)| [self.x + c * a - s * b, self.y + s * a + c * b])
    }

    fn axes(&self) -> [[f64; 2]; 2] {
        let (s, c) = self.psi.sin_cos();
        [[c, s], [-s, c]]
    }

    /// Whether two footprints overlap (separating-axis test on the four edge normals).
    /// Touching rectangles do not count as overlapping.
    pub fn overlaps(&self, other: &Footprint) -> bool {
        let (a, b) = (self.corners(), other.corners());
        let project = |pts: &[[f64; 2]; 4], axis: [f64; 2]| {
            pts.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    let d = p[0] * axis[0] + p[1] * axis[1];
                    (lo.min(d), hi.max(d))
                })
        };
        self.axes().into_iter().chain(other.axes()).all(|axis| {
            let (a_lo, a_hi) = project(&a, axis);
            let (b_lo, b_hi) = project(&b, axis);
            a_hi > b_lo && b_hi > a_lo
        })
    }

    /// Smallest distance between the two bodies (0 when they overlap or touch).
    pub fn distance(&self, other: &Footprint) -> f64 {
        if self.overlaps(other) {
            return 0.0;
        }
        let (a, b) = (self.corners(), other.corners());
        let mut d = f64::INFINITY;
        for (p, q) in [(&a, &b), (&b, &a)] {
            for c in p {
                for k in 0..4 {
                    d = d.min(segment_point_distance(*c, q[k], q[(k + 1) % 4]));
                }
            }
        }
        d
    }

    /// Axis-aligned bounding box `[x_min, x_max, y_min, y_max]` of the rotated rectangle.
    pub fn bounding_box(&self) -> [f64; 4] {
        let (hx, hy) = (
            0.5 * self.longitudinal_extent(),
            0.5 * self.lateral_extent(),
        );
        [self.x - hx, self.x + hx, self.y - hy, self.y + hy]
    }

    /// Whether the two vehicles share some lateral extent (y-intervals of the
    /// axis-aligned boxes overlap), i.e. one is in the other's way along the road.
    pub fn shares_lane_with(&self, other: &Footprint) -> bool {
        (self.y - other.y).abs() < 0.5 * (self.lateral_extent() + other.lateral_extent())
    }

    /// Bumper-to-bumper gap along x between the axis-aligned boxes (negative if they
    /// overlap along x).
    pub fn longitudinal_gap(&self, other: &Footprint) -> f64 {
        (self.x - other.x).abs() - 0.5 * (self.longitudinal_extent() + other.longitudinal_extent())
    }

    fn longitudinal_extent(&self) -> f64 {
        let (s, c) = self.psi.sin_cos();
        self.length * c.abs() + self.width * s.abs()
    }

    fn lateral_extent(&self) -> f64 {
        let (s, c) = self.psi.sin_cos();
        self.length * s.abs() + self.width * c.abs()
    }
}

/// Wrap an angle in radians to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

fn segment_point_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, psi: f64) -> Footprint {
        Footprint {
            x,
            y,
            psi,
            length: 4.5,
            width: 1.8,
        }
    }

    #[test]
    fn overlap_cases() {
        assert!(car(0.0, 0.0, 0.0).overlaps(&car(4.0, 0.0, 0.0)));
        assert!(!car(0.0, 0.0, 0.0).overlaps(&car(4.6, 0.0, 0.0)));
        assert!(
            !car(0.0, 0.0, 0.0).overlaps(&car(4.5, 0.0, 0.0)),
            "touching is not a collision"
        );
        assert!(
            !car(0.0, 0.0, 0.0).overlaps(&car(0.0, 3.5, 0.0)),
            "side by side in two lanes"
        );
        assert!(car(0.0, 0.0, 0.0).overlaps(&car(0.0, 1.7, 0.0)));
        // Rotated 90 degrees: the long side now spans y in [-2.25, 2.25].
        assert!(car(0.0, 0.0, 0.0).overlaps(&car(0.0, 3.0, std::f64::consts::FRAC_PI_2)));
        // Diagonal near miss that axis-aligned boxes would call a hit.
        let a = car(0.0, 0.0, 0.7);
        let b = car(3.3, -2.6, 0.7);
        assert!(!a.overlaps(&b));
    }

    #[test]
    fn gaps_and_lanes() {
        let (a, b) = (car(0.0, 0.0, 0.0), car(10.0, 0.5, 0.0));
        assert!((a.longitudinal_gap(&b) - 5.5).abs() < 1e-12);
        assert!(a.shares_lane_with(&b));
        assert!(!a.shares_lane_with(&car(10.0, 3.5, 0.0)));
    }

    #[test]
    fn distance_hand_checked() {
        let rect = |x, y, psi| Footprint {
            x,
            y,
            psi,
            length: 4.0,
            width: 2.0,
        };
        let a = rect(0.0, 0.0, 0.0);
        assert!((a.distance(&rect(10.0, 0.0, 0.0)) - 6.0).abs() < 1e-12);
        // 1 m apart laterally, overlapping in x.
        assert!((a.distance(&rect(3.0, 3.0, 0.0)) - 1.0).abs() < 1e-12);
        assert_eq!(a.distance(&rect(3.0, 1.5, 0.3)), 0.0);
        assert_eq!(a.distance(&rect(4.0, 0.0, 0.0)), 0.0, "touching");
    }

    #[test]
    fn bounding_box_of_a_rotated_car() {
        let b = car(1.0, 2.0, std::f64::consts::FRAC_PI_2).bounding_box();
        let want = [1.0 - 0.9, 1.0 + 0.9, 2.0 - 2.25, 2.0 + 2.25];
        for (g, w) in b.iter().zip(want) {
            assert!((g - w).abs() < 1e-12);
        }
    }
}
