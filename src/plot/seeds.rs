//! The figures of a traffic-seed report (`lcsim report`): for each per-lane-change
//! measure, its empirical distribution function per controller, all lane changes of all
//! seeds (one step per lane change, so a reader sees the whole distribution, its tail
//! included, not only the percentiles the Markdown table gives).

use super::{canvas, chart, extent, legend, out_err, PlotError, BLUE, GREEN, ORANGE};
use crate::record::{ControllerChoice, LaneChangeMeasure, SeedReport};
use plotters::prelude::*;

const PURPLE: RGBColor = RGBColor(128, 80, 160);

/// The colour a controller is drawn in, the same in every figure.
pub(super) fn colour(controller: ControllerChoice) -> RGBColor {
    match controller {
        ControllerChoice::CdtApfMpc => BLUE,
        ControllerChoice::ApfMpc => ORANGE,
        ControllerChoice::Sumo => GREEN,
        ControllerChoice::SumoSl2015 => PURPLE,
    }
}

/// The points of the empirical distribution function of `values` as a staircase: for the
/// i-th smallest value v (of n), (v, i/n) then (v, (i+1)/n).
pub fn ecdf_points(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter()
        .enumerate()
        .flat_map(|(i, &x)| [(x, i as f64 / n), (x, (i + 1) as f64 / n)])
        .collect()
}

/// One SVG per measure: (file name, SVG text). Controllers without a value of a measure
/// are left out of its figure (and named in its legend with n = 0).
pub fn seed_report_svgs(report: &SeedReport) -> Result<Vec<(String, String)>, PlotError> {
    let mut out = Vec::new();
    for measure in LaneChangeMeasure::ALL {
        let (stem, label) = measure.names();
        let series: Vec<(ControllerChoice, Vec<f64>)> = report
            .controllers
            .iter()
            .map(|c| (c.controller, report.measure_values(c.controller, measure)))
            .collect();
        let mut buf = String::new();
        {
            let area = canvas(&mut buf, (640, 400));
            area.fill(&WHITE).map_err(out_err)?;
            let x = extent(series.iter().flat_map(|(_, v)| v.iter().copied()), 0.04);
            let caption = format!(
                "{label}: every lane change, seeds {}..={}",
                report.seeds.first().copied().unwrap_or(0),
                report.seeds.last().copied().unwrap_or(0)
            );
            let mut c = chart(
                &area,
                &caption,
                x,
                (0.0, 1.02),
                label,
                "fraction of lane changes",
            )?;
            for (controller, values) in &series {
                let color = colour(*controller);
                let name = format!("{controller} (n = {})", values.len());
                if values.is_empty() {
                    continue;
                }
                c.draw_series(LineSeries::new(ecdf_points(values), color.stroke_width(2)))
                    .map_err(out_err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                    });
            }
            legend(&mut c)?;
            area.present().map_err(out_err)?;
        }
        out.push((format!("{stem}.svg"), buf));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_staircase_climbs_one_step_per_value() {
        let p = ecdf_points(&[3.0, 1.0, f64::NAN, 2.0]);
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], (1.0, 0.0));
        assert_eq!(p[1], (1.0, 1.0 / 3.0));
        assert_eq!(p[5], (3.0, 1.0));
        assert!(p.windows(2).all(|w| w[1].0 >= w[0].0 && w[1].1 >= w[0].1));
    }
}
