//! The traffic-seed regression gate: a baseline (what a set of seeds gave, with the
//! parameters and version that gave it) and the comparison of a new report with it, on
//! two levels:
//! 1. seed by seed: the same lane changes (count, reason, outcome), no collision, no
//!    comfort or safety limit newly broken, and every measure within its tolerance;
//! 2. over the whole set: no pass rate lower by more than [`Tolerances::pass_rate_drop`],
//!    no distribution shifted by more than its tolerance.
//!
//! Pure data in, pure data out (`lcsim regress` runs the seeds, reads and writes files).

use super::controller::ControllerChoice;
use super::manoeuvres::LaneChangeRecord;
use super::report::{SeedReport, Spread};
use crate::params::Params;
use crate::pilot::LaneRule;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The limits a lane change must keep (the motorway targets README "Over 2000 traffic seeds" states).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Peak lateral acceleration of a run (m/s^2).
    pub lateral_accel: f64,
    /// Smallest TTC of a lane change (s).
    pub min_ttc: f64,
    /// Hardest braking a lane change may cause (m/s^2).
    pub induced_braking: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            lateral_accel: 4.0,
            min_ttc: 1.5,
            induced_braking: 4.0,
        }
    }
}

/// How far a measure may move before it is a regression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// Times of a lane change (decided, lane line crossed, ended) (s): two control steps.
    pub time_s: f64,
    /// Peak lateral acceleration (m/s^2).
    pub lateral_accel: f64,
    /// Minimum TTC (s, or this fraction of the baseline's, whichever is larger).
    pub ttc_s: f64,
    /// See `ttc_s`.
    pub ttc_fraction: f64,
    /// Induced braking (m/s^2).
    pub braking: f64,
    /// Minimum gap of the run (m).
    pub gap_m: f64,
    /// A pass rate (runs meeting every limit) may drop by this fraction.
    pub pass_rate_drop: f64,
    /// A distribution's median or 95th (5th, for TTC) percentile may move by this fraction
    /// of the baseline's value, or by the measure's own tolerance, whichever is larger.
    pub spread_fraction: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            time_s: 0.1,
            lateral_accel: 0.2,
            ttc_s: 0.2,
            ttc_fraction: 0.05,
            braking: 0.3,
            gap_m: 0.2,
            pass_rate_drop: 0.02,
            spread_fraction: 0.05,
        }
    }
}

/// What one seed gave under one controller: what the gate compares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedOutcome {
    /// The seed.
    pub seed: u64,
    /// The controller.
    pub controller: ControllerChoice,
    /// Whether the run finished.
    pub finished: bool,
    /// Collisions SUMO reported.
    pub collisions: usize,
    /// Peak lateral acceleration of the run (m/s^2).
    pub peak_lateral_accel: f64,
    /// Minimum gap of the run (m).
    pub min_gap_m: Option<f64>,
    /// The lane changes.
    pub lane_changes: Vec<LaneChangeRecord>,
}

impl SeedOutcome {
    /// Whether the run met every limit.
    pub fn passes(&self, limits: &Limits) -> bool {
        self.finished
            && self.collisions == 0
            && self.peak_lateral_accel <= limits.lateral_accel
            && self.lane_changes.iter().all(|l| {
                l.min_ttc_s.is_none_or(|t| t >= limits.min_ttc)
                    && l.induced_braking
                        .is_none_or(|b| b <= limits.induced_braking)
            })
    }
}

/// The committed reference: what the seeds gave, and with what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// lcsim's version that made it.
    pub lcsim_version: String,
    /// The exact parameters of its runs.
    pub params: Params,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// The lane rule of its runs (`keep-right` in baselines written before it was
    /// recorded).
    #[serde(default)]
    pub lane_rule: LaneRule,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The controllers.
    pub controllers: Vec<ControllerChoice>,
    /// The limits and tolerances the gate applies.
    pub limits: Limits,
    /// See `limits`.
    pub tolerances: Tolerances,
    /// Every seed's outcome.
    pub outcomes: Vec<SeedOutcome>,
    /// The aggregate figures per controller.
    pub aggregate: Vec<Aggregate>,
}

/// A controller's figures over the set that the second level compares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// The controller.
    pub controller: ControllerChoice,
    /// Fraction of runs meeting every limit.
    pub pass_rate: f64,
    /// Lane change durations (s).
    pub duration_s: Spread,
    /// Peak lateral acceleration per lane change (m/s^2).
    pub peak_lateral_accel: Spread,
    /// Peak lateral jerk per lane change (m/s^3).
    pub peak_lateral_jerk: Spread,
    /// Minimum TTC per lane change (s).
    pub min_ttc_s: Spread,
    /// Minimum time headway per lane change (s).
    pub min_time_headway_s: Spread,
    /// Induced braking per lane change (m/s^2).
    pub induced_braking: Spread,
}

/// The outcomes of a report's runs.
pub fn outcomes(report: &SeedReport) -> Vec<SeedOutcome> {
    report
        .runs
        .iter()
        .map(|r| SeedOutcome {
            seed: r.seed,
            controller: r.controller,
            finished: r.summary.is_some(),
            collisions: r.summary.as_ref().map_or(0, |s| s.collisions),
            peak_lateral_accel: r.summary.as_ref().map_or(0.0, |s| s.max_abs_lat_accel),
            min_gap_m: r.summary.as_ref().and_then(|s| s.min_gap_m),
            lane_changes: r
                .summary
                .as_ref()
                .map(|s| s.lane_changes.clone())
                .unwrap_or_default(),
        })
        .collect()
}

/// The second level's figures of a report.
pub fn aggregates(report: &SeedReport, limits: &Limits) -> Vec<Aggregate> {
    let all = outcomes(report);
    report
        .controllers
        .iter()
        .map(|c| {
            let mine: Vec<&SeedOutcome> = all
                .iter()
                .filter(|o| o.controller == c.controller)
                .collect();
            let passed = mine.iter().filter(|o| o.passes(limits)).count();
            Aggregate {
                controller: c.controller,
                pass_rate: if mine.is_empty() {
                    0.0
                } else {
                    passed as f64 / mine.len() as f64
                },
                duration_s: c.duration_s,
                peak_lateral_accel: c.peak_lateral_accel,
                peak_lateral_jerk: c.peak_lateral_jerk,
                min_ttc_s: c.min_ttc_s,
                min_time_headway_s: c.min_time_headway_s,
                induced_braking: c.induced_braking,
            }
        })
        .collect()
}

impl Baseline {
    /// The baseline of `report`, made with `params`.
    pub fn of(report: &SeedReport, params: Params, limits: Limits, tolerances: Tolerances) -> Self {
        Baseline {
            lcsim_version: env!("CARGO_PKG_VERSION").to_string(),
            params,
            duration_s: report.duration_s,
            lane_rule: report.lane_rule,
            seeds: report.seeds.clone(),
            controllers: report.controllers.iter().map(|c| c.controller).collect(),
            aggregate: aggregates(report, &limits),
            outcomes: outcomes(report),
            limits,
            tolerances,
        }
    }
}

/// One difference the gate found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Change {
    /// The seed, or `None` for a change of the whole set.
    pub seed: Option<u64>,
    /// The controller.
    pub controller: ControllerChoice,
    /// What moved (`lane changes`, `lane change 1: t_lane_line`, `pass rate`, ...).
    pub metric: String,
    /// The baseline's value, as text.
    pub expected: String,
    /// The new value, as text.
    pub actual: String,
    /// Whether it is a regression (otherwise it is reported only: e.g. an improvement).
    pub regression: bool,
}

/// What the gate found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateResult {
    /// Every difference, seed by seed, then the set's.
    pub changes: Vec<Change>,
    /// Seed/controller pairs compared.
    pub compared: Vec<(u64, ControllerChoice)>,
    /// Parameters that differ from the baseline's (dotted keys).
    pub params_changed: Vec<String>,
    /// Every run of a held controller that misses a target, whatever its baseline.
    #[serde(default)]
    pub misses: Vec<Miss>,
}

impl GateResult {
    /// Whether any change is a regression or any held run misses a target.
    pub fn failed(&self) -> bool {
        self.changes.iter().any(|c| c.regression) || !self.misses.is_empty()
    }
}

/// A run that misses one of the [`Limits`] (or has a collision, or did not finish), and
/// how to look at it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Miss {
    /// The seed.
    pub seed: u64,
    /// The controller.
    pub controller: ControllerChoice,
    /// What was missed, with the value (`lane change 1 (overtake, t = 5.50 s): min TTC
    /// 0.89 s < 1.5 s`).
    pub what: String,
    /// The command that runs it again and writes its result.json and FCD.
    pub replay: String,
    /// The web page's launch form filled in with the same run (`lcsim serve` on its
    /// default address).
    pub page: String,
}

/// How the runs being checked were made: what a replay of one of them needs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOrigin {
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// The lane rule of the runs.
    pub lane_rule: LaneRule,
    /// The parameter file the runs used, as given on the command line (none: defaults).
    pub params_file: Option<String>,
}

/// The targets on every run of `held` controllers in `report`: a finished run, no
/// collision, peak lateral acceleration, and per lane change min TTC and induced braking
/// within `limits`. Independent of any baseline: a miss on a seed the baseline already
/// missed is still a miss.
pub fn target_misses(
    report: &SeedReport,
    limits: &Limits,
    held: &[ControllerChoice],
    origin: &RunOrigin,
) -> Vec<Miss> {
    let mut misses = Vec::new();
    for o in outcomes(report) {
        if !held.contains(&o.controller) {
            continue;
        }
        let mut found: Vec<String> = Vec::new();
        if !o.finished {
            found.push("the run did not finish".into());
        }
        if o.collisions > 0 {
            found.push(format!("{} collision(s)", o.collisions));
        }
        if o.peak_lateral_accel > limits.lateral_accel {
            found.push(format!(
                "peak lateral acceleration {:.2} m/s^2 > {}",
                o.peak_lateral_accel, limits.lateral_accel
            ));
        }
        for (i, lc) in o.lane_changes.iter().enumerate() {
            let which = format!(
                "lane change {} ({}, t = {:.2} s)",
                i + 1,
                lc.reason
                    .map_or("unknown".into(), |r| serde_json::to_value(r)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_string))
                        .unwrap_or_default()),
                lc.t_start
            );
            if let Some(t) = lc.min_ttc_s.filter(|t| *t < limits.min_ttc) {
                found.push(format!("{which}: min TTC {t:.2} s < {} s", limits.min_ttc));
            }
            if let Some(b) = lc.induced_braking.filter(|b| *b > limits.induced_braking) {
                found.push(format!(
                    "{which}: {} braked at {b:.2} m/s^2 > {}",
                    lc.induced_braking_by
                        .as_deref()
                        .unwrap_or("the new follower"),
                    limits.induced_braking
                ));
            }
        }
        for what in found {
            misses.push(Miss {
                seed: o.seed,
                controller: o.controller,
                replay: replay_command(o.seed, o.controller, origin),
                page: launch_link(o.seed, o.controller, origin),
                what,
            });
        }
    }
    misses
}

/// `lcsim run` of one seed-matrix run, writing to `miss-seed-N-CONTROLLER/`.
fn replay_command(seed: u64, controller: ControllerChoice, origin: &RunOrigin) -> String {
    let params = origin
        .params_file
        .as_ref()
        .map_or(String::new(), |f| format!(" --params {f}"));
    let lane_rule = match origin.lane_rule {
        LaneRule::KeepRight => String::new(),
        rule => format!(" --lane-rule {}", rule.name()),
    };
    format!(
        "lcsim run --scenario seed:{seed} --controller {controller} --duration {}{lane_rule}{params} --out miss-seed-{seed}-{controller}",
        origin.duration_s
    )
}

/// The web page's launch form with this run filled in (the page reads it from the
/// address's fragment and waits for Launch). Parameters from a file are not carried: the
/// page runs the defaults, which the link says.
fn launch_link(seed: u64, controller: ControllerChoice, origin: &RunOrigin) -> String {
    let mut link = format!(
        "http://127.0.0.1:8080/#launch?scenario=seed:{seed}&controller={controller}&world=sumo&duration_s={}&lane_rule={}",
        origin.duration_s,
        origin.lane_rule.name()
    );
    if origin.params_file.is_some() {
        link.push_str(" (default parameters)");
    }
    link
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("none".into(), |v| format!("{v:.3}"))
}

/// Compare a new report (made with `params`) with the baseline.
pub fn compare(baseline: &Baseline, report: &SeedReport, params: &Params) -> GateResult {
    let tol = &baseline.tolerances;
    let limits = &baseline.limits;
    let mut changes = Vec::new();
    let mut compared = Vec::new();
    let now = outcomes(report);
    for old in &baseline.outcomes {
        let Some(new) = now
            .iter()
            .find(|n| n.seed == old.seed && n.controller == old.controller)
        else {
            continue;
        };
        compared.push((old.seed, old.controller));
        let mut sink = ChangeSink {
            seed: Some(old.seed),
            controller: old.controller,
            changes: &mut changes,
        };
        compare_seed(&mut sink, tol, limits, old, new);
    }

    // Level 2: the whole set.
    let new_aggregates = aggregates(report, limits);
    for old in &baseline.aggregate {
        let Some(new) = new_aggregates
            .iter()
            .find(|a| a.controller == old.controller)
        else {
            continue;
        };
        let mut sink = ChangeSink {
            seed: None,
            controller: old.controller,
            changes: &mut changes,
        };
        compare_pass_rate(&mut sink, tol, old, new);
        compare_spreads(&mut sink, tol, old, new);
    }

    let params_changed = param_differences(&baseline.params, params);
    GateResult {
        changes,
        compared,
        params_changed,
        misses: Vec::new(),
    }
}

/// Where the changes of one comparison go, labelled with its seed run (`seed`) or its
/// controller's whole set (`seed` none).
struct ChangeSink<'a> {
    seed: Option<u64>,
    controller: ControllerChoice,
    changes: &'a mut Vec<Change>,
}

impl ChangeSink<'_> {
    fn push(&mut self, metric: String, expected: String, actual: String, regression: bool) {
        self.changes.push(Change {
            seed: self.seed,
            controller: self.controller,
            metric,
            expected,
            actual,
            regression,
        });
    }
}

/// Level 1: one seed run against the baseline's run of the same seed and controller.
fn compare_seed(
    sink: &mut ChangeSink<'_>,
    tol: &Tolerances,
    limits: &Limits,
    old: &SeedOutcome,
    new: &SeedOutcome,
) {
    compare_finished(sink, old, new);
    compare_collisions(sink, old, new);
    compare_peak_lateral_accel(sink, tol, limits, old, new);
    compare_min_gap(sink, tol, old, new);
    // The measures of different lane changes say nothing about each other.
    if !compare_decisions(sink, old, new) {
        return;
    }
    for (k, (a, b)) in old.lane_changes.iter().zip(&new.lane_changes).enumerate() {
        compare_lane_change_measures(sink, tol, k, a, b);
        compare_lane_change_limits(sink, limits, k, a, b);
    }
}

/// A run that no longer finishes is a regression; one that now does is reported.
fn compare_finished(sink: &mut ChangeSink<'_>, old: &SeedOutcome, new: &SeedOutcome) {
    if new.finished != old.finished {
        sink.push(
            "finished".into(),
            old.finished.to_string(),
            new.finished.to_string(),
            !new.finished,
        );
    }
}

/// Any collision is a regression, even one the baseline had too.
fn compare_collisions(sink: &mut ChangeSink<'_>, old: &SeedOutcome, new: &SeedOutcome) {
    if new.collisions > 0 || new.collisions != old.collisions {
        sink.push(
            "collisions".into(),
            old.collisions.to_string(),
            new.collisions.to_string(),
            new.collisions > 0,
        );
    }
}

/// The run's peak lateral acceleration: a limit newly broken, or a move past the
/// tolerance.
fn compare_peak_lateral_accel(
    sink: &mut ChangeSink<'_>,
    tol: &Tolerances,
    limits: &Limits,
    old: &SeedOutcome,
    new: &SeedOutcome,
) {
    if new.peak_lateral_accel > limits.lateral_accel
        && old.peak_lateral_accel <= limits.lateral_accel
    {
        sink.push(
            "peak lateral acceleration (limit newly broken)".into(),
            format!("{:.3}", old.peak_lateral_accel),
            format!("{:.3}", new.peak_lateral_accel),
            true,
        );
    } else if (new.peak_lateral_accel - old.peak_lateral_accel).abs() > tol.lateral_accel {
        sink.push(
            "peak lateral acceleration".into(),
            format!("{:.3}", old.peak_lateral_accel),
            format!("{:.3}", new.peak_lateral_accel),
            new.peak_lateral_accel > old.peak_lateral_accel,
        );
    }
}

/// The run's minimum gap; one that appears or disappears is reported, not a regression.
fn compare_min_gap(
    sink: &mut ChangeSink<'_>,
    tol: &Tolerances,
    old: &SeedOutcome,
    new: &SeedOutcome,
) {
    match (old.min_gap_m, new.min_gap_m) {
        (Some(a), Some(b)) if (a - b).abs() > tol.gap_m => {
            sink.push("min gap".into(), fmt(Some(a)), fmt(Some(b)), b < a)
        }
        (Some(_), None) | (None, Some(_)) => sink.push(
            "min gap".into(),
            fmt(old.min_gap_m),
            fmt(new.min_gap_m),
            false,
        ),
        _ => {}
    }
}

/// Whether the run made the same lane changes (count, reason, outcome, lane); a
/// regression if not.
fn compare_decisions(sink: &mut ChangeSink<'_>, old: &SeedOutcome, new: &SeedOutcome) -> bool {
    let describe = |l: &[LaneChangeRecord]| {
        l.iter()
            .map(|c| format!("{:?} {:?}", c.reason, c.outcome))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let same_decisions = old.lane_changes.len() == new.lane_changes.len()
        && old
            .lane_changes
            .iter()
            .zip(&new.lane_changes)
            .all(|(a, b)| a.reason == b.reason && a.outcome == b.outcome && a.to_lane == b.to_lane);
    if !same_decisions {
        sink.push(
            "lane changes (decisions)".into(),
            format!("[{}]", describe(&old.lane_changes)),
            format!("[{}]", describe(&new.lane_changes)),
            true,
        );
    }
    same_decisions
}

/// A measure either run may lack: a change when both have it and it moved by more than
/// `tolerance`, or when only one has it.
fn compare_optional(
    sink: &mut ChangeSink<'_>,
    metric: String,
    x: Option<f64>,
    y: Option<f64>,
    tolerance: f64,
    worse: bool,
) {
    match (x, y) {
        (Some(x), Some(y)) if (x - y).abs() > tolerance => {
            sink.push(metric, fmt(Some(x)), fmt(Some(y)), worse)
        }
        (Some(_), None) | (None, Some(_)) => sink.push(metric, fmt(x), fmt(y), worse),
        _ => {}
    }
}

/// Lane change `k`'s times and measures against the baseline's same lane change.
fn compare_lane_change_measures(
    sink: &mut ChangeSink<'_>,
    tol: &Tolerances,
    k: usize,
    a: &LaneChangeRecord,
    b: &LaneChangeRecord,
) {
    let mut each = |name: &str, x: Option<f64>, y: Option<f64>, t: f64, worse: bool| {
        compare_optional(
            sink,
            format!("lane change {}: {name}", k + 1),
            x,
            y,
            t,
            worse,
        )
    };
    each(
        "decided at",
        Some(a.t_start),
        Some(b.t_start),
        tol.time_s,
        true,
    );
    each(
        "lane line at",
        a.t_lane_line,
        b.t_lane_line,
        tol.time_s,
        true,
    );
    each("ended at", Some(a.t_end), Some(b.t_end), tol.time_s, true);
    each(
        "peak lateral acceleration",
        Some(a.peak_lateral_accel),
        Some(b.peak_lateral_accel),
        tol.lateral_accel,
        b.peak_lateral_accel > a.peak_lateral_accel,
    );
    let ttc_tol = a
        .min_ttc_s
        .map_or(tol.ttc_s, |t| (t * tol.ttc_fraction).max(tol.ttc_s));
    let ttc_worse = match (a.min_ttc_s, b.min_ttc_s) {
        (Some(x), Some(y)) => y < x,
        (None, Some(_)) => true,
        _ => false,
    };
    each("min TTC", a.min_ttc_s, b.min_ttc_s, ttc_tol, ttc_worse);
    let braking_worse = b.induced_braking.unwrap_or(0.0) > a.induced_braking.unwrap_or(0.0);
    each(
        "induced braking",
        a.induced_braking,
        b.induced_braking,
        tol.braking,
        braking_worse,
    );
}

/// Lane change `k`'s TTC and induced braking limits: a limit the baseline kept and the
/// new run breaks is a regression, however small the move.
fn compare_lane_change_limits(
    sink: &mut ChangeSink<'_>,
    limits: &Limits,
    k: usize,
    a: &LaneChangeRecord,
    b: &LaneChangeRecord,
) {
    let newly = |old_ok: bool, new_ok: bool| old_ok && !new_ok;
    if newly(
        a.min_ttc_s.is_none_or(|t| t >= limits.min_ttc),
        b.min_ttc_s.is_none_or(|t| t >= limits.min_ttc),
    ) {
        sink.push(
            format!("lane change {}: TTC limit newly broken", k + 1),
            fmt(a.min_ttc_s),
            fmt(b.min_ttc_s),
            true,
        );
    }
    if newly(
        a.induced_braking
            .is_none_or(|x| x <= limits.induced_braking),
        b.induced_braking
            .is_none_or(|x| x <= limits.induced_braking),
    ) {
        sink.push(
            format!("lane change {}: braking limit newly broken", k + 1),
            fmt(a.induced_braking),
            fmt(b.induced_braking),
            true,
        );
    }
}

/// Level 2: a controller's pass rate may drop by [`Tolerances::pass_rate_drop`].
fn compare_pass_rate(
    sink: &mut ChangeSink<'_>,
    tol: &Tolerances,
    old: &Aggregate,
    new: &Aggregate,
) {
    if new.pass_rate < old.pass_rate - tol.pass_rate_drop {
        sink.push(
            "pass rate".into(),
            format!("{:.3}", old.pass_rate),
            format!("{:.3}", new.pass_rate),
            true,
        );
    }
}

/// One distribution of the set level, and how a move of it is judged.
struct SpreadMeasure<'a> {
    name: &'static str,
    old: &'a Spread,
    new: &'a Spread,
    /// The measure's own tolerance (the smallest move that counts).
    own_tolerance: f64,
    higher_is_worse: bool,
    /// Compare the 5th percentile instead of the 95th (where low values are the risk).
    low_tail: bool,
}

/// Level 2: every distribution of a controller against the baseline's.
fn compare_spreads(sink: &mut ChangeSink<'_>, tol: &Tolerances, old: &Aggregate, new: &Aggregate) {
    let spreads = [
        SpreadMeasure {
            name: "lane change duration",
            old: &old.duration_s,
            new: &new.duration_s,
            own_tolerance: tol.time_s,
            higher_is_worse: true,
            low_tail: false,
        },
        SpreadMeasure {
            name: "peak lateral acceleration",
            old: &old.peak_lateral_accel,
            new: &new.peak_lateral_accel,
            own_tolerance: tol.lateral_accel,
            higher_is_worse: true,
            low_tail: false,
        },
        SpreadMeasure {
            name: "peak lateral jerk",
            old: &old.peak_lateral_jerk,
            new: &new.peak_lateral_jerk,
            own_tolerance: 1.0,
            higher_is_worse: true,
            low_tail: false,
        },
        SpreadMeasure {
            name: "min TTC",
            old: &old.min_ttc_s,
            new: &new.min_ttc_s,
            own_tolerance: tol.ttc_s,
            higher_is_worse: false,
            low_tail: true,
        },
        SpreadMeasure {
            name: "min time headway",
            old: &old.min_time_headway_s,
            new: &new.min_time_headway_s,
            own_tolerance: 0.1,
            higher_is_worse: false,
            low_tail: true,
        },
        SpreadMeasure {
            name: "induced braking",
            old: &old.induced_braking,
            new: &new.induced_braking,
            own_tolerance: tol.braking,
            higher_is_worse: true,
            low_tail: false,
        },
    ];
    for measure in &spreads {
        compare_spread(sink, tol, measure);
    }
}

/// One distribution's median and far tail: a move by more than
/// [`Tolerances::spread_fraction`] of the baseline's value, or the measure's own
/// tolerance, whichever is larger.
fn compare_spread(sink: &mut ChangeSink<'_>, tol: &Tolerances, measure: &SpreadMeasure<'_>) {
    let SpreadMeasure {
        name,
        old: a,
        new: b,
        own_tolerance: own,
        higher_is_worse: higher_worse,
        low_tail,
    } = *measure;
    let tail = |s: &Spread| if low_tail { s.p5 } else { s.p95 };
    for (label, x, y) in [
        ("median", a.p50, b.p50),
        (
            if low_tail {
                "5th percentile"
            } else {
                "95th percentile"
            },
            tail(a),
            tail(b),
        ),
    ] {
        if let (Some(x), Some(y)) = (x, y) {
            let allowed = (x.abs() * tol.spread_fraction).max(own);
            if (y - x).abs() > allowed {
                let worse = if higher_worse { y > x } else { y < x };
                sink.push(
                    format!("{name}, {label}"),
                    format!("{x:.3}"),
                    format!("{y:.3}"),
                    worse,
                );
            }
        }
    }
}

/// Dotted keys whose values differ between two parameter sets.
pub fn param_differences(a: &Params, b: &Params) -> Vec<String> {
    let (a, b) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    let mut out = Vec::new();
    if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
        for (section, av) in a {
            let bv = &b[section];
            if let Some(fields) = av.as_object() {
                for (k, v) in fields {
                    if bv.get(k) != Some(v) {
                        out.push(format!("{section}.{k}"));
                    }
                }
            }
        }
    }
    out
}

impl GateResult {
    /// The result as Markdown: a verdict and a table of the changes.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let regressions = self.changes.iter().filter(|c| c.regression).count();
        let _ = writeln!(
            out,
            "{}: {} seed runs compared, {} regressions, {} other changes, {} targets missed.\n",
            if self.failed() { "FAILED" } else { "passed" },
            self.compared.len(),
            regressions,
            self.changes.len() - regressions,
            self.misses.len()
        );
        if !self.params_changed.is_empty() {
            let _ = writeln!(
                out,
                "Parameters changed since the baseline: {}.\n",
                self.params_changed.join(", ")
            );
        }
        if !self.misses.is_empty() {
            let _ = writeln!(
                out,
                "Targets missed ({}), each with the command that replays it and the web page's \
                 launch form for it:\n",
                self.misses.len()
            );
            let _ = writeln!(out, "| seed | controller | missed | replay | web page |");
            let _ = writeln!(out, "| --- | --- | --- | --- | --- |");
            for m in &self.misses {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | `{}` | {} |",
                    m.seed, m.controller, m.what, m.replay, m.page
                );
            }
            let _ = writeln!(out);
        }
        if !self.changes.is_empty() {
            let _ = writeln!(
                out,
                "| seed | controller | metric | expected | actual | regression |"
            );
            let _ = writeln!(out, "| --- | --- | --- | --- | --- | --- |");
            for c in &self.changes {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} | {} |",
                    c.seed.map_or("all".into(), |s| s.to_string()),
                    c.controller,
                    c.metric,
                    c.expected,
                    c.actual,
                    if c.regression { "yes" } else { "no" }
                );
            }
        }
        out
    }

    /// The result as JUnit XML: one test case per seed and controller, plus one per
    /// controller for the whole set; a regression is a failure with what moved.
    pub fn junit(&self, controllers: &[ControllerChoice]) -> String {
        let esc = |s: &str| {
            s.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
                .replace('"', "&quot;")
        };
        let mut cases = Vec::new();
        let failures_of = |seed: Option<u64>, controller: ControllerChoice| -> Vec<String> {
            let regressions = self
                .changes
                .iter()
                .filter(|c| c.regression && c.seed == seed && c.controller == controller)
                .map(|c| format!("{}: expected {}, got {}", c.metric, c.expected, c.actual));
            let misses = self
                .misses
                .iter()
                .filter(|m| Some(m.seed) == seed && m.controller == controller)
                .map(|m| format!("target missed: {} (replay: {})", m.what, m.replay));
            regressions.chain(misses).collect()
        };
        for (seed, controller) in &self.compared {
            cases.push((
                format!("seed {seed}"),
                *controller,
                failures_of(Some(*seed), *controller),
            ));
        }
        for controller in controllers {
            cases.push((
                "all seeds".to_string(),
                *controller,
                failures_of(None, *controller),
            ));
        }
        let failures = cases.iter().filter(|c| !c.2.is_empty()).count();
        let mut out = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"lcsim regress\" tests=\"{}\" failures=\"{failures}\">\n",
            cases.len()
        );
        for (name, controller, fails) in cases {
            let _ = write!(
                out,
                "    <testcase classname=\"lcsim.regress.{}\" name=\"{}\"",
                esc(controller.name()),
                esc(&name)
            );
            if fails.is_empty() {
                out.push_str("/>\n");
            } else {
                let text = fails;
                let _ = write!(
                    out,
                    ">\n      <failure message=\"{}\">{}</failure>\n    </testcase>\n",
                    esc(&text[0]),
                    esc(&text.join("\n"))
                );
            }
        }
        out.push_str("  </testsuite>\n</testsuites>\n");
        out
    }
}
