//! Plots of dpmc's results, each written as PNG and SVG: titled, axes labelled with units, a
//! legend. Two shapes cover the reports: an x-y [`Chart`] (points with error bars, lines, bars,
//! an optional y = x line) and a heading [`Polar`] (0 deg up, clockwise, as capability plots are
//! drawn). The text is DejaVu Sans, embedded (`assets/`), so plots look the same on every machine.

use std::path::{Path, PathBuf};

use image::ImageEncoder;
use plotters::coord::types::RangedCoordf64;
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
    pub mark: Mark,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark) -> Self {
        Self {
            label: label.into(),
            points,
            y_err: Vec::new(),
            mark,
        }
    }

    pub fn with_errors(mut self, y_err: Vec<f64>) -> Self {
        self.y_err = y_err;
        self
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
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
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

impl Draw for Chart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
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
            s.points.iter().enumerate().flat_map(move |(i, p)| {
                let u = s.y_err.get(i).copied().unwrap_or(0.0);
                [p.1 - u, p.1 + u]
            })
        });
        let (mut x0, mut x1) = range(xs, false);
        let (mut y0, mut y1) = range(ys, bars);
        if self.diagonal {
            let (lo, hi) = (x0.min(y0), x1.max(y1));
            (x0, x1, y0, y1) = (lo, hi, lo, hi);
        }
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 26))
            .margin(16)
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
            .axis_desc_style((FONT, 18));
        if self.counts {
            // Integer ticks only (a count of seeds is never 2.5).
            let span = (y1 - y0).max(1.0);
            mesh.y_labels((span.ceil() as usize + 1).min(11))
                .y_label_formatter(&int_label);
        }
        mesh.draw().map_err(|x| e(&x))?;
        for (k, (label, x)) in self.marks.iter().enumerate() {
            let c = colour(self.series.len() + k);
            let style = c.stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new([(*x, y0), (*x, y1)], 8, 5, style))
                .map_err(|x| e(&x))?
                .label(format!("{label} {x:.3}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
        }
        if self.diagonal {
            chart
                .draw_series(LineSeries::new([(x0, x0), (x1, x1)], BLACK.mix(0.5).stroke_width(1)))
                .map_err(|x| e(&x))?
                .label("S = D")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5)));
        }
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            let anno = match s.mark {
                Mark::Points | Mark::Hollow => {
                    let filled = s.mark == Mark::Points;
                    for (k, p) in s.points.iter().enumerate() {
                        if let Some(&u) = s.y_err.get(k) {
                            chart
                                .draw_series(std::iter::once(PathElement::new(
                                    vec![(p.0, p.1 - u), (p.0, p.1 + u)],
                                    c.stroke_width(1),
                                )))
                                .map_err(|x| e(&x))?;
                        }
                    }
                    let style = if filled { c.filled() } else { c.stroke_width(2) };
                    chart
                        .draw_series(s.points.iter().map(|p| Circle::new(*p, 4, style)))
                        .map_err(|x| e(&x))?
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
                            .map_err(|x| e(&x))?
                    } else {
                        chart
                            .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                            .map_err(|x| e(&x))?
                    }
                }
                Mark::Bars { width } => chart
                    .draw_series(s.points.iter().map(|p| {
                        Rectangle::new(
                            [(p.0 - width / 2.0, 0.0), (p.0 + width / 2.0, p.1)],
                            c.mix(0.6).filled(),
                        )
                    }))
                    .map_err(|x| e(&x))?,
            };
            anno.label(&s.label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// Several charts on one image, `cols` wide (e.g. one histogram per condition, a page of them).
pub struct Pages<'a> {
    pub charts: &'a [Chart],
    pub cols: usize,
}

impl Pages<'_> {
    /// Write `stem`.png and `stem`.svg; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
        let rows = self.charts.len().div_ceil(self.cols.max(1)) as u32;
        both(stem, (WIDTH * self.cols as u32 * 3 / 4, HEIGHT * rows * 3 / 4), self)
    }
}

impl Draw for Pages<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(|x| x.to_string())?;
        let rows = self.charts.len().div_ceil(self.cols.max(1));
        for (area, chart) in root.split_evenly((rows, self.cols.max(1))).iter().zip(self.charts) {
            chart.draw(area)?;
        }
        Ok(())
    }
}

type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The legend box of a chart, at `pos`.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart2d<'a, DB>, pos: SeriesLabelPosition) -> Result<(), String> {
    chart
        .configure_series_labels()
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .position(pos)
        .draw()
        .map_err(|x| x.to_string())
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
    /// Write `stem`.png and `stem`.svg; returns their paths.
    pub fn save(&self, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
        both(stem, (820, 860), self)
    }
}

impl Draw for Polar {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let rmax = self
            .max_radius
            .unwrap_or_else(|| {
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().map(|p| p.1))
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max)
            })
            .max(1e-9);
        let step = ring_step(rmax);
        let outer = (rmax / step).ceil() * step;
        let lim = outer * 1.18;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 24))
            .margin(16)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(|x| e(&x))?;
        let xy = |deg: f64, r: f64| {
            let a = deg.to_radians();
            (r * a.sin(), r * a.cos())
        };
        let grey = BLACK.mix(0.25);
        let mut r = step;
        while r <= outer + 1e-9 * outer {
            let ring: Vec<(f64, f64)> = (0..=360).map(|d| xy(d as f64, r)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(ring, grey)))
                .map_err(|x| e(&x))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{}", (r * 1e6).round() / 1e6),
                    xy(8.0, r),
                    (FONT, 13),
                )))
                .map_err(|x| e(&x))?;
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
        for (i, s) in self.series.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = s.points.iter().map(|p| xy(p.0, p.1.min(outer))).collect();
            let anno = match s.mark {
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
                        .map_err(|x| e(&x))?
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
                        .map_err(|x| e(&x))?
                }
                _ => chart
                    .draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))
                    .map_err(|x| e(&x))?,
            };
            anno.label(&s.label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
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
