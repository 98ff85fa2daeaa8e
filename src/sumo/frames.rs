//! The one place where lcsim's vehicle frame and SUMO's are converted.
//!
//! lcsim (and the decision and motion cores) describe a vehicle by the centre of its
//! bounding box `(x, y)` in metres, in SUMO's network coordinates (x east, y north), and its
//! yaw in radians, counter-clockwise from +x. SUMO describes it by the middle of its front
//! bumper and a navigational angle in degrees (0 = north, clockwise), see SUMO's
//! `vehicle.getPosition`/`getAngle` and `moveToXY`.
//!
//! The "centre" is the geometric centre, which is what a bumper-to-bumper gap needs; a
//! controller whose model is written about the centre of gravity shifts it itself.

use crate::geometry::wrap_angle;
#[cfg(test)]
use std::f64::consts::PI;

/// A pose in lcsim's frame: centre of the vehicle, heading counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CentrePose {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
    /// rad, in (-pi, pi]
    pub psi: f64,
}

/// A pose in SUMO's frame: front bumper, navigational angle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SumoPose {
    /// m, middle of the front bumper
    pub x: f64,
    /// m
    pub y: f64,
    /// degrees, 0 = north, clockwise, in [0, 360)
    pub angle: f64,
}

/// Navigational angle (deg, 0 = north, clockwise) of a yaw (rad, 0 = east, counter-clockwise).
pub fn heading_to_navigational(yaw: f64) -> f64 {
    (90.0 - yaw.to_degrees()).rem_euclid(360.0)
}

/// Yaw (rad, in (-pi, pi]) of a navigational angle (deg).
pub fn navigational_to_heading(angle_deg: f64) -> f64 {
    wrap_angle((90.0 - angle_deg).to_radians())
}

/// SUMO's pose of a vehicle of the given length whose centre is at `pose`.
pub fn centre_to_sumo(pose: CentrePose, length: f64) -> SumoPose {
    let half = 0.5 * length;
    SumoPose {
        x: pose.x + half * pose.psi.cos(),
        y: pose.y + half * pose.psi.sin(),
        angle: heading_to_navigational(pose.psi),
    }
}

/// lcsim's pose of a vehicle of the given length whose front bumper SUMO reports at `pose`.
pub fn sumo_to_centre(pose: SumoPose, length: f64) -> CentrePose {
    let yaw = navigational_to_heading(pose.angle);
    let half = 0.5 * length;
    CentrePose {
        x: pose.x - half * yaw.cos(),
        y: pose.y - half * yaw.sin(),
        psi: yaw,
    }
}

/// Distance between two centre positions (m), the synchronisation error.
pub fn position_error(a: CentrePose, b: CentrePose) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn cardinal_directions() {
        // east-bound: yaw 0 <-> 90 deg; north: pi/2 <-> 0; west: pi <-> 270; south: -pi/2 <-> 180
        assert!((heading_to_navigational(0.0) - 90.0).abs() < 1e-12);
        assert!(heading_to_navigational(PI / 2.0).abs() < 1e-12);
        assert!((heading_to_navigational(PI) - 270.0).abs() < 1e-12);
        assert!((heading_to_navigational(-PI / 2.0) - 180.0).abs() < 1e-12);
        assert!(navigational_to_heading(90.0).abs() < 1e-12);
        assert!((navigational_to_heading(0.0) - PI / 2.0).abs() < 1e-12);
        assert!((navigational_to_heading(180.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn front_bumper_is_half_a_length_ahead() {
        // An east-bound 4.5 m car centred at the origin has its front bumper at x = 2.25.
        let s = centre_to_sumo(
            CentrePose {
                x: 0.0,
                y: 0.0,
                psi: 0.0,
            },
            4.5,
        );
        assert!((s.x - 2.25).abs() < 1e-12 && s.y.abs() < 1e-12, "{s:?}");
        assert!((s.angle - 90.0).abs() < 1e-12);
        // A north-bound one has it at y = +2.25.
        let s = centre_to_sumo(
            CentrePose {
                x: 1.0,
                y: 2.0,
                psi: PI / 2.0,
            },
            4.5,
        );
        assert!(
            (s.x - 1.0).abs() < 1e-12 && (s.y - 4.25).abs() < 1e-12,
            "{s:?}"
        );
        assert!(s.angle.abs() < 1e-9 || (s.angle - 360.0).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn centre_sumo_round_trip(x in -1e4..1e4f64, y in -1e4..1e4f64, yaw in -PI..PI, len in 0.5..20.0f64) {
            let c = CentrePose { x, y, psi: yaw };
            let back = sumo_to_centre(centre_to_sumo(c, len), len);
            prop_assert!(position_error(c, back) < 1e-9);
            prop_assert!(wrap_angle(back.psi - yaw).abs() < 1e-12);
            // the front bumper is exactly half a length from the centre
            let s = centre_to_sumo(c, len);
            prop_assert!(((s.x - x).hypot(s.y - y) - 0.5 * len).abs() < 1e-9);
            prop_assert!((0.0..360.0).contains(&s.angle));
        }
    }
}
