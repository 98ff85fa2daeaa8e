//! The figures of a set of runs over traffic seeds, per controller: collisions, lane
//! changes and the distributions of their comfort and safety measures. Pure arithmetic on
//! summaries (`lcsim report` runs the seeds and writes this as JSON and Markdown).

use super::controller::ControllerChoice;
use super::manoeuvres::{LaneChangeOutcome, LaneChangeRecord};
use super::summary::Summary;
use crate::pilot::LaneRule;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One seed's run under one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedRun {
    /// The traffic seed.
    pub seed: u64,
    /// Who drove the ego.
    pub controller: ControllerChoice,
    /// Its summary, or why the run failed.
    pub summary: Option<Summary>,
    /// The failure, if the run did not finish.
    pub error: Option<String>,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// A measure of each lane change the report gives the distribution of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneChangeMeasure {
    /// Peak |a_y| (m/s^2).
    PeakLateralAccel,
    /// Peak |da_y/dt| (m/s^3).
    PeakLateralJerk,
    /// Peak |r| (rad/s).
    PeakYawRate,
    /// Start to settled, completed lane changes only (s).
    Duration,
    /// Smallest TTC to a vehicle in the ego's way (s).
    MinTtc,
    /// Smallest time headway to such a vehicle (s).
    MinTimeHeadway,
    /// The new follower's hardest braking (m/s^2).
    InducedBraking,
}

impl LaneChangeMeasure {
    /// Every measure, in the report's order.
    pub const ALL: [LaneChangeMeasure; 7] = [
        LaneChangeMeasure::PeakLateralAccel,
        LaneChangeMeasure::PeakLateralJerk,
        LaneChangeMeasure::PeakYawRate,
        LaneChangeMeasure::Duration,
        LaneChangeMeasure::InducedBraking,
        LaneChangeMeasure::MinTtc,
        LaneChangeMeasure::MinTimeHeadway,
    ];

    /// The measure of one lane change, if it has one.
    pub fn of(self, l: &LaneChangeRecord) -> Option<f64> {
        match self {
            LaneChangeMeasure::PeakLateralAccel => Some(l.peak_lateral_accel),
            LaneChangeMeasure::PeakLateralJerk => Some(l.peak_lateral_jerk),
            LaneChangeMeasure::PeakYawRate => Some(l.peak_yaw_rate),
            LaneChangeMeasure::Duration => {
                (l.outcome == LaneChangeOutcome::Completed).then_some(l.duration_s)
            }
            LaneChangeMeasure::MinTtc => l.min_ttc_s,
            LaneChangeMeasure::MinTimeHeadway => l.min_time_headway_s,
            LaneChangeMeasure::InducedBraking => l.induced_braking,
        }
    }

    /// (file-name stem, axis label with unit).
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            LaneChangeMeasure::PeakLateralAccel => {
                ("peak-lateral-accel", "peak lateral acceleration (m/s^2)")
            }
            LaneChangeMeasure::PeakLateralJerk => {
                ("peak-lateral-jerk", "peak lateral jerk (m/s^3)")
            }
            LaneChangeMeasure::PeakYawRate => ("peak-yaw-rate", "peak yaw rate (rad/s)"),
            LaneChangeMeasure::Duration => ("duration", "duration of a completed lane change (s)"),
            LaneChangeMeasure::MinTtc => ("min-ttc", "min time to collision (s)"),
            LaneChangeMeasure::MinTimeHeadway => ("min-time-headway", "min time headway (s)"),
            LaneChangeMeasure::InducedBraking => {
                ("induced-braking", "new follower's braking (m/s^2)")
            }
        }
    }
}

impl SeedReport {
    /// The measure over every lane change of `controller`'s runs, in seed order.
    pub fn measure_values(
        &self,
        controller: ControllerChoice,
        measure: LaneChangeMeasure,
    ) -> Vec<f64> {
        lane_change_values(
            self.runs
                .iter()
                .filter(|r| r.controller == controller)
                .filter_map(|r| r.summary.as_ref()),
            measure,
        )
    }
}

fn lane_change_values<'a>(
    summaries: impl Iterator<Item = &'a Summary>,
    measure: LaneChangeMeasure,
) -> Vec<f64> {
    summaries
        .flat_map(|s| &s.lane_changes)
        .filter_map(|l| measure.of(l))
        .collect()
}

/// Nearest-rank percentile, `None` for no values.
fn percentile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}

/// A distribution's key points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// How many values.
    pub n: usize,
    /// Smallest.
    pub min: Option<f64>,
    /// 5th percentile.
    pub p5: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    /// The spread of `values` (non-finite ones ignored).
    pub fn of(values: &[f64]) -> Self {
        Spread {
            n: values.iter().filter(|v| v.is_finite()).count(),
            min: percentile(values, 0.0),
            p5: percentile(values, 0.05),
            p50: percentile(values, 0.5),
            p95: percentile(values, 0.95),
            max: percentile(values, 1.0),
        }
    }
}

/// One controller's figures over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// The controller.
    pub controller: ControllerChoice,
    /// Runs made.
    pub runs: usize,
    /// Runs that failed (no summary).
    pub failed: usize,
    /// Runs in which SUMO reported a collision with the ego.
    pub runs_with_collision: usize,
    /// The seeds of those runs.
    pub collision_seeds: Vec<u64>,
    /// Lane changes started.
    pub lane_changes: usize,
    /// ... completed, aborted, cancelled, unfinished at the end of the run.
    pub completed: usize,
    /// Aborted (lcsim's abort).
    pub aborted: usize,
    /// Cancelled (no corridor).
    pub cancelled: usize,
    /// Still under way at the end.
    pub unfinished: usize,
    /// Overtakings into a lane slower than the own one (speed gain < 0 at the decision).
    pub into_slower_lane: usize,
    /// Peak lateral acceleration of the whole run (m/s^2), one value per run.
    pub run_peak_lateral_accel: Spread,
    /// Per lane change: peak lateral acceleration (m/s^2).
    pub peak_lateral_accel: Spread,
    /// Per lane change: peak lateral jerk (m/s^3).
    pub peak_lateral_jerk: Spread,
    /// Per lane change: peak yaw rate (rad/s).
    pub peak_yaw_rate: Spread,
    /// Per completed lane change: duration (s).
    pub duration_s: Spread,
    /// Per lane change: minimum TTC (s), where someone was closing in.
    pub min_ttc_s: Spread,
    /// Per lane change: minimum time headway (s).
    pub min_time_headway_s: Spread,
    /// Per lane change: the hardest braking it induced (m/s^2).
    pub induced_braking: Spread,
    /// Lane changes with a minimum TTC under 1.5 s.
    pub ttc_under_1_5_s: usize,
    /// Lane changes that made a vehicle brake harder than 4 m/s^2.
    pub induced_braking_over_4: usize,
    /// Median and 99th percentile of the per-step compute time over the runs' medians and
    /// 99th percentiles (us).
    pub step_time_p50_us: Option<f64>,
    /// See `step_time_p50_us`.
    pub step_time_p99_us: Option<f64>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedReport {
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// Simulated seconds per run.
    pub duration_s: f64,
    /// The lane rule of every run (`keep-right` in reports written before it was recorded).
    #[serde(default)]
    pub lane_rule: LaneRule,
    /// Per controller, in the order asked for.
    pub controllers: Vec<ControllerReport>,
    /// Every run.
    pub runs: Vec<SeedRun>,
}

impl SeedReport {
    /// Aggregate `runs` (of `controllers`, in that order), all run under `lane_rule`.
    pub fn new(
        seeds: Vec<u64>,
        duration_s: f64,
        lane_rule: LaneRule,
        controllers: &[ControllerChoice],
        runs: Vec<SeedRun>,
    ) -> Self {
        let controllers = controllers
            .iter()
            .map(|&c| ControllerReport::of(c, runs.iter().filter(|r| r.controller == c)))
            .collect();
        SeedReport {
            seeds,
            duration_s,
            lane_rule,
            controllers,
            runs,
        }
    }

    /// The report as Markdown: one column per controller.
    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let first = self.seeds.first().copied().unwrap_or(0);
        let last = self.seeds.last().copied().unwrap_or(0);
        let _ = writeln!(
            out,
            "Traffic seeds {first}..={last} ({} seeds), {} s each, SUMO world, lane rule {}.\n",
            self.seeds.len(),
            self.duration_s,
            self.lane_rule.name()
        );
        let names: Vec<&str> = self
            .controllers
            .iter()
            .map(|c| c.controller.name())
            .collect();
        let _ = writeln!(out, "| measure | {} |", names.join(" | "));
        let _ = writeln!(out, "| --- |{}", " --- |".repeat(names.len()));
        let row = |out: &mut String, label: &str, f: &dyn Fn(&ControllerReport) -> String| {
            let cells: Vec<String> = self.controllers.iter().map(f).collect();
            let _ = writeln!(out, "| {label} | {} |", cells.join(" | "));
        };
        let num =
            |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |v| format!("{v:.digits$}"));
        row(&mut out, "runs (failed)", &|c| {
            format!("{} ({})", c.runs, c.failed)
        });
        row(&mut out, "runs with a collision", &|c| {
            c.runs_with_collision.to_string()
        });
        row(
            &mut out,
            "lane changes (completed / aborted / cancelled / unfinished)",
            &|c| {
                format!(
                    "{} ({} / {} / {} / {})",
                    c.lane_changes, c.completed, c.aborted, c.cancelled, c.unfinished
                )
            },
        );
        row(&mut out, "into a slower lane", &|c| {
            c.into_slower_lane.to_string()
        });
        row(
            &mut out,
            "peak lateral acceleration per run, p50 / p95 / max (m/s^2)",
            &|c| {
                let s = &c.run_peak_lateral_accel;
                format!("{} / {} / {}", num(s.p50, 2), num(s.p95, 2), num(s.max, 2))
            },
        );
        let spread = |label: &str,
                      f: fn(&ControllerReport) -> &Spread,
                      digits: usize,
                      low: bool| { (label.to_string(), f, digits, low) };
        for (label, f, digits, low) in [
            spread(
                "per lane change: peak lateral acceleration, p50 / p95 / max (m/s^2)",
                |c| &c.peak_lateral_accel,
                2,
                false,
            ),
            spread(
                "per lane change: peak lateral jerk, p50 / p95 / max (m/s^3)",
                |c| &c.peak_lateral_jerk,
                1,
                false,
            ),
            spread(
                "per lane change: peak yaw rate, p50 / p95 / max (rad/s)",
                |c| &c.peak_yaw_rate,
                3,
                false,
            ),
            spread(
                "per lane change: duration, p50 / p95 / max (s)",
                |c| &c.duration_s,
                2,
                false,
            ),
            spread(
                "per lane change: induced braking, p50 / p95 / max (m/s^2)",
                |c| &c.induced_braking,
                2,
                false,
            ),
            spread(
                "per lane change: min TTC, min / p5 / p50 (s)",
                |c| &c.min_ttc_s,
                2,
                true,
            ),
            spread(
                "per lane change: min time headway, min / p5 / p50 (s)",
                |c| &c.min_time_headway_s,
                2,
                true,
            ),
        ] {
            row(&mut out, &label, &|c| {
                let s = f(c);
                if low {
                    format!(
                        "{} / {} / {}",
                        num(s.min, digits),
                        num(s.p5, digits),
                        num(s.p50, digits)
                    )
                } else {
                    format!(
                        "{} / {} / {}",
                        num(s.p50, digits),
                        num(s.p95, digits),
                        num(s.max, digits)
                    )
                }
            });
        }
        row(&mut out, "lane changes with min TTC < 1.5 s", &|c| {
            c.ttc_under_1_5_s.to_string()
        });
        row(&mut out, "lane changes inducing braking > 4 m/s^2", &|c| {
            c.induced_braking_over_4.to_string()
        });
        row(&mut out, "compute per step, p50 / p99 (us)", &|c| {
            format!(
                "{} / {}",
                num(c.step_time_p50_us, 0),
                num(c.step_time_p99_us, 0)
            )
        });
        out
    }
}

impl ControllerReport {
    fn of<'a>(controller: ControllerChoice, runs: impl Iterator<Item = &'a SeedRun>) -> Self {
        let runs: Vec<&SeedRun> = runs.collect();
        let summaries: Vec<&Summary> = runs.iter().filter_map(|r| r.summary.as_ref()).collect();
        let lcs: Vec<&LaneChangeRecord> = summaries.iter().flat_map(|s| &s.lane_changes).collect();
        let count = |o: LaneChangeOutcome| lcs.iter().filter(|l| l.outcome == o).count();
        let values =
            |m: LaneChangeMeasure| Spread::of(&lane_change_values(summaries.iter().copied(), m));
        let collision_seeds: Vec<u64> = runs
            .iter()
            .filter(|r| r.summary.as_ref().is_some_and(|s| s.collisions > 0))
            .map(|r| r.seed)
            .collect();
        let p50s: Vec<f64> = summaries.iter().map(|s| s.step_time_us.p50).collect();
        let p99s: Vec<f64> = summaries.iter().map(|s| s.step_time_us.p99).collect();
        ControllerReport {
            controller,
            runs: runs.len(),
            failed: runs.len() - summaries.len(),
            runs_with_collision: collision_seeds.len(),
            collision_seeds,
            lane_changes: lcs.len(),
            completed: count(LaneChangeOutcome::Completed),
            aborted: count(LaneChangeOutcome::Aborted),
            cancelled: count(LaneChangeOutcome::Cancelled),
            unfinished: count(LaneChangeOutcome::Unfinished),
            into_slower_lane: lcs
                .iter()
                .filter(|l| {
                    l.reason == Some(crate::decision::TargetReason::Overtake)
                        && l.speed_gain.is_some_and(|g| g < 0.0)
                })
                .count(),
            run_peak_lateral_accel: Spread::of(
                &summaries
                    .iter()
                    .map(|s| s.max_abs_lat_accel)
                    .collect::<Vec<_>>(),
            ),
            peak_lateral_accel: values(LaneChangeMeasure::PeakLateralAccel),
            peak_lateral_jerk: values(LaneChangeMeasure::PeakLateralJerk),
            peak_yaw_rate: values(LaneChangeMeasure::PeakYawRate),
            duration_s: values(LaneChangeMeasure::Duration),
            min_ttc_s: values(LaneChangeMeasure::MinTtc),
            min_time_headway_s: values(LaneChangeMeasure::MinTimeHeadway),
            induced_braking: values(LaneChangeMeasure::InducedBraking),
            ttc_under_1_5_s: lcs
                .iter()
                .filter(|l| l.min_ttc_s.is_some_and(|t| t < 1.5))
                .count(),
            induced_braking_over_4: lcs
                .iter()
                .filter(|l| l.induced_braking.is_some_and(|b| b > 4.0))
                .count(),
            step_time_p50_us: percentile(&p50s, 0.5),
            step_time_p99_us: percentile(&p99s, 0.5),
        }
    }
}

/// A self-contained web page of `markdown` (its tables and its figures, which it links by
/// relative path): what a CI system publishes as an artifact, or a browser opens from disk.
pub fn html_page(title: &str, markdown: &str) -> String {
    use pulldown_cmark::{html, Options, Parser};
    let mut body = String::new();
    html::push_html(&mut body, Parser::new_ext(markdown, Options::ENABLE_TABLES));
    let title = title
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    format!(
        r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
body {{ font: 15px/1.45 system-ui, sans-serif; margin: 1.5rem auto; max-width: 80rem; padding: 0 1rem; color: #1d2430; }}
table {{ border-collapse: collapse; margin: 1rem 0; display: block; overflow-x: auto; }}
th, td {{ border: 1px solid #c9ced6; padding: 0.3rem 0.6rem; text-align: left; vertical-align: top; }}
th {{ background: #eef1f5; }}
tr:nth-child(even) td {{ background: #f7f8fa; }}
img {{ max-width: 100%; height: auto; display: block; margin: 0.5rem 0 1rem; }}
</style>
</head>
<body>
<h1>{title}</h1>
{body}</body>
</html>
"#
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_nearest_rank() {
        let s = Spread::of(&[5.0, 1.0, 3.0, f64::NAN, 2.0, 4.0]);
        assert_eq!(
            (s.n, s.min, s.p50, s.max),
            (5, Some(1.0), Some(3.0), Some(5.0))
        );
        assert_eq!(s.p5, Some(1.0));
        assert_eq!(Spread::of(&[]).max, None);
    }
}
