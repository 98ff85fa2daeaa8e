//! Personalised lane-change decision making (paper Section III). Pure: no I/O.
//!
//! - [`dpf`]: the dynamic potential field, Eq. (1) and (3);
//! - [`fuzzy`]: the aggressiveness rho_e, Section III-B and Table I;
//! - [`thresholds`]: points S, B, C, Eq. (2), (4), (5);
//! - [`gap`]: lead/lag gap acceptance, Eq. (6)-(9);
//! - [`maker`]: the state machine stepped every control period.
//!
//! Every distance here is a bumper-to-bumper gap in metres: Eq. (2)'s d_s is a clearance
//! and Eq. (4)-(5) combine it with d_pe0, so both must be measured the same way, and it is
//! what SUMO reports as a gap. Table II's distances are read as such gaps.

pub mod dpf;
pub mod fuzzy;
pub mod gap;
pub mod maker;
pub mod thresholds;

pub use fuzzy::Level;
pub use gap::GapRejection;
pub use maker::{
    Decision, DecisionInput, DecisionMaker, DecisionOutput, InputError, Neighbour, Phase,
    TargetReason,
};

use crate::params::{PaperCase, Params};
use serde::Serialize;

/// The personalised quantities of one initial situation (what `lcsim estimate` prints).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CaseEstimate {
    /// rho_e in [0, 1], the estimated aggressiveness.
    pub rho_e: f64,
    /// The aggressiveness level rho_e falls in.
    pub level: Level,
    /// U0, the preceding car's initial field on the ego, Eq. (3).
    pub u0: f64,
    /// d_s, Eq. (2) (point S).
    pub d_s: f64,
    /// Gap of point B (intention), Eq. (4).
    pub d_b: f64,
    /// Gap of point C (lane keeping), Eq. (5).
    pub d_c: f64,
    /// U_B, Eq. (4).
    pub u_b: f64,
    /// U_C, Eq. (5).
    pub u_c: f64,
}

/// Estimate rho_e and the thresholds for an ego at `ego_speed` behind a preceding car at
/// `preceding_speed`, `gap` metres ahead (bumper to bumper). `fixed_rho` skips the fuzzy
/// estimate.
pub fn estimate_case(
    params: &Params,
    ego_speed: f64,
    preceding_speed: f64,
    gap: f64,
    fixed_rho: Option<f64>,
) -> CaseEstimate {
    let closing = ego_speed - preceding_speed;
    let u0 = dpf::longitudinal_potential(&params.dpf, closing, gap);
    let (rho_e, level) = match fixed_rho {
        Some(r) => {
            let r = r.clamp(0.0, 1.0);
            (r, fuzzy::level_of(&params.aggressiveness, r))
        }
        None => {
            let a = fuzzy::estimate(&params.aggressiveness, u0, ego_speed);
            (a.rho_e, a.level)
        }
    };
    let t = thresholds::ThresholdGaps::new(
        &params.thresholds,
        &params.decision,
        gap,
        ego_speed,
        preceding_speed,
        rho_e,
    );
    CaseEstimate {
        rho_e,
        level,
        u0,
        d_s: t.d_s,
        d_b: t.d_b,
        d_c: t.d_c,
        u_b: t.u_b(&params.dpf, closing),
        u_c: t.u_c(&params.dpf, closing),
    }
}

/// Refit the fuzzy breakpoints so that Table II gives the paper's rho_e under `params`
/// (for instance after changing the DPF parameters, which move U0).
pub fn calibrate_to_paper(params: &Params) -> fuzzy::Calibration {
    let s = &params.scenario;
    let cases: Vec<fuzzy::CalibrationCase> = PaperCase::ALL
        .iter()
        .map(|c| fuzzy::CalibrationCase {
            u0: dpf::longitudinal_potential(
                &params.dpf,
                c.ego_speed(s) - s.preceding_speed,
                s.preceding_gap,
            ),
            v0: c.ego_speed(s),
            rho_e: c.reported_rho_e(),
        })
        .collect();
    fuzzy::calibrate(&params.aggressiveness, &cases)
}

#[cfg(test)]
mod test_world;
#[cfg(test)]
mod tests;
