//! Probabilistic lead/lag gap acceptance, Eq. (6)-(9).
//!
//! The critical gaps follow the MIT lead/lag model form ln G = eta + kappa U + beta
//! (1 - rho_e) + N(0, sigma^2), with U the field of the leader (or follower) on the ego.
//! The real gaps are bumper-to-bumper. A missing leader or follower means that gap is
//! unbounded (probability 1).

use super::dpf::longitudinal_potential;
use crate::params::{DpfParams, GapAcceptanceParams, LaneChangeParams};
use serde::{Deserialize, Serialize};

/// A vehicle next to the ego: its gap to the ego (m, bumper to bumper) and its speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapSide {
    /// Bumper-to-bumper gap to the ego (m).
    pub gap: f64,
    /// Speed along the road (m/s).
    pub speed: f64,
}

/// Everything behind one evaluation of Eq. (6)-(9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapAssessment {
    /// U of the leader on the ego (closing speed v_e - v_l), 0 without a leader.
    pub u_lead: f64,
    /// U of the follower on the ego (closing speed v_f - v_e), 0 without a follower.
    pub u_lag: f64,
    /// G_l, the lead critical gap (m), Eq. (6).
    pub g_l: f64,
    /// G_f, the lag critical gap (m), Eq. (6).
    pub g_f: f64,
    /// The real lead gap (m); `None` without a leader.
    pub gap_lead: Option<f64>,
    /// The real lag gap (m); `None` without a follower.
    pub gap_lag: Option<f64>,
    /// P[G_l^real > G_l], Eq. (8).
    pub p_lead: f64,
    /// P[G_f^real > G_f], Eq. (9).
    pub p_lag: f64,
    /// P(LC), Eq. (7).
    pub p_lc: f64,
    /// P(LC) > 1 - P(LC): the lane change is judged safe.
    pub accept: bool,
}

/// Phi, the standard normal cumulative distribution.
pub fn std_normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// P[G^real > G] for ln G ~ N(ln G_median, sigma^2); a gap <= 0 (overlap) is never accepted.
fn acceptance(real_gap: Option<f64>, critical: f64, sigma: f64) -> f64 {
    match real_gap {
        None => 1.0,
        Some(g) if g <= 0.0 => 0.0,
        Some(g) => std_normal_cdf((g.ln() - critical.ln()) / sigma),
    }
}

/// Eq. (6)-(9) for an ego at `ego_speed` with aggressiveness `rho_e`.
pub fn assess(
    p: &GapAcceptanceParams,
    dpf: &DpfParams,
    rho_e: f64,
    ego_speed: f64,
    leader: Option<GapSide>,
    follower: Option<GapSide>,
) -> GapAssessment {
    let cautious = 1.0 - rho_e;
    let u_lead = leader.map_or(0.0, |l| {
        longitudinal_potential(dpf, ego_speed - l.speed, l.gap.max(0.0))
    });
    let u_lag = follower.map_or(0.0, |f| {
        longitudinal_potential(dpf, f.speed - ego_speed, f.gap.max(0.0))
    });
    let g_l = (p.eta_l + p.kappa_l * u_lead + p.beta_l * cautious).exp();
    let g_f = (p.eta_f + p.kappa_f * u_lag + p.beta_f * cautious).exp();
    let gap_lead = leader.map(|l| l.gap);
    let gap_lag = follower.map(|f| f.gap);
    let p_lead = acceptance(gap_lead, g_l, p.sigma_l);
    let p_lag = acceptance(gap_lag, g_f, p.sigma_f);
    let p_lc = p_lead * p_lag;
    GapAssessment {
        u_lead,
        u_lag,
        g_l,
        g_f,
        gap_lead,
        gap_lag,
        p_lead,
        p_lag,
        p_lc,
        accept: p_lc > 1.0 - p_lc,
    }
}

/// Which check turned a gap down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GapRejection {
    /// Eq. (7) failed, the lead gap being the less acceptable side (p_lead <= p_lag).
    LeadGap,
    /// Eq. (7) failed, the lag gap being the less acceptable side.
    LagGap,
    /// Eq. (7) held, but the follower would have to brake harder than
    /// `lane_change.follower_decel_safe` (lcsim's politeness check).
    FollowerBraking,
    /// Eq. (7) held, but the ego would follow the new leader closer than
    /// `lane_change.lead_headway_min` (1 - rho_e) (lcsim's check, see [`lead_headway`]).
    LeadHeadway,
    /// Eq. (7) held, but the lead gap closes: the ego could not fall in behind the new
    /// leader without braking harder than `lane_change.lookahead_ego_decel` or coming
    /// closer than `lane_change.follower_min_gap` (lcsim's look-ahead, [`lead_gap_ahead`]).
    LeadClosing,
}

/// Step of the look-ahead's integration (s): the co-simulation's period.
const LOOKAHEAD_STEP_S: f64 = 0.05;
/// The look-ahead ends by this time (s) even if the ego has not matched its leader yet
/// (then the gap has long closed or never will).
const LOOKAHEAD_LIMIT_S: f64 = 30.0;

/// The lead gap's future over a lane change, as [`lead_gap_ahead`] predicts it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeadAhead {
    /// The smallest bumper-to-bumper gap to the leader on the way (m).
    pub min_gap: f64,
    /// The ego's speed `horizon` s on (m/s).
    pub ego_speed: f64,
    /// The distance the ego covers in those `horizon` s (m).
    pub ego_travel: f64,
}

/// The lead gap over a lane change: the leader keeps its present deceleration to a stop
/// (an accelerating leader is taken at constant speed: its acceleration may end any
/// moment), the ego brakes at up to `ego_decel` until it is no faster than the leader and
/// then keeps its speed. Integrated until both hold: `horizon` s have passed and the ego is
/// no faster than the leader (or [`LOOKAHEAD_LIMIT_S`]). Without a leader the ego keeps its
/// speed.
pub fn lead_gap_ahead(
    leader: Option<(f64, f64, f64)>,
    ego_speed: f64,
    ego_decel: f64,
    horizon: f64,
) -> LeadAhead {
    let Some((gap, leader_speed, leader_accel)) = leader else {
        return LeadAhead {
            min_gap: f64::INFINITY,
            ego_speed,
            ego_travel: ego_speed * horizon,
        };
    };
    let a_l = leader_accel.min(0.0);
    let (mut g, mut v_l, mut v_e) = (gap, leader_speed.max(0.0), ego_speed.max(0.0));
    let mut min_gap = g;
    let (mut t, mut travel) = (0.0, 0.0);
    let mut at_horizon = None;
    while t < LOOKAHEAD_LIMIT_S {
        if t >= horizon - 1e-9 {
            at_horizon.get_or_insert((v_e, travel));
            if v_e <= v_l {
                break;
            }
        }
        let dt = LOOKAHEAD_STEP_S;
        let v_l_next = (v_l + a_l * dt).max(0.0);
        let v_e_next = if v_e > v_l_next {
            (v_e - ego_decel * dt).max(v_l_next)
        } else {
            v_e
        };
        let ds_e = 0.5 * (v_e + v_e_next) * dt;
        g += 0.5 * (v_l + v_l_next) * dt - ds_e;
        if t < horizon - 1e-9 {
            travel += ds_e;
        }
        (v_l, v_e) = (v_l_next, v_e_next);
        min_gap = min_gap.min(g);
        t += dt;
    }
    let (speed, travel) = at_horizon.unwrap_or((v_e, travel));
    LeadAhead {
        min_gap,
        ego_speed: speed,
        ego_travel: travel,
    }
}

/// The ego's time headway to the new leader `horizon` s after the decision, at constant
/// speeds (s): (gap + (v_l - v_e) horizon) / v_e; infinite for an ego at rest, 0 once the
/// gap would have closed.
pub fn lead_headway(gap: f64, leader_speed: f64, ego_speed: f64, horizon: f64) -> f64 {
    if ego_speed <= 0.0 {
        return f64::INFINITY;
    }
    ((gap + (leader_speed - ego_speed) * horizon) / ego_speed).max(0.0)
}

/// The braking the target lane's follower would need once the ego is in front of it
/// (m/s^2, positive = braking): the interaction term of the IDM (Treiber, Hennecke and
/// Helbing 2000), a (s* / s)^2 with s* = s_0 + max(0, v_f T + v_f (v_f - v_e) / (2 sqrt(a b))),
/// the follower's desired gap, and s the lag gap. This is MOBIL's estimate of the new
/// follower's deceleration (Kesting, Treiber and Helbing 2007), with SUMO's defaults for
/// the follower's parameters. Without a gap (s <= 0) the braking is unbounded.
pub fn follower_braking(
    p: &LaneChangeParams,
    follower_speed: f64,
    ego_speed: f64,
    gap: f64,
) -> f64 {
    if gap <= 0.0 {
        return f64::INFINITY;
    }
    let v = follower_speed.max(0.0);
    let dynamic = v * p.follower_time_headway
        + v * (v - ego_speed) / (2.0 * (p.follower_accel * p.follower_decel).sqrt());
    let desired_gap = p.follower_min_gap + dynamic.max(0.0);
    p.follower_accel * (desired_gap / gap).powi(2)
}

/// The braking of the target lane's follower once the ego is in front of it, as SUMO's
/// default car-following model (Krauss) brakes (m/s^2): Krauss drives at most at its safe
/// speed v_safe = -tau b + sqrt((tau b)^2 + v_e^2 + 2 b s) (the speed from which it stops
/// behind a leader braking as hard as it can itself; SUMO's `MSCFModel_Krauss`), with tau
/// the follower's time headway and b its deceleration, and sheds any excess within one
/// step, at most at b. So where the IDM estimate ([`follower_braking`]) brakes early and
/// gently, a Krauss follower brakes late and at full deceleration: a car closing at 20 m/s
/// from 130 m behind brakes at 4.5 m/s^2 when the ego enters its lane, which the IDM puts
/// at 3 m/s^2 (`lcsim report --seeds 0..2000`, seeds 392, 432, 596).
pub fn follower_braking_krauss(
    p: &LaneChangeParams,
    follower_speed: f64,
    ego_speed: f64,
    gap: f64,
) -> f64 {
    if gap <= 0.0 {
        return f64::INFINITY;
    }
    let (tau, b) = (p.follower_time_headway, p.follower_decel);
    let v_e = ego_speed.max(0.0);
    let v_safe = -tau * b + ((tau * b).powi(2) + v_e * v_e + 2.0 * b * gap).sqrt();
    ((follower_speed - v_safe) / LOOKAHEAD_STEP_S).clamp(0.0, b)
}

/// The time headway at the ego's speed that [`follower_braking_to_match`] keeps between
/// the follower and the ego on top of the follower's minimum gap (s): the least a follower
/// in SUMO's car-following settles at without braking hard again.
const MATCH_HEADWAY_S: f64 = 0.5;

/// How long after the decision the follower starts to brake for the ego (s): a car of
/// SUMO's follows the ego once the ego's front bumper is in its lane, about half a lane
/// change later; meanwhile the gap closes at the speed difference.
const FOLLOWER_NOTICE_S: f64 = 1.5;

/// How long a follower that has come nearer than s_min behind the ego is given to fall
/// back to s_min once it has matched the ego's speed (s): about a lane change's duration.
const FALL_BACK_S: f64 = 4.0;

/// The braking the target lane's follower needs to avoid the ego (m/s^2): it brakes at a
/// constant rate until it has matched the ego's speed, ending at a gap x on the way
/// (x_min < x <= s_min, x_min its minimum gap, s_min that plus [`MATCH_HEADWAY_S`] at the
/// ego's speed), and then drops back from x to s_min with a symmetric brake-and-recover
/// over [`FALL_BACK_S`]. Matching costs c^2 / (2 (s - x)) (as SUMO's SSM device computes
/// DRAC; c the closing speed, s the gap left once the follower notices the ego,
/// [`FOLLOWER_NOTICE_S`]), dropping back 4 (s_min - x) / T^2; the estimate is the x that
/// makes the harder of the two least, where they are equal. So the estimate grows
/// steadily as the gap shrinks or the follower closes faster, and is unbounded only
/// within the minimum gap. A follower already within s_min that is not closing in (a car
/// of SUMO's that will not pass the ego on the right and holds its speed a few metres
/// behind it) has only to drop back; counting it as unbounded kept the ego beside it
/// until it missed its exit (`lcsim run --scenario seed:exit:1`, tests/journeys.rs).
/// Unlike the IDM's interaction term it asks only for what avoiding the ego takes, which
/// is what a change the route needs may demand as its deadline nears.
pub fn follower_braking_to_match(
    p: &LaneChangeParams,
    follower_speed: f64,
    ego_speed: f64,
    gap: f64,
) -> f64 {
    let x_min = p.follower_min_gap;
    let s_min = x_min + MATCH_HEADWAY_S * ego_speed.max(0.0);
    let t2 = FALL_BACK_S * FALL_BACK_S;
    let closing = follower_speed - ego_speed;
    if closing <= 0.0 {
        // Falling back already: the speed difference opens part of the distance.
        if gap <= x_min {
            return f64::INFINITY;
        }
        let missing = s_min - gap + closing * FALL_BACK_S;
        return (4.0 * missing / t2).max(0.0);
    }
    let s = gap - closing * FOLLOWER_NOTICE_S;
    if s <= x_min {
        return f64::INFINITY;
    }
    // c^2 / (2 (s - x)) = 4 (s_min - x) / T^2: (s - x)(s_min - x) = c^2 T^2 / 8, the
    // smaller root, which lies below both s and s_min.
    let k = closing * closing * t2 / 8.0;
    let x = 0.5 * ((s + s_min) - ((s - s_min).powi(2) + 4.0 * k).sqrt());
    let x = x.max(x_min);
    let dropping_back = 4.0 * (s_min - x) / t2;
    if s - x <= f64::EPSILON * s {
        // A closing speed so small that the root rounds onto s: dropping back is all.
        return dropping_back;
    }
    (closing * closing / (2.0 * (s - x))).max(dropping_back)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_lead_look_ahead_is_the_kinematics_of_falling_in_behind() {
        // A leader at constant speed, 8 m/s slower: braking at 3 m/s^2 the ego matches it
        // after 8/3 s and closes 8^2 / (2 3) = 10.67 m of the gap meanwhile.
        let a = lead_gap_ahead(Some((30.0, 22.0, 0.0)), 30.0, 3.0, 1.0);
        assert!((a.min_gap - (30.0 - 64.0 / 6.0)).abs() < 0.05, "{a:?}");
        // One second on: 30 - 3 = 27 m/s, 28.5 m travelled.
        assert!(
            (a.ego_speed - 27.0).abs() < 1e-9 && (a.ego_travel - 28.5).abs() < 1e-9,
            "{a:?}"
        );
        // The same leader braking at 5 m/s^2 outbrakes an ego that may brake at 3: the gap
        // closes (to 0 and below) whatever its size at the start.
        let braking = lead_gap_ahead(Some((30.0, 22.0, -5.0)), 30.0, 3.0, 2.5);
        assert!(braking.min_gap < 0.0, "{braking:?}");
        // An accelerating leader counts as one at constant speed.
        let faster = lead_gap_ahead(Some((30.0, 22.0, 2.0)), 30.0, 3.0, 2.5);
        assert!((faster.min_gap - a.min_gap).abs() < 1e-9);
        // A faster leader: the gap only grows; no leader: the ego keeps its speed.
        assert_eq!(
            lead_gap_ahead(Some((5.0, 25.0, 0.0)), 20.0, 3.0, 2.5).min_gap,
            5.0
        );
        let free = lead_gap_ahead(None, 20.0, 3.0, 2.5);
        assert_eq!(
            (free.min_gap, free.ego_speed, free.ego_travel),
            (f64::INFINITY, 20.0, 50.0)
        );
    }

    #[test]
    fn a_krauss_follower_brakes_at_full_deceleration_or_not_at_all() {
        let p = LaneChangeParams::default();
        // 33 m/s, 130 m behind an ego at 12 m/s: v_safe = -4.5 + sqrt(20.25 + 144 + 1170)
        // = 32.03 m/s, so it brakes at b ...
        assert_eq!(
            follower_braking_krauss(&p, 33.0, 12.0, 130.0),
            p.follower_decel
        );
        // ... where the IDM expects less (the case SUMO's followers broke).
        assert!(follower_braking(&p, 33.0, 12.0, 130.0) < 3.5);
        // 160 m behind it is safe and keeps its speed; so is a follower slower than the ego.
        assert_eq!(follower_braking_krauss(&p, 33.0, 12.0, 160.0), 0.0);
        assert_eq!(follower_braking_krauss(&p, 20.0, 25.0, 5.0), 0.0);
        assert!(follower_braking_krauss(&p, 20.0, 25.0, 0.0).is_infinite());
    }

    #[test]
    fn braking_to_match_balances_matching_the_speed_against_dropping_back() {
        let p = LaneChangeParams::default();
        let t2 = FALL_BACK_S * FALL_BACK_S;
        // 10 m/s faster, 60 m behind an ego at 20 m/s: s_min = s_0 + 10 m, 15 m of the gap
        // are gone before the follower brakes. It matches at some x below s_min and drops
        // back the rest: both costs equal there, and below matching to s_min itself.
        let (s, s_min) = (60.0 - 15.0, p.follower_min_gap + 10.0);
        let b = follower_braking_to_match(&p, 30.0, 20.0, 60.0);
        let x = s_min - b * t2 / 4.0;
        assert!(x > p.follower_min_gap && x < s_min, "{x}");
        assert!((100.0 / (2.0 * (s - x)) - b).abs() < 1e-9, "{b}");
        assert!(b < 100.0 / (2.0 * (s - s_min)));
        // A slower follower 60 m behind: nothing to do.
        assert_eq!(follower_braking_to_match(&p, 18.0, 20.0, 60.0), 0.0);
        // At the ego's speed 5 m behind it (s_min = 12.5 m): drop back 7.5 m over 4 s.
        let fall_back = follower_braking_to_match(&p, 20.0, 20.0, 5.0);
        assert!((fall_back - 4.0 * 7.5 / t2).abs() < 1e-12, "{fall_back}");
        // 1 m/s slower, the speed difference opens 4 m of it; 2 m/s slower, all of it.
        let slower = follower_braking_to_match(&p, 19.0, 20.0, 5.0);
        assert!((slower - 4.0 * 3.5 / t2).abs() < 1e-12, "{slower}");
        assert_eq!(follower_braking_to_match(&p, 18.0, 20.0, 5.0), 0.0);
        // Closing in a little: a little more than holding its speed would take.
        let closing = follower_braking_to_match(&p, 20.3, 20.0, 5.0);
        assert!(
            closing > fall_back && closing < fall_back + 0.5,
            "{closing}"
        );
        // Within the standstill gap (once noticed), at any speed, no braking suffices.
        assert!(follower_braking_to_match(&p, 15.0, 20.0, 2.0).is_infinite());
        assert!(follower_braking_to_match(&p, 30.0, 20.0, 15.0).is_infinite());
        // Far below the IDM's estimate for the same fast follower.
        assert!(b < follower_braking(&p, 30.0, 20.0, 60.0));
    }

    proptest! {
        /// The estimate never drops as the gap shrinks or the follower closes faster.
        #[test]
        fn braking_to_match_grows_as_the_gap_shrinks_or_the_follower_closes(
            v_e in 0.0f64..40.0,
            v_f in 0.0f64..40.0,
            gap in 0.0f64..150.0,
            less in 0.0f64..20.0,
            faster in 0.0f64..5.0,
        ) {
            let p = LaneChangeParams::default();
            let b = follower_braking_to_match(&p, v_f, v_e, gap);
            let nearer = follower_braking_to_match(&p, v_f, v_e, gap - less);
            let quicker = follower_braking_to_match(&p, v_f + faster, v_e, gap);
            prop_assert!(nearer >= b - 1e-9, "{b} {nearer}");
            prop_assert!(quicker >= b - 1e-9, "{b} {quicker}");
        }
    }

    /// Phi against the standard table (Abramowitz & Stegun 26.2): Phi(0) = 0.5,
    /// Phi(1) = 0.841344746, Phi(-1.96) = 0.024997895.
    #[test]
    fn follower_braking_is_idm_interaction() {
        let p = LaneChangeParams::default();
        // v_f = 25, v_e = 25, T = 1, s_0 = 2.5: s* = 27.5; at s = 27.5 the follower
        // brakes with a (2.6 m/s^2), at half the gap with 4a.
        assert!((follower_braking(&p, 25.0, 25.0, 27.5) - 2.6).abs() < 1e-12);
        assert!((follower_braking(&p, 25.0, 25.0, 13.75) - 10.4).abs() < 1e-12);
        // Faster follower: more braking; slower: less, never a negative desired gap.
        assert!(follower_braking(&p, 28.0, 25.0, 20.0) > follower_braking(&p, 25.0, 25.0, 20.0));
        let slow = follower_braking(&p, 5.0, 30.0, 20.0);
        assert!((slow - 2.6 * (2.5f64 / 20.0).powi(2)).abs() < 1e-12);
        assert_eq!(follower_braking(&p, 20.0, 20.0, 0.0), f64::INFINITY);
    }

    #[test]
    fn normal_cdf_table_values() {
        assert_eq!(std_normal_cdf(0.0), 0.5);
        assert!((std_normal_cdf(1.0) - 0.841_344_746_068_543).abs() < 1e-12);
        assert!((std_normal_cdf(-1.96) - 0.024_997_895_148_220).abs() < 1e-12);
    }

    /// Eq. (6)-(9) by hand, with the field switched off (kappa = 0) so only the published
    /// constants act: G_l = e^{1.127 + 0.4 * 0.5} = e^{1.327} = 3.769717 m; a 10 m lead gap
    /// gives Phi((ln 10 - 1.327) / 1.217) = Phi(0.801631) = 0.788617 (Python's math.erfc).
    #[test]
    fn critical_gap_hand_values() {
        let p = GapAcceptanceParams {
            kappa_l: 0.0,
            kappa_f: 0.0,
            ..GapAcceptanceParams::default()
        };
        let a = assess(
            &p,
            &DpfParams::default(),
            0.5,
            13.0,
            Some(GapSide {
                gap: 10.0,
                speed: 14.0,
            }),
            None,
        );
        assert!((a.g_l - 1.327f64.exp()).abs() < 1e-12);
        assert!((a.g_l - 3.769_717).abs() < 1e-6, "{}", a.g_l);
        let z = (10f64.ln() - 1.327) / 1.217;
        assert!((z - 0.801_631).abs() < 1e-6, "{z}");
        assert!((a.p_lead - 0.788_617).abs() < 1e-6, "{}", a.p_lead);
        assert_eq!(a.p_lag, 1.0, "no follower: unbounded lag gap");
        assert!(a.accept);
    }

    #[test]
    fn closing_in_raises_the_critical_gap() {
        let p = GapAcceptanceParams::default();
        let d = DpfParams::default();
        let side = |speed| Some(GapSide { gap: 6.0, speed });
        let opening = assess(&p, &d, 0.5, 13.0, side(15.0), side(10.0));
        let closing = assess(&p, &d, 0.5, 13.0, side(11.0), side(16.0));
        assert!(
            closing.g_l > opening.g_l,
            "ego faster than leader needs a larger lead gap"
        );
        assert!(
            closing.g_f > opening.g_f,
            "faster follower needs a larger lag gap"
        );
    }

    #[test]
    fn overlap_is_never_accepted() {
        let a = assess(
            &GapAcceptanceParams::default(),
            &DpfParams::default(),
            1.0,
            13.0,
            Some(GapSide {
                gap: -0.5,
                speed: 13.0,
            }),
            None,
        );
        assert_eq!(a.p_lc, 0.0);
        assert!(!a.accept);
    }

    fn side() -> impl Strategy<Value = Option<GapSide>> {
        proptest::option::of(
            (-5.0f64..300.0, 0.0f64..45.0).prop_map(|(gap, speed)| GapSide { gap, speed }),
        )
    }

    proptest! {
        #[test]
        fn probability_stays_in_unit_interval(rho in 0.0f64..=1.0, v in 0.0f64..45.0, l in side(), f in side()) {
            let a = assess(&GapAcceptanceParams::default(), &DpfParams::default(), rho, v, l, f);
            for q in [a.p_lead, a.p_lag, a.p_lc] {
                prop_assert!((0.0..=1.0).contains(&q));
            }
        }

        /// P(LC) grows with each real gap, the speeds held fixed.
        #[test]
        fn probability_grows_with_the_gaps(rho in 0.0f64..=1.0, v in 0.0f64..45.0, vl in 0.0f64..45.0, vf in 0.0f64..45.0,
                                           gl in 0.1f64..200.0, gf in 0.1f64..200.0, dl in 0.0f64..50.0, df in 0.0f64..50.0) {
            let p = GapAcceptanceParams::default();
            let d = DpfParams::default();
            let at = |gl, gf| assess(&p, &d, rho, v, Some(GapSide { gap: gl, speed: vl }), Some(GapSide { gap: gf, speed: vf })).p_lc;
            prop_assert!(at(gl + dl, gf + df) >= at(gl, gf) - 1e-12);
        }

        /// A more aggressive ego needs critical gaps no larger.
        #[test]
        fn aggressive_ego_needs_no_larger_gaps(r1 in 0.0f64..=1.0, dr in 0.0f64..=1.0, v in 0.0f64..45.0, l in side(), f in side()) {
            let p = GapAcceptanceParams::default();
            let d = DpfParams::default();
            let calm = assess(&p, &d, r1, v, l, f);
            let bold = assess(&p, &d, (r1 + dr).min(1.0), v, l, f);
            prop_assert!(bold.g_l <= calm.g_l && bold.g_f <= calm.g_f);
        }
    }
}
