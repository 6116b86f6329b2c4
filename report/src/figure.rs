//! Figures resolved to numbers ([`Figure`]) and their SVG rendering ([`render_svg`]).
//!
//! A figure is one file: a title and one or more panels stacked over a shared abscissa (time
//! plots: one panel per unit) or a single x-y panel with equal scales (paths). A panel holds
//! lines (solid signals, dashed targets, dotted limits), horizontal reference lines, shaded
//! bands and markers; time figures carry event markers drawn across every panel.
//!
//! Values that are not finite (an agent that is not there yet or any more, a refused update)
//! break a line instead of being drawn; log axes draw positive values only. Text is written as
//! SVG `<text>` (no font files are read). Long series are thinned to what half a pixel can
//! show.

use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// How a line is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    /// A measured signal.
    Solid,
    /// A target (reference) of a signal, in the signal's colour.
    Dashed,
    /// A limit, in the colour of the signal it bounds.
    Dotted,
}

/// A colour: an entry of the line palette, or a fixed one for references.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colour {
    /// Entry `k` (modulo ten) of the "tab10" palette.
    Palette(usize),
    /// Mid grey (shared limits, event markers).
    Grey,
    /// Light grey (raw data behind a band and its median).
    LightGrey,
    /// Red (the sampling-time reference, refused events).
    Red,
    /// Black (obstacles, the zero line of constraints).
    Black,
}

/// One drawn line.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Legend entry (`None`: no entry).
    pub name: Option<String>,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (NaN breaks the line).
    pub y: Vec<f64>,
    /// Colour.
    pub colour: Colour,
    /// Stroke.
    pub stroke: Stroke,
    /// Width in pixels.
    pub width: u32,
}

impl Line {
    /// A solid line of palette colour `k`, width 2.
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>, k: usize) -> Self {
        Self {
            name: Some(name.into()),
            x,
            y,
            colour: Colour::Palette(k),
            stroke: Stroke::Solid,
            width: 2,
        }
    }
}

/// A horizontal reference line (a limit, `t_c`, `c = 0`).
#[derive(Clone, Debug, PartialEq)]
pub struct HLine {
    /// Ordinate.
    pub y: f64,
    /// Legend entry (`None`: no entry).
    pub name: Option<String>,
    /// Colour.
    pub colour: Colour,
    /// Stroke.
    pub stroke: Stroke,
}

/// A shaded band between two series (a percentile band).
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Legend entry.
    pub name: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Lower edge.
    pub lo: Vec<f64>,
    /// Upper edge.
    pub hi: Vec<f64>,
    /// Colour (drawn translucent).
    pub colour: Colour,
}

/// The shape of a [`Marker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A circle of this radius in data units (an obstacle's keep-out radius).
    Circle(f64),
    /// A cross (a waypoint or target).
    Cross,
    /// A filled dot (a start point).
    Dot,
}

/// A point marker in a panel's data coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// Legend entry (shared by markers of the same name: the first one is listed).
    pub name: String,
    /// Position.
    pub at: (f64, f64),
    /// Shape.
    pub shape: Shape,
    /// Colour.
    pub colour: Colour,
}

/// An event of the run, drawn as a vertical line across the panels of a time figure.
#[derive(Clone, Debug, PartialEq)]
pub struct EventMark {
    /// Time \[s\].
    pub t: f64,
    /// Short label (`SetParam uav`).
    pub label: String,
    /// The event was refused.
    pub refused: bool,
}

/// One panel (axis) of a figure.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Panel {
    /// Y axis label (the unit, e.g. `[m/s]`).
    pub y_label: String,
    /// Lines.
    pub lines: Vec<Line>,
    /// Horizontal reference lines.
    pub hlines: Vec<HLine>,
    /// Shaded bands (drawn below the lines).
    pub bands: Vec<Band>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Y on a log10 scale (positive values only).
    pub log_y: bool,
}

impl Panel {
    /// An empty panel with a y label.
    pub fn new(y_label: impl Into<String>) -> Self {
        Self {
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// Whether the panel has anything to draw.
    pub fn has_data(&self) -> bool {
        self.lines.iter().any(|l| {
            l.x.iter()
                .zip(&l.y)
                .any(|(x, y)| x.is_finite() && y.is_finite())
        }) || !self.markers.is_empty()
            || !self.bands.is_empty()
    }
}

/// A figure resolved to numbers, ready to draw: one SVG file.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Title (and file stem).
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Panels, top to bottom, sharing the abscissa.
    pub panels: Vec<Panel>,
    /// Events (time figures).
    pub events: Vec<EventMark>,
    /// An x-y path: one panel, equal scales on both axes.
    pub path: bool,
}

impl Figure {
    /// A time figure (`t \[s\]` abscissa).
    pub fn time(title: impl Into<String>, panels: Vec<Panel>) -> Self {
        Self {
            title: title.into(),
            x_label: "t [s]".to_owned(),
            panels,
            events: Vec::new(),
            path: false,
        }
    }

    /// Whether any panel has data.
    pub fn has_data(&self) -> bool {
        self.panels.iter().any(Panel::has_data)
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

fn rgb(c: Colour) -> RGBColor {
    match c {
        Colour::Palette(k) => PALETTE[k % PALETTE.len()],
        Colour::Grey => RGBColor(150, 150, 150),
        Colour::LightGrey => RGBColor(205, 205, 205),
        Colour::Red => RGBColor(200, 30, 30),
        Colour::Black => RGBColor(20, 20, 20),
    }
}

/// The runs of consecutive finite points (`y` through `log10` on a log scale).
pub fn segments(x: &[f64], y: &[f64], log_y: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (&x, &y) in x.iter().zip(y) {
        let y = to_axis(y, log_y);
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

fn to_axis(y: f64, log_y: bool) -> f64 {
    if !log_y {
        y
    } else if y > 0.0 {
        y.log10()
    } else {
        f64::NAN
    }
}

/// Drops the points of `seg` that move less than `(dx, dy)` (half a pixel) from the last kept
/// one, first and last kept: long records stay light in SVG without a visible change (a peak
/// moves more than half a pixel from its neighbours, so it is kept).
pub fn thin(seg: &[(f64, f64)], dx: f64, dy: f64) -> Vec<(f64, f64)> {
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
pub fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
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

/// A tick label without trailing zeros; scientific for very large or small magnitudes. A value
/// within rounding of zero relative to the axis `span` is `0` (not `-5.6e-17`).
pub fn tick(v: f64, span: f64) -> String {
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

/// A tick label on a log10 axis (`v` is the exponent): the value in plain digits between
/// 1e-3 and 1e4 (`0.01`, `3.2`, `100`), `1e-5` at whole decades beyond, scientific otherwise.
pub fn pow10_tick(v: f64) -> String {
    let x = 10f64.powf(v);
    let whole = (v - v.round()).abs() < 1e-6;
    if (-3.0..=4.0).contains(&v.round()) {
        let digits = if whole { 0 } else { 1 };
        let s = format!("{:.*}", (digits - v.floor() as i64).max(0) as usize, x);
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            s
        }
    } else if whole {
        format!("1e{}", v.round() as i64)
    } else {
        format!("{x:.1e}")
    }
}

/// Every ordinate a panel draws (axis coordinates), for its range.
fn panel_ys(p: &Panel) -> Vec<f64> {
    let mut ys: Vec<f64> = Vec::new();
    for l in &p.lines {
        ys.extend(l.y.iter().map(|&y| to_axis(y, p.log_y)));
    }
    for h in &p.hlines {
        ys.push(to_axis(h.y, p.log_y));
    }
    for b in &p.bands {
        ys.extend(b.lo.iter().chain(&b.hi).map(|&y| to_axis(y, p.log_y)));
    }
    for m in &p.markers {
        let r = match m.shape {
            Shape::Circle(r) => r,
            _ => 0.0,
        };
        ys.push(to_axis(m.at.1 - r, p.log_y));
        ys.push(to_axis(m.at.1 + r, p.log_y));
    }
    ys
}

/// Every abscissa a panel draws; time panels (`all`) span their lines' whole time axis, so
/// that an agent present for part of the run is seen against the whole run.
fn panel_xs(p: &Panel, all: bool) -> Vec<f64> {
    let mut xs: Vec<f64> = Vec::new();
    for l in &p.lines {
        xs.extend(
            l.x.iter()
                .zip(&l.y)
                .filter(|(_, y)| all || y.is_finite())
                .map(|(x, _)| *x),
        );
    }
    for b in &p.bands {
        xs.extend(&b.x);
    }
    for m in &p.markers {
        let r = match m.shape {
            Shape::Circle(r) => r,
            _ => 0.0,
        };
        xs.push(m.at.0 - r);
        xs.push(m.at.0 + r);
    }
    xs
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws `fig` as an SVG file at `path`.
pub fn render_svg(fig: &Figure, path: &Path) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("plot `{}`: {e}", fig.title);
    let n = fig.panels.len().max(1);
    let size: (u32, u32) = if fig.path {
        (760, 720)
    } else {
        (960, 120 + 300 * n as u32)
    };
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(&fig.title, ("sans-serif", 22))
        .map_err(|e| err(&e))?;
    // Time panels share the abscissa range.
    let x_range = if fig.path {
        None
    } else {
        let xs: Vec<f64> = fig.panels.iter().flat_map(|p| panel_xs(p, true)).collect();
        Some(bounds(xs.into_iter()))
    };
    let areas = root.split_evenly((n, 1));
    for (k, (panel, area)) in fig.panels.iter().zip(&areas).enumerate() {
        draw_panel(fig, panel, area, k == n - 1, k == 0, x_range).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn draw_panel(
    fig: &Figure,
    panel: &Panel,
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    last: bool,
    first: bool,
    x_range: Option<(f64, f64)>,
) -> Result<(), Box<dyn std::error::Error>> {
    let (x_area, y_area, margin) = (if last { 44u32 } else { 26 }, 84u32, 12u32);
    let (w, h) = area.dim_in_pixel();
    let width = f64::from(w.saturating_sub(y_area + 2 * margin).max(50));
    let height = f64::from(h.saturating_sub(x_area + 2 * margin).max(50));
    let (mut x0, mut x1) = x_range.unwrap_or_else(|| bounds(panel_xs(panel, false).into_iter()));
    let (mut y0, mut y1) = bounds(panel_ys(panel).into_iter());
    if fig.path {
        let aspect = width / height;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let half_h = (0.5 * (y1 - y0)).max(0.5 * (x1 - x0) / aspect) * 1.08;
        let half_w = half_h * aspect;
        (x0, x1, y0, y1) = (cx - half_w, cx + half_w, cy - half_h, cy + half_h);
    } else {
        let pad = if panel.log_y { 0.1 } else { 0.06 * (y1 - y0) };
        (y0, y1) = (y0 - pad, y1 + pad);
    }
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let x_fmt = |v: &f64| tick(*v, x1 - x0);
    let log_y = panel.log_y;
    let y_fmt = move |v: &f64| {
        if log_y {
            pow10_tick(*v)
        } else {
            tick(*v, y1 - y0)
        }
    };
    let x_desc = if last || fig.path {
        fig.x_label.as_str()
    } else {
        ""
    };
    let y_desc = if panel.log_y {
        format!("{} (log)", panel.y_label)
    } else {
        panel.y_label.clone()
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;

    let (half_px_x, half_px_y) = (0.5 * (x1 - x0) / width, 0.5 * (y1 - y0) / height);
    let mut legend = false;
    // Raw data (light grey) below the bands, everything else above them.
    let (back, front): (Vec<&Line>, Vec<&Line>) = panel
        .lines
        .iter()
        .partition(|l| l.colour == Colour::LightGrey);
    draw_lines(
        &mut chart,
        &back,
        log_y,
        (half_px_x, half_px_y),
        &mut legend,
    )?;
    for b in &panel.bands {
        let colour = rgb(b.colour);
        let pts: Vec<(f64, f64, f64)> =
            b.x.iter()
                .zip(b.lo.iter().zip(&b.hi))
                .map(|(&x, (&lo, &hi))| (x, to_axis(lo, log_y), to_axis(hi, log_y)))
                .filter(|(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite())
                .collect();
        if pts.len() < 2 {
            continue;
        }
        let upper = thin(
            &pts.iter().map(|p| (p.0, p.2)).collect::<Vec<_>>(),
            half_px_x,
            half_px_y,
        );
        let lower = thin(
            &pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>(),
            half_px_x,
            half_px_y,
        );
        let mut poly = upper;
        poly.extend(lower.into_iter().rev());
        let fill = colour.mix(0.22);
        chart
            .draw_series(std::iter::once(Polygon::new(poly, fill.filled())))?
            .label(b.name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 22, y + 5)], fill.filled()));
        legend = true;
    }
    draw_lines(
        &mut chart,
        &front,
        log_y,
        (half_px_x, half_px_y),
        &mut legend,
    )?;
    for h in &panel.hlines {
        let y = to_axis(h.y, log_y);
        if !y.is_finite() {
            continue;
        }
        let style = rgb(h.colour).stroke_width(if h.colour == Colour::Red { 2 } else { 1 });
        let pts = vec![(x0, y), (x1, y)];
        let drawn = match h.stroke {
            Stroke::Solid => chart.draw_series(LineSeries::new(pts, style))?,
            Stroke::Dashed => chart.draw_series(DashedLineSeries::new(pts, 9, 5, style))?,
            Stroke::Dotted => chart.draw_series(DashedLineSeries::new(pts, 2, 4, style))?,
        };
        if let Some(name) = &h.name {
            let stroke = h.stroke;
            drawn
                .label(name.as_str())
                .legend(move |(x, y)| legend_line(x, y, stroke, style));
            legend = true;
        }
    }
    let mut listed: Vec<&str> = Vec::new();
    for m in &panel.markers {
        let colour = rgb(m.colour);
        let drawn = match m.shape {
            Shape::Circle(r) => {
                let pts: Vec<(f64, f64)> = (0..=96)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / 96.0;
                        (m.at.0 + r * a.cos(), m.at.1 + r * a.sin())
                    })
                    .collect();
                chart.draw_series(std::iter::once(Polygon::new(
                    pts.clone(),
                    colour.mix(0.12).filled(),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    pts,
                    colour.stroke_width(2),
                )))?;
                chart.draw_series(std::iter::once(Cross::new(m.at, 4, colour.stroke_width(1))))?
            }
            Shape::Cross => {
                chart.draw_series(std::iter::once(Cross::new(m.at, 7, colour.stroke_width(3))))?
            }
            Shape::Dot => {
                chart.draw_series(std::iter::once(Circle::new(m.at, 5, colour.filled())))?
            }
        };
        if !listed.contains(&m.name.as_str()) {
            listed.push(&m.name);
            let shape = m.shape;
            drawn
                .label(m.name.as_str())
                .legend(move |(x, y)| marker_legend(x, y, shape, colour));
            legend = true;
        }
    }
    draw_events(&mut chart, fig, (x0, x1), (y0, y1), first)?;
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    Ok(())
}

/// Draws `lines` (the segments between non-finite values, thinned to half a pixel).
fn draw_lines<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    lines: &[&Line],
    log_y: bool,
    (half_px_x, half_px_y): (f64, f64),
    legend: &mut bool,
) -> Result<(), Box<dyn std::error::Error>> {
    for line in lines {
        let colour = rgb(line.colour);
        let style = colour.stroke_width(line.width);
        let mut labelled = line.name.is_none();
        for seg in segments(&line.x, &line.y, log_y) {
            let seg = thin(&seg, half_px_x, half_px_y);
            let drawn = if seg.len() == 1 {
                // A lone point between gaps: a dot, so that it does not vanish.
                chart.draw_series(std::iter::once(Circle::new(seg[0], 2, style.filled())))?
            } else {
                match line.stroke {
                    Stroke::Solid => chart.draw_series(LineSeries::new(seg, style))?,
                    Stroke::Dashed => chart.draw_series(DashedLineSeries::new(seg, 9, 5, style))?,
                    Stroke::Dotted => chart.draw_series(DashedLineSeries::new(seg, 2, 4, style))?,
                }
            };
            if !labelled && let Some(name) = &line.name {
                let stroke = line.stroke;
                drawn
                    .label(name.as_str())
                    .legend(move |(x, y)| legend_line(x, y, stroke, style));
                labelled = true;
                *legend = true;
            }
        }
    }
    Ok(())
}

fn legend_line<'b>(
    x: i32,
    y: i32,
    stroke: Stroke,
    style: ShapeStyle,
) -> DynElement<'static, SVGBackend<'b>, (i32, i32)> {
    let pts = vec![(x, y), (x + 22, y)];
    match stroke {
        Stroke::Solid => PathElement::new(pts, style).into_dyn(),
        Stroke::Dashed => DashedPathElement::new(pts, 7, 4, style).into_dyn(),
        Stroke::Dotted => DashedPathElement::new(pts, 2, 3, style).into_dyn(),
    }
}

fn marker_legend<'b>(
    x: i32,
    y: i32,
    shape: Shape,
    colour: RGBColor,
) -> DynElement<'static, SVGBackend<'b>, (i32, i32)> {
    match shape {
        Shape::Circle(_) => Circle::new((x + 11, y), 6, colour.stroke_width(2)).into_dyn(),
        Shape::Cross => Cross::new((x + 11, y), 6, colour.stroke_width(3)).into_dyn(),
        Shape::Dot => Circle::new((x + 11, y), 5, colour.filled()).into_dyn(),
    }
}

/// Vertical dashed lines at the events, labelled in the top panel.
fn draw_events(
    chart: &mut Chart<'_, '_>,
    fig: &Figure,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    first: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    if fig.path {
        return Ok(());
    }
    let mut last_label = f64::NEG_INFINITY;
    for (k, e) in fig.events.iter().enumerate() {
        if !(e.t >= x0 && e.t <= x1) {
            continue;
        }
        let colour = if e.refused {
            rgb(Colour::Red)
        } else {
            RGBColor(110, 110, 110)
        };
        let drawn = chart.draw_series(DashedLineSeries::new(
            vec![(e.t, y0), (e.t, y1)],
            4,
            4,
            colour.stroke_width(1),
        ))?;
        if k == 0 && first {
            drawn.label("event").legend(move |(x, y)| {
                DashedPathElement::new(vec![(x + 11, y - 6), (x + 11, y + 6)], 3, 3, colour)
            });
        }
        // Labels of events closer than 4 % of the axis would overlap: the first one stands.
        if first && e.t - last_label > 0.04 * (x1 - x0) {
            chart.draw_series(std::iter::once(Text::new(
                e.label.clone(),
                (e.t + 0.008 * (x1 - x0), y1),
                ("sans-serif", 12)
                    .into_font()
                    .transform(FontTransform::Rotate90)
                    .color(&colour),
            )))?;
            last_label = e.t;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_breaks_lines() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [f64::NAN, 1.0, 2.0, f64::NAN, 3.0, f64::NAN];
        assert_eq!(
            segments(&x, &y, false),
            vec![vec![(1.0, 1.0), (2.0, 2.0)], vec![(4.0, 3.0)]]
        );
        assert_eq!(
            segments(&[0.0, 1.0, 2.0], &[100.0, 0.0, 0.01], true),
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
        assert_eq!(bounds([f64::NAN].into_iter()), (0.0, 1.0));
    }

    #[test]
    fn ticks() {
        assert_eq!(tick(0.25, 1.0), "0.25");
        assert_eq!(tick(2.0, 1.0), "2");
        assert_eq!(tick(-0.0, 1.0), "0");
        assert_eq!(tick(-5.6e-17, 1.4), "0");
        assert_eq!(tick(2e-5, 1e-4), "2.0e-5");
        assert_eq!(pow10_tick(-3.0), "0.001");
        assert_eq!(pow10_tick(-5.0), "1e-5");
        assert_eq!(pow10_tick(1.0), "10");
        assert_eq!(pow10_tick(0.5), "3.2");
        assert_eq!(pow10_tick(-0.5), "0.32");
        assert_eq!(pow10_tick(2.0), "100");
        assert_eq!(pow10_tick(6.5), "3.2e6");
    }
}
