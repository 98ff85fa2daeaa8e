//! `lcsim plot`: the paper's figures of a run (and of runs compared) as SVG and PNG files,
//! drawn with `plotters` from a `result.json` ([`crate::record::RunResult`]); a PNG is its
//! SVG rendered by `resvg` with a system font. The same figures as the web page: replay
//! snapshots (with the ego's planned horizon), Fig. 8 (trajectory, vehicles, corridor,
//! planned horizon), Fig. 9 (flags over time and x, speed; several runs side by side), the
//! decision quantities, Fig. 10 (two runs: trajectories, lateral repulsive force, yaw rate).
//!
//! I/O (reads and writes files), so it sits above `record`; it uses only `record` and
//! `params`.

use crate::params::Network;
use crate::record::series::field_value;
use crate::record::{corridor_in_network, plan_in_network, NetworkCorridor, RunResult, TraceStep};
use crate::road::RoadLayout;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

mod penetration;
mod seeds;
pub use penetration::penetration_svgs;
pub use seeds::{ecdf_points, seed_report_svgs};

/// Why the figures could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The result file could not be read or parsed (the user's to fix).
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// Writing or drawing failed.
    #[error("{0}")]
    Output(String),
}

/// One lane of the road as drawn: SUMO's lane shape in the run's frame, or a straight lane.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnLane {
    /// The lane's id.
    pub id: String,
    /// 0 = rightmost.
    pub index: usize,
    /// Width (m).
    pub width: f64,
    /// The centre line's points (m).
    pub shape: Vec<(f64, f64)>,
}

/// A run as `lcsim plot` draws it: the result, the road's lanes (from `road.lanes` when
/// the file has them) and, per step, the constrained Delaunay triangles when the trace
/// holds them (`triangles` or `channel` in a step).
pub struct PlotRun {
    /// The result.
    pub result: RunResult,
    /// The road's lanes, if the file has them.
    pub road: Option<Vec<DrawnLane>>,
    /// Per step, its triangles (empty when the trace has none).
    pub triangles: Vec<Vec<[(f64, f64); 3]>>,
}

fn point(v: &Value) -> Option<(f64, f64)> {
    match v {
        Value::Array(a) if a.len() >= 2 => Some((a[0].as_f64()?, a[1].as_f64()?)),
        Value::Object(o) => Some((o.get("x")?.as_f64()?, o.get("y")?.as_f64()?)),
        _ => None,
    }
}

fn triangles_of(step: &Value) -> Vec<[(f64, f64); 3]> {
    let list = step
        .get("triangles")
        .or_else(|| step.get("channel").map(|c| c.get("triangles").unwrap_or(c)))
        .or_else(|| step.get("corridor").and_then(|c| c.get("triangles")));
    let Some(Value::Array(list)) = list else {
        return Vec::new();
    };
    list.iter()
        .filter_map(|t| {
            let ps: Vec<(f64, f64)> = match t {
                Value::Array(a) => a.iter().filter_map(point).collect(),
                Value::Object(o) => ["a", "b", "c"]
                    .iter()
                    .filter_map(|k| o.get(*k).and_then(point))
                    .collect(),
                _ => Vec::new(),
            };
            (ps.len() == 3).then(|| [ps[0], ps[1], ps[2]])
        })
        .collect()
}

/// The lanes of a result's recorded road (`RunResult::road`), as drawn.
fn road_of(road: Option<&RoadLayout>) -> Option<Vec<DrawnLane>> {
    let lanes = &road?.lanes;
    let out: Vec<DrawnLane> = lanes
        .iter()
        .map(|l| DrawnLane {
            id: l.id.clone(),
            index: l.index,
            width: l.width,
            shape: l.shape.iter().map(|p| (p[0], p[1])).collect(),
        })
        .collect();
    (!out.is_empty()).then_some(out)
}

impl PlotRun {
    /// Parse a `result.json`.
    pub fn from_json(text: &str) -> Result<PlotRun, String> {
        let value: Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let triangles = value
            .get("trace")
            .and_then(Value::as_array)
            .map(|steps| steps.iter().map(triangles_of).collect())
            .unwrap_or_default();
        let result: RunResult = serde_json::from_value(value).map_err(|e| e.to_string())?;
        let road = road_of(result.road.as_ref());
        Ok(PlotRun {
            result,
            road,
            triangles,
        })
    }

    /// Read and parse a `result.json`.
    pub fn load(path: &Path) -> Result<PlotRun, PlotError> {
        let input = |message: String| PlotError::Input {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| input(e.to_string()))?;
        let run = Self::from_json(&text).map_err(input)?;
        if run.result.trace.is_empty() {
            return Err(input("the trace is empty".into()));
        }
        Ok(run)
    }

    /// The road's lanes: `road.lanes` when the file has them, otherwise the straight
    /// lanes of the scenario's network (lane 0 centred on y = 0), spanning `x`.
    pub fn lanes(&self, x: (f64, f64)) -> Vec<DrawnLane> {
        if let Some(road) = &self.road {
            return road.clone();
        }
        let network = if self.result.scenario.contains("three-lane") {
            Network::ThreeLane
        } else {
            Network::TwoLane
        };
        let seen = self
            .result
            .trace
            .iter()
            .flat_map(|s| s.others.iter().map(|o| o.lane).chain([s.ego.lane]))
            .max()
            .unwrap_or(0);
        let w = network.lane_width();
        (0..network.lane_count().max(seen + 1))
            .map(|i| DrawnLane {
                id: format!("lane_{i}"),
                index: i,
                width: w,
                shape: vec![(x.0, i as f64 * w), (x.1, i as f64 * w)],
            })
            .collect()
    }

    /// The instants the snapshots show: start, intention, lane departure, lane change
    /// done (or the end), as step indices.
    pub fn instants(&self) -> Vec<usize> {
        let trace = &self.result.trace;
        let s = &self.result.summary;
        let at = |t: Option<f64>| {
            t.map(|t| {
                trace
                    .partition_point(|st| st.t < t - 1e-9)
                    .min(trace.len() - 1)
            })
        };
        let mut out = vec![0];
        out.extend(at(s.t_intention));
        out.extend(at(s.t_lane_departure));
        out.push(at(s.t_lane_change_done).unwrap_or(trace.len() - 1));
        out.dedup();
        out
    }
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The SVG drawing area of a figure of `size` pixels, drawn into `buf`.
fn canvas(
    buf: &mut String,
    size: (u32, u32),
) -> DrawingArea<SVGBackend<'_>, plotters::coord::Shift> {
    SVGBackend::with_string(buf, size).into_drawing_area()
}

fn out_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Output(e.to_string())
}

const BLUE: RGBColor = RGBColor(31, 95, 191);
const ORANGE: RGBColor = RGBColor(210, 85, 58);
const GREEN: RGBColor = RGBColor(46, 139, 87);
const GREY: RGBColor = RGBColor(138, 148, 166);
const EGO: RGBColor = RGBColor(232, 84, 47);
const ROAD: RGBColor = RGBColor(201, 206, 214);
const PLAN: RGBColor = RGBColor(142, 68, 173);

fn extent(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        lo -= 0.5;
        hi += 0.5;
    }
    let p = (hi - lo) * pad;
    (lo - p, hi + p)
}

fn chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, 'b>, PlotError> {
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(48)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(out_err)?;
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(out_err)?;
    Ok(c)
}

/// A named line through the points, broken where a sample is missing (`None`), with one
/// legend entry.
fn line(
    c: &mut Chart<'_, '_>,
    name: &str,
    points: Vec<Option<(f64, f64)>>,
    color: RGBColor,
) -> Result<(), PlotError> {
    let segments: Vec<Vec<(f64, f64)>> = points
        .split(Option::is_none)
        .map(|s| s.iter().flatten().copied().collect::<Vec<_>>())
        .filter(|s| !s.is_empty())
        .collect();
    for (k, seg) in segments.into_iter().enumerate() {
        let drawn = c
            .draw_series(LineSeries::new(seg, color.stroke_width(2)))
            .map_err(out_err)?;
        if k == 0 {
            drawn.label(name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
        }
    }
    Ok(())
}

fn legend<'a, 'b: 'a>(c: &mut Chart<'a, 'b>) -> Result<(), PlotError> {
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(out_err)
}

/// (x, y) of every step; `None` where the step lacks either.
fn pairs(trace: &[TraceStep], x: &str, y: &str) -> Vec<Option<(f64, f64)>> {
    trace
        .iter()
        .map(|s| Some((field_value(s, x)?, field_value(s, y)?)))
        .collect()
}

fn corners(x: f64, y: f64, psi: f64, length: f64, width: f64) -> Vec<(f64, f64)> {
    let (s, c) = psi.sin_cos();
    [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
        .iter()
        .map(|(a, b)| {
            let (dx, dy) = (a * length / 2.0, b * width / 2.0);
            (x + dx * c - dy * s, y + dx * s + dy * c)
        })
        .collect()
}

fn lane_y_range(lanes: &[DrawnLane]) -> (f64, f64) {
    let lo = lanes
        .iter()
        .flat_map(|l| l.shape.iter().map(move |p| p.1 - l.width / 2.0))
        .fold(f64::INFINITY, f64::min);
    let hi = lanes
        .iter()
        .flat_map(|l| l.shape.iter().map(move |p| p.1 + l.width / 2.0))
        .fold(f64::NEG_INFINITY, f64::max);
    (lo - 0.5, hi + 0.5)
}

/// The corridor of `step` where the road and the vehicles are drawn: converted with the
/// run's recorded road, or (a result without one) the road frame taken as its own, as on
/// the built-in straight roads (s = x, d = y).
pub fn drawn_corridor(run: &PlotRun, step: &TraceStep) -> Option<NetworkCorridor> {
    let c = step.corridor.as_ref()?;
    Some(match &run.result.road {
        Some(road) => corridor_in_network(c, road),
        None => {
            let side = |b: &[f64]| c.x.iter().zip(b).map(|(&s, &d)| [s, d]).collect();
            NetworkCorridor {
                lower: side(&c.lower),
                upper: side(&c.upper),
            }
        }
    })
}

/// The ego's planned horizon at `step` where the road and the vehicles are drawn (as
/// [`drawn_corridor`]: through the run's recorded road, else the road frame as its own).
pub fn drawn_plan(run: &PlotRun, step: &TraceStep) -> Vec<(f64, f64)> {
    let plan = match &run.result.road {
        Some(road) => plan_in_network(&step.plan, road),
        None => step.plan.clone(),
    };
    plan.into_iter().map(|p| (p[0], p[1])).collect()
}

/// The road, the corridor and triangles of `step`, every vehicle at `step` and the ego's
/// planned horizon.
fn scene(
    c: &mut Chart<'_, '_>,
    run: &PlotRun,
    lanes: &[DrawnLane],
    step: &TraceStep,
    triangles: &[[(f64, f64); 3]],
    px_per_m_y: f64,
) -> Result<(), PlotError> {
    for l in lanes {
        let w = (l.width * px_per_m_y - 1.0).max(1.0) as u32;
        c.draw_series(std::iter::once(PathElement::new(
            l.shape.clone(),
            ROAD.stroke_width(w),
        )))
        .map_err(out_err)?;
    }
    for t in triangles {
        c.draw_series(std::iter::once(Polygon::new(
            t.to_vec(),
            RGBColor(108, 123, 209).mix(0.15),
        )))
        .map_err(out_err)?;
    }
    if let Some(NetworkCorridor { lower, upper }) = drawn_corridor(run, step) {
        let xy = |p: &[f64; 2]| (p[0], p[1]);
        let mut area: Vec<(f64, f64)> = upper.iter().map(xy).collect();
        area.extend(lower.iter().rev().map(xy));
        c.draw_series(std::iter::once(Polygon::new(area, GREEN.mix(0.18))))
            .map_err(out_err)?;
        line(
            c,
            "corridor boundary",
            upper.iter().map(|p| Some(xy(p))).collect(),
            GREEN,
        )?;
        c.draw_series(LineSeries::new(lower.iter().map(xy), GREEN.stroke_width(2)))
            .map_err(out_err)?;
    }
    for o in &step.others {
        c.draw_series(std::iter::once(Polygon::new(
            corners(o.x, o.y, o.psi, o.length, o.width),
            GREY.filled(),
        )))
        .map_err(out_err)?;
    }
    let e = &step.ego;
    c.draw_series(std::iter::once(Polygon::new(
        corners(e.state.x, e.state.y, e.state.psi, e.length, e.width),
        EGO.filled(),
    )))
    .map_err(out_err)?;
    let plan = drawn_plan(run, step);
    if plan.len() > 1 {
        line(
            c,
            "planned horizon",
            plan.into_iter().map(Some).collect(),
            PLAN,
        )?;
    }
    Ok(())
}

const WIDTH: u32 = 1000;

/// Replay snapshots at [`PlotRun::instants`]: the road, the vehicles, the corridor, the
/// ego's planned horizon.
pub fn replay_svg(run: &PlotRun, buf: &mut String) -> Result<(), PlotError> {
    let trace = &run.result.trace;
    let instants = run.instants();
    let panel_h = 190;
    let root = canvas(buf, (WIDTH, panel_h * instants.len() as u32));
    root.fill(&WHITE).map_err(out_err)?;
    for (area, &i) in root.split_evenly((instants.len(), 1)).iter().zip(&instants) {
        let step = &trace[i];
        let lanes = run.lanes((step.ego.state.x - 200.0, step.ego.state.x + 400.0));
        let y = lane_y_range(&lanes);
        // Equal scales on both axes: the window follows the ego.
        let (plot_w, plot_h) = ((WIDTH - 70) as f64, (panel_h - 70) as f64);
        let span = plot_w / plot_h * (y.1 - y.0);
        let x0 = step.ego.state.x - 0.3 * span;
        let mut c = chart(
            area,
            &format!("Replay at t = {:.2} s", step.t),
            (x0, x0 + span),
            y,
            "x (m)",
            "y (m)",
        )?;
        let tri = run.triangles.get(i).map(Vec::as_slice).unwrap_or(&[]);
        scene(&mut c, run, &lanes, step, tri, plot_h / (y.1 - y.0))?;
    }
    root.present().map_err(out_err)
}

/// Fig. 8: the road over the whole run, the ego's trajectory (one point per step), the
/// vehicles, the corridor and its boundary (and the triangles when the trace has them) and
/// the ego's planned horizon at step `at`.
pub fn fig8_svg(run: &PlotRun, at: usize, buf: &mut String) -> Result<(), PlotError> {
    let trace = &run.result.trace;
    let step = &trace[at.min(trace.len() - 1)];
    let traj = pairs(trace, "x", "y");
    let x = extent(
        traj.iter()
            .flatten()
            .map(|p| p.0)
            .chain(step.others.iter().map(|o| o.x)),
        0.03,
    );
    let lanes = run.lanes(x);
    let y = lane_y_range(&lanes);
    let h = 320;
    let root = canvas(buf, (WIDTH, h));
    root.fill(&WHITE).map_err(out_err)?;
    let mut c = chart(
        &root,
        &format!(
            "Fig. 8: trajectory, vehicles and the safe corridor at t = {:.2} s",
            step.t
        ),
        x,
        y,
        "x (m)",
        "y (m)",
    )?;
    let tri = run.triangles.get(at).map(Vec::as_slice).unwrap_or(&[]);
    scene(
        &mut c,
        run,
        &lanes,
        step,
        tri,
        (h - 80) as f64 / (y.1 - y.0),
    )?;
    line(&mut c, "ego trajectory", traj, BLUE)?;
    legend(&mut c)?;
    root.present().map_err(out_err)
}

/// Fig. 9: LC_intention, LC_safety and LK_safety over time and over x (each flag offset
/// by its row), and the ego's speed against the target speed (the preceding car's: the
/// trace has no separate target).
pub fn fig9_svg(run: &PlotRun, buf: &mut String) -> Result<(), PlotError> {
    let root = canvas(buf, (WIDTH, 3 * 260));
    root.fill(&WHITE).map_err(out_err)?;
    let areas = root.split_evenly((3, 1));
    fig9_panels(&[run], 0, &areas, "Fig. 9: ", true)?;
    root.present().map_err(out_err)
}

/// Fig. 9 of several runs side by side, one column per run ordered by rho_e (the fixed
/// value, else the estimated one), on shared axes: the flags over t, over x, the speed.
pub fn fig9_levels_svg(runs: &[&PlotRun], buf: &mut String) -> Result<(), PlotError> {
    let mut runs = runs.to_vec();
    runs.sort_by(|a, b| {
        rho_of(a)
            .unwrap_or(f64::INFINITY)
            .total_cmp(&rho_of(b).unwrap_or(f64::INFINITY))
    });
    let col_w = 520;
    let root = canvas(buf, (col_w * runs.len() as u32, 3 * 240 + 30));
    root.fill(&WHITE).map_err(out_err)?;
    let (title, body) = root.split_vertically(30);
    title
        .titled(
            "Fig. 9 side by side: LK_safety (0), LC_safety (1), LC_intention (2); speed",
            ("sans-serif", 16),
        )
        .map_err(out_err)?;
    let columns = body.split_evenly((1, runs.len()));
    let cells: Vec<_> = columns.iter().map(|c| c.split_evenly((3, 1))).collect();
    for (k, run) in runs.iter().enumerate() {
        let rho = rho_of(run).map_or("-".to_string(), |r| format!("{r:.2}"));
        let how = if run.result.fixed_rho_e.is_some() {
            "fixed"
        } else {
            "estimated"
        };
        let label = format!("rho_e {rho} ({how}), {}: ", run.result.controller);
        fig9_panels(&runs, k, &cells[k], &label, false)?;
    }
    root.present().map_err(out_err)
}

/// A run's rho_e: fixed, else estimated.
fn rho_of(run: &PlotRun) -> Option<f64> {
    run.result.fixed_rho_e.or(run.result.summary.rho_e)
}

/// Fig. 9's three panels (flags over t, over x, speed) of `runs[k]` in `areas`, on axes
/// shared by all `runs`; `wide`: the single figure's long captions.
fn fig9_panels(
    runs: &[&PlotRun],
    k: usize,
    areas: &[DrawingArea<SVGBackend<'_>, plotters::coord::Shift>],
    caption: &str,
    wide: bool,
) -> Result<(), PlotError> {
    let trace = &runs[k].result.trace;
    let all = |name: &'static str| {
        runs.iter().flat_map(move |r| {
            r.result
                .trace
                .iter()
                .filter_map(move |s| field_value(s, name))
        })
    };
    for (area, (axis, desc)) in areas.iter().zip([("t", "t (s)"), ("x", "x (m)")]) {
        let xr = extent(all(axis), 0.0);
        let title = if wide {
            format!("{caption}LK_safety (0), LC_safety (1), LC_intention (2) over {axis}")
        } else {
            format!("{caption}flags over {axis}")
        };
        let mut c = chart(area, &title, xr, (-0.2, 3.4), desc, "flag + row")?;
        for (row, (name, color)) in [
            ("lk_safety", GREEN),
            ("lc_safety", ORANGE),
            ("lc_intention", BLUE),
        ]
        .into_iter()
        .enumerate()
        {
            let pts = pairs(trace, axis, name)
                .into_iter()
                .map(|p| p.map(|(a, f)| (a, row as f64 + 0.8 * f)))
                .collect();
            line(&mut c, name, pts, color)?;
        }
        legend(&mut c)?;
    }
    let speed = pairs(trace, "t", "vx");
    let target = pairs(trace, "t", "v_preceding");
    let title = if wide {
        format!("{caption}the ego's speed against the target speed (the preceding car's)")
    } else {
        format!("{caption}speed")
    };
    let mut c = chart(
        &areas[2],
        &title,
        extent(all("t"), 0.0),
        extent(all("vx").chain(all("v_preceding")), 0.05),
        "t (s)",
        "m/s",
    )?;
    line(&mut c, "ego v_x", speed, BLUE)?;
    line(&mut c, "target (preceding car)", target, ORANGE)?;
    legend(&mut c)?;
    Ok(())
}

/// One panel of the decision figure: caption, unit, and the series (name, colour).
type Panel = (
    &'static str,
    &'static str,
    &'static [(&'static str, RGBColor)],
);

/// The decision quantities: U against U_B and U_C; G_l and G_f against the real gaps;
/// P(LC).
pub fn decision_svg(run: &PlotRun, buf: &mut String) -> Result<(), PlotError> {
    let trace = &run.result.trace;
    let root = canvas(buf, (WIDTH, 3 * 250));
    root.fill(&WHITE).map_err(out_err)?;
    let areas = root.split_evenly((3, 1));
    let t = extent(trace.iter().map(|s| s.t), 0.0);
    let panels: [Panel; 3] = [
        (
            "U (Eq. 3) against U_B (Eq. 4) and U_C (Eq. 5)",
            "U",
            &[("u", BLUE), ("u_b", ORANGE), ("u_c", GREEN)],
        ),
        (
            "Critical gaps G_l, G_f (Eq. 6) against the real lead and lag gaps",
            "m",
            &[
                ("g_l", BLUE),
                ("gap_lead", RGBColor(120, 160, 230)),
                ("g_f", ORANGE),
                ("gap_lag", RGBColor(235, 160, 140)),
            ],
        ),
        ("P(LC) (Eq. 7)", "P(LC)", &[("p_lc", BLUE)]),
    ];
    for (area, (caption, unit, names)) in areas.iter().zip(panels) {
        let all: Vec<Vec<Option<(f64, f64)>>> =
            names.iter().map(|(n, _)| pairs(trace, "t", n)).collect();
        let y = if unit == "P(LC)" {
            (0.0, 1.05)
        } else {
            extent(all.iter().flatten().flatten().map(|p| p.1), 0.05)
        };
        let mut c = chart(area, caption, t, y, "t (s)", unit)?;
        for ((name, color), pts) in names.iter().zip(all) {
            line(&mut c, name, pts, *color)?;
        }
        legend(&mut c)?;
    }
    root.present().map_err(out_err)
}

/// Fig. 10: two runs' trajectories y(x), the lateral repulsive force at the ego along
/// the path (`force_y` = -dP^r/dy of Eq. (10), road frame, positive to the left, against
/// x; broken where a step has no field) and yaw rates r(t).
pub fn fig10_svg(a: &PlotRun, b: &PlotRun, buf: &mut String) -> Result<(), PlotError> {
    let root = canvas(buf, (WIDTH, 3 * 280));
    root.fill(&WHITE).map_err(out_err)?;
    let areas = root.split_evenly((3, 1));
    let label =
        |r: &PlotRun, tag: &str| format!("{tag}: {} ({})", r.result.controller, r.result.scenario);
    for (area, (x, y, caption, xd, yd)) in areas.iter().zip([
        ("x", "y", "Fig. 10: trajectories y(x)", "x (m)", "y (m)"),
        (
            "x",
            "force_y",
            "Fig. 10: lateral repulsive force F_y = -dP^r/dy (Eq. 10) at the ego along x",
            "x (m)",
            "F_y (1/m)",
        ),
        ("t", "r", "Fig. 10: yaw rate r(t)", "t (s)", "r (rad/s)"),
    ]) {
        let pa = pairs(&a.result.trace, x, y);
        let pb = pairs(&b.result.trace, x, y);
        let mut c = chart(
            area,
            caption,
            extent(pa.iter().chain(&pb).flatten().map(|p| p.0), 0.0),
            extent(pa.iter().chain(&pb).flatten().map(|p| p.1), 0.08),
            xd,
            yd,
        )?;
        line(&mut c, &label(a, "A"), pa, BLUE)?;
        line(&mut c, &label(b, "B"), pb, ORANGE)?;
        legend(&mut c)?;
    }
    root.present().map_err(out_err)
}

/// What `lcsim plot` writes of each figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ImageFormat {
    /// SVG only.
    #[default]
    Svg,
    /// PNG only (the SVG rendered at [`PNG_SCALE`] times its size).
    Png,
    /// Both.
    Both,
}

/// PNG pixels per SVG pixel: 2000 px wide figures, sharp enough for a paper or a CI page.
pub const PNG_SCALE: f32 = 2.0;

/// The fonts a PNG's text is drawn with: the system's (fontconfig's directories), with
/// DejaVu Sans (Debian: `fonts-dejavu-core`) first for plotters' `sans-serif`. An error
/// when no sans-serif face is found, rather than a PNG without its text.
pub fn png_fonts() -> Result<std::sync::Arc<resvg::usvg::fontdb::Database>, PlotError> {
    use resvg::usvg::fontdb::{Database, Family, Query};
    let mut db = Database::new();
    db.load_system_fonts();
    db.set_sans_serif_family("DejaVu Sans");
    let query = Query {
        families: &[Family::SansSerif],
        ..Query::default()
    };
    if db.query(&query).is_none() {
        // Not DejaVu: any face will do.
        let any = db
            .faces()
            .next()
            .map(|f| f.families.first().map(|n| n.0.clone()));
        match any.flatten() {
            Some(family) => db.set_sans_serif_family(family),
            None => {
                return Err(PlotError::Output(
                    "PNG output needs a font and none was found (on Debian: apt-get install \
                     fonts-dejavu-core); SVG output does not"
                        .into(),
                ))
            }
        }
    }
    Ok(std::sync::Arc::new(db))
}

/// `svg` rendered as PNG at [`PNG_SCALE`], on white, its text in `fonts`.
pub fn svg_to_png(
    svg: &str,
    fonts: &std::sync::Arc<resvg::usvg::fontdb::Database>,
) -> Result<Vec<u8>, PlotError> {
    use resvg::{tiny_skia, usvg};
    let options = usvg::Options {
        fontdb: fonts.clone(),
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &options).map_err(out_err)?;
    let size = tree.size();
    let (w, h) = (
        (size.width() * PNG_SCALE).ceil() as u32,
        (size.height() * PNG_SCALE).ceil() as u32,
    );
    let mut pixmap = tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| PlotError::Output(format!("cannot make a {w}x{h} image")))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(PNG_SCALE, PNG_SCALE),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(out_err)
}

/// Every figure of `run` into `out`, in `format`; returns the files. With `compare`:
/// Fig. 10 of `run` against the first of them, and `fig9-levels` (Fig. 9 of `run` and
/// every one of them side by side, by rho_e).
pub fn write_figures(
    run: &PlotRun,
    compare: &[PlotRun],
    out: &Path,
    format: ImageFormat,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out)
        .map_err(|e| PlotError::Output(format!("cannot create {}: {e}", out.display())))?;
    let fonts = match format {
        ImageFormat::Svg => None,
        ImageFormat::Png | ImageFormat::Both => Some(png_fonts()?),
    };
    let mut written = Vec::new();
    let mut save = |name: &str, svg: String| -> Result<(), PlotError> {
        let mut write = |ext: &str, bytes: &[u8]| {
            let path = out.join(format!("{name}.{ext}"));
            std::fs::write(&path, bytes)
                .map_err(|e| PlotError::Output(format!("cannot write {}: {e}", path.display())))?;
            written.push(path);
            Ok::<(), PlotError>(())
        };
        if format != ImageFormat::Png {
            write("svg", svg.as_bytes())?;
        }
        if let Some(fonts) = &fonts {
            write("png", &svg_to_png(&svg, fonts)?)?;
        }
        Ok(())
    };
    let draw = |f: &dyn Fn(&mut String) -> Result<(), PlotError>| {
        let mut buf = String::new();
        f(&mut buf).map(|()| buf)
    };
    save("replay", draw(&|b| replay_svg(run, b))?)?;
    // Fig. 8 at the intention (the paper's instant), else mid-run.
    let at = run
        .instants()
        .get(1)
        .copied()
        .unwrap_or(run.result.trace.len() / 2);
    save("fig8", draw(&|b| fig8_svg(run, at, b))?)?;
    save("fig9", draw(&|b| fig9_svg(run, b))?)?;
    save("decision", draw(&|b| decision_svg(run, b))?)?;
    if let Some(other) = compare.first() {
        save("fig10", draw(&|b| fig10_svg(run, other, b))?)?;
        let all: Vec<&PlotRun> = std::iter::once(run).chain(compare).collect();
        save("fig9-levels", draw(&|b| fig9_levels_svg(&all, b))?)?;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_lanes_and_triangles_are_read_when_the_file_has_them() {
        let mut layout = RoadLayout::straight(3.2, 2, 0.0, 100.0);
        let lane = |id: &str, index, shape: Vec<[f64; 2]>| crate::road::LaneShape {
            id: id.into(),
            index,
            width: 3.2,
            shape,
        };
        layout.lanes = vec![
            lane("e_0", 0, vec![[0.0, 0.0], [50.0, 1.0], [100.0, 4.0]]),
            lane("e_1", 1, vec![[0.0, 3.2], [100.0, 7.2]]),
        ];
        let road = road_of(Some(&layout)).unwrap();
        assert_eq!(road.len(), 2);
        assert_eq!(road[0].shape, vec![(0.0, 0.0), (50.0, 1.0), (100.0, 4.0)]);
        assert_eq!(road[1].width, 3.2);
        assert_eq!(road_of(None), None);

        let step = serde_json::json!({"triangles": [
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            [{"x": 1.0, "y": 1.0}, {"x": 2.0, "y": 1.0}, {"x": 1.0, "y": 2.0}],
            [[0.0, 0.0], [1.0, 0.0]]
        ]});
        let t = triangles_of(&step);
        assert_eq!(t.len(), 2, "the malformed one is left out");
        assert_eq!(t[1][2], (1.0, 2.0));
        let channel = serde_json::json!({"channel": {"triangles": [
            {"a": [0.0, 0.0], "b": [1.0, 0.0], "c": [0.0, 1.0]}
        ]}});
        assert_eq!(
            triangles_of(&channel),
            vec![[(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]]
        );
        assert!(triangles_of(&serde_json::json!({"corridor": null})).is_empty());
    }

    #[test]
    fn straight_lanes_follow_the_scenario() {
        let text = |scenario: &str| {
            serde_json::json!({
                "lcsim_version": "0", "scenario": scenario, "controller": "cdt-apf-mpc",
                "world": "kinematic", "seed": 0, "fixed_rho_e": null, "sumo_version": null,
                "end": "duration", "params": crate::params::Params::default(),
                "summary": crate::record::summarise(&[]), "trace": []
            })
            .to_string()
        };
        let two = PlotRun::from_json(&text("paper-medium")).unwrap();
        let lanes = two.lanes((0.0, 10.0));
        assert_eq!(lanes.len(), 2);
        assert_eq!(lanes[1].shape, vec![(0.0, 3.5), (10.0, 3.5)]);
        let three = PlotRun::from_json(&text("paper-medium@three-lane")).unwrap();
        assert_eq!(three.lanes((0.0, 10.0)).len(), 3);
        assert!(PlotRun::from_json("{").is_err());
    }
}
