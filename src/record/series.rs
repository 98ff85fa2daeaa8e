//! Named per-step quantities of a trace as plain time series, and the downsampling the web
//! page and `lcsim plot` share: what a figure draws, without the whole trace.

use super::trace::{CorridorSample, TraceStep};
use crate::road::RoadLayout;
use serde::{Deserialize, Serialize};

/// The quantities a series can hold, by name: the ego's state and inputs, the decision
/// flags (1 or 0) and the quantities behind them, the neighbours' gaps and speeds, and
/// Eq. (10) at the ego (the repulsive potential and its force, road frame).
pub const SERIES_FIELDS: &[&str] = &[
    "t",
    "x",
    "y",
    "psi",
    "vx",
    "vy",
    "r",
    "delta_f",
    "a_x",
    "lane",
    "lc_intention",
    "lc_safety",
    "lk_safety",
    "rho_e",
    "u",
    "u_b",
    "u_c",
    "d_pe",
    "g_l",
    "g_f",
    "gap_lead",
    "gap_lag",
    "p_lead",
    "p_lag",
    "p_lc",
    "v_preceding",
    "v_leader",
    "v_follower",
    "field_value",
    "force_x",
    "force_y",
    "step_time_us",
];

/// The value of the named quantity at `step`: `None` when the step does not have it (no
/// decision core, no preceding car, no controller field) or the name is not one of
/// [`SERIES_FIELDS`]. `field_value` is P^r of Eq. (10) at the ego, `force_x` and `force_y`
/// its repulsive force (-dP^r/dx along the road, -dP^r/dy across it, positive to the left).
pub fn field_value(step: &TraceStep, name: &str) -> Option<f64> {
    let e = &step.ego;
    let d = step.decision.as_ref();
    let g = d.and_then(|d| d.gap_acceptance.as_ref());
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    match name {
        "t" => Some(step.t),
        "x" => Some(e.state.x),
        "y" => Some(e.state.y),
        "psi" => Some(e.state.psi),
        "vx" => Some(e.state.vx),
        "vy" => Some(e.state.vy),
        "r" => Some(e.state.r),
        "delta_f" => Some(e.input.delta_f),
        "a_x" => Some(e.input.a_x),
        "lane" => Some(e.lane as f64),
        "lc_intention" => d.map(|d| flag(d.lc_intention)),
        "lc_safety" => d.map(|d| flag(d.lc_safety)),
        "lk_safety" => d.map(|d| flag(d.lk_safety)),
        "rho_e" => d.and_then(|d| d.rho_e),
        "u" => d.and_then(|d| d.u),
        "u_b" => d.and_then(|d| d.u_b),
        "u_c" => d.and_then(|d| d.u_c),
        "d_pe" => d.and_then(|d| d.d_pe),
        "g_l" => g.map(|g| g.g_l),
        "g_f" => g.map(|g| g.g_f),
        "gap_lead" => g.and_then(|g| g.gap_lead),
        "gap_lag" => g.and_then(|g| g.gap_lag),
        "p_lead" => g.map(|g| g.p_lead),
        "p_lag" => g.map(|g| g.p_lag),
        "p_lc" => g.map(|g| g.p_lc),
        "v_preceding" => step.preceding.as_ref().map(|n| n.speed),
        "v_leader" => step.leader.as_ref().map(|n| n.speed),
        "v_follower" => step.follower.as_ref().map(|n| n.speed),
        "field_value" => step.field.map(|f| f.value),
        "force_x" => step.field.map(|f| f.force_x),
        "force_y" => step.field.map(|f| f.force_y),
        "step_time_us" => Some(step.step_time_us),
        _ => None,
    }
    .filter(|v| v.is_finite())
}

/// At most `max_points` indices into `0..n`, evenly spread, always holding the first and
/// the last (every index when `n <= max_points`). `max_points` below 2 counts as 2.
pub fn downsample_indices(n: usize, max_points: usize) -> Vec<usize> {
    let m = max_points.max(2);
    if n <= m {
        return (0..n).collect();
    }
    // m < n: the rounded positions k (n-1)/(m-1) are strictly increasing.
    (0..m)
        .map(|k| ((k as f64) * (n - 1) as f64 / (m - 1) as f64).round() as usize)
        .collect()
}

/// The named quantity at the given steps.
pub fn series(trace: &[TraceStep], indices: &[usize], name: &str) -> Vec<Option<f64>> {
    indices
        .iter()
        .map(|&i| trace.get(i).and_then(|s| field_value(s, name)))
        .collect()
}

/// The ego's planned horizon (`TraceStep::plan`, road frame: s along the road, d across
/// it) in network coordinates, where the road and the vehicles are drawn: each `[s, d]`
/// through [`RoadLayout::to_network`]'s reference line.
pub fn plan_in_network(plan: &[[f64; 2]], road: &RoadLayout) -> Vec<[f64; 2]> {
    plan.iter()
        .map(|&[s, d]| road.reference.to_network(s, d).0)
        .collect()
}

/// A recorded corridor (road frame: s along the road, bounds in d) in network coordinates,
/// where the road, the vehicles and the trajectory are drawn: each boundary sample
/// `(x[i], lower[i])`, `(x[i], upper[i])` through [`RoadLayout::to_network`]. On a bend the
/// boundary bends with the road; on a straight road along +x that is its own frame it is
/// the recorded corridor itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkCorridor {
    /// The lower boundary's points, `[x, y]` (m).
    pub lower: Vec<[f64; 2]>,
    /// The upper boundary's points, `[x, y]` (m).
    pub upper: Vec<[f64; 2]>,
}

/// [`NetworkCorridor`] of `corridor` on `road`.
pub fn corridor_in_network(corridor: &CorridorSample, road: &RoadLayout) -> NetworkCorridor {
    let convert = |bound: &[f64]| {
        corridor
            .x
            .iter()
            .zip(bound)
            .map(|(&s, &d)| road.reference.to_network(s, d).0)
            .collect()
    };
    NetworkCorridor {
        lower: convert(&corridor.lower),
        upper: convert(&corridor.upper),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 3.5 m lanes whose reference line (the left road edge) is a left quarter circle
    /// of radius `r` from the origin along +x.
    fn bend_road(r: f64) -> RoadLayout {
        let arc: Vec<[f64; 2]> = (0..=90)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 * k as f64 / 90.0;
                [r * a.sin(), r - r * a.cos()]
            })
            .collect();
        RoadLayout {
            reference: crate::road::ReferenceLine::new(&arc).unwrap(),
            ..RoadLayout::straight(3.5, 2, 0.0, 100.0)
        }
    }

    #[test]
    fn a_corridor_on_a_bend_is_drawn_on_the_bend() {
        // A left quarter circle of radius 200 m from the origin along +x: the reference
        // line (the left road edge), so d = -1.75 is 201.75 m from the circle's centre.
        let r = 200.0;
        let road = bend_road(r);
        let c = CorridorSample {
            x: vec![50.0, 150.0, 250.0],
            lower: vec![-5.25, -5.25, -5.25],
            upper: vec![-1.75, -0.5, -1.75],
            bound: None,
            channel_refused: None,
            triangles: Vec::new(),
            mesh: Vec::new(),
        };
        let n = corridor_in_network(&c, &road);
        assert_eq!((n.lower.len(), n.upper.len()), (3, 3));
        for (i, p) in n.upper.iter().enumerate() {
            let (q, _) = road.reference.to_network(c.x[i], c.upper[i]);
            assert_eq!(*p, q);
            // Where the (s, d) point is: s along the arc, r - d from its centre (0, r).
            let radius = p[0].hypot(p[1] - r);
            assert!((radius - (r - c.upper[i])).abs() < 0.05, "{p:?}: {radius}");
            let angle = p[0].atan2(r - p[1]);
            assert!((angle * r - c.x[i]).abs() < 0.2, "{p:?}: s {}", angle * r);
        }
        // Far along the bend the drawn point is nowhere near (s, d) taken as (x, y).
        assert!((n.upper[2][0] - 250.0).abs() > 50.0, "{:?}", n.upper[2]);
        // A straight road along +x is its own frame: the corridor as recorded.
        let straight = corridor_in_network(&c, &RoadLayout::straight(3.5, 2, 0.0, 300.0));
        for (p, (&s, &d)) in straight.lower.iter().zip(c.x.iter().zip(&c.lower)) {
            assert!((p[0] - s).abs() < 1e-9 && (p[1] - d).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn downsampling_keeps_the_ends_and_the_bound() {
        for (n, m) in [
            (0, 5),
            (1, 5),
            (5, 5),
            (6, 5),
            (400, 2),
            (400, 7),
            (12_000, 1000),
        ] {
            let idx = downsample_indices(n, m);
            assert_eq!(idx.len(), n.min(m), "n = {n}, m = {m}");
            if n > 0 {
                assert_eq!(idx[0], 0);
                assert_eq!(*idx.last().unwrap(), n - 1);
            }
            assert!(idx.windows(2).all(|w| w[0] < w[1]), "n = {n}, m = {m}");
        }
        // Evenly spread: 0, 2, 4 of 0..5.
        assert_eq!(downsample_indices(5, 3), vec![0, 2, 4]);
        assert_eq!(downsample_indices(10, 1), vec![0, 9]);
    }

    #[test]
    fn every_named_field_is_known() {
        let json = serde_json::json!({
            "t": 1.0,
            "ego": {"x": 2.0, "y": 3.0, "psi": 0.0, "vx": 13.0, "vy": 0.0, "r": 0.5,
                    "delta_f": 0.0, "a_x": 0.0, "lane": 1, "length": 4.5, "width": 1.8,
                    "road": {"s": 2.0, "d": -1.75, "psi": 0.0}},
            "others": [], "decision": null,
            "preceding": {"id": "p", "gap": 30.0, "speed": 10.0},
            "leader": null, "follower": null, "corridor": null, "controller_fallback": null,
            "step_time_us": 80.0, "sync_error_m": null, "sync_yaw_error_rad": null,
            "sumo_lane": null, "collisions": []
        });
        let step: TraceStep = serde_json::from_value(json).unwrap();
        assert_eq!(field_value(&step, "x"), Some(2.0));
        assert_eq!(field_value(&step, "r"), Some(0.5));
        assert_eq!(field_value(&step, "lane"), Some(1.0));
        assert_eq!(field_value(&step, "v_preceding"), Some(10.0));
        assert_eq!(field_value(&step, "lc_intention"), None);
        assert_eq!(field_value(&step, "nonsense"), None);
        assert_eq!(series(&[step], &[0, 5], "t"), vec![Some(1.0), None]);
    }

    /// A step as the trace holds it, with `field` as given (`null`: no controller field).
    fn step_with_field(field: serde_json::Value) -> TraceStep {
        serde_json::from_value(serde_json::json!({
            "t": 0.5,
            "ego": {"x": 40.0, "y": 0.2, "psi": 0.0, "vx": 15.0, "vy": 0.0, "r": 0.0,
                    "delta_f": 0.0, "a_x": 0.0, "lane": 0, "length": 4.5, "width": 1.8,
                    "road": {"s": 40.0, "d": 0.2, "psi": 0.0}},
            "others": [], "decision": null, "preceding": null, "leader": null,
            "follower": null, "corridor": null, "controller_fallback": null,
            "field": field,
            "step_time_us": 80.0, "sync_error_m": null, "sync_yaw_error_rad": null,
            "sumo_lane": null, "collisions": []
        }))
        .unwrap()
    }

    #[test]
    fn the_field_at_the_ego_is_a_series_and_null_without_one() {
        for name in ["field_value", "force_x", "force_y"] {
            assert!(SERIES_FIELDS.contains(&name), "{name}");
        }
        let with =
            step_with_field(serde_json::json!({"value": 0.25, "force_x": -0.03, "force_y": 1.5}));
        assert_eq!(field_value(&with, "field_value"), Some(0.25));
        assert_eq!(field_value(&with, "force_x"), Some(-0.03));
        assert_eq!(field_value(&with, "force_y"), Some(1.5));
        let without = step_with_field(serde_json::Value::Null);
        for name in ["field_value", "force_x", "force_y"] {
            assert_eq!(field_value(&without, name), None, "{name}");
        }
        // A series over both: null where the step has no field.
        let trace = [with, without];
        assert_eq!(
            series(&trace, &[0, 1], "force_y"),
            vec![Some(1.5), None],
            "force_y"
        );
    }

    #[test]
    fn a_plan_is_drawn_where_the_road_puts_its_s_d() {
        let r = 200.0;
        let road = bend_road(r);
        let plan = [[10.0, -1.75], [120.0, -1.0], [250.0, -3.0]];
        let drawn = plan_in_network(&plan, &road);
        assert_eq!(drawn.len(), 3);
        for (p, &[s, d]) in drawn.iter().zip(&plan) {
            assert_eq!(*p, road.reference.to_network(s, d).0);
            let radius = p[0].hypot(p[1] - r);
            assert!((radius - (r - d)).abs() < 0.05, "{p:?}: {radius}");
        }
        assert!((drawn[2][0] - 250.0).abs() > 50.0, "{:?}", drawn[2]);
        let straight = plan_in_network(&plan, &RoadLayout::straight(3.5, 2, 0.0, 300.0));
        for (p, q) in straight.iter().zip(&plan) {
            assert!(
                (p[0] - q[0]).abs() < 1e-9 && (p[1] - q[1]).abs() < 1e-9,
                "{p:?}"
            );
        }
        assert!(plan_in_network(&[], &road).is_empty());
    }
}
