//! Recorded drivers' decision parameters by maximum likelihood: the decision's parameters
//! (any scalar of `params`, chosen by key) fitted so that lcsim's decision maker, fed the
//! recorded situations, decides what the recorded drivers did. Pure: events and
//! parameters in, a fit out.
//!
//! **The model of one decision event** (decided here; the paper's decision is
//! deterministic, a likelihood needs a probability). A driver's track is stepped frame by
//! frame through [`DecisionMaker`] itself (a maker per encounter, shown its point A first;
//! a decision the driver did not take is cancelled at once), with the driver's rho_e
//! estimated once from its first encounter, as lcsim's ego does; frame by frame, because
//! the maker's state depends on every frame (lane keeping locked at point C between two
//! events kept SUMO-run egos from changes a maker stepped every 0.5 s would have made). The maker decides a lane change when the
//! intention holds (closing in, gap <= d_B, with the incentive) and the gap acceptance
//! does (P(LC) > 1/2, Eq. 7, and lcsim's politeness and look-ahead checks). The
//! probability that a driver begins a change at the event softens the two margins the
//! fitted parameters move:
//!
//! `P(start) = e + (1 - 2e) sigmoid((d_B - d_pe) / tau_gap) sigmoid(logit P(LC) / tau_p)`
//!
//! when the hard conditions hold (closing in, the incentive, no lane keeping locked at
//! point C, no rejection by a check other than Eq. 7), and `e` otherwise, with
//! `e` = `recordings.lapse`. `tau_gap` (m) and `tau_p` are fitted with the parameters: how sharply
//! the recorded drivers keep to a boundary (a deterministic driver, such as lcsim's own
//! ego, drives both to their lower bounds). Only overtaking events (to the driver's left)
//! are fitted: a change to the right returns to the preferred lane, which the paper's
//! intention does not decide.
//!
//! **The search**: Nelder-Mead on the box of the parameters' ranges (a point outside is
//! clamped onto it), restarted from its best point with a fresh simplex. A dozen lines of
//! the textbook method over a handful of dimensions; the likelihood is piecewise smooth
//! (a lane keeping locked at point C switches an event off), which derivative-free search
//! tolerates.

use super::recorded_decisions::{DecisionEvent, Side};
use crate::decision::{
    estimate_case, DecisionInput, DecisionMaker, GapRejection, Phase, TargetReason,
};
use crate::params::{ParamKind, Params};
use serde::Serialize;
use serde_json::Value;

/// Upper ends of the decision noise's search box, `tau_gap` in metres and `tau_p` in logit
/// units (the lower ends are `recordings.noise_*_min`): beyond them the model no longer
/// tells the events apart (a 20 m spread of d_B; P(LC) of 0.01 and 0.99 within 1 tau_p).
const NOISE_GAP_MAX_M: f64 = 20.0;
const NOISE_LOGIT_MAX: f64 = 5.0;

/// Where the search starts the decision noise: a spread of a car length around d_B, and
/// P(LC) of 0.27 against 0.73 one tau_p apart.
const NOISE_START: DecisionNoise = DecisionNoise {
    gap_m: 2.0,
    logit: 0.5,
};

/// A recorded driver and its overtaking events, in frame order.
#[derive(Debug, Clone)]
pub struct RecordedDriver {
    /// The recording it is in.
    pub recording: u32,
    /// Its id in the recording.
    pub vehicle: u32,
    /// The speed it would drive on a free road (m/s): its highest recorded speed (the
    /// recordings do not say), for the incentive.
    pub desired_speed: f64,
    /// Its decision events toward its left, in frame order.
    pub events: Vec<DecisionEvent>,
}

impl RecordedDriver {
    /// Its lane changes among the events.
    pub fn changes(&self) -> usize {
        self.events.iter().filter(|e| e.started).count()
    }

    /// Its decision events proper (the frames between them only step the decision).
    pub fn scored_events(&self) -> usize {
        self.events.iter().filter(|e| e.scored).count()
    }
}

/// The drivers of one recording's events: those with at least one overtaking event.
/// `desired_speed` gives a vehicle's highest recorded speed.
pub fn recorded_drivers(
    recording: u32,
    events: Vec<DecisionEvent>,
    desired_speed: impl Fn(u32) -> f64,
) -> Vec<RecordedDriver> {
    let mut out: Vec<RecordedDriver> = Vec::new();
    for e in events.into_iter().filter(|e| e.side == Side::Left) {
        match out.last_mut() {
            Some(d) if d.vehicle == e.vehicle => d.events.push(e),
            _ => out.push(RecordedDriver {
                recording,
                vehicle: e.vehicle,
                desired_speed: desired_speed(e.vehicle),
                events: vec![e],
            }),
        }
    }
    out
}

/// What the fit refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// A key that names no scalar number of the parameters.
    #[error("cannot fit `{key}`: {reason}")]
    Key {
        /// The key as given.
        key: String,
        /// Why.
        reason: String,
    },
    /// Nothing to fit on.
    #[error("the recordings hold no overtaking decision event (a vehicle behind another with a lane to its left)")]
    NoEvents,
    /// No lane change among the events: every parameter value that forbids one fits.
    #[error(
        "the recordings' {events} overtaking events hold no lane change: nothing bounds the fit"
    )]
    NoChanges {
        /// How many events there were.
        events: usize,
    },
    /// The base parameters themselves are invalid.
    #[error("the parameters to start from are invalid: {0}")]
    Params(String),
}

/// One parameter to fit: a dotted key (`thresholds.beta_i`), or one element of an array
/// (`aggressiveness.field_centres[2]`), with its range as bounds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitKey {
    /// The key as written in a parameter file, with the element's index if any.
    pub key: String,
    /// The section.
    #[serde(skip)]
    section: String,
    /// The name in the section.
    #[serde(skip)]
    name: String,
    /// The element of an array.
    #[serde(skip)]
    index: Option<usize>,
    /// Lower bound (the parameter's range).
    pub lower: f64,
    /// Upper bound (the parameter's range).
    pub upper: f64,
    /// Its unit.
    pub unit: &'static str,
}

/// The keys `patterns` name: a key, a key with an element index, or `section.*` (every
/// scalar number of the section; arrays only by element).
pub fn fit_keys(patterns: &[String]) -> Result<Vec<FitKey>, FitError> {
    let described = Params::describe();
    let mut out: Vec<FitKey> = Vec::new();
    for pattern in patterns {
        let bad = |reason: &str| FitError::Key {
            key: pattern.clone(),
            reason: reason.to_string(),
        };
        let (base, index) = match pattern.split_once('[') {
            Some((base, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse::<usize>().ok())
                    .ok_or_else(|| bad("an element is written `key[i]`"))?;
                (base, Some(i))
            }
            None => (pattern.as_str(), None),
        };
        let matching: Vec<_> = match base.strip_suffix(".*") {
            Some(section) => described
                .iter()
                .filter(|p| {
                    p.key.split_once('.').is_some_and(|(s, _)| s == section)
                        && p.kind == ParamKind::Number
                })
                .collect(),
            None => described.iter().filter(|p| p.key == base).collect(),
        };
        if matching.is_empty() {
            return Err(bad(
                "no such number among the parameters (`lcsim params` lists them)",
            ));
        }
        for info in matching {
            match (info.kind, index) {
                (ParamKind::Number, None) => {}
                (ParamKind::Numbers(n), Some(i)) if i < n => {}
                (ParamKind::Numbers(n), _) => {
                    return Err(bad(&format!(
                        "an array of {n}: fit an element, `{}[0]` to `{}[{}]`",
                        info.key,
                        info.key,
                        n - 1
                    )))
                }
                _ => return Err(bad("not a number (integers and switches are not fitted)")),
            }
            let (section, name) = info.key.split_once('.').expect("dotted keys");
            let key = match index {
                Some(i) => format!("{}[{i}]", info.key),
                None => info.key.clone(),
            };
            if out.iter().any(|k| k.key == key) {
                continue;
            }
            // An open end is kept off by a thousandth of the range.
            let nudge = 1e-3 * (info.range.max - info.range.min);
            out.push(FitKey {
                key,
                section: section.to_string(),
                name: name.to_string(),
                index,
                lower: info.range.min + if info.range.min_open { nudge } else { 0.0 },
                upper: info.range.max - if info.range.max_open { nudge } else { 0.0 },
                unit: info.unit,
            });
        }
    }
    Ok(out)
}

impl FitKey {
    fn slot<'a>(&self, params: &'a mut Value) -> Option<&'a mut Value> {
        let v = params.get_mut(&self.section)?.get_mut(&self.name)?;
        match self.index {
            Some(i) => v.get_mut(i),
            None => Some(v),
        }
    }

    /// The key's value in `params`.
    pub fn value_in(&self, params: &Params) -> f64 {
        let mut v = serde_json::to_value(params).expect("parameters serialise");
        self.slot(&mut v)
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN)
    }
}

/// `base` with the keys set to `values`; `None` when the result is invalid (an order the
/// parameters require broken, say).
fn with_values(base: &Value, keys: &[FitKey], values: &[f64]) -> Option<Params> {
    let mut v = base.clone();
    for (k, x) in keys.iter().zip(values) {
        *k.slot(&mut v)? = serde_json::json!(x);
    }
    Params::from_json_value(v).ok()
}

/// The decision noise of the model (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DecisionNoise {
    /// tau_gap: the spread of the gap at which the intention starts around d_B (m).
    pub gap_m: f64,
    /// tau_p: the spread of the gap acceptance around P(LC) = 1/2 (logit units).
    pub logit: f64,
}

/// What the model says of one event.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EventOutcome {
    /// P(start), the model's probability of the observed kind of event.
    p_start: f64,
    /// The intention's part of it: sigmoid((d_B - d_pe) / tau_gap) where the intention can
    /// hold (closing in, the incentive, no lane keeping locked), else 0.
    intention: f64,
    /// The decision maker decided a lane change.
    decided: bool,
    /// The recorded driver began one.
    started: bool,
    /// P(LC) of Eq. (7), where it alone decided: the intention held, no other check
    /// turned the gap down and no lane keeping was locked.
    p_lc_deciding: Option<f64>,
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The driver's rho_e: estimated from its first encounter, as the decision does.
fn estimated_rho(params: &Params, driver: &RecordedDriver) -> f64 {
    let first = driver.events[0].first_encounter;
    estimate_case(params, first.speed, first.preceding_speed, first.gap, None).rho_e
}

/// Every event of `driver` through a decision maker with `params` and `rho_e`.
fn driver_outcomes(
    params: &Params,
    noise: DecisionNoise,
    driver: &RecordedDriver,
    rho_e: f64,
    out: &mut Vec<EventOutcome>,
) {
    let mut maker: Option<(u32, DecisionMaker)> = None;
    for e in &driver.events {
        let input = |t: f64, preceding, leader, follower, target| DecisionInput {
            t,
            ego_speed: e.speed,
            ego_lane: 0,
            ego_lateral_offset: 0.0,
            target_lane: target,
            target_reason: TargetReason::Overtake,
            desired_speed: driver.desired_speed.max(e.speed),
            preceding,
            leader,
            follower,
            urgency: 0.0,
        };
        // A maker per encounter, first shown point A (no target lane then).
        let fresh = maker.as_ref().is_none_or(|m| m.0 != e.encounter.frame);
        if fresh {
            let mut m = DecisionMaker::new(params.clone(), Some(rho_e));
            let a = e.encounter;
            let at_a = crate::decision::Neighbour {
                id: e.preceding.id.clone(),
                gap: a.gap,
                speed: a.preceding_speed,
                accel: 0.0,
            };
            // (Only the order of the times matters to the maker.)
            let mut first = input(e.t - 1.0, Some(at_a), None, None, None);
            first.ego_speed = a.speed;
            let _ = m.step(&first);
            maker = Some((a.frame, m));
        }
        let m = &mut maker.as_mut().expect("set above").1;
        let locked = m.phase() == Phase::KeepingLane;
        let step = input(
            e.t + 1e-3,
            Some(e.preceding.clone()),
            e.leader.clone(),
            e.follower.clone(),
            Some(1),
        );
        let Ok(o) = m.step(&step) else {
            continue;
        };
        let decided = o.lane_change_started();
        if decided && !e.started {
            // Taken afresh at the next frame, as the recorded driver did not change.
            m.cancel_lane_change();
        }
        if !e.scored {
            continue;
        }
        let closing = e.speed > e.preceding.speed;
        let other_check = matches!(
            o.gap_rejected_by,
            Some(
                GapRejection::FollowerBraking
                    | GapRejection::LeadHeadway
                    | GapRejection::LeadClosing
            )
        );
        let (margin_gap, p_lc) = match (o.thresholds, o.gap_acceptance) {
            (Some(t), Some(g)) => (t.d_b - e.preceding.gap, g.p_lc),
            _ => (f64::NEG_INFINITY, 0.0),
        };
        let intention = if closing && o.lc_incentive && !locked {
            sigmoid(margin_gap / noise.gap_m)
        } else {
            0.0
        };
        let soft = if other_check {
            0.0
        } else {
            let p = p_lc.clamp(1e-12, 1.0 - 1e-12);
            intention * sigmoid((p / (1.0 - p)).ln() / noise.logit)
        };
        let lapse = params.recordings.lapse;
        let p_start = lapse + (1.0 - 2.0 * lapse) * soft;
        out.push(EventOutcome {
            p_start,
            intention,
            decided,
            started: e.started,
            p_lc_deciding: (o.lc_intention && !other_check && !locked).then_some(p_lc),
        });
    }
}

/// Drivers are stepped on this many threads, in fixed shares whatever the machine, so
/// that the outcomes (and every sum over them) come out in the same order everywhere.
const SHARES: usize = 4;

fn outcomes(
    params: &Params,
    noise: DecisionNoise,
    drivers: &[RecordedDriver],
    rho: Option<&[f64]>,
) -> Vec<EventOutcome> {
    let share = drivers.len().div_ceil(SHARES).max(1);
    let run = |first: usize, part: &[RecordedDriver]| {
        let mut out = Vec::new();
        for (i, d) in part.iter().enumerate() {
            let rho_e = rho.map_or_else(|| estimated_rho(params, d), |r| r[first + i]);
            driver_outcomes(params, noise, d, rho_e, &mut out);
        }
        out
    };
    if drivers.len() < 2 * SHARES {
        return run(0, drivers);
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = drivers
            .chunks(share)
            .enumerate()
            .map(|(k, part)| scope.spawn(move || run(k * share, part)))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a share of the drivers panicked"))
            .collect()
    })
}

fn log_likelihood(outcomes: &[EventOutcome]) -> f64 {
    outcomes
        .iter()
        .map(|o| {
            if o.started {
                o.p_start.ln()
            } else {
                (1.0 - o.p_start).ln()
            }
        })
        .sum()
}

/// The area under the ROC curve of `score` for the positives: the chance that a random
/// positive scores above a random negative (ties count half).
pub fn roc_auc(scored: &[(f64, bool)]) -> Option<f64> {
    let mut v: Vec<(f64, bool)> = scored.to_vec();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let positives = v.iter().filter(|s| s.1).count() as f64;
    let negatives = v.len() as f64 - positives;
    if positives == 0.0 || negatives == 0.0 {
        return None;
    }
    // Sum of the positives' ranks, ties given their mean rank.
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j < v.len() && v[j].0 == v[i].0 {
            j += 1;
        }
        let mean_rank = (i + j + 1) as f64 / 2.0;
        rank_sum += mean_rank * v[i..j].iter().filter(|s| s.1).count() as f64;
        i = j;
    }
    Some((rank_sum - positives * (positives + 1.0) / 2.0) / (positives * negatives))
}

/// How well a parameter set explains the events.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitQuality {
    /// The log-likelihood of the observed events under the model.
    pub log_likelihood: f64,
    /// ROC AUC of P(start) against the observed starts (none without both kinds).
    pub auc: Option<f64>,
    /// ROC AUC of the intention's part of P(start) alone against the observed starts.
    pub auc_intention: Option<f64>,
    /// The share of events at which the decision maker decides as the driver did.
    pub agreement: f64,
    /// Events at which the decision maker decides a lane change.
    pub decided_changes: usize,
    /// Recorded lane changes the decision maker decides at their own event.
    pub changes_reproduced: usize,
}

fn quality(outcomes: &[EventOutcome]) -> FitQuality {
    let scored: Vec<(f64, bool)> = outcomes.iter().map(|o| (o.p_start, o.started)).collect();
    let intention: Vec<(f64, bool)> = outcomes.iter().map(|o| (o.intention, o.started)).collect();
    FitQuality {
        log_likelihood: log_likelihood(outcomes),
        auc: roc_auc(&scored),
        auc_intention: roc_auc(&intention),
        agreement: outcomes.iter().filter(|o| o.decided == o.started).count() as f64
            / outcomes.len().max(1) as f64,
        decided_changes: outcomes.iter().filter(|o| o.decided).count(),
        changes_reproduced: outcomes.iter().filter(|o| o.decided && o.started).count(),
    }
}

/// One bin of the calibration of P(LC): events at which Eq. (7) alone decided (the
/// intention held, no other check turned the gap down, no lane keeping was locked) whose
/// P(LC) fell in `[from, to)`, and how many of them began a change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationBin {
    /// The bin's lower end.
    pub from: f64,
    /// The bin's upper end.
    pub to: f64,
    /// Events in it.
    pub events: usize,
    /// Their mean P(LC).
    pub mean_p_lc: f64,
    /// The share of them at which the driver began a change.
    pub observed: f64,
}

fn calibration(outcomes: &[EventOutcome], bins: usize) -> Vec<CalibrationBin> {
    (0..bins)
        .map(|b| {
            let (from, to) = (b as f64 / bins as f64, (b + 1) as f64 / bins as f64);
            let inside: Vec<&EventOutcome> = outcomes
                .iter()
                .filter(|o| {
                    o.p_lc_deciding
                        .is_some_and(|p| p >= from && (p < to || b + 1 == bins))
                })
                .collect();
            let n = inside.len();
            let mean = |f: &dyn Fn(&EventOutcome) -> f64| {
                if n == 0 {
                    0.0
                } else {
                    inside.iter().map(|o| f(o)).sum::<f64>() / n as f64
                }
            };
            CalibrationBin {
                from,
                to,
                events: n,
                mean_p_lc: mean(&|o| o.p_lc_deciding.unwrap_or(0.0)),
                observed: mean(&|o| f64::from(u8::from(o.started))),
            }
        })
        .collect()
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FittedValue {
    /// The key.
    pub key: String,
    /// Its unit.
    pub unit: &'static str,
    /// The value the fit started from (the base parameters').
    pub start: f64,
    /// The maximum-likelihood value.
    pub value: f64,
    /// The bounds searched.
    pub bounds: [f64; 2],
}

/// One driver's own aggressiveness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriverFit {
    /// The recording.
    pub recording: u32,
    /// The vehicle's id in it.
    pub vehicle: u32,
    /// Its overtaking events.
    pub events: usize,
    /// Its lane changes among them.
    pub changes: usize,
    /// rho_e as the fitted parameters estimate it from its first encounter.
    pub rho_e_estimated: f64,
    /// rho_e of maximum likelihood for its own events, the fitted parameters held (only
    /// for a driver with enough lane changes).
    pub rho_e_fitted: Option<f64>,
}

/// How a set of rho_e values (one per driver) is spread.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RhoSpread {
    /// How many values.
    pub n: usize,
    /// Smallest, quartiles, largest.
    pub quantiles: [f64; 5],
    /// Counts in ten bins of [0, 1].
    pub histogram: [usize; 10],
}

fn spread(values: &[f64]) -> Option<RhoSpread> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let mut histogram = [0; 10];
    for x in &v {
        histogram[((x * 10.0) as usize).min(9)] += 1;
    }
    Some(RhoSpread {
        n: v.len(),
        quantiles: [q(0.0), q(0.25), q(0.5), q(0.75), q(1.0)],
        histogram,
    })
}

/// A population's aggressiveness as a Beta distribution on [0, 1], by the method of
/// moments: what `lcsim run --fleet-aggressiveness beta:ALPHA,BETA` draws a fleet's rho_e
/// from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BetaPopulation {
    /// alpha (> 0).
    pub alpha: f64,
    /// beta (> 0).
    pub beta: f64,
    /// The drivers it was drawn from.
    pub drivers: usize,
}

/// The Beta distribution with the mean and variance of `values` (at least two, not all
/// alike, inside (0, 1)); none otherwise.
pub fn beta_population(values: &[f64]) -> Option<BetaPopulation> {
    let n = values.len();
    if n < 2 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    // A Beta's variance is below mean (1 - mean); at or above it no Beta fits.
    let spread = mean * (1.0 - mean) / var - 1.0;
    (var > 0.0 && spread > 0.0 && mean > 0.0 && mean < 1.0).then_some(BetaPopulation {
        alpha: mean * spread,
        beta: (1.0 - mean) * spread,
        drivers: n,
    })
}

/// The outcome of [`fit`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    /// The fitted parameters.
    pub fitted: Vec<FittedValue>,
    /// The fitted decision noise.
    pub noise: DecisionNoise,
    /// The decision noise the search started from (the start's quality is judged with it).
    pub noise_start: DecisionNoise,
    /// The decision noise's search box: [lowest, highest] of tau_gap (m), then of tau_p.
    pub noise_bounds: [[f64; 2]; 2],
    /// Drivers with overtaking events.
    pub drivers: usize,
    /// Overtaking events.
    pub events: usize,
    /// Lane changes among them.
    pub changes: usize,
    /// The base parameters with the noise at its start.
    pub at_start: FitQuality,
    /// The fit.
    pub at_fit: FitQuality,
    /// The log-likelihood of a constant probability of a change (the share observed).
    pub null_log_likelihood: f64,
    /// P(LC) against the observed acceptance, where Eq. (7) alone decided under the fit.
    pub calibration: Vec<CalibrationBin>,
    /// The drivers' rho_e as estimated under the fit.
    pub rho_e_estimated: Option<RhoSpread>,
    /// The rho_e fitted per driver (drivers with enough lane changes).
    pub rho_e_fitted: Option<RhoSpread>,
    /// The population of the per-driver fits as a Beta distribution (for a fleet).
    pub population_fitted: Option<BetaPopulation>,
    /// The population of the estimated rho_e as a Beta distribution.
    pub population_estimated: Option<BetaPopulation>,
    /// Per driver.
    pub per_driver: Vec<DriverFit>,
    /// Likelihood evaluations the search took.
    pub evaluations: usize,
}

/// Maximum likelihood of the drivers' events over `keys`, starting from `base`.
pub fn fit(
    base: &Params,
    keys: &[FitKey],
    drivers: &[RecordedDriver],
) -> Result<(Params, FitReport), FitError> {
    let r = &base.recordings;
    let events: usize = drivers.iter().map(RecordedDriver::scored_events).sum();
    let changes: usize = drivers.iter().map(RecordedDriver::changes).sum();
    if events == 0 {
        return Err(FitError::NoEvents);
    }
    if changes == 0 {
        return Err(FitError::NoChanges { events });
    }
    base.validate()
        .map_err(|e| FitError::Params(e.to_string()))?;
    let base_value = serde_json::to_value(base).expect("parameters serialise");
    // The search runs on [0, 1] per coordinate: the parameters' boxes, then log tau.
    let mut lower: Vec<f64> = keys.iter().map(|k| k.lower).collect();
    let mut upper: Vec<f64> = keys.iter().map(|k| k.upper).collect();
    lower.extend([r.noise_gap_min.ln(), r.noise_logit_min.ln()]);
    upper.extend([NOISE_GAP_MAX_M.ln(), NOISE_LOGIT_MAX.ln()]);
    let to_real = |u: &[f64]| -> Vec<f64> {
        u.iter()
            .zip(lower.iter().zip(&upper))
            .map(|(x, (lo, hi))| lo + x.clamp(0.0, 1.0) * (hi - lo))
            .collect()
    };
    let start_noise = DecisionNoise {
        gap_m: NOISE_START.gap_m.clamp(r.noise_gap_min, NOISE_GAP_MAX_M),
        logit: NOISE_START.logit.clamp(r.noise_logit_min, NOISE_LOGIT_MAX),
    };
    let mut start: Vec<f64> = keys.iter().map(|k| k.value_in(base)).collect();
    start.extend([start_noise.gap_m.ln(), start_noise.logit.ln()]);
    let start_unit: Vec<f64> = start
        .iter()
        .zip(lower.iter().zip(&upper))
        .map(|(x, (lo, hi))| ((x - lo) / (hi - lo)).clamp(0.0, 1.0))
        .collect();
    let mut evaluations = 0;
    let mut negative_ll = |u: &[f64]| -> f64 {
        evaluations += 1;
        let x = to_real(u);
        let n = keys.len();
        let Some(params) = with_values(&base_value, keys, &x[..n]) else {
            return f64::INFINITY;
        };
        let noise = DecisionNoise {
            gap_m: x[n].exp(),
            logit: x[n + 1].exp(),
        };
        -log_likelihood(&outcomes(&params, noise, drivers, None))
    };
    // A grid over the parameters' box and the noise's first: the likelihood has plateaus
    // (every change blocked, say) on which a simplex from the start would stay, and a
    // sharp driver's parameters stand out only with a small noise.
    let mut best = start_unit.clone();
    let mut best_value = negative_ll(&best);
    for point in screening_grid(&start_unit, keys.len(), r.fit_screening_points) {
        let value = negative_ll(&point);
        if value < best_value {
            (best, best_value) = (point, value);
        }
    }
    let mut step = 0.1;
    for _ in 0..r.fit_restarts.max(1) {
        best = nelder_mead(&mut negative_ll, &best, step, r.fit_evaluations);
        step *= 0.5;
    }
    let x = to_real(&best);
    let n = keys.len();
    let fitted_params =
        with_values(&base_value, keys, &x[..n]).expect("the search keeps to valid points");
    let noise = DecisionNoise {
        gap_m: x[n].exp(),
        logit: x[n + 1].exp(),
    };
    let at_fit = outcomes(&fitted_params, noise, drivers, None);
    let at_start = outcomes(base, start_noise, drivers, None);

    let share = changes as f64 / events as f64;
    let null_log_likelihood =
        changes as f64 * share.ln() + (events - changes) as f64 * (1.0 - share).ln();

    // Per driver: rho_e as estimated, and fitted on its own events where it has enough.
    let mut per_driver = Vec::new();
    for d in drivers {
        let rho_e_estimated = estimated_rho(&fitted_params, d);
        let rho_e_fitted = (d.changes() >= r.min_changes_per_driver).then(|| {
            let one = std::slice::from_ref(d);
            (0..=100)
                .map(|k| f64::from(k) / 100.0)
                .map(|r| {
                    let ll = log_likelihood(&outcomes(&fitted_params, noise, one, Some(&[r])));
                    (r, ll)
                })
                .fold((rho_e_estimated, f64::NEG_INFINITY), |best, (r, ll)| {
                    if ll > best.1 {
                        (r, ll)
                    } else {
                        best
                    }
                })
                .0
        });
        per_driver.push(DriverFit {
            recording: d.recording,
            vehicle: d.vehicle,
            events: d.scored_events(),
            changes: d.changes(),
            rho_e_estimated,
            rho_e_fitted,
        });
    }
    let estimated: Vec<f64> = per_driver.iter().map(|d| d.rho_e_estimated).collect();
    let fitted_rho: Vec<f64> = per_driver.iter().filter_map(|d| d.rho_e_fitted).collect();
    let report = FitReport {
        fitted: keys
            .iter()
            .zip(&x)
            .zip(&start)
            .map(|((k, &value), &start)| FittedValue {
                key: k.key.clone(),
                unit: k.unit,
                start,
                value,
                bounds: [k.lower, k.upper],
            })
            .collect(),
        noise,
        noise_start: start_noise,
        noise_bounds: [
            [r.noise_gap_min, NOISE_GAP_MAX_M],
            [r.noise_logit_min, NOISE_LOGIT_MAX],
        ],
        drivers: drivers.len(),
        events,
        changes,
        at_start: quality(&at_start),
        at_fit: quality(&at_fit),
        null_log_likelihood,
        calibration: calibration(&at_fit, 5),
        rho_e_estimated: spread(&estimated),
        rho_e_fitted: spread(&fitted_rho),
        population_fitted: beta_population(&fitted_rho),
        population_estimated: beta_population(&estimated),
        per_driver,
        evaluations,
    };
    Ok((fitted_params, report))
}

/// The noise levels screened, on each noise axis's [0, 1] (log) scale: the sharpest, a
/// third and two thirds of the way up.
const SCREENING_NOISE: [f64; 3] = [0.0, 1.0 / 3.0, 2.0 / 3.0];

/// A regular grid of at most `points` points (but at least two an axis) over the first `n` coordinates of the unit
/// cube (each axis's points at the centres of equal cells), times the noise levels of
/// [`SCREENING_NOISE`] on the two coordinates after them.
fn screening_grid(start: &[f64], n: usize, points: usize) -> Vec<Vec<f64>> {
    let per_axis = ((points as f64).powf(1.0 / n.max(1) as f64).floor() as usize).max(2);
    let total = per_axis.pow(n as u32);
    let mut out = Vec::new();
    for mut k in 0..total {
        let mut x = start.to_vec();
        for xi in x.iter_mut().take(n) {
            *xi = ((k % per_axis) as f64 + 0.5) / per_axis as f64;
            k /= per_axis;
        }
        for gap in SCREENING_NOISE {
            for logit in SCREENING_NOISE {
                x[n] = gap;
                x[n + 1] = logit;
                out.push(x.clone());
            }
        }
    }
    out
}

/// Nelder-Mead from `start` (a simplex of `step` along each axis), at most `budget`
/// evaluations of `f`; the best vertex. Standard coefficients (reflection 1, expansion 2,
/// contraction 1/2, shrink 1/2).
fn nelder_mead(
    f: &mut impl FnMut(&[f64]) -> f64,
    start: &[f64],
    step: f64,
    budget: usize,
) -> Vec<f64> {
    let n = start.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    simplex.push((start.to_vec(), f(start)));
    for i in 0..n {
        let mut x = start.to_vec();
        // Step inward from a bound so that the vertex moves.
        x[i] = if x[i] + step <= 1.0 {
            x[i] + step
        } else {
            x[i] - step
        };
        let fx = f(&x);
        simplex.push((x, fx));
    }
    let mut used = n + 1;
    let along = |a: &[f64], b: &[f64], t: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(a, b)| a + t * (b - a)).collect()
    };
    while used < budget {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let spread = simplex[n].1 - simplex[0].1;
        if spread.abs() < 1e-9 && used > 2 * (n + 1) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|v| v.0[j]).sum::<f64>() / n as f64)
            .collect();
        let worst = simplex[n].0.clone();
        let reflected = along(&centroid, &worst, -1.0);
        let fr = f(&reflected);
        used += 1;
        if fr < simplex[0].1 {
            let expanded = along(&centroid, &worst, -2.0);
            let fe = f(&expanded);
            used += 1;
            simplex[n] = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (reflected, fr);
        } else {
            let contracted = along(&centroid, &worst, 0.5);
            let fc = f(&contracted);
            used += 1;
            if fc < simplex[n].1 {
                simplex[n] = (contracted, fc);
            } else {
                let best = simplex[0].0.clone();
                for v in simplex.iter_mut().skip(1) {
                    v.0 = along(&best, &v.0, 0.5);
                    v.1 = f(&v.0);
                    used += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex.swap_remove(0).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decision::Neighbour;
    use crate::record::recorded_decisions::EncounterStart;

    /// Drivers closing in at 5 m/s on a car ahead, each from its own gap at point A, the
    /// lane to the left free; each changes lanes at the first event (every 0.5 s) at which
    /// a decision maker with `beta_i` decides to.
    fn drivers_deciding_with(beta_i: f64) -> Vec<RecordedDriver> {
        let mut truth = Params::default();
        truth.thresholds.beta_i = beta_i;
        (0..40u32)
            .map(|k| {
                let gap_a = 50.0 + 1.7 * f64::from(k);
                let a = EncounterStart {
                    frame: 1,
                    gap: gap_a,
                    speed: 30.0,
                    preceding_speed: 25.0,
                };
                let mut events = Vec::new();
                for i in 0..40u32 {
                    let t = 0.5 * f64::from(i);
                    let gap = gap_a - 5.0 * t;
                    if gap < 5.0 {
                        break;
                    }
                    events.push(DecisionEvent {
                        vehicle: k + 1,
                        frame: 1 + 10 * i,
                        t,
                        speed: 30.0,
                        length: 4.5,
                        side: Side::Left,
                        preceding: Neighbour {
                            id: "ahead".into(),
                            gap,
                            speed: 25.0,
                            accel: 0.0,
                        },
                        leader: None,
                        follower: None,
                        started: false,
                        scored: true,
                        encounter: a,
                        first_encounter: a,
                    });
                }
                let mut driver = RecordedDriver {
                    recording: 1,
                    vehicle: k + 1,
                    desired_speed: 33.0,
                    events,
                };
                // Label with the truth's own decisions, and end the track at the change.
                let noise = NOISE_START;
                let mut seen = Vec::new();
                let rho = estimated_rho(&truth, &driver);
                driver_outcomes(&truth, noise, &driver, rho, &mut seen);
                if let Some(first) = seen.iter().position(|o| o.decided) {
                    driver.events.truncate(first + 1);
                    driver.events[first].started = true;
                }
                driver
            })
            .collect()
    }

    #[test]
    fn a_fit_to_drivers_deciding_with_a_known_beta_i_finds_it() {
        let drivers = drivers_deciding_with(1.8);
        assert!(drivers.iter().all(|d| d.changes() == 1));
        let keys = fit_keys(&["thresholds.beta_i".into()]).unwrap();
        let (fitted, report) = fit(&Params::default(), &keys, &drivers).unwrap();
        // Events every 2.5 m of gap, A spread over 66 m: beta_i is pinned within a few
        // hundredths.
        assert!(
            (fitted.thresholds.beta_i - 1.8).abs() < 0.05,
            "{}",
            fitted.thresholds.beta_i
        );
        assert_eq!(report.at_fit.changes_reproduced, 40);
        assert!(report.at_fit.agreement > 0.99);
        assert!(report.at_fit.log_likelihood > report.at_start.log_likelihood);
        assert!(report.at_fit.log_likelihood > report.null_log_likelihood);
    }

    #[test]
    fn a_populations_beta_has_its_mean_and_variance() {
        let values = [0.2, 0.4, 0.5, 0.6, 0.8];
        let b = beta_population(&values).unwrap();
        let (a, c) = (b.alpha, b.beta);
        let mean = a / (a + c);
        let var = a * c / ((a + c).powi(2) * (a + c + 1.0));
        assert!((mean - 0.5).abs() < 1e-12);
        assert!((var - 0.05).abs() < 1e-12, "{var}");
        assert_eq!(b.drivers, 5);
        // One driver, or all alike: no distribution.
        assert!(beta_population(&[0.5]).is_none());
        assert!(beta_population(&[0.5, 0.5]).is_none());
        // Wider than any Beta on [0, 1].
        assert!(beta_population(&[0.0, 1.0]).is_none());
    }

    #[test]
    fn a_fit_needs_lane_changes() {
        let mut drivers = drivers_deciding_with(1.8);
        for d in &mut drivers {
            d.events.iter_mut().for_each(|e| e.started = false);
        }
        let keys = fit_keys(&["thresholds.beta_i".into()]).unwrap();
        let e = fit(&Params::default(), &keys, &drivers).unwrap_err();
        assert!(matches!(e, FitError::NoChanges { .. }), "{e}");
        assert!(matches!(
            fit(&Params::default(), &keys, &[]).unwrap_err(),
            FitError::NoEvents
        ));
    }

    #[test]
    fn auc_is_the_share_of_positive_negative_pairs_ranked_right() {
        assert_eq!(roc_auc(&[(0.1, false), (0.9, true)]), Some(1.0));
        assert_eq!(roc_auc(&[(0.9, false), (0.1, true)]), Some(0.0));
        assert_eq!(roc_auc(&[(0.5, false), (0.5, true)]), Some(0.5));
        // Two positives, two negatives, one pair wrong: 3 of 4.
        let v = [(0.1, false), (0.4, true), (0.3, false), (0.8, true)];
        assert_eq!(roc_auc(&v), Some(1.0));
        let v = [(0.1, false), (0.2, true), (0.3, false), (0.8, true)];
        assert_eq!(roc_auc(&v), Some(0.75));
        assert_eq!(roc_auc(&[(0.1, true)]), None);
    }

    #[test]
    fn nelder_mead_finds_a_quadratics_minimum_inside_the_box() {
        let mut f = |x: &[f64]| (x[0] - 0.3).powi(2) + 2.0 * (x[1] - 0.7).powi(2);
        let x = nelder_mead(&mut f, &[0.9, 0.1], 0.1, 500);
        assert!(
            (x[0] - 0.3).abs() < 1e-3 && (x[1] - 0.7).abs() < 1e-3,
            "{x:?}"
        );
    }

    #[test]
    fn keys_are_found_with_their_ranges_and_bad_ones_named() {
        let k = fit_keys(&["thresholds.beta_i".into()]).unwrap();
        assert_eq!(k.len(), 1);
        assert_eq!((k[0].lower, k[0].upper), (0.0, 10.0));
        let section = fit_keys(&["gap_acceptance.*".into()]).unwrap();
        assert_eq!(section.len(), 8);
        let element = fit_keys(&["aggressiveness.field_centres[2]".into()]).unwrap();
        assert_eq!(element[0].key, "aggressiveness.field_centres[2]");
        let p = Params::default();
        assert_eq!(element[0].value_in(&p), p.aggressiveness.field_centres[2]);
        for bad in [
            "thresholds.nope",
            "aggressiveness.field_centres",
            "aggressiveness.field_centres[5]",
            "aggressiveness.centroid_samples",
        ] {
            let e = fit_keys(&[bad.to_string()]).unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    #[test]
    fn values_outside_what_the_parameters_allow_are_no_candidate() {
        let base = serde_json::to_value(Params::default()).unwrap();
        let keys = fit_keys(&["aggressiveness.field_centres[1]".into()]).unwrap();
        // Centres must increase: c1 below c0 is refused.
        assert!(with_values(&base, &keys, &[-0.5]).is_none());
        let p = with_values(&base, &keys, &[0.1]).unwrap();
        assert_eq!(p.aggressiveness.field_centres[1], 0.1);
    }
}
