//! The figures, in the style of the paper's, each written as SVG and PNG:
//!
//! * [`errors`] (Figure 3b, c): components and norm of the tool position error `p̃_w^e`, and the
//!   components of the orientation error `ẽ` (11), over time;
//! * [`positions`] (Figures 3a, 5, 7): the tool position against the reference over time, and
//!   the wrist height with the height band;
//! * [`paths_xy`] (Figure 4): the xy-paths of the tool in every scenario, the reference, the
//!   spheres and their safety circles;
//! * [`scenario_xy`]: the same for one scenario, with the wrist path and, for moving spheres,
//!   where they are at the end;
//! * [`solve_times`]: a histogram of the OCP solve times per scenario;
//! * [`comparison`]: the tracking errors of the decomposed and both full controllers, one row
//!   per compared scenario.
//!
//! Text is drawn with the DejaVu Sans font embedded in the binary (`dejavu` crate, through
//! plotters' `ab_glyph` backend), so no system font library is needed.

use crate::Evaluation;
use crate::comparison::Comparison;
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Size of the time-series figures, pixels.
const WIDE: (u32, u32) = (1000, 720);
/// Size of the xy figures, pixels.
const SQUARE: (u32, u32) = (820, 820);
/// The safety widening is drawn in this colour (the paper's orange).
const ORANGE: RGBColor = RGBColor(230, 130, 0);
/// The obstacles (the paper's green).
const GREEN_OBSTACLE: RGBColor = RGBColor(40, 160, 60);
/// One colour per scenario.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(200, 160, 0),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
/// Colours of the x, y, z components.
const XYZ: [RGBColor; 3] = [RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(31, 119, 180)];

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The font is valid TTF data compiled into the binary; a failure here is a build defect.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Colour of the `i`-th scenario.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

type Drawn<DB> = std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws one figure into `<dir>/<stem>.svg` and `<dir>/<stem>.png`; returns both paths.
macro_rules! render {
    ($dir:expr, $stem:expr, $size:expr, $draw:ident ( $($arg:expr),* )) => {{
        register_font();
        let svg = $dir.join(format!("{}.svg", $stem));
        let png = $dir.join(format!("{}.png", $stem));
        {
            let root = SVGBackend::new(&svg, $size).into_drawing_area();
            $draw(&root, $($arg),*).and_then(|_| root.present()).map_err(|e| write_error(&svg, e))?;
        }
        {
            let root = BitMapBackend::new(&png, $size).into_drawing_area();
            $draw(&root, $($arg),*).and_then(|_| root.present()).map_err(|e| write_error(&png, e))?;
        }
        Ok(vec![svg, png])
    }};
}

fn write_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Range of `values` with a margin, never empty.
fn range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.08).max(1e-9).max(hi.abs().max(lo.abs()) * 1e-3);
    (lo - pad)..(hi + pad)
}

/// The frame of a chart: caption font size, margin, and the sizes of the x and y label areas,
/// pixels.
struct Frame(u32, u32, u32, u32);

/// A time series filling its figure.
const TIME: Frame = Frame(20, 12, 36, 64);
/// An xy-plane figure.
const PLANE: Frame = Frame(20, 12, 40, 64);
/// One panel of a multi-panel figure.
const PANEL: Frame = Frame(16, 10, 32, 64);
/// One histogram panel.
const HISTOGRAM: Frame = Frame(16, 8, 30, 50);

/// A chart on `area` with `caption` over `x` × `y`, in `frame`.
fn framed<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: impl AsRef<str>,
    Frame(font, margin, x_area, y_area): Frame,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> std::result::Result<XyChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    ChartBuilder::on(area)
        .caption(caption.as_ref(), ("sans-serif", font))
        .margin(margin)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x, y)
}

/// The legend's sample of a line, `length` pixels long.
fn line_sample(color: RGBColor, width: u32, length: i32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + length, y)], color.stroke_width(width))
}

/// The legend at `position`, on a translucent white box.
fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut XyChart<'a, DB>, position: SeriesLabelPosition) -> Drawn<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// Figure 3 b, c: tool position error (mm) and orientation error of `e`.
///
/// # Errors
/// [`Error::Write`].
pub fn errors(dir: &Path, e: &Evaluation) -> Result<Vec<PathBuf>> {
    render!(dir, format!("{}-errors", e.scenario.name), WIDE, draw_errors(e))
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, e: &Evaluation) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(WIDE.1 / 2);
    let rows = &e.trace.rows;
    let t_end = e.scenario.end_time;
    let position = |k: usize| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| {
                (
                    r.t,
                    if k < 3 {
                        r.position_error[k]
                    } else {
                        r.position_error.norm()
                    } * 1e3,
                )
            })
            .collect()
    };
    let y = range((0..4).flat_map(|k| position(k).into_iter().map(|p| p.1)));
    let mut chart = framed(
        &top,
        format!("{}: tool position error p_des − p (Fig. 3b)", e.scenario.title),
        TIME,
        0.0..t_end,
        y,
    )?;
    chart.configure_mesh().x_desc("t (s)").y_desc("mm").draw()?;
    for (k, (name, c)) in [("x", XYZ[0]), ("y", XYZ[1]), ("z", XYZ[2]), ("norm", BLACK)]
        .into_iter()
        .enumerate()
    {
        chart
            .draw_series(LineSeries::new(position(k), c.stroke_width(2)))?
            .label(name)
            .legend(line_sample(c, 2, 20));
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;

    let orientation = |k: usize| -> Vec<(f64, f64)> { rows.iter().map(|r| (r.t, r.orientation_error[k])).collect() };
    let y = range((0..3).flat_map(|k| orientation(k).into_iter().map(|p| p.1)));
    let mut chart = framed(&bottom, "orientation error e, eq. (11) (Fig. 3c)", TIME, 0.0..t_end, y)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("e")
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .draw()?;
    for (k, name) in ["x", "y", "z"].into_iter().enumerate() {
        let c = XYZ[k];
        chart
            .draw_series(LineSeries::new(orientation(k), c.stroke_width(2)))?
            .label(name)
            .legend(line_sample(c, 2, 20));
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(())
}

/// Figures 3a, 5, 7: tool position against the reference, and the wrist height with the band.
///
/// # Errors
/// [`Error::Write`].
pub fn positions(dir: &Path, e: &Evaluation) -> Result<Vec<PathBuf>> {
    render!(dir, format!("{}-positions", e.scenario.name), WIDE, draw_positions(e))
}

fn draw_positions<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, e: &Evaluation) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(WIDE.0 * 3 / 5);
    let rows = &e.trace.rows;
    let t_end = e.scenario.end_time;
    let series = |k: usize, reference: bool| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| (r.t, if reference { r.tool_reference[k] } else { r.tool[k] } * 1e3))
            .collect()
    };
    let y = range(
        (0..2)
            .flat_map(|k| [series(k, false), series(k, true)])
            .flatten()
            .map(|p| p.1),
    );
    let mut chart = framed(&left, format!("{}: tool x, y", e.scenario.title), TIME, 0.0..t_end, y)?;
    chart.configure_mesh().x_desc("t (s)").y_desc("mm").draw()?;
    for (k, name) in ["x", "y"].into_iter().enumerate() {
        let c = XYZ[k];
        chart
            .draw_series(LineSeries::new(series(k, false), c.stroke_width(2)))?
            .label(format!("p{name}"))
            .legend(line_sample(c, 2, 20));
        chart
            .draw_series(DashedLineSeries::new(series(k, true), 8, 5, c.stroke_width(1)))?
            .label(format!("p{name},des"))
            .legend(line_sample(c, 1, 8));
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;

    let (band_lo, band_hi) = e.scenario.height_band;
    let wrist: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.wrist.z * 1e3)).collect();
    let wrist_ref: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.wrist_reference.z * 1e3)).collect();
    let values = [series(2, false), series(2, true), wrist.clone(), wrist_ref.clone()];
    let band: Vec<f64> = [band_lo, band_hi]
        .into_iter()
        .filter(|v| v.is_finite())
        .map(|v| v * 1e3)
        .collect();
    let y = range(values.iter().flatten().map(|p| p.1).chain(band.iter().copied()));
    let mut chart = framed(&right, "tool z and wrist z", TIME, 0.0..t_end, y)?;
    chart.configure_mesh().x_desc("t (s)").y_desc("mm").draw()?;
    let c = XYZ[2];
    chart
        .draw_series(LineSeries::new(series(2, false), c.stroke_width(2)))?
        .label("pz (tool)")
        .legend(line_sample(c, 2, 20));
    chart.draw_series(DashedLineSeries::new(series(2, true), 8, 5, c.stroke_width(1)))?;
    let g = GREEN_OBSTACLE;
    chart
        .draw_series(LineSeries::new(wrist, g.stroke_width(2)))?
        .label("pz (wrist)")
        .legend(line_sample(g, 2, 20));
    chart.draw_series(DashedLineSeries::new(wrist_ref, 8, 5, g.stroke_width(1)))?;
    for (i, b) in band.into_iter().enumerate() {
        let line = chart.draw_series(LineSeries::new([(0.0, b), (t_end, b)], BLACK.stroke_width(1)))?;
        if i == 0 {
            line.label("band (10g)").legend(line_sample(BLACK, 1, 20));
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}

/// A circle of radius `r` around `(x, y)` as a closed polyline.
fn circle(x: f64, y: f64, r: f64) -> Vec<(f64, f64)> {
    (0..=96)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 96.0;
            (x + r * a.cos(), y + r * a.sin())
        })
        .collect()
}

/// Square xy range (equal scale) that holds every path and sphere of `evaluations`.
fn xy_range(evaluations: &[&Evaluation]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for e in evaluations {
        for r in &e.trace.rows {
            xs.extend([r.tool.x, r.tool_reference.x, r.wrist.x]);
            ys.extend([r.tool.y, r.tool_reference.y, r.wrist.y]);
        }
        let reach = e.scenario.config.robot.wrist_reach();
        for o in &e.scenario.obstacles {
            for t in [0.0, e.scenario.end_time] {
                let c = o.center_at(t);
                let w = o.radius + reach;
                xs.extend([c.x - w, c.x + w]);
                ys.extend([c.y - w, c.y + w]);
            }
        }
    }
    let (x, y) = (range(xs.into_iter()), range(ys.into_iter()));
    let half = (x.end - x.start).max(y.end - y.start) / 2.0;
    let (cx, cy) = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
    ((cx - half)..(cx + half), (cy - half)..(cy + half))
}

type XyChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// Draws the spheres of `e` at time `t` (physical circle filled, safety circle of radius
/// `r + d_f + sqrt(a_e² + d_e²)` outlined), faded by `alpha`.
fn draw_spheres<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    e: &Evaluation,
    t: f64,
    alpha: f64,
    label: bool,
) -> Drawn<DB> {
    let reach = e.scenario.config.robot.wrist_reach();
    for o in &e.scenario.obstacles {
        let c = o.center_at(t);
        chart.draw_series(std::iter::once(Polygon::new(
            circle(c.x, c.y, o.radius),
            GREEN_OBSTACLE.mix(0.6 * alpha).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            circle(c.x, c.y, o.radius + reach),
            ORANGE.mix(alpha).stroke_width(1),
        )))?;
        if label {
            chart.draw_series(std::iter::once(Text::new(
                o.name.clone(),
                (c.x, c.y),
                ("sans-serif", 16).into_font().color(&BLACK.mix(alpha)),
            )))?;
        }
    }
    Ok(())
}

/// Figure 4: the xy-paths of the tool in all `evaluations`, with the reference of the first one
/// that has obstacles, and its spheres at `t = 0`.
///
/// # Errors
/// [`Error::Write`].
pub fn paths_xy(dir: &Path, evaluations: &[Evaluation]) -> Result<Vec<PathBuf>> {
    render!(dir, "paths-xy", SQUARE, draw_paths_xy(evaluations))
}

fn draw_paths_xy<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, evaluations: &[Evaluation]) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let all: Vec<&Evaluation> = evaluations.iter().collect();
    let (x, y) = xy_range(&all);
    let mut chart = framed(root, "tool paths in the xy-plane (spheres at t = 0)", PLANE, x, y)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    let with_obstacles = evaluations.iter().find(|e| !e.scenario.obstacles.is_empty());
    if let Some(e) = with_obstacles {
        draw_spheres(&mut chart, e, 0.0, 1.0, true)?;
    }
    if let Some(e) = with_obstacles.or(evaluations.first()) {
        let reference: Vec<(f64, f64)> = e
            .trace
            .rows
            .iter()
            .map(|r| (r.tool_reference.x, r.tool_reference.y))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(reference, 8, 5, BLACK.stroke_width(2)))?
            .label("reference (tool)")
            .legend(line_sample(BLACK, 2, 8));
    }
    for (i, e) in evaluations.iter().enumerate() {
        let c = color(i);
        let path: Vec<(f64, f64)> = e.trace.rows.iter().map(|r| (r.tool.x, r.tool.y)).collect();
        chart
            .draw_series(LineSeries::new(path, c.stroke_width(2)))?
            .label(e.scenario.name.clone())
            .legend(line_sample(c, 2, 20));
    }
    draw_markers(&mut chart, evaluations.first())?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// Start (blue) and goal (red) markers of the tool.
fn draw_markers<DB: DrawingBackend>(chart: &mut XyChart<'_, DB>, e: Option<&Evaluation>) -> Drawn<DB> {
    if let Some(e) = e {
        let robot = &e.scenario.config.robot;
        let start = robot.forward(&e.trace.run.q0).translation.vector;
        let goal = e.scenario.goal.pose.translation.vector;
        chart.draw_series([
            Circle::new((start.x, start.y), 7, BLUE.filled()),
            Circle::new((goal.x, goal.y), 7, RED.filled()),
        ])?;
    }
    Ok(())
}

/// One scenario in the xy-plane: tool and wrist paths, the reference, the spheres at `t = 0`
/// and, when they move, at the end time (faded) with their tracks.
///
/// # Errors
/// [`Error::Write`].
pub fn scenario_xy(dir: &Path, e: &Evaluation) -> Result<Vec<PathBuf>> {
    render!(dir, format!("{}-xy", e.scenario.name), SQUARE, draw_scenario_xy(e))
}

fn draw_scenario_xy<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, e: &Evaluation) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let (x, y) = xy_range(&[e]);
    let mut chart = framed(root, format!("{}: xy-plane", e.scenario.title), PLANE, x, y)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    let moving = e.scenario.obstacles.iter().any(|o| o.velocity.norm() > 0.0);
    if moving {
        draw_spheres(&mut chart, e, e.scenario.end_time, 0.35, false)?;
        for o in &e.scenario.obstacles {
            let (a, b) = (o.center_at(0.0), o.center_at(e.scenario.end_time));
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(a.x, a.y), (b.x, b.y)],
                GREEN_OBSTACLE.stroke_width(1),
            )))?;
        }
    }
    draw_spheres(&mut chart, e, 0.0, 1.0, true)?;
    let rows = &e.trace.rows;
    let reference: Vec<(f64, f64)> = rows.iter().map(|r| (r.tool_reference.x, r.tool_reference.y)).collect();
    chart
        .draw_series(DashedLineSeries::new(reference, 8, 5, BLACK.stroke_width(2)))?
        .label("reference (tool)")
        .legend(line_sample(BLACK, 2, 8));
    let wrist: Vec<(f64, f64)> = rows.iter().map(|r| (r.wrist.x, r.wrist.y)).collect();
    let c = XYZ[1];
    chart
        .draw_series(LineSeries::new(wrist, c.stroke_width(1)))?
        .label("wrist point")
        .legend(line_sample(c, 1, 20));
    let tool: Vec<(f64, f64)> = rows.iter().map(|r| (r.tool.x, r.tool.y)).collect();
    chart
        .draw_series(LineSeries::new(tool, RED.stroke_width(2)))?
        .label("tool")
        .legend(line_sample(RED, 2, 20));
    draw_markers(&mut chart, Some(e))?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    Ok(())
}

/// Histogram of the OCP solve times, one panel per scenario.
///
/// # Errors
/// [`Error::Write`].
pub fn solve_times(dir: &Path, evaluations: &[Evaluation]) -> Result<Vec<PathBuf>> {
    let height = (170 * evaluations.len().max(1)) as u32 + 60;
    render!(dir, "solve-times", (WIDE.0, height), draw_solve_times(evaluations))
}

fn draw_solve_times<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, evaluations: &[Evaluation]) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let root = root.titled("OCP solve times", ("sans-serif", 22))?;
    let times = |e: &Evaluation| -> Vec<f64> {
        let failed = nmpc_ocp::flags::DEADLINE_HIT | nmpc_ocp::flags::INFEASIBLE | nmpc_ocp::flags::SOLVER_FAILED;
        e.trace
            .run
            .samples
            .iter()
            .filter(|s| s.info.solved || s.info.flags & failed != 0)
            .map(|s| s.info.solve_seconds * 1e3)
            .collect()
    };
    let max = evaluations.iter().flat_map(&times).fold(1.0_f64, f64::max).ceil();
    let bins = 40usize;
    let width = max / bins as f64;
    let panels = root.split_evenly((evaluations.len().max(1), 1));
    for (i, (e, area)) in evaluations.iter().zip(panels.iter()).enumerate() {
        let mut counts = vec![0u32; bins];
        for t in times(e) {
            counts[((t / width) as usize).min(bins - 1)] += 1;
        }
        let top = f64::from(counts.iter().copied().max().unwrap_or(1).max(1)) * 1.15;
        let mut chart = framed(area, &e.scenario.name, HISTOGRAM, 0.0..max, 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc("solve time (ms)")
            .y_desc("solves")
            .draw()?;
        let c = color(i);
        chart.draw_series(counts.iter().enumerate().filter(|(_, n)| **n > 0).map(|(b, n)| {
            Rectangle::new(
                [(b as f64 * width, 0.0), ((b + 1) as f64 * width, f64::from(*n))],
                c.mix(0.8).filled(),
            )
        }))?;
    }
    Ok(())
}

/// The tracking comparison: per compared scenario, the tool position error `|p̃_w^e|` and the
/// orientation error `|ẽ|` (11) over time, one line per controller.
///
/// # Errors
/// [`Error::Write`].
pub fn comparison(dir: &Path, comparisons: &[Comparison]) -> Result<Vec<PathBuf>> {
    let height = (300 * comparisons.len().max(1)) as u32 + 60;
    render!(dir, "comparison", (WIDE.0, height), draw_comparison(comparisons))
}

/// A time series of one run.
type Series = fn(&Evaluation) -> Vec<(f64, f64)>;

fn draw_comparison<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, comparisons: &[Comparison]) -> Drawn<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(
        "tracking: decomposed vs. full 6-DOF NMPC (same scenario, same simulator)",
        ("sans-serif", 22),
    )?;
    let panels = root.split_evenly((comparisons.len().max(1), 2));
    for (c, row) in comparisons.iter().zip(panels.chunks(2)) {
        let t_end = c.runs.iter().map(|r| r.1.scenario.end_time).fold(0.0, f64::max);
        let metrics: [(&str, &str, Series); 2] = [
            ("tool position error |p_des − p|", "mm", |e| {
                e.trace
                    .rows
                    .iter()
                    .map(|r| (r.t, r.position_error.norm() * 1e3))
                    .collect()
            }),
            ("orientation error |e|, eq. (11)", "|e|", |e| {
                e.trace.rows.iter().map(|r| (r.t, r.orientation_error.norm())).collect()
            }),
        ];
        for ((title, unit, series), area) in metrics.into_iter().zip(row) {
            let y = range(c.runs.iter().flat_map(|r| series(&r.1)).map(|p| p.1).chain([0.0]));
            let mut chart = framed(area, format!("{}: {title}", c.name()), PANEL, 0.0..t_end, y)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(unit)
                .y_label_formatter(&|v| {
                    if unit == "mm" {
                        format!("{v:.1}")
                    } else {
                        format!("{v:.1e}")
                    }
                })
                .draw()?;
            for (i, (k, e)) in c.runs.iter().enumerate() {
                let color = self::color(i);
                chart
                    .draw_series(LineSeries::new(series(e), color.stroke_width(2)))?
                    .label(k.label())
                    .legend(line_sample(color, 2, 20));
            }
            draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
        }
    }
    Ok(())
}
