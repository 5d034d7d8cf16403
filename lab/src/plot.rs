//! SVG figures (plotters): line charts (error bars or bands, optional log y), scatter maps,
//! terminal-pose maps over the robot (Figs 4-3/4-4) and outcome panels (Fig 4-2).
//!
//! Every figure draws its legend in a strip below the plot, so it never covers data.

use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One named series of (x, y) points, with an optional ± spread per point.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Half-width of the spread at each point (e.g. a standard deviation or a confidence
    /// half-width), drawn as capped error bars or as a band (see [`ChartOpts::bands`]).
    /// The chart does not say what the spread is: the caller's `name` must (e.g.
    /// `"greedy (±95% CI over 10 seeds)"`).
    pub spread: Option<Vec<f64>>,
}

/// Options of [`line_chart_with`].
#[derive(Debug, Clone, Default)]
pub struct ChartOpts {
    /// Draw y on a log10 scale; non-positive values (and spread ends) are left out.
    pub log_y: bool,
    /// Fix the y axis to this range (must be positive with `log_y`); data outside is clipped.
    pub y_range: Option<(f64, f64)>,
    /// Draw each series' spread as a translucent band (mean ± spread) instead of error bars.
    pub bands: bool,
}

/// The outcome of one test episode, as drawn by [`outcome_panels`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// Reached the goal (filled green circle).
    Goal,
    /// Ran out of time (orange square).
    Timeout,
    /// The arms touched each other (red triangle).
    ArmsTouch,
    /// The object went too far away (purple diamond).
    TooFar,
    /// Any other ending (grey cross).
    Other,
}

impl Mark {
    /// Every mark, in legend order.
    pub const ALL: [Mark; 5] = [
        Mark::Goal,
        Mark::Timeout,
        Mark::ArmsTouch,
        Mark::TooFar,
        Mark::Other,
    ];

    /// Legend label.
    pub fn label(self) -> &'static str {
        match self {
            Mark::Goal => "goal",
            Mark::Timeout => "timeout",
            Mark::ArmsTouch => "arms touch",
            Mark::TooFar => "too far",
            Mark::Other => "other",
        }
    }

    fn colour(self) -> RGBColor {
        match self {
            Mark::Goal => RGBColor(44, 160, 44),
            Mark::Timeout => RGBColor(255, 127, 14),
            Mark::ArmsTouch => RGBColor(214, 39, 40),
            Mark::TooFar => RGBColor(148, 103, 189),
            Mark::Other => RGBColor(127, 127, 127),
        }
    }
}

/// One panel of [`outcome_panels`]: test start positions (metres) marked by outcome.
#[derive(Debug, Clone)]
pub struct OutcomePanel {
    /// Panel caption.
    pub title: String,
    /// Test start positions with their outcomes.
    pub points: Vec<((f64, f64), Mark)>,
    /// Training start positions, drawn on top as hollow black stars.
    pub training_starts: Vec<(f64, f64)>,
}

/// A capsule segment of an arm: (start, end, radius), metres.
pub type Capsule = ((f64, f64), (f64, f64), f64);

/// The robot and test region drawn under [`terminal_poses`] (torso frame, metres:
/// +x right, +y ahead).
#[derive(Debug, Clone)]
pub struct Scene {
    /// Torso centre.
    pub torso_center: (f64, f64),
    /// Torso half width and half depth.
    pub torso_half_extents: (f64, f64),
    /// Each arm as its capsule segments.
    pub arms: Vec<Vec<Capsule>>,
    /// Centre of the square test region.
    pub region_center: (f64, f64),
    /// Side length of the square test region.
    pub region_size: f64,
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Chart<'b, 'a> = ChartContext<'b, SVGBackend<'a>, Cartesian2d<Axis, Axis>>;

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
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
    C[i % C.len()]
}

const ROBOT: RGBColor = RGBColor(150, 150, 150);
const TORSO: RGBColor = RGBColor(215, 215, 215);
const MARGIN: u32 = 12;
const X_LABELS: u32 = 40;
const Y_LABELS: u32 = 60;

/// A linear axis with explicit tick positions and no light grid lines.
struct Axis {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl Axis {
    fn new((lo, hi): (f64, f64), ticks: Vec<f64>) -> Self {
        Axis {
            inner: (lo..hi).into(),
            ticks,
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(v, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            vec![]
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// A running (min, max) of finite values, padded on use.
#[derive(Clone, Copy)]
struct Span(f64, f64);

impl Span {
    const EMPTY: Span = Span(f64::INFINITY, f64::NEG_INFINITY);

    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.0 = self.0.min(v);
            self.1 = self.1.max(v);
        }
    }

    /// 5% padding; a unit range if empty, ±0.5 if degenerate.
    fn padded(self) -> (f64, f64) {
        let Span(lo, hi) = self;
        if lo > hi {
            (0.0, 1.0)
        } else if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        }
    }
}

/// A 1-2-5 tick step giving at most `max_n + 1` ticks over `span` (at least 1 if `integer`).
fn nice_step(span: f64, max_n: u32, integer: bool) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / f64::from(max_n);
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw * (1.0 - 1e-9));
    let step = step.unwrap_or(10.0 * mag);
    if integer {
        step.max(1.0)
    } else {
        step
    }
}

/// Multiples of `step` in `[lo, hi]`.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    (k0..=k1).map(|k| k as f64 * step + 0.0).collect()
}

/// Decimals needed to print multiples of a 1-2-5 `step`.
fn decimals(step: f64) -> usize {
    (-(step.log10() + 1e-9).floor()).max(0.0) as usize
}

/// Ticks (in log10 space) for a log axis over `[lo, hi]` (log10 units).
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mults: [&[f64]; 3] = [
        &[1.0],
        &[1.0, 2.0, 5.0],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
    ];
    for m in mults {
        let t: Vec<f64> = (lo.floor() as i32..=hi.ceil() as i32)
            .flat_map(|k| m.iter().map(move |m| f64::from(k) + m.log10()))
            .filter(|t| (lo - 1e-9..=hi + 1e-9).contains(t))
            .collect();
        if t.len() >= 3 {
            return t.iter().step_by(t.len().div_ceil(12)).copied().collect();
        }
    }
    let (a, b) = (10f64.powf(lo), 10f64.powf(hi));
    ticks(a, b, nice_step(b - a, 6, false))
        .into_iter()
        .filter(|&v| v > 0.0)
        .map(f64::log10)
        .collect()
}

/// A positive value with up to 4 significant digits, trailing zeros trimmed.
fn fmt_sig(v: f64) -> String {
    if !(1e-4..1e5).contains(&v) {
        return format!("{v:.0e}");
    }
    let d = (3.0 - v.log10().floor()).max(0.0) as usize;
    let s = format!("{v:.d$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Splits a polyline into the pieces inside `lo <= y <= hi`.
fn clip_y(pts: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| (lo..=hi).contains(&p.1);
    if let [p] = pts {
        return if inside(*p) { vec![vec![*p]] } else { vec![] };
    }
    let mut out = vec![];
    let mut cur: Vec<(f64, f64)> = vec![];
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let dy = b.1 - a.1;
        let (t0, t1) = if dy == 0.0 {
            if inside(a) {
                (0.0, 1.0)
            } else {
                (1.0, 0.0)
            }
        } else {
            let (ta, tb) = ((lo - a.1) / dy, (hi - a.1) / dy);
            (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
        };
        if t0 > t1 {
            out.extend((!cur.is_empty()).then(|| std::mem::take(&mut cur)));
            continue;
        }
        let at = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * dy);
        if t0 > 0.0 || cur.is_empty() {
            out.extend((!cur.is_empty()).then(|| std::mem::take(&mut cur)));
            cur.push(at(t0));
        }
        cur.push(at(t1));
        if t1 < 1.0 {
            out.push(std::mem::take(&mut cur));
        }
    }
    out.extend((!cur.is_empty()).then_some(cur));
    out
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Swatch {
    Line(RGBColor, bool),
    Dot(RGBColor),
    Mark(Mark),
    Start,
    Robot,
    Region,
}

const LEGEND_FONT: u32 = 15;
const ROW_H: i32 = 22;
const SWATCH_W: i32 = 26;

/// Top-left positions of legend entries flowed into rows of `width` px, and the strip height.
fn legend_layout(width: u32, names: &[&str]) -> (Vec<(i32, i32)>, u32) {
    let (mut x, mut y, mut pos) = (12, 6, vec![]);
    for n in names {
        let w =
            SWATCH_W + 8 + (0.5 * f64::from(LEGEND_FONT) * n.chars().count() as f64) as i32 + 20;
        if x > 12 && x + w > width as i32 - 12 {
            (x, y) = (12, y + ROW_H);
        }
        pos.push((x, y));
        x += w;
    }
    let h = if names.is_empty() { 0 } else { y + ROW_H + 6 };
    (pos, h as u32)
}

/// Draws the marker of `m` (a hollow black star if `None`) centred at `at`.
fn draw_glyph<CT: CoordTranslate>(
    area: &DrawingArea<SVGBackend, CT>,
    at: CT::From,
    m: Option<Mark>,
) -> anyhow::Result<()> {
    let e = EmptyElement::at(at);
    let c = m.map_or(BLACK, Mark::colour);
    match m {
        Some(Mark::Goal) => area.draw(&(e + Circle::new((0, 0), 4, c.filled()))),
        Some(Mark::Timeout) => area.draw(&(e + Rectangle::new([(-4, -4), (4, 4)], c.filled()))),
        Some(Mark::ArmsTouch) => area.draw(&(e + TriangleMarker::new((0, 0), 6, c.filled()))),
        Some(Mark::TooFar) => {
            area.draw(&(e + Polygon::new(vec![(0, -5), (5, 0), (0, 5), (-5, 0)], c.filled())))
        }
        Some(Mark::Other) => area.draw(&(e + Cross::new((0, 0), 4, c.stroke_width(2)))),
        None => {
            let star = (0..=10).map(|k| {
                let r = if k % 2 == 0 { 9.0 } else { 3.8 };
                let a = std::f64::consts::PI * (f64::from(k) / 5.0 - 0.5);
                ((r * a.cos()).round() as i32, (r * a.sin()).round() as i32)
            });
            area.draw(&(e + PathElement::new(star.collect::<Vec<_>>(), c.stroke_width(2))))
        }
    }
    .map_err(err)
}

fn draw_legend(area: &Area, entries: &[(String, Swatch)]) -> anyhow::Result<()> {
    let names: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
    let (pos, _) = legend_layout(area.dim_in_pixel().0, &names);
    let font = ("sans-serif", LEGEND_FONT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for ((name, sw), (x, y)) in entries.iter().zip(pos) {
        let (cx, cy) = (x + SWATCH_W / 2, y + ROW_H / 2);
        let (l, r) = (x + 2, x + SWATCH_W - 2);
        match *sw {
            Swatch::Line(c, band) => {
                if band {
                    area.draw(&Rectangle::new(
                        [(l, cy - 6), (r, cy + 6)],
                        c.mix(0.2).filled(),
                    ))
                    .map_err(err)?;
                }
                area.draw(&PathElement::new(vec![(l, cy), (r, cy)], c.stroke_width(2)))
                    .map_err(err)?;
            }
            Swatch::Dot(c) => area
                .draw(&Circle::new((cx, cy), 5, c.filled()))
                .map_err(err)?,
            Swatch::Mark(m) => draw_glyph(area, (cx, cy), Some(m))?,
            Swatch::Start => draw_glyph(area, (cx, cy), None)?,
            Swatch::Robot => {
                area.draw(&Rectangle::new([(l, cy - 5), (r, cy + 5)], TORSO.filled()))
                    .map_err(err)?;
                area.draw(&PathElement::new(
                    vec![(l, cy), (r, cy)],
                    ROBOT.stroke_width(4),
                ))
                .map_err(err)?;
            }
            Swatch::Region => {
                let sq = vec![
                    (l, cy - 7),
                    (r, cy - 7),
                    (r, cy + 7),
                    (l, cy + 7),
                    (l, cy - 7),
                ];
                area.draw(&DashedPathElement::new(sq, 4, 3, BLACK.stroke_width(1)))
                    .map_err(err)?;
            }
        }
        area.draw_text(name, &font, (x + SWATCH_W + 8, cy))
            .map_err(err)?;
    }
    Ok(())
}

/// A white `w`×`h` canvas plus a legend strip below it; returns the area above the strip.
fn canvas<'a>(
    path: &'a Path,
    (w, h): (u32, u32),
    legend: &[(String, Swatch)],
) -> anyhow::Result<Area<'a>> {
    let names: Vec<&str> = legend.iter().map(|e| e.0.as_str()).collect();
    let (_, lh) = legend_layout(w, &names);
    let root = SVGBackend::new(path, (w, h + lh)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(h);
    draw_legend(&bottom, legend)?;
    Ok(top)
}

/// The spread of `s`, empty if none.
fn spreads(s: &Series) -> &[f64] {
    s.spread.as_deref().unwrap_or(&[])
}

/// A line chart of `series` into an SVG file, with default [`ChartOpts`] (error bars, linear y).
/// An empty `series` writes an empty chart.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    line_chart_with(path, title, x_label, y_label, series, &ChartOpts::default())
}

/// A line chart of `series` into an SVG file. The legend sits below the plot; x gets integer
/// ticks when every x is an integer. An empty `series` writes an empty chart.
///
/// # Errors
/// On I/O failure, or an empty or (with `log_y`) non-positive `y_range`.
pub fn line_chart_with(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    opts: &ChartOpts,
) -> anyhow::Result<()> {
    let ty = |y: f64| match opts.log_y {
        true => (y > 0.0).then(|| y.log10()),
        false => Some(y),
    };
    let (mut xs, mut ys) = (Span::EMPTY, Span::EMPTY);
    let mut int_x = series.iter().any(|s| !s.points.is_empty());
    for s in series {
        for (i, &(x, y)) in s.points.iter().enumerate() {
            xs.add(x);
            int_x &= x.fract() == 0.0;
            let d = spreads(s).get(i).copied().unwrap_or(0.0);
            for v in [y, y - d, y + d] {
                ys.add(ty(v).unwrap_or(f64::NAN));
            }
        }
    }
    let (x0, x1) = xs.padded();
    let (y0, y1) = match opts.y_range {
        Some((a, b)) => match (ty(a), ty(b)) {
            (Some(a), Some(b)) if a < b => (a, b),
            _ => anyhow::bail!("invalid y range {a}..{b}"),
        },
        None => ys.padded(),
    };
    let xstep = nice_step(x1 - x0, 10, int_x);
    let xd = decimals(xstep);
    let ystep = nice_step(y1 - y0, 8, false);
    let yd = decimals(ystep);
    let yt = if opts.log_y {
        log_ticks(y0, y1)
    } else {
        ticks(y0, y1, ystep)
    };
    let fx = move |v: &f64| format!("{v:.xd$}");
    let fy = move |v: &f64| {
        if opts.log_y {
            fmt_sig(10f64.powf(*v))
        } else {
            format!("{v:.yd$}")
        }
    };

    let legend: Vec<_> = series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            (
                s.name.clone(),
                Swatch::Line(colour(i), opts.bands && s.spread.is_some()),
            )
        })
        .collect();
    let area = canvas(path, (900, 560), &legend)?;
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", 20))
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(
            Axis::new((x0, x1), ticks(x0, x1, xstep)),
            Axis::new((y0, y1), yt),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()
        .map_err(err)?;
    let clamp = |v: Option<f64>| v.unwrap_or(y0).clamp(y0, y1);
    if opts.bands {
        for (i, s) in series.iter().enumerate() {
            let band: Vec<_> = s
                .points
                .iter()
                .zip(spreads(s).iter().copied())
                .filter(|(p, _)| ty(p.1).is_some())
                .collect();
            let upper = band.iter().map(|&(p, d)| (p.0, clamp(ty(p.1 + d))));
            let lower = band.iter().rev().map(|&(p, d)| (p.0, clamp(ty(p.1 - d))));
            let poly: Vec<_> = upper.chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    colour(i).mix(0.2).filled(),
                )))
                .map_err(err)?;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<Option<(f64, f64)>> = s
            .points
            .iter()
            .map(|&(x, y)| ty(y).map(|y| (x, y)))
            .collect();
        for run in pts.split(Option::is_none) {
            let run: Vec<_> = run.iter().flatten().copied().collect();
            for piece in clip_y(&run, y0, y1) {
                if let [p] = piece[..] {
                    chart
                        .draw_series(std::iter::once(Circle::new(p, 3, c.filled())))
                        .map_err(err)?;
                } else {
                    chart
                        .draw_series(LineSeries::new(piece, c.stroke_width(2)))
                        .map_err(err)?;
                }
            }
        }
        if opts.bands {
            continue;
        }
        for (&(x, y), &d) in s.points.iter().zip(spreads(s)) {
            let (Some(m), true) = (ty(y), d.is_finite()) else {
                continue;
            };
            if !(y0..=y1).contains(&m) {
                continue;
            }
            let (lo, hi) = (ty(y - d), ty(y + d));
            let style = c.mix(0.7).stroke_width(1);
            let (a, b) = (clamp(lo), clamp(hi));
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, a), (x, b)],
                    style,
                )))
                .map_err(err)?;
            for (end, v) in [(lo, a), (hi, b)] {
                if end.is_some_and(|e| (y0..=y1).contains(&e)) {
                    let cap =
                        EmptyElement::at((x, v)) + PathElement::new(vec![(-4, 0), (4, 0)], style);
                    chart.draw_series(std::iter::once(cap)).map_err(err)?;
                }
            }
        }
    }
    area.present().map_err(err)?;
    Ok(())
}

/// Pixel size of the plotting area a chart built on `area` will get.
fn plot_dims(area: &Area) -> (f64, f64) {
    let (w, h) = area.dim_in_pixel();
    (
        f64::from(w.saturating_sub(2 * MARGIN + Y_LABELS).max(1)),
        f64::from(h.saturating_sub(2 * MARGIN + X_LABELS).max(1)),
    )
}

/// Grows the padded `xs`×`ys` box so one metre spans the same pixels on both axes of `dims`.
fn equal_ranges(xs: Span, ys: Span, (w, h): (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let ((x0, x1), (y0, y1)) = (xs.padded(), ys.padded());
    let scale = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (
        (cx - 0.5 * scale * w, cx + 0.5 * scale * w),
        (cy - 0.5 * scale * h, cy + 0.5 * scale * h),
    )
}

/// An equal-axis chart in metres over the given ranges, with its mesh drawn.
fn map_chart<'b, 'a>(
    area: &'b Area<'a>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> anyhow::Result<Chart<'b, 'a>> {
    let step = nice_step((x1 - x0).max(y1 - y0), 8, false);
    let d = decimals(step);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(
            Axis::new((x0, x1), ticks(x0, x1, step)),
            Axis::new((y0, y1), ticks(y0, y1, step)),
        )
        .map_err(err)?;
    let f = move |v: &f64| format!("{v:.d$}");
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_label_formatter(&f)
        .y_label_formatter(&f)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Draws the test region, torso and arms.
fn draw_scene(chart: &mut Chart, scene: &Scene, px_per_m: f64) -> anyhow::Result<()> {
    let ((rx, ry), h) = (scene.region_center, 0.5 * scene.region_size);
    let sq = vec![
        (rx - h, ry - h),
        (rx + h, ry - h),
        (rx + h, ry + h),
        (rx - h, ry + h),
        (rx - h, ry - h),
    ];
    chart
        .draw_series(std::iter::once(DashedPathElement::new(
            sq,
            6,
            4,
            BLACK.stroke_width(1),
        )))
        .map_err(err)?;
    let ((tx, ty), (hx, hy)) = (scene.torso_center, scene.torso_half_extents);
    let torso = [(tx - hx, ty - hy), (tx + hx, ty + hy)];
    chart
        .draw_series([
            Rectangle::new(torso, TORSO.filled()),
            Rectangle::new(torso, ROBOT.stroke_width(1)),
        ])
        .map_err(err)?;
    for &(a, b, r) in scene.arms.iter().flatten() {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        if len > 1e-12 {
            let (nx, ny) = (-dy / len * r, dx / len * r);
            let body = vec![
                (a.0 + nx, a.1 + ny),
                (b.0 + nx, b.1 + ny),
                (b.0 - nx, b.1 - ny),
                (a.0 - nx, a.1 - ny),
            ];
            chart
                .draw_series(std::iter::once(Polygon::new(body, ROBOT.filled())))
                .map_err(err)?;
        }
        let rad = (r * px_per_m).round().max(1.0) as i32;
        chart
            .draw_series([a, b].map(|p| Circle::new(p, rad, ROBOT.filled())))
            .map_err(err)?;
    }
    Ok(())
}

/// An equal-axis map of `series` (metres) over an optional scene.
fn map_figure(
    path: &Path,
    title: &str,
    scene: Option<&Scene>,
    series: &[Series],
) -> anyhow::Result<()> {
    let mut legend: Vec<_> = series
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name.clone(), Swatch::Dot(colour(i))))
        .collect();
    let (mut xs, mut ys) = (Span::EMPTY, Span::EMPTY);
    let mut add = |(x, y): (f64, f64), r: f64| {
        xs.add(x - r);
        xs.add(x + r);
        ys.add(y - r);
        ys.add(y + r);
    };
    for p in series.iter().flat_map(|s| &s.points) {
        add(*p, 0.0);
    }
    if let Some(sc) = scene {
        legend.push(("robot".into(), Swatch::Robot));
        legend.push(("test region".into(), Swatch::Region));
        let ((tx, ty), (hx, hy)) = (sc.torso_center, sc.torso_half_extents);
        add((tx - hx, ty - hy), 0.0);
        add((tx + hx, ty + hy), 0.0);
        add(sc.region_center, 0.5 * sc.region_size);
        for &(a, b, r) in sc.arms.iter().flatten() {
            add(a, r);
            add(b, r);
        }
    }
    let area = canvas(path, (760, 760), &legend)?
        .titled(title, ("sans-serif", 18))
        .map_err(err)?;
    let dims = plot_dims(&area);
    let (xr, yr) = equal_ranges(xs, ys, dims);
    let mut chart = map_chart(&area, xr, yr)?;
    if let Some(sc) = scene {
        draw_scene(&mut chart, sc, dims.0 / (xr.1 - xr.0))?;
    }
    for (i, s) in series.iter().enumerate() {
        let (c, size) = (colour(i), 3 + 2 * (series.len() - i) as i32);
        chart
            .draw_series(s.points.iter().map(|&p| Circle::new(p, size, c.filled())))
            .map_err(err)?;
    }
    area.present().map_err(err)?;
    Ok(())
}

/// A scatter chart of `series` (x, y in metres, equal axes) into an SVG file; legend below.
/// An empty `series` writes an empty chart.
pub fn scatter_chart(path: &Path, title: &str, series: &[Series]) -> anyhow::Result<()> {
    map_figure(path, title, None, series)
}

/// Terminal object poses (Figs 4-3/4-4): an equal-axis map in metres (torso frame: +x right,
/// +y ahead) of the test region (dashed square), torso (light-grey box) and arms (grey
/// capsules) with each series' points as coloured dots on top; legend below. The axes cover
/// the whole scene and every point. Empty `series` draws just the scene.
pub fn terminal_poses(
    path: &Path,
    title: &str,
    scene: &Scene,
    series: &[Series],
) -> anyhow::Result<()> {
    map_figure(path, title, Some(scene), series)
}

/// Test outcomes by start position (Fig 4-2): one equal-axis panel per [`OutcomePanel`], side
/// by side with identical ranges (metres); points marked per [`Mark`], training starts as
/// hollow black stars on top; one shared legend below.
///
/// # Errors
/// If `panels` is empty, or on I/O failure.
pub fn outcome_panels(path: &Path, title: &str, panels: &[OutcomePanel]) -> anyhow::Result<()> {
    anyhow::ensure!(!panels.is_empty(), "outcome_panels: no panels");
    let mut legend: Vec<_> = Mark::ALL
        .iter()
        .map(|&m| (m.label().to_string(), Swatch::Mark(m)))
        .collect();
    legend.push(("training start".into(), Swatch::Start));
    let (mut xs, mut ys) = (Span::EMPTY, Span::EMPTY);
    for p in panels {
        for &(x, y) in p.points.iter().map(|(p, _)| p).chain(&p.training_starts) {
            xs.add(x);
            ys.add(y);
        }
    }
    const PANEL: u32 = 420;
    let n = panels.len() as u32;
    let area = canvas(path, (n * PANEL, PANEL + 70), &legend)?
        .titled(title, ("sans-serif", 20))
        .map_err(err)?;
    let mut ranges = None;
    for (p, cell) in panels.iter().zip(area.split_evenly((1, panels.len()))) {
        let cell = cell.titled(&p.title, ("sans-serif", 16)).map_err(err)?;
        let (xr, yr) = *ranges.get_or_insert_with(|| equal_ranges(xs, ys, plot_dims(&cell)));
        let chart = map_chart(&cell, xr, yr)?;
        let plot = chart.plotting_area();
        for &(q, m) in &p.points {
            draw_glyph(plot, q, Some(m))?;
        }
        for &q in &p.training_starts {
            draw_glyph(plot, q, None)?;
        }
    }
    area.present().map_err(err)?;
    Ok(())
}
