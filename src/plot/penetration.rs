//! The figures of a penetration study (`lcsim report --penetration`): each traffic
//! measure against the share of lcsim-driven vehicles, the mean over the seeds with its
//! 95 % interval as a bar, SUMO's own models (nobody driven by lcsim) as level lines, so a
//! reader sees at a glance whether a share moves a measure beyond the seeds' spread.

use super::seeds::colour;
use super::{canvas, chart, extent, legend, out_err, PlotError};
use crate::record::penetration::{Group, MeanInterval, PenetrationReport, TrafficMeasure};
use crate::record::ControllerChoice;
use plotters::prelude::*;

/// One SVG per measure: (file name, SVG text).
pub fn penetration_svgs(report: &PenetrationReport) -> Result<Vec<(String, String)>, PlotError> {
    let mut out = Vec::new();
    let lcsim: Vec<ControllerChoice> = {
        let mut c: Vec<ControllerChoice> = report
            .rows
            .iter()
            .map(|r| r.controller)
            .filter(|c| !c.is_sumo())
            .collect();
        c.dedup();
        c
    };
    for measure in TrafficMeasure::ALL {
        let (stem, label) = measure.names();
        let groups: &[Group] = if measure.per_group() {
            &[Group::All, Group::Egos, Group::Sumo]
        } else {
            &[Group::All]
        };
        let spans = |m: Option<MeanInterval>| {
            m.map(|m| {
                let h = m.half_width.unwrap_or(0.0);
                [m.mean - h, m.mean + h]
            })
        };
        let y = extent(
            report
                .rows
                .iter()
                .flat_map(|r| groups.iter().filter_map(|g| spans(r.measure(*g, measure))))
                .flatten(),
            0.08,
        );
        let mut buf = String::new();
        {
            let area = canvas(&mut buf, (640, 400));
            area.fill(&WHITE).map_err(out_err)?;
            let caption = format!(
                "{label} against the share lcsim drives, {} seeds",
                report.seeds.len()
            );
            let mut c = chart(
                &area,
                &caption,
                (-0.03, 1.03),
                y,
                "share of vehicles driven by lcsim",
                label,
            )?;
            // SUMO's models: level lines across the figure.
            for row in report.rows.iter().filter(|r| r.controller.is_sumo()) {
                let Some(m) = row.measure(Group::All, measure) else {
                    continue;
                };
                let color = colour(row.controller);
                let style = color.stroke_width(1);
                c.draw_series(DashedLineSeries::new(
                    [(-0.03, m.mean), (1.03, m.mean)],
                    6,
                    4,
                    style,
                ))
                .map_err(out_err)?
                .label(format!(
                    "{}, every vehicle",
                    PenetrationReport::row_label(row)
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
            }
            for controller in &lcsim {
                let color = colour(*controller);
                for group in groups {
                    let points: Vec<(f64, MeanInterval)> = report
                        .rows
                        .iter()
                        .filter(|r| r.controller == *controller)
                        .filter_map(|r| r.measure(*group, measure).map(|m| (r.share, m)))
                        .collect();
                    if points.is_empty() {
                        continue;
                    }
                    let (width, name) = match group {
                        Group::All => (2, format!("{controller}: every vehicle")),
                        Group::Egos => (1, format!("{controller}: its egos")),
                        Group::Sumo => (1, format!("{controller}: SUMO's vehicles")),
                    };
                    let shade = match group {
                        Group::All => color.mix(1.0),
                        Group::Egos => color.mix(0.75),
                        Group::Sumo => color.mix(0.45),
                    };
                    let style = shade.stroke_width(width);
                    let line = points.iter().map(|(s, m)| (*s, m.mean));
                    let drawn = match group {
                        Group::Sumo => c
                            .draw_series(DashedLineSeries::new(line, 3, 3, style))
                            .map_err(out_err)?,
                        _ => c
                            .draw_series(LineSeries::new(line, style))
                            .map_err(out_err)?,
                    };
                    drawn
                        .label(name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
                    // The 95 % interval: a bar with caps 0.012 of the share axis wide.
                    c.draw_series(points.iter().filter_map(|(s, m)| {
                        let h = m.half_width?;
                        let (lo, hi) = (m.mean - h, m.mean + h);
                        Some(PathElement::new(
                            vec![
                                (s - 0.012, lo),
                                (s + 0.012, lo),
                                (*s, lo),
                                (*s, hi),
                                (s - 0.012, hi),
                                (s + 0.012, hi),
                            ],
                            style,
                        ))
                    }))
                    .map_err(out_err)?;
                    c.draw_series(
                        points
                            .iter()
                            .map(|(s, m)| Circle::new((*s, m.mean), 3, style.filled())),
                    )
                    .map_err(out_err)?;
                }
            }
            legend(&mut c)?;
            area.present().map_err(out_err)?;
        }
        out.push((format!("penetration-{stem}.svg"), buf));
    }
    Ok(out)
}
