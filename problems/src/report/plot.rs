//! SVG plots of a scenario's [`Plot`]s: time series with a legend and axis labels, x-y paths
//! with equal axis scales. One file per plot, named after its title ([`super::file_stem`]).
//!
//! Values that are not finite (an agent that is not there yet or any more, a refused update)
//! break a line instead of being drawn; `||F||` is drawn on a log scale; the update time in
//! milliseconds. Text is written as SVG `<text>` (no font files are read).

use std::path::{Path, PathBuf};

use denmpc::closed_loop::Record;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::csv::{WriteError, run_with_len};
use super::{file_stem, unique_stem};
use crate::scenarios::{Plot, Prepared, Series, SeriesRef};

/// One drawn line.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Legend entry.
    pub name: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (NaN breaks the line).
    pub y: Vec<f64>,
}

/// A plot resolved to numbers, ready to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Title (and file stem).
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The lines.
    pub lines: Vec<Line>,
    /// Y on a log scale (positive values only).
    pub log_y: bool,
    /// Equal scales on both axes, start points marked (x-y paths).
    pub path: bool,
}

/// What a plot refers to, resolved against the records.
struct Context<'a> {
    records: &'a [&'a Record],
    labels: &'a [&'a str],
    derived: &'a [Series],
}

impl Context<'_> {
    fn run(&self, run: usize) -> Result<&Record, String> {
        self.records
            .get(run)
            .copied()
            .ok_or_else(|| format!("run {run} does not exist"))
    }
}

/// Resolves `plot` against the runs' records; series that cannot be found are left out and
/// reported in `warnings`.
pub fn figure(
    plot: &Plot,
    records: &[&Record],
    labels: &[&str],
    derived: &[Series],
    warnings: &mut Vec<String>,
) -> Figure {
    let cx = Context {
        records,
        labels,
        derived,
    };
    match plot {
        Plot::Time {
            title,
            y_label,
            series,
        } => time_figure(&cx, title, y_label, series, warnings),
        Plot::Path { title, agents } => path_figure(&cx, title, agents, warnings),
    }
}

fn ref_run(r: &SeriesRef) -> Option<usize> {
    match r {
        SeriesRef::State { run, .. } | SeriesRef::Control { run, .. } => Some(*run),
        SeriesRef::FNorm(run) | SeriesRef::UpdateTime(run) => Some(*run),
        SeriesRef::Derived(_) => None,
    }
}

fn ref_agent(r: &SeriesRef) -> Option<(usize, &str)> {
    match r {
        SeriesRef::State { run, agent, .. } | SeriesRef::Control { run, agent, .. } => {
            Some((*run, agent.as_str()))
        }
        _ => None,
    }
}

fn distinct<T: PartialEq>(items: impl Iterator<Item = T>) -> usize {
    let mut seen: Vec<T> = Vec::new();
    for i in items {
        if !seen.contains(&i) {
            seen.push(i);
        }
    }
    seen.len()
}

fn time_figure(
    cx: &Context<'_>,
    title: &str,
    y_label: &str,
    series: &[SeriesRef],
    warnings: &mut Vec<String>,
) -> Figure {
    // Legends name only what differs between the lines of the plot.
    let many_runs = distinct(series.iter().filter_map(ref_run)) > 1;
    let many_agents = distinct(series.iter().filter_map(ref_agent)) > 1;
    let prefix = |run: usize| {
        if many_runs {
            format!("{}: ", cx.labels.get(run).copied().unwrap_or("?"))
        } else {
            String::new()
        }
    };
    let mut lines = Vec::new();
    for r in series {
        let resolved: Result<Line, String> = (|| match r {
            SeriesRef::State { run, agent, name } | SeriesRef::Control { run, agent, name } => {
                let rec = cx.run(*run)?;
                let control = matches!(r, SeriesRef::Control { .. });
                let y = if control {
                    rec.control(agent, name)
                } else {
                    rec.state(agent, name)
                }
                .ok_or_else(|| {
                    let what = if control { "control" } else { "state" };
                    format!("no {what} `{name}` of agent `{agent}` in run {run}")
                })?;
                let who = if many_agents {
                    format!("{agent}.{name}")
                } else {
                    name.clone()
                };
                Ok(Line {
                    name: format!("{}{who}", prefix(*run)),
                    x: rec.time().to_vec(),
                    y,
                })
            }
            SeriesRef::FNorm(run) => {
                let rec = cx.run(*run)?;
                Ok(Line {
                    name: format!("{}||F||", prefix(*run)),
                    x: rec.time().to_vec(),
                    y: rec.f_norm().to_vec(),
                })
            }
            SeriesRef::UpdateTime(run) => {
                let rec = cx.run(*run)?;
                Ok(Line {
                    name: format!("{}update time", prefix(*run)),
                    x: rec.time().to_vec(),
                    y: rec
                        .update_time()
                        .iter()
                        .map(|d| d.as_secs_f64() * 1e3)
                        .collect(),
                })
            }
            SeriesRef::Derived(name) => {
                let s = cx
                    .derived
                    .iter()
                    .find(|s| &s.name == name)
                    .ok_or_else(|| format!("no derived series `{name}`"))?;
                let x = match run_with_len(cx.records, s.values.len()) {
                    Some(k) => cx.records[k].time().to_vec(),
                    None => (0..s.values.len()).map(|k| k as f64).collect(),
                };
                Ok(Line {
                    name: name.clone(),
                    x,
                    y: s.values.clone(),
                })
            }
        })();
        match resolved {
            Ok(l) => lines.push(l),
            Err(e) => warnings.push(format!("plot `{title}`: {e}")),
        }
    }
    let log_y = !series.is_empty() && series.iter().all(|r| matches!(r, SeriesRef::FNorm(_)));
    Figure {
        title: title.to_owned(),
        x_label: "t [s]".to_owned(),
        y_label: if log_y {
            format!("{y_label} (log scale)")
        } else {
            y_label.to_owned()
        },
        lines,
        log_y,
        path: false,
    }
}

fn path_figure(
    cx: &Context<'_>,
    title: &str,
    agents: &[(usize, String)],
    warnings: &mut Vec<String>,
) -> Figure {
    let many_runs = distinct(agents.iter().map(|a| a.0)) > 1;
    let mut lines = Vec::new();
    for (run, agent) in agents {
        let rec = match cx.run(*run) {
            Ok(r) => r,
            Err(e) => {
                warnings.push(format!("plot `{title}`: {e}"));
                continue;
            }
        };
        match (rec.state(agent, "x"), rec.state(agent, "y")) {
            (Some(x), Some(y)) => lines.push(Line {
                name: if many_runs {
                    format!("{}: {agent}", cx.labels.get(*run).copied().unwrap_or("?"))
                } else {
                    agent.clone()
                },
                x,
                y,
            }),
            _ => warnings.push(format!(
                "plot `{title}`: agent `{agent}` of run {run} has no x and y"
            )),
        }
    }
    Figure {
        title: title.to_owned(),
        x_label: "x [m]".to_owned(),
        y_label: "y [m]".to_owned(),
        lines,
        log_y: false,
        path: true,
    }
}

/// The ten colours of the "tab10" palette: distinct, readable on white.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The runs of consecutive finite points (`y` through `log10` on a log scale).
fn segments(line: &Line, log_y: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (&x, &y) in line.x.iter().zip(&line.y) {
        let y = if log_y {
            if y > 0.0 { y.log10() } else { f64::NAN }
        } else {
            y
        };
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Drops the points of `seg` that move less than `(dx, dy)` (half a pixel) from the last kept
/// one, first and last kept: long records stay light in SVG without a visible change (a peak
/// moves more than half a pixel from its neighbours, so it is kept).
fn thin(seg: &[(f64, f64)], dx: f64, dy: f64) -> Vec<(f64, f64)> {
    if seg.len() <= 2 {
        return seg.to_vec();
    }
    let mut out = Vec::with_capacity(seg.len().min(4096));
    out.push(seg[0]);
    let mut last = seg[0];
    for &p in &seg[1..seg.len() - 1] {
        if (p.0 - last.0).abs() >= dx || (p.1 - last.1).abs() >= dy {
            out.push(p);
            last = p;
        }
    }
    out.push(seg[seg.len() - 1]);
    out
}

/// `[lo, hi]` of the finite values, widened when empty or degenerate.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi - lo <= 1e-12 * lo.abs().max(1.0) {
        let w = (0.1 * lo.abs()).max(0.5);
        (lo - w, hi + w)
    } else {
        (lo, hi)
    }
}

/// Axis ranges of a figure: the data with a 5 % margin in y (0.1 decade on a log scale); for
/// paths both axes widened to the same scale for the plotting area `aspect` (width / height).
fn ranges(segs: &[Vec<Vec<(f64, f64)>>], fig: &Figure, aspect: f64) -> ((f64, f64), (f64, f64)) {
    let pts = || segs.iter().flatten().flatten();
    let (x0, x1) = bounds(pts().map(|p| p.0));
    let (y0, y1) = bounds(pts().map(|p| p.1));
    if fig.path {
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let half_h = (0.5 * (y1 - y0)).max(0.5 * (x1 - x0) / aspect) * 1.08;
        let half_w = half_h * aspect;
        return ((cx - half_w, cx + half_w), (cy - half_h, cy + half_h));
    }
    let pad = if fig.log_y { 0.1 } else { 0.05 * (y1 - y0) };
    ((x0, x1), (y0 - pad, y1 + pad))
}

/// A tick label without trailing zeros; scientific for very large or small magnitudes. A value
/// within rounding of zero relative to the axis `span` is `0` (not `-5.6e-17`).
fn tick(v: f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span {
        return "0".to_owned();
    }
    if v.abs() >= 1e5 || v.abs() < 1e-3 {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

/// A tick label on a log10 axis: `1e-3` at whole decades, the value otherwise.
fn pow10_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-6 {
        format!("1e{}", v.round() as i64)
    } else {
        format!("{:.1e}", 10f64.powf(v))
    }
}

/// Draws `fig` as an SVG file at `path`.
pub fn render_svg(fig: &Figure, path: &Path) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("plot `{}`: {e}", fig.title);
    let size: (u32, u32) = if fig.path { (760, 720) } else { (960, 540) };
    let (x_area, y_area, margin, caption) = (48u32, 84u32, 16u32, 34u32);
    // The plotting area in pixels (approximately: label widths vary).
    let width = f64::from(size.0 - y_area - 2 * margin);
    let height = f64::from(size.1 - x_area - caption - 2 * margin);
    let segs: Vec<Vec<Vec<(f64, f64)>>> =
        fig.lines.iter().map(|l| segments(l, fig.log_y)).collect();
    let ((x0, x1), (y0, y1)) = ranges(&segs, fig, width / height);
    let (half_px_x, half_px_y) = (0.5 * (x1 - x0) / width, 0.5 * (y1 - y0) / height);
    let segs: Vec<Vec<Vec<(f64, f64)>>> = segs
        .iter()
        .map(|line| line.iter().map(|s| thin(s, half_px_x, half_px_y)).collect())
        .collect();

    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, ("sans-serif", 22))
        .margin(margin)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let x_fmt = |v: &f64| tick(*v, x1 - x0);
    let log_y = fig.log_y;
    let y_fmt = move |v: &f64| {
        if log_y {
            pow10_tick(*v)
        } else {
            tick(*v, y1 - y0)
        }
    };
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(&e))?;

    let legend = fig.lines.len() > 1 || fig.path;
    for (i, (line, segs)) in fig.lines.iter().zip(&segs).enumerate() {
        let style = PALETTE[i % PALETTE.len()].stroke_width(2);
        // Past ten lines the colours repeat: the second round is dashed.
        let dashed = i >= PALETTE.len();
        let mut labelled = false;
        for seg in segs {
            let drawn = if seg.len() == 1 {
                // A lone point between gaps: a dot, so that it does not vanish.
                chart.draw_series(std::iter::once(Circle::new(seg[0], 2, style.filled())))
            } else if dashed {
                chart.draw_series(DashedLineSeries::new(seg.iter().copied(), 7, 4, style))
            } else {
                chart.draw_series(LineSeries::new(seg.iter().copied(), style))
            }
            .map_err(|e| err(&e))?;
            if legend && !labelled {
                let name = line.name.as_str();
                if dashed {
                    drawn.label(name).legend(move |(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 22, y)], 7, 4, style)
                    });
                } else {
                    drawn
                        .label(name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
                }
                labelled = true;
            }
        }
        if fig.path
            && let Some(&start) = segs.first().and_then(|s| s.first())
        {
            chart
                .draw_series(std::iter::once(Circle::new(start, 5, style.filled())))
                .map_err(|e| err(&e))?;
        }
    }
    if fig.path && fig.lines.iter().any(|l| !l.x.is_empty()) {
        // A legend entry explaining the start markers.
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(|e| err(&e))?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 11, y), 5, BLACK.filled()));
    }
    if legend && !fig.lines.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws every plot of `prepared` into `dir` (`<title>.svg`); returns the files written and
/// warnings about series that could not be found (their plots are drawn without them, a plot
/// left with no line is skipped).
pub fn write_all(
    dir: &Path,
    prepared: &Prepared,
    derived: &[Series],
) -> Result<(Vec<PathBuf>, Vec<String>), WriteError> {
    let records = prepared.records();
    let labels: Vec<&str> = prepared.runs.iter().map(|r| r.label).collect();
    let mut warnings = Vec::new();
    let mut taken = Vec::new();
    let mut written = Vec::new();
    for plot in &prepared.plots {
        let fig = figure(plot, &records, &labels, derived, &mut warnings);
        if fig.lines.is_empty() {
            warnings.push(format!("plot `{}` has no data; skipped", fig.title));
            continue;
        }
        let stem = unique_stem(file_stem(&fig.title), &mut taken);
        let path = dir.join(format!("{stem}.svg"));
        render_svg(&fig, &path).map_err(|e| WriteError {
            path: path.clone(),
            error: std::io::Error::other(e),
        })?;
        written.push(path);
    }
    Ok((written, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_breaks_lines() {
        let l = Line {
            name: "a".into(),
            x: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
            y: vec![f64::NAN, 1.0, 2.0, f64::NAN, 3.0, f64::NAN],
        };
        assert_eq!(
            segments(&l, false),
            vec![vec![(1.0, 1.0), (2.0, 2.0)], vec![(4.0, 3.0)]]
        );
        let l = Line {
            name: "f".into(),
            x: vec![0.0, 1.0, 2.0],
            y: vec![100.0, 0.0, 0.01],
        };
        assert_eq!(
            segments(&l, true),
            vec![vec![(0.0, 2.0)], vec![(2.0, -2.0)]]
        );
    }

    #[test]
    fn thinning_keeps_ends_and_peaks() {
        let seg: Vec<(f64, f64)> = (0..1000)
            .map(|k| (k as f64 * 0.001, if k == 500 { 1.0 } else { 0.0 }))
            .collect();
        let t = thin(&seg, 0.01, 0.01);
        assert!(t.len() < 120, "{}", t.len());
        assert_eq!(t.first(), seg.first());
        assert_eq!(t.last(), seg.last());
        assert!(t.contains(&(0.5, 1.0)), "the peak is kept");
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(bounds([2.0, 2.0].into_iter()), (1.5, 2.5));
        assert_eq!(bounds(std::iter::empty()), (0.0, 1.0));
        assert_eq!(
            bounds([f64::NAN].into_iter().filter(|v| v.is_finite())),
            (0.0, 1.0)
        );
    }

    #[test]
    fn ticks() {
        assert_eq!(tick(0.25, 1.0), "0.25");
        assert_eq!(tick(2.0, 1.0), "2");
        assert_eq!(tick(-0.0, 1.0), "0");
        assert_eq!(tick(-5.6e-17, 1.4), "0");
        assert_eq!(tick(2e-5, 1e-4), "2.0e-5");
        assert_eq!(pow10_tick(-3.0), "1e-3");
    }

    #[test]
    fn svg_has_text_and_lines() {
        let dir = std::env::temp_dir().join(format!("denmpc-plot-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.svg");
        let fig = Figure {
            title: "test plot".into(),
            x_label: "t [s]".into(),
            y_label: "value".into(),
            lines: vec![
                Line {
                    name: "a".into(),
                    x: vec![0.0, 1.0, 2.0],
                    y: vec![0.0, 1.0, 0.5],
                },
                Line {
                    name: "b".into(),
                    x: vec![0.0, 1.0, 2.0],
                    y: vec![f64::NAN, 2.0, 1.0],
                },
            ],
            log_y: false,
            path: false,
        };
        render_svg(&fig, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("<svg"));
        assert!(svg.contains("test plot"));
        assert!(svg.contains("t [s]"));
        assert!(svg.contains("<polyline"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
