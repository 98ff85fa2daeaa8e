//! A penetration study's figures: what a share of lcsim-driven vehicles does to traffic,
//! against SUMO's own models. Each row is one (controller, share) over the same traffic
//! seeds; each traffic measure is given as its mean over the seeds with a 95 % interval
//! (mean +- 1.96 standard errors, the seeds taken as independent samples). Pure
//! arithmetic on the runs' [`TrafficMeasures`] (`lcsim report --penetration` runs them).

use super::controller::ControllerChoice;
use super::traffic::{GroupMeasures, TrafficMeasures};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One seed's run at one share under one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PenetrationRun {
    /// The seed (SUMO's seed of the scenario, and the draw of who is driven).
    pub seed: u64,
    /// Who drove the vehicles lcsim was given (a SUMO model: nobody, a 0 % row).
    pub controller: ControllerChoice,
    /// The share of the other vehicles lcsim drove, in [0, 1].
    pub share: f64,
    /// What the run did to traffic; `None` when it failed or SUMO wrote no FCD.
    pub traffic: Option<TrafficMeasures>,
    /// The failure, if the run did not finish.
    pub error: Option<String>,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// A traffic measure the study follows against the share.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum TrafficMeasure {
    /// Edie's flow over the section (veh/h).
    FlowVehH,
    /// Edie's density over the section (veh/km).
    DensityVehKm,
    /// Space-mean speed (m/s).
    MeanSpeedMS,
    /// Lane changes per vehicle-km.
    LaneChangesPerVehKm,
    /// Harsh-braking stretches per vehicle-km.
    HarshBrakingPerVehKm,
    /// TTC conflicts per vehicle-km.
    ConflictsPerVehKm,
    /// The smallest TTC of the window (s).
    MinTtcS,
}

impl TrafficMeasure {
    /// Every measure, in the report's order.
    pub const ALL: [TrafficMeasure; 7] = [
        TrafficMeasure::FlowVehH,
        TrafficMeasure::DensityVehKm,
        TrafficMeasure::MeanSpeedMS,
        TrafficMeasure::LaneChangesPerVehKm,
        TrafficMeasure::HarshBrakingPerVehKm,
        TrafficMeasure::ConflictsPerVehKm,
        TrafficMeasure::MinTtcS,
    ];

    /// The measure of one group of one run, if it has one.
    pub fn of(self, g: &GroupMeasures) -> Option<f64> {
        let v = match self {
            TrafficMeasure::FlowVehH => (g.vehicles > 0).then_some(g.flow_veh_h),
            TrafficMeasure::DensityVehKm => (g.vehicles > 0).then_some(g.density_veh_km),
            TrafficMeasure::MeanSpeedMS => g.mean_speed_m_s,
            TrafficMeasure::LaneChangesPerVehKm => g.lane_changes_per_veh_km,
            TrafficMeasure::HarshBrakingPerVehKm => g.harsh_braking_per_veh_km,
            TrafficMeasure::ConflictsPerVehKm => g.conflicts_per_veh_km,
            TrafficMeasure::MinTtcS => g.min_ttc_s,
        };
        v.filter(|x| x.is_finite())
    }

    /// (file-name stem, label with unit).
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            TrafficMeasure::FlowVehH => ("flow", "flow (veh/h)"),
            TrafficMeasure::DensityVehKm => ("density", "density (veh/km)"),
            TrafficMeasure::MeanSpeedMS => ("mean-speed", "space-mean speed (m/s)"),
            TrafficMeasure::LaneChangesPerVehKm => ("lane-changes", "lane changes per veh-km"),
            TrafficMeasure::HarshBrakingPerVehKm => ("harsh-braking", "harsh braking per veh-km"),
            TrafficMeasure::ConflictsPerVehKm => ("conflicts", "TTC conflicts per veh-km"),
            TrafficMeasure::MinTtcS => ("min-ttc", "min TTC (s)"),
        }
    }

    /// Whether the measure is a count of one group's doing (per vehicle-km), so that the
    /// report also gives it for the egos and for SUMO's vehicles apart.
    pub fn per_group(self) -> bool {
        matches!(
            self,
            TrafficMeasure::MeanSpeedMS
                | TrafficMeasure::LaneChangesPerVehKm
                | TrafficMeasure::HarshBrakingPerVehKm
                | TrafficMeasure::ConflictsPerVehKm
        )
    }
}

/// Which vehicles of a run a figure is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    /// Every vehicle on the section.
    All,
    /// The vehicles lcsim drove.
    Egos,
    /// The vehicles SUMO drove.
    Sumo,
}

impl Group {
    /// The group's measures in a run's record.
    pub fn of(self, t: &TrafficMeasures) -> &GroupMeasures {
        match self {
            Group::All => &t.all,
            Group::Egos => &t.egos,
            Group::Sumo => &t.sumo,
        }
    }
}

/// A measure's mean over the seeds that have it, and the half-width of its 95 % interval
/// (none with fewer than two values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct MeanInterval {
    /// The mean.
    pub mean: f64,
    /// 1.96 standard errors of the mean.
    pub half_width: Option<f64>,
    /// How many seeds gave a value.
    pub n: usize,
}

impl MeanInterval {
    /// Of `values` (finite ones); `None` when there are none.
    pub fn of(values: &[f64]) -> Option<MeanInterval> {
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let half_width = (v.len() > 1).then(|| {
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
            1.96 * (var / n).sqrt()
        });
        Some(MeanInterval {
            mean,
            half_width,
            n: v.len(),
        })
    }
}

/// One row of the study: a controller at a share, over every seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct PenetrationRow {
    /// Who drove lcsim's vehicles (a SUMO model: the row is SUMO alone).
    pub controller: ControllerChoice,
    /// The share of the other vehicles lcsim drove.
    pub share: f64,
    /// Runs of the row.
    pub runs: usize,
    /// Of them, runs that failed or left no measures.
    pub failed: usize,
    /// Mean number of vehicles lcsim drove in a run (the main ego included).
    pub egos: f64,
    /// Each measure over every vehicle, in [`TrafficMeasure::ALL`]'s order.
    pub all: Vec<Option<MeanInterval>>,
    /// The same measures of the egos alone.
    pub egos_only: Vec<Option<MeanInterval>>,
    /// The same measures of SUMO's vehicles alone.
    pub sumo_only: Vec<Option<MeanInterval>>,
}

impl PenetrationRow {
    /// The row's figure of `measure` for `group`.
    pub fn measure(&self, group: Group, measure: TrafficMeasure) -> Option<MeanInterval> {
        let k = TrafficMeasure::ALL.iter().position(|m| *m == measure)?;
        let row = match group {
            Group::All => &self.all,
            Group::Egos => &self.egos_only,
            Group::Sumo => &self.sumo_only,
        };
        row.get(k).copied().flatten()
    }
}

/// The whole study: its seeds, its rows and every run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PenetrationReport {
    /// The seeds, in order.
    pub seeds: Vec<u64>,
    /// Simulated seconds per run (from the takeover).
    pub duration_s: f64,
    /// The scenario's name (its `.sumocfg`).
    pub scenario: String,
    /// One row per (controller, share): SUMO's models first (0 %), then lcsim's
    /// controller by share.
    pub rows: Vec<PenetrationRow>,
    /// Every run, by row then seed.
    pub runs: Vec<PenetrationRun>,
}

impl PenetrationReport {
    /// The report of `runs`: one row per distinct (controller, share), SUMO's models
    /// first, then by share.
    pub fn new(
        seeds: Vec<u64>,
        duration_s: f64,
        scenario: String,
        mut runs: Vec<PenetrationRun>,
    ) -> Self {
        let order = |r: &PenetrationRun| (!r.controller.is_sumo(), r.share, r.controller.name());
        runs.sort_by(|a, b| {
            let (x, y) = (order(a), order(b));
            x.0.cmp(&y.0)
                .then(x.1.total_cmp(&y.1))
                .then(x.2.cmp(y.2))
                .then(a.seed.cmp(&b.seed))
        });
        let mut rows: Vec<PenetrationRow> = Vec::new();
        let mut start = 0;
        while start < runs.len() {
            let key = (runs[start].controller, runs[start].share);
            let end = start
                + runs[start..]
                    .iter()
                    .take_while(|r| (r.controller, r.share) == key)
                    .count();
            rows.push(Self::row(key, &runs[start..end]));
            start = end;
        }
        PenetrationReport {
            seeds,
            duration_s,
            scenario,
            rows,
            runs,
        }
    }

    fn row(
        (controller, share): (ControllerChoice, f64),
        runs: &[PenetrationRun],
    ) -> PenetrationRow {
        let measured: Vec<&TrafficMeasures> =
            runs.iter().filter_map(|r| r.traffic.as_ref()).collect();
        let figures = |group: Group| -> Vec<Option<MeanInterval>> {
            TrafficMeasure::ALL
                .iter()
                .map(|m| {
                    let values: Vec<f64> =
                        measured.iter().filter_map(|t| m.of(group.of(t))).collect();
                    MeanInterval::of(&values)
                })
                .collect()
        };
        let egos = measured.iter().map(|t| t.egos.vehicles as f64).sum::<f64>()
            / measured.len().max(1) as f64;
        PenetrationRow {
            controller,
            share,
            runs: runs.len(),
            failed: runs.len() - measured.len(),
            egos,
            all: figures(Group::All),
            egos_only: figures(Group::Egos),
            sumo_only: figures(Group::Sumo),
        }
    }

    /// The row's label: `LC2013`, `SL2015` for SUMO's models, else the controller.
    pub fn row_label(row: &PenetrationRow) -> String {
        match row.controller {
            ControllerChoice::Sumo => "SUMO LC2013".into(),
            ControllerChoice::SumoSl2015 => "SUMO SL2015".into(),
            c => c.name().into(),
        }
    }

    /// The study as Markdown: every measure over every vehicle, then the egos' and SUMO's
    /// vehicles' own, each as mean +- 95 % interval over the seeds.
    pub fn markdown(&self) -> String {
        let mut md = String::new();
        let _ = writeln!(
            md,
            "Penetration study on `{}`: seeds {}..={} ({} seeds), {:.0} s per run from the \
             takeover; mean +- 95 % interval over the seeds.\n",
            self.scenario,
            self.seeds.first().copied().unwrap_or(0),
            self.seeds.last().copied().unwrap_or(0),
            self.seeds.len(),
            self.duration_s
        );
        md.push_str(&self.tables());
        md
    }

    /// The study's tables, each under its title (what the README shows).
    pub fn tables(&self) -> String {
        let mut md = String::new();
        let cell = |m: Option<MeanInterval>| match m {
            None => "-".to_string(),
            Some(MeanInterval {
                mean,
                half_width: Some(h),
                ..
            }) => format!("{} +- {}", sig(mean), sig(h)),
            Some(MeanInterval { mean, .. }) => sig(mean),
        };
        let header = |md: &mut String, measures: &[TrafficMeasure]| {
            let _ = write!(md, "| driven by | share | egos | runs (failed) |");
            for m in measures {
                let _ = write!(md, " {} |", m.names().1);
            }
            let _ = write!(md, "\n| --- | --- | --- | --- |");
            for _ in measures {
                let _ = write!(md, " --- |");
            }
            md.push('\n');
        };
        // Every table's first cells: who drove, the share, the egos, the runs.
        let row_head = |md: &mut String, row: &PenetrationRow| {
            let _ = write!(
                md,
                "| {} | {:.0} % | {:.1} | {} ({}) |",
                Self::row_label(row),
                100.0 * row.share,
                row.egos,
                row.runs,
                row.failed
            );
        };
        let _ = writeln!(md, "Every vehicle on the section:\n");
        header(&mut md, &TrafficMeasure::ALL);
        for row in &self.rows {
            row_head(&mut md, row);
            for m in TrafficMeasure::ALL {
                let _ = write!(md, " {} |", cell(row.measure(Group::All, m)));
            }
            md.push('\n');
        }
        let per_group: Vec<TrafficMeasure> = TrafficMeasure::ALL
            .into_iter()
            .filter(|m| m.per_group())
            .collect();
        for (group, title) in [
            (Group::Egos, "The vehicles lcsim drove"),
            (Group::Sumo, "The vehicles SUMO drove"),
        ] {
            let _ = writeln!(md, "\n{title}:\n");
            header(&mut md, &per_group);
            for row in &self.rows {
                if group == Group::Egos && row.egos == 0.0 {
                    continue;
                }
                row_head(&mut md, row);
                for m in &per_group {
                    let _ = write!(md, " {} |", cell(row.measure(group, *m)));
                }
                md.push('\n');
            }
        }
        md
    }
}

/// Three significant figures, as a table shows them.
fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measures(flow: f64, ego_vehicles: usize) -> TrafficMeasures {
        let group = |flow: f64, vehicles: usize| GroupMeasures {
            vehicles,
            flow_veh_h: flow,
            mean_speed_m_s: Some(flow / 100.0),
            ..GroupMeasures::default()
        };
        TrafficMeasures {
            window_s: [0.0, 10.0],
            section_edges: vec!["e0".into()],
            section_length_m: 1000.0,
            thresholds: Default::default(),
            egos: group(0.0, ego_vehicles),
            sumo: group(flow, 10),
            all: group(flow, 10 + ego_vehicles),
        }
    }

    fn run(seed: u64, controller: ControllerChoice, share: f64, flow: f64) -> PenetrationRun {
        PenetrationRun {
            seed,
            controller,
            share,
            traffic: Some(measures(flow, (share * 10.0) as usize)),
            error: None,
            wall_s: 1.0,
        }
    }

    #[test]
    fn rows_put_sumos_models_first_and_average_over_the_seeds() {
        let runs = vec![
            run(1, ControllerChoice::CdtApfMpc, 0.5, 3000.0),
            run(0, ControllerChoice::Sumo, 0.0, 4000.0),
            run(0, ControllerChoice::CdtApfMpc, 0.5, 2000.0),
            run(1, ControllerChoice::Sumo, 0.0, 4200.0),
            PenetrationRun {
                traffic: None,
                error: Some("boom".into()),
                ..run(2, ControllerChoice::CdtApfMpc, 0.5, 0.0)
            },
        ];
        let report = PenetrationReport::new(vec![0, 1, 2], 20.0, "s.sumocfg".into(), runs);
        let keys: Vec<(ControllerChoice, f64, usize, usize)> = report
            .rows
            .iter()
            .map(|r| (r.controller, r.share, r.runs, r.failed))
            .collect();
        assert_eq!(
            keys,
            vec![
                (ControllerChoice::Sumo, 0.0, 2, 0),
                (ControllerChoice::CdtApfMpc, 0.5, 3, 1)
            ]
        );
        let flow = report.rows[1]
            .measure(Group::All, TrafficMeasure::FlowVehH)
            .unwrap();
        assert_eq!(flow.n, 2);
        assert!((flow.mean - 2500.0).abs() < 1e-9);
        // sd of {2000, 3000} is 707.1; 1.96 * 707.1 / sqrt(2) = 980.
        assert!((flow.half_width.unwrap() - 980.0).abs() < 0.5);
        let md = report.markdown();
        assert!(md.contains("| SUMO LC2013 | 0 % |"), "{md}");
        assert!(md.contains("| cdt-apf-mpc | 50 % |"), "{md}");
        assert!(md.contains("2500 +- 980"), "{md}");
    }

    #[test]
    fn one_value_has_no_interval_and_none_has_no_mean() {
        assert_eq!(
            MeanInterval::of(&[2.0, f64::NAN]),
            Some(MeanInterval {
                mean: 2.0,
                half_width: None,
                n: 1
            })
        );
        assert_eq!(MeanInterval::of(&[]), None);
        assert_eq!(sig(0.0123456), "0.0123");
        assert_eq!(sig(4321.7), "4322");
    }
}
