//! Plots of dpmc's results, each written as PNG and SVG: titled, axes labelled with units, a
//! legend. Two shapes cover the reports: an x-y [`Chart`] (points with error bars, lines, bars,
//! an optional y = x line) and a heading [`Polar`] (0 deg up, clockwise, as capability plots are
//! drawn). The text is DejaVu Sans, embedded (`assets/`), so plots look the same on every machine.

use std::path::{Path, PathBuf};

use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    /// Filled circles, with vertical error bars where `y_err` is given.
    Points,
    /// A polyline through the points in order, each point marked.
    Line,
    /// A dashed polyline, each point marked, drawn wider: the reference a plot is read against
    /// (e.g. the intact capability over the failures), visible where another line lies on it.
    Dashed,
    /// Vertical bars centred on each x, `width` wide (a histogram).
    Bars { width: f64 },
    /// Hollow circles (e.g. dominated points beside a front).
    Hollow,
}

/// One series of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Half-widths of vertical error bars, one per point, or empty.
    pub y_err: Vec<f64>,
    /// Error bars as intervals [low, high], one per point (an asymmetric bootstrap interval),
    /// or empty; drawn in place of `y_err` where given.
    pub y_bounds: Vec<[f64; 2]>,
    pub mark: Mark,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark) -> Self {
        Self {
            label: label.into(),
            points,
            y_err: Vec::new(),
            y_bounds: Vec::new(),
            mark,
        }
    }

    pub fn with_errors(mut self, y_err: Vec<f64>) -> Self {
        self.y_err = y_err;
        self
    }

    pub fn with_bounds(mut self, y_bounds: Vec<[f64; 2]>) -> Self {
        self.y_bounds = y_bounds;
        self
    }

    /// The error bar of point `k`: its interval, or the point plus and minus its half-width.
    fn bar(&self, k: usize) -> Option<[f64; 2]> {
        let y = self.points[k].1;
        match (self.y_bounds.get(k), self.y_err.get(k)) {
            (Some(b), _) if b[0].is_finite() && b[1].is_finite() => Some(*b),
            (_, Some(&u)) if u.is_finite() => Some([y - u, y + u]),
            _ => None,
        }
    }
}

/// An x-y chart.
#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    /// Axis labels with units, e.g. "measured D (N, model scale)".
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Draw the line y = x (simulation against measurement).
    pub diagonal: bool,
    /// Vertical reference lines at x, labelled (e.g. a distribution's P90 and most probable
    /// maximum).
    pub marks: Vec<(String, f64)>,
    /// The y axis counts things: integer ticks only.
    pub counts: bool,
}

/// A polar plot over heading: 0 deg up, clockwise; radius in `radial_label`'s unit.
#[derive(Clone, Debug)]
pub struct Polar {
    pub title: String,
    pub radial_label: String,
    /// Points are (heading deg, radius); a `Line` series is closed round the circle when its
    /// headings go all the way round (no gap over 90 deg).
    pub series: Vec<Series>,
    /// Outer radius; `None` takes the largest value.
    pub max_radius: Option<f64>,
    /// Reference circles, labelled (e.g. the watch-circle criterion of 5 m), drawn dashed.
    pub circles: Vec<(String, f64)>,
}

/// Where a plot drew its legend and its data, in the image's pixels: what the layout test
/// checks (no legend over a data mark).
#[derive(Clone, Debug, Default)]
pub struct Layout {
    /// The legend box: left, top, right, bottom.
    pub legend: [i32; 4],
    /// Every data mark drawn (a point, a bar's top corners, an error bar's ends).
    pub marks: Vec<(i32, i32)>,
}

impl Layout {
    /// The marks inside the legend box.
    pub fn covered(&self) -> Vec<(i32, i32)> {
        let [l, t, r, b] = self.legend;
        self.marks
            .iter()
            .copied()
            .filter(|&(x, y)| x >= l && x <= r && y >= t && y <= b)
            .collect()
    }
}

/// How a legend entry is drawn, as its series is.
#[derive(Clone, Copy, Debug)]
enum Swatch {
    Box,
    Line,
    Dashed,
    Dot,
    Ring,
}

/// One legend line.
struct Entry {
    label: String,
    colour: RGBColor,
    swatch: Swatch,
}

impl Swatch {
    fn of(mark: Mark) -> Swatch {
        match mark {
            Mark::Points => Swatch::Dot,
            Mark::Hollow => Swatch::Ring,
            Mark::Line => Swatch::Line,
            Mark::Dashed => Swatch::Dashed,
            Mark::Bars { .. } => Swatch::Box,
        }
    }
}

/// Line height of a legend entry (px).
const LEGEND_LINE: i32 = 22;

/// The legend drawn in `area` (outside the data), one entry per line from its top left; returns
/// its box in the image's pixels.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[Entry]) -> Result<[i32; 4], String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (w, _) = area.dim_in_pixel();
    let (x0, y0) = area.get_base_pixel();
    let h = LEGEND_LINE * entries.len() as i32 + 10;
    area.draw(&Rectangle::new([(2, 2), (w as i32 - 4, h)], BLACK.mix(0.4)))
        .map_err(|x| e(&x))?;
    for (k, en) in entries.iter().enumerate() {
        let y = 6 + LEGEND_LINE * k as i32 + LEGEND_LINE / 2;
        let c = en.colour;
        let (a, b) = (10, 34);
        let r = match en.swatch {
            Swatch::Box => area.draw(&Rectangle::new([(a + 4, y - 6), (b - 4, y + 6)], c.mix(0.6).filled())),
            Swatch::Line => area.draw(&PathElement::new(vec![(a, y), (b, y)], c.stroke_width(2))),
            Swatch::Dashed => area
                .draw(&PathElement::new(vec![(a, y), (a + 9, y)], c.stroke_width(3)))
                .and_then(|_| area.draw(&PathElement::new(vec![(a + 15, y), (b, y)], c.stroke_width(3)))),
            Swatch::Dot => area.draw(&Circle::new((a + 12, y), 4, c.filled())),
            Swatch::Ring => area.draw(&Circle::new((a + 12, y), 4, c.stroke_width(2))),
        };
        r.map_err(|x| e(&x))?;
        area.draw(&Text::new(
            en.label.clone(),
            (b + 8, y - 8),
            (FONT, 13).into_font().color(&BLACK),
        ))
        .map_err(|x| e(&x))?;
    }
    Ok([x0 + 2, y0 + 2, x0 + w as i32 - 4, y0 + h])
}

/// The unit in an axis label: the text in its last parentheses up to a comma ("largest radius
/// (m, full scale)" -> "m"); empty where there is none.
fn unit_of(label: &str) -> &str {
    label
        .rfind('(')
        .and_then(|i| label[i + 1..].split([',', ')']).next())
        .map_or("", str::trim)
}

/// A value for a legend: 4 significant figures, trailing zeros dropped.
fn short(v: f64) -> String {
    let s = crate::report::summary::sig_figs(v, 4);
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A plot that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    pub path: PathBuf,
    pub message: String,
}

const WIDTH: u32 = 960;
const HEIGHT: u32 = 640;
const FONT: &str = "sans-serif";

fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, include_bytes!("../../assets/DejaVuSans.ttf"))
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans is a valid font");
    });
}

/// Something drawn on any plotters backend.
trait Draw {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Vec<Layout>, String>;
}

/// The layouts of `plot` drawn at `size` (into memory, as SVG): one per chart.
fn layouts(size: (u32, u32), plot: &impl Draw) -> Result<Vec<Layout>, String> {
    register_font();
    let mut text = String::new();
    let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
    plot.draw(&root)
}

/// `stem`.png and `stem`.svg, drawn by `plot` on each backend into memory, then written
/// atomically (never through an existing path, see [`crate::io::write_atomic`]).
fn both(stem: &Path, size: (u32, u32), plot: &impl Draw) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let fail = |p: &Path, message: String| PlotError {
        path: p.to_path_buf(),
        message,
    };
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        plot.draw(&root).map_err(|m| fail(&png, m))?;
        root.present().map_err(|e| fail(&png, e.to_string()))?;
    }
    let mut encoded = Vec::new();
    image::codecs::png::PngEncoder::new(&mut encoded)
        .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
        .map_err(|e| fail(&png, e.to_string()))?;
    crate::io::write_atomic(&png, &encoded).map_err(|e| fail(&png, e.cause.to_string()))?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        plot.draw(&root).map_err(|m| fail(&svg, m))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    crate::io::write_atomic(&svg, text.as_bytes()).map_err(|e| fail(&svg, e.cause.to_string()))?;
    Ok(vec![png, svg])
}

/// Whether headings (the points' first coordinates, deg) go all the way round: no gap over
/// 90 deg, so a line through them is closed.
fn covers_the_circle(points: &[(f64, f64)]) -> bool {
    let mut h: Vec<f64> = points.iter().map(|p| p.0.rem_euclid(360.0)).collect();
    h.sort_by(f64::total_cmp);
    let widest = h
        .windows(2)
        .map(|w| w[1] - w[0])
        .chain(h.first().zip(h.last()).map(|(a, b)| a + 360.0 - b))
        .fold(0.0, f64::max);
    widest <= 90.0
}

fn range(values: impl Iterator<Item = f64>, include_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if include_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

impl Chart {
    /// Write `stem`.png and `stem`.svg; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
        both(stem, (WIDTH, HEIGHT), self)
    }
}

impl Chart {
    /// The axes' ranges: every bar's width, error bar and reference mark inside, zero in a
    /// histogram's, and one square range for a plot against y = x.
    fn extent(&self) -> (f64, f64, f64, f64) {
        let bars = self.series.iter().any(|s| matches!(s.mark, Mark::Bars { .. }));
        let xs = self.series.iter().flat_map(|s| {
            let w = match s.mark {
                Mark::Bars { width } => width / 2.0,
                _ => 0.0,
            };
            s.points.iter().flat_map(move |p| [p.0 - w, p.0 + w])
        });
        // The reference marks are inside the x range, so each is drawn where it belongs.
        let xs = xs.chain(self.marks.iter().map(|m| m.1).filter(|x| x.is_finite()));
        let ys = self.series.iter().flat_map(|s| {
            (0..s.points.len()).flat_map(move |i| {
                let y = s.points[i].1;
                s.bar(i).map_or([y, y], |b| b)
            })
        });
        let (mut x0, mut x1) = range(xs, false);
        let (mut y0, mut y1) = range(ys, bars);
        if self.diagonal {
            let (lo, hi) = (x0.min(y0), x1.max(y1));
            (x0, x1, y0, y1) = (lo, hi, lo, hi);
        }
        (x0, x1, y0, y1)
    }

    /// Where the chart draws its legend and data at the size it is saved at.
    pub fn layout(&self) -> Result<Vec<Layout>, String> {
        layouts((WIDTH, HEIGHT), self)
    }
}

/// The fraction of a chart's width its legend column takes, right of the data.
const LEGEND_WIDTH: f64 = 0.30;

impl Draw for Chart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Vec<Layout>, String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (x0, x1, y0, y1) = self.extent();
        let body = root.titled(&self.title, (FONT, 22)).map_err(|x| e(&x))?;
        let (w, _) = body.dim_in_pixel();
        let (data_area, legend_area) = body.split_horizontally(w as f64 * (1.0 - LEGEND_WIDTH));
        let mut chart = ChartBuilder::on(&data_area)
            .margin(12)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        let int_label = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round())
            } else {
                String::new()
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17));
        if self.counts {
            // Integer ticks only (a count of seeds is never 2.5).
            let span = (y1 - y0).max(1.0);
            mesh.y_labels((span.ceil() as usize + 1).min(11))
                .y_label_formatter(&int_label);
        }
        mesh.draw().map_err(|x| e(&x))?;
        let mut entries = Vec::new();
        let mut marks = Vec::new();
        let unit = unit_of(&self.x_label);
        for (k, (label, x)) in self.marks.iter().enumerate() {
            let c = colour(self.series.len() + k);
            chart
                .draw_series(DashedLineSeries::new([(*x, y0), (*x, y1)], 8, 5, c.stroke_width(2)))
                .map_err(|x| e(&x))?;
            entries.push(Entry {
                label: format!("{label} = {} {unit}", short(*x)).trim_end().to_string(),
                colour: c,
                swatch: Swatch::Dashed,
            });
        }
        if self.diagonal {
            chart
                .draw_series(LineSeries::new([(x0, x0), (x1, x1)], BLACK.mix(0.5).stroke_width(1)))
                .map_err(|x| e(&x))?;
            entries.push(Entry {
                label: "S = D".into(),
                colour: RGBColor(128, 128, 128),
                swatch: Swatch::Line,
            });
        }
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            for k in 0..s.points.len() {
                let p = s.points[k];
                if let Some([lo, hi]) = s.bar(k) {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(p.0, lo), (p.0, hi)],
                            c.stroke_width(1),
                        )))
                        .map_err(|x| e(&x))?;
                    marks.push(chart.backend_coord(&(p.0, lo)));
                    marks.push(chart.backend_coord(&(p.0, hi)));
                }
                marks.push(chart.backend_coord(&p));
            }
            match s.mark {
                Mark::Points | Mark::Hollow => {
                    let style = if s.mark == Mark::Points {
                        c.filled()
                    } else {
                        c.stroke_width(2)
                    };
                    chart
                        .draw_series(s.points.iter().map(|p| Circle::new(*p, 4, style)))
                        .map_err(|x| e(&x))?;
                }
                Mark::Line | Mark::Dashed => {
                    let dashed = s.mark == Mark::Dashed;
                    chart
                        .draw_series(
                            s.points
                                .iter()
                                .map(|p| Circle::new(*p, if dashed { 5 } else { 3 }, c.filled())),
                        )
                        .map_err(|x| e(&x))?;
                    if dashed {
                        chart
                            .draw_series(DashedLineSeries::new(
                                s.points.iter().copied(),
                                10,
                                6,
                                c.stroke_width(3),
                            ))
                            .map_err(|x| e(&x))?;
                    } else {
                        chart
                            .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                            .map_err(|x| e(&x))?;
                    }
                }
                Mark::Bars { width } => {
                    chart
                        .draw_series(s.points.iter().map(|p| {
                            Rectangle::new(
                                [(p.0 - width / 2.0, 0.0), (p.0 + width / 2.0, p.1)],
                                c.mix(0.6).filled(),
                            )
                        }))
                        .map_err(|x| e(&x))?;
                    for p in &s.points {
                        marks.push(chart.backend_coord(&(p.0 - width / 2.0, p.1)));
                        marks.push(chart.backend_coord(&(p.0 + width / 2.0, p.1)));
                    }
                }
            }
            entries.push(Entry {
                label: s.label.clone(),
                colour: c,
                swatch: Swatch::of(s.mark),
            });
        }
        let legend = draw_legend(&legend_area.margin(40, 8, 4, 8), &entries)?;
        Ok(vec![Layout { legend, marks }])
    }
}

/// Several charts on one image, `cols` wide (e.g. one histogram per condition, a page of them).
pub struct Pages<'a> {
    pub charts: &'a [Chart],
    pub cols: usize,
}

impl Pages<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.charts.len().div_ceil(self.cols.max(1)) as u32;
        (WIDTH * self.cols as u32 * 3 / 4, HEIGHT * rows * 3 / 4)
    }

    /// Write `stem`.png and `stem`.svg; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
        both(stem, self.size(), self)
    }
}

impl Pages<'_> {
    /// Where each chart draws its legend and data at the size the page is saved at.
    pub fn layout(&self) -> Result<Vec<Layout>, String> {
        layouts(self.size(), self)
    }
}

impl Draw for Pages<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Vec<Layout>, String> {
        root.fill(&WHITE).map_err(|x| x.to_string())?;
        let rows = self.charts.len().div_ceil(self.cols.max(1));
        let mut out = Vec::new();
        for (area, chart) in root.split_evenly((rows, self.cols.max(1))).iter().zip(self.charts) {
            out.extend(chart.draw(area)?);
        }
        Ok(out)
    }
}

/// A round number of about `x / 4`, for the rings of a polar plot.
fn ring_step(x: f64) -> f64 {
    let raw = x / 4.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

impl Polar {
    /// The image size: a square polar above a legend of one line per entry.
    fn size(&self) -> (u32, u32) {
        let entries = (self.series.len() + self.circles.len()) as u32;
        (820, 820 + LEGEND_LINE as u32 * entries + 24)
    }

    /// Write `stem`.png and `stem`.svg; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
        both(stem, self.size(), self)
    }

    /// Where the polar draws its legend and data at the size it is saved at.
    pub fn layout(&self) -> Result<Vec<Layout>, String> {
        layouts(self.size(), self)
    }
}

impl Draw for Polar {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Vec<Layout>, String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let rmax = self
            .series
            .iter()
            .flat_map(|s| (0..s.points.len()).map(move |k| s.bar(k).map_or(s.points[k].1, |b| b[1])))
            .chain(self.circles.iter().map(|c| c.1))
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let rmax = self.max_radius.unwrap_or(rmax).max(1e-9);
        let step = ring_step(rmax);
        let outer = (rmax / step).ceil() * step;
        let lim = outer * 1.18;
        let body = root.titled(&self.title, (FONT, 22)).map_err(|x| e(&x))?;
        let (w, _) = body.dim_in_pixel();
        let (polar_area, legend_area) = body.split_vertically(w.saturating_sub(40));
        let mut chart = ChartBuilder::on(&polar_area)
            .margin(16)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(|x| e(&x))?;
        let xy = |deg: f64, r: f64| {
            let a = deg.to_radians();
            (r * a.sin(), r * a.cos())
        };
        let grey = BLACK.mix(0.25);
        let mut rings = Vec::new();
        let mut r = step;
        while r <= outer + 1e-9 * outer {
            let ring: Vec<(f64, f64)> = (0..=360).map(|d| xy(d as f64, r)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(ring, grey)))
                .map_err(|x| e(&x))?;
            rings.push(r);
            r += step;
        }
        for d in (0..360).step_by(30) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, 0.0), xy(d as f64, outer)],
                    grey,
                )))
                .map_err(|x| e(&x))?;
            let (x, y) = xy(d as f64, outer * 1.09);
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{d}°"),
                    (x - outer * 0.03, y + outer * 0.02),
                    (FONT, 15),
                )))
                .map_err(|x| e(&x))?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                self.radial_label.clone(),
                (-lim * 0.98, -lim * 0.92),
                (FONT, 15),
            )))
            .map_err(|x| e(&x))?;
        let mut entries = Vec::new();
        let mut marks = Vec::new();
        for (k, (label, radius)) in self.circles.iter().enumerate() {
            let c = colour(self.series.len() + k);
            let ring: Vec<(f64, f64)> = (0..=360).map(|d| xy(d as f64, radius.min(outer))).collect();
            chart
                .draw_series(DashedLineSeries::new(ring, 8, 5, c.stroke_width(2)))
                .map_err(|x| e(&x))?;
            entries.push(Entry {
                label: format!("{label} = {} {}", short(*radius), unit_of(&self.radial_label))
                    .trim_end()
                    .to_string(),
                colour: c,
                swatch: Swatch::Dashed,
            });
        }
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = s.points.iter().map(|p| xy(p.0, p.1.min(outer))).collect();
            for k in 0..s.points.len() {
                if let Some([lo, hi]) = s.bar(k) {
                    let h = s.points[k].0;
                    let (a, b) = (xy(h, lo.clamp(0.0, outer)), xy(h, hi.clamp(0.0, outer)));
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![a, b], c.stroke_width(2))))
                        .map_err(|x| e(&x))?;
                    marks.push(chart.backend_coord(&a));
                    marks.push(chart.backend_coord(&b));
                }
            }
            marks.extend(pts.iter().map(|p| chart.backend_coord(p)));
            match s.mark {
                Mark::Line => {
                    let mut closed = pts.clone();
                    if let (Some(f), true) = (pts.first(), covers_the_circle(&s.points)) {
                        closed.push(*f);
                    }
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())))
                        .map_err(|x| e(&x))?;
                    chart
                        .draw_series(LineSeries::new(closed, c.stroke_width(2)))
                        .map_err(|x| e(&x))?;
                }
                Mark::Dashed => {
                    let mut closed = pts.clone();
                    if pts.len() > 2 && covers_the_circle(&s.points) {
                        closed.push(pts[0]);
                    }
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 5, c.stroke_width(2))))
                        .map_err(|x| e(&x))?;
                    chart
                        .draw_series(DashedLineSeries::new(closed, 10, 6, c.stroke_width(3)))
                        .map_err(|x| e(&x))?;
                }
                _ => {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))
                        .map_err(|x| e(&x))?;
                }
            }
            entries.push(Entry {
                label: s.label.clone(),
                colour: c,
                swatch: Swatch::of(s.mark),
            });
        }
        // The ring labels last, each on a white box, so no line is drawn over them.
        for r in rings {
            let at = chart.backend_coord(&xy(8.0, r));
            let text = format!("{}", (r * 1e6).round() / 1e6);
            let wpx = 8 * text.len() as i32 + 6;
            let (bx, by) = polar_area.get_base_pixel();
            let (x, y) = (at.0 - bx, at.1 - by);
            polar_area
                .draw(&Rectangle::new(
                    [(x - 2, y - 2), (x + wpx, y + 15)],
                    WHITE.mix(0.85).filled(),
                ))
                .map_err(|x| e(&x))?;
            polar_area
                .draw(&Text::new(text, (x, y), (FONT, 13)))
                .map_err(|x| e(&x))?;
        }
        let legend = draw_legend(&legend_area.margin(0, 4, 16, 16), &entries)?;
        Ok(vec![Layout { legend, marks }])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_are_round_numbers() {
        assert_eq!(ring_step(10.0), 2.5);
        assert_eq!(ring_step(7.3), 2.0);
        assert_eq!(ring_step(0.9), 0.25);
    }

    /// Every plot kind, drawn with data that reach every corner of its axes: no legend box
    /// covers a data mark (points, error-bar ends, bar tops), from the drawn pixel coordinates,
    /// and every legend holds one line per entry.
    #[test]
    fn no_legend_covers_a_data_mark() {
        let corners = vec![(0.0, 0.0), (10.0, 0.2), (0.3, 9.8), (9.7, 10.0), (5.0, 5.0)];
        let scatter = Chart {
            title: "S against D".into(),
            x_label: "measured D (N)".into(),
            y_label: "simulated S (N)".into(),
            series: vec![
                Series::new("head", corners.clone(), Mark::Points).with_errors(vec![0.5; 5]),
                Series::new("front", corners.clone(), Mark::Line),
                Series::new("dominated", corners.clone(), Mark::Hollow),
            ],
            diagonal: true,
            marks: Vec::new(),
            counts: false,
        };
        let histogram = Chart {
            title: "dp, environment none, gains dp, 0 deg (8 seeds)".into(),
            x_label: "largest radius per record (m)".into(),
            y_label: "seeds (-)".into(),
            series: vec![Series::new(
                "per-seed maxima",
                (0..10).map(|i| (i as f64, [9.0, 1.0][i % 2])).collect(),
                Mark::Bars { width: 0.9 },
            )],
            diagonal: false,
            marks: vec![("P90".into(), 8.1), ("Gumbel MPM".into(), 0.4)],
            counts: true,
        };
        let page = Pages {
            charts: &[
                histogram.clone(),
                histogram.clone(),
                histogram.clone(),
                histogram.clone(),
            ],
            cols: 3,
        };
        let polar =
            Polar {
                title: "capability".into(),
                radial_label: "number (-)".into(),
                series: vec![
                    Series::new(
                        "intact",
                        (0..36).map(|i| (i as f64 * 10.0, 10.0)).collect(),
                        Mark::Dashed,
                    ),
                    Series::new(
                        "failure",
                        (0..36).map(|i| (i as f64 * 10.0, 3.0 + (i % 7) as f64)).collect(),
                        Mark::Line,
                    ),
                    Series::new("static", vec![(0.0, 9.0), (30.0, 10.0), (330.0, 10.0)], Mark::Points)
                        .with_bounds(vec![[8.0, 10.0]; 3]),
                ],
                max_radius: None,
                circles: vec![("criterion".into(), 10.0)],
            };
        let all = [
            ("scatter", scatter.layout().unwrap(), 4),
            ("histogram", histogram.layout().unwrap(), 3),
            ("page", page.layout().unwrap(), 3),
            ("polar", polar.layout().unwrap(), 4),
        ];
        for (name, layouts, entries) in all {
            assert!(!layouts.is_empty(), "{name}");
            for l in layouts {
                let [a, b, c, d] = l.legend;
                assert!(c > a && d - b >= LEGEND_LINE * entries, "{name}: legend {:?}", l.legend);
                assert!(l.marks.len() >= 5, "{name}: {} marks", l.marks.len());
                assert!(
                    l.covered().is_empty(),
                    "{name}: legend {:?} covers {:?}",
                    l.legend,
                    l.covered()
                );
            }
        }
    }

    #[test]
    fn legend_values_carry_the_axis_unit() {
        assert_eq!(unit_of("largest radius after the failure (m, full scale)"), "m");
        assert_eq!(unit_of("seeds"), "");
        assert_eq!(short(5.0), "5");
        assert_eq!(short(12.3456), "12.35");
    }

    #[test]
    fn a_chart_and_a_polar_are_written_as_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let chart = Chart {
            title: "S against D".into(),
            x_label: "measured D (N)".into(),
            y_label: "simulated S (N)".into(),
            series: vec![Series::new("head", vec![(1.0, 1.1), (2.0, 1.8)], Mark::Points).with_errors(vec![0.1, 0.2])],
            diagonal: true,
            marks: Vec::new(),
            counts: false,
        };
        let files = chart.save(&dir.path().join("sd")).unwrap();
        let polar = Polar {
            title: "radius".into(),
            radial_label: "P90 radius (m)".into(),
            series: vec![Series::new(
                "P90",
                (0..36).map(|i| (i as f64 * 10.0, 3.0)).collect(),
                Mark::Line,
            )],
            max_radius: None,
            circles: vec![("criterion".into(), 2.5)],
        };
        let more = polar.save(&dir.path().join("polar")).unwrap();
        for f in files.iter().chain(&more) {
            let bytes = std::fs::read(f).unwrap();
            assert!(bytes.len() > 1000, "{} is {} bytes", f.display(), bytes.len());
            if f.extension().unwrap() == "png" {
                assert_eq!(&bytes[1..4], b"PNG");
            } else {
                let text = String::from_utf8(bytes).unwrap();
                assert!(text.contains("<svg") && text.contains("radius") || text.contains("S against D"));
            }
        }
    }
}

/// Markdown image links to the PNGs among `files` (relative to `dir`), under a "Plots" heading.
pub fn markdown_links(files: &[std::path::PathBuf], dir: &std::path::Path) -> String {
    let mut s = String::from("\n## Plots\n\n");
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "png")) {
        let rel = f.strip_prefix(dir).unwrap_or(f);
        s += &format!("![{}]({})\n\n", rel.display(), rel.display());
    }
    s
}
