//! PNG plots of scenario results (tracking path, errors over time) and of
//! logarithmic latency histograms.

use crate::font;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Why a plot could not be written.
#[derive(Debug)]
pub struct PlotError {
    /// PNG file.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for PlotError {}

/// Line colours, in the order series are drawn.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

const CAPTION_SIZE: u32 = 24;
const LABEL_SIZE: u32 = 16;

fn fail(path: &Path, reason: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Range of the finite values, widened by 5 % (and to a unit span if flat).
fn padded_range(values: impl Iterator<Item = f64>) -> Option<Range<f64>> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let span = hi - lo;
    let pad = if span > 0.0 { 0.05 * span } else { 0.5 };
    Some(lo - pad..hi + pad)
}

fn finite(points: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

fn open(path: &Path, size: (u32, u32)) -> Result<DrawingArea<BitMapBackend<'_>, Shift>, PlotError> {
    font::ensure_registered();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(path, e))?;
    Ok(root)
}

/// Plots the planar path of the robot (`actual`) over the `reference` path,
/// with equal scales on both axes (m).
pub fn plot_xy_path(
    path: impl AsRef<Path>,
    reference: &[(f64, f64)],
    actual: &[(f64, f64)],
    title: &str,
) -> Result<(), PlotError> {
    let path = path.as_ref();
    let all = || finite(reference).chain(finite(actual));
    let (Some(xr), Some(yr)) = (
        padded_range(all().map(|p| p.0)),
        padded_range(all().map(|p| p.1)),
    ) else {
        return Err(fail(path, "no finite point to plot"));
    };
    // Equal metres per pixel on both axes: the plotting area is square.
    let span = (xr.end - xr.start).max(yr.end - yr.start);
    let xc = 0.5 * (xr.start + xr.end);
    let yc = 0.5 * (yr.start + yr.end);
    let xr = xc - 0.5 * span..xc + 0.5 * span;
    let yr = yc - 0.5 * span..yc + 0.5 * span;

    let (label_x, label_y, margin, caption) = (50, 70, 15, 40);
    let side = 700;
    let size = (
        side + label_y + 2 * margin,
        side + label_x + caption + 2 * margin,
    );
    let root = open(path, size)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, CAPTION_SIZE))
        .margin(margin)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| fail(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((font::FAMILY, LABEL_SIZE))
        .draw()
        .map_err(|e| fail(path, e))?;
    for (i, (name, points)) in [("reference", reference), ("actual", actual)]
        .into_iter()
        .enumerate()
    {
        let color = PALETTE[i];
        chart
            .draw_series(LineSeries::new(finite(points), color.stroke_width(2)))
            .map_err(|e| fail(path, e))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    draw_legend(&mut chart, path)?;
    root.present().map_err(|e| fail(path, e))
}

fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    path: &Path,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((font::FAMILY, LABEL_SIZE))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| fail(path, e))
}

/// How an [`XyLayer`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XyStyle {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// A thin line (context, e.g. a true path under estimates).
    Thin,
    /// Markers at the points (no line), e.g. measured poses.
    Markers,
}

/// One layer of [`plot_xy_layers`]: points (m) with a label (empty: not in
/// the legend), a style and a palette colour.
#[derive(Debug, Clone, Copy)]
pub struct XyLayer<'a> {
    /// Legend label ("" leaves it out).
    pub label: &'a str,
    /// Points (x, y), m.
    pub points: &'a [(f64, f64)],
    /// Style.
    pub style: XyStyle,
    /// Index into the palette (blue, red, green, orange, purple, cyan; 6: grey, 7: black).
    pub color: usize,
}

fn layer_color(i: usize) -> RGBColor {
    match i {
        6 => RGBColor(150, 150, 150),
        7 => BLACK,
        _ => PALETTE[i % PALETTE.len()],
    }
}

/// Plots planar layers (paths, markers) with equal scales on both axes (m).
pub fn plot_xy_layers(
    path: impl AsRef<Path>,
    layers: &[XyLayer<'_>],
    title: &str,
) -> Result<(), PlotError> {
    let path = path.as_ref();
    let all = || layers.iter().flat_map(|l| finite(l.points));
    let (Some(xr), Some(yr)) = (
        padded_range(all().map(|p| p.0)),
        padded_range(all().map(|p| p.1)),
    ) else {
        return Err(fail(path, "no finite point to plot"));
    };
    let span = (xr.end - xr.start).max(yr.end - yr.start);
    let xc = 0.5 * (xr.start + xr.end);
    let yc = 0.5 * (yr.start + yr.end);
    let xr = xc - 0.5 * span..xc + 0.5 * span;
    let yr = yc - 0.5 * span..yc + 0.5 * span;
    let (label_x, label_y, margin, caption) = (50, 70, 15, 40);
    let side = 700;
    let size = (
        side + label_y + 2 * margin,
        side + label_x + caption + 2 * margin,
    );
    let root = open(path, size)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, CAPTION_SIZE))
        .margin(margin)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| fail(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((font::FAMILY, LABEL_SIZE))
        .draw()
        .map_err(|e| fail(path, e))?;
    let mut labelled = false;
    for layer in layers {
        let color = layer_color(layer.color);
        let points: Vec<(f64, f64)> = finite(layer.points).collect();
        let points = points.into_iter();
        let drawn = match layer.style {
            XyStyle::Line => chart.draw_series(LineSeries::new(points, color.stroke_width(2))),
            XyStyle::Thin => chart.draw_series(LineSeries::new(points, color.stroke_width(1))),
            XyStyle::Dashed => {
                chart.draw_series(DashedLineSeries::new(points, 8, 5, color.stroke_width(2)))
            }
            XyStyle::Markers => {
                chart.draw_series(points.map(|p| Cross::new(p, 6, color.stroke_width(2))))
            }
        }
        .map_err(|e| fail(path, e))?;
        if !layer.label.is_empty() {
            labelled = true;
            let style = layer.style;
            drawn.label(layer.label).legend(move |(x, y)| match style {
                XyStyle::Markers => {
                    PathElement::new(vec![(x + 5, y - 5), (x + 15, y + 5)], color.stroke_width(2))
                }
                _ => PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)),
            });
        }
    }
    if labelled {
        draw_legend(&mut chart, path)?;
    }
    root.present().map_err(|e| fail(path, e))
}

/// Plots named time series `(t [s], value)` on one axis.
pub fn plot_time_series(
    path: impl AsRef<Path>,
    series: &[(&str, &[(f64, f64)])],
    title: &str,
    y_label: &str,
) -> Result<(), PlotError> {
    plot_lines(path, series, title, "t [s]", y_label)
}

/// Plots named series `(x, y)` as lines on one pair of axes.
pub fn plot_lines(
    path: impl AsRef<Path>,
    series: &[(&str, &[(f64, f64)])],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<(), PlotError> {
    let path = path.as_ref();
    let all = || series.iter().flat_map(|(_, points)| finite(points));
    let (Some(tr), Some(vr)) = (
        padded_range(all().map(|p| p.0)),
        padded_range(all().map(|p| p.1)),
    ) else {
        return Err(fail(path, "no finite point to plot"));
    };
    let root = open(path, (1000, 500))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, CAPTION_SIZE))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(tr, vr)
        .map_err(|e| fail(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((font::FAMILY, LABEL_SIZE))
        .draw()
        .map_err(|e| fail(path, e))?;
    for (i, (name, points)) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(finite(points), color.stroke_width(2)))
            .map_err(|e| fail(path, e))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    draw_legend(&mut chart, path)?;
    root.present().map_err(|e| fail(path, e))
}

/// One histogram bar: `[lower, upper)` in the plotted unit, and its count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistogramBar {
    /// Lower edge (> 0: the axis is logarithmic).
    pub lower: f64,
    /// Upper edge.
    pub upper: f64,
    /// Number of samples in the bar.
    pub count: u64,
}

/// Tick label of a logarithmic axis: whole numbers from 1 up, two decimals below.
fn log_tick(v: &f64) -> String {
    if v.abs() >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// A vertical line drawn over a histogram (e.g. a latency budget).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker<'a> {
    /// Position on the x axis.
    pub x: f64,
    /// Legend text.
    pub label: &'a str,
}

/// Plots a histogram on logarithmic x and y axes (latency tails span decades
/// in both). Empty bars are skipped; the x range covers the non-empty bars
/// and the marker.
pub fn plot_log_histogram(
    path: impl AsRef<Path>,
    bars: &[HistogramBar],
    title: &str,
    x_label: &str,
    marker: Option<Marker<'_>>,
) -> Result<(), PlotError> {
    let path = path.as_ref();
    let shown: Vec<HistogramBar> = bars
        .iter()
        .copied()
        .filter(|b| b.count > 0 && b.lower > 0.0 && b.upper > b.lower)
        .collect();
    let root = open(path, (1000, 500))?;
    let (x_range, max_count) = match (
        shown.iter().map(|b| b.lower).reduce(f64::min),
        shown.iter().map(|b| b.upper).reduce(f64::max),
        shown.iter().map(|b| b.count).max(),
    ) {
        (Some(lo), Some(hi), Some(max)) => {
            let (lo, hi) = match marker {
                Some(m) if m.x > 0.0 => (lo.min(m.x), hi.max(m.x)),
                _ => (lo, hi),
            };
            (lo / 1.5..hi * 1.5, max)
        }
        // Nothing recorded: still draw titled, labelled axes.
        _ => (1.0..1000.0, 1),
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, CAPTION_SIZE))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(
            x_range.log_scale(),
            (0.5..max_count as f64 * 2.0).log_scale(),
        )
        .map_err(|e| fail(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("samples")
        .x_label_formatter(&log_tick)
        .y_label_formatter(&log_tick)
        .label_style((font::FAMILY, LABEL_SIZE))
        .draw()
        .map_err(|e| fail(path, e))?;
    chart
        .draw_series(shown.iter().map(|b| {
            Rectangle::new(
                [(b.lower, 0.5), (b.upper, b.count as f64)],
                PALETTE[0].mix(0.75).filled(),
            )
        }))
        .map_err(|e| fail(path, e))?;
    if let Some(m) = marker.filter(|m| m.x > 0.0) {
        let color = PALETTE[1];
        chart
            .draw_series(LineSeries::new(
                [(m.x, 0.5), (m.x, max_count as f64 * 2.0)],
                color.stroke_width(2),
            ))
            .map_err(|e| fail(path, e))?
            .label(m.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        draw_legend(&mut chart, path)?;
    }
    if shown.is_empty() {
        root.draw(&Text::new(
            "no samples",
            (450, 240),
            (font::FAMILY, CAPTION_SIZE).into_font(),
        ))
        .map_err(|e| fail(path, e))?;
    }
    root.present().map_err(|e| fail(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
        if let Ok(keep) = std::env::var("ETNA_KEEP_REPORT") {
            std::fs::copy(path, Path::new(&keep).join(path.file_name().unwrap())).unwrap();
        }
    }

    #[test]
    fn xy_path_and_time_series_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let reference: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let s = f64::from(i) * std::f64::consts::TAU / 200.0;
                (2.0 * s.sin(), s.sin() * s.cos())
            })
            .collect();
        let actual: Vec<(f64, f64)> = reference
            .iter()
            .map(|&(x, y)| (x + 0.05, y - 0.03))
            .collect();
        let path = dir.path().join("path.png");
        plot_xy_path(&path, &reference, &actual, "figure-eight: path").unwrap();
        assert_png(&path);

        let err: Vec<(f64, f64)> = (0..500)
            .map(|i| (f64::from(i) * 0.01, (f64::from(i) * 0.05).sin() * 0.02))
            .collect();
        let err2: Vec<(f64, f64)> = err.iter().map(|&(t, e)| (t, 0.5 * e + 0.01)).collect();
        let path = dir.path().join("errors.png");
        plot_time_series(
            &path,
            &[
                ("along-track", err.as_slice()),
                ("cross-track", err2.as_slice()),
            ],
            "figure-eight: tracking error",
            "error [m]",
        )
        .unwrap();
        assert_png(&path);
    }

    #[test]
    fn plots_without_finite_points_fail_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        let err = plot_xy_path(&path, &[], &[(f64::NAN, 0.0)], "t").unwrap_err();
        assert!(err.to_string().contains("empty.png"), "{err}");
        let err = plot_time_series(&path, &[], "t", "v").unwrap_err();
        assert!(err.to_string().contains("no finite point"), "{err}");
    }

    #[test]
    fn padded_range_widens_and_handles_flat_data() {
        let r = padded_range([3.0, 1.0].into_iter()).unwrap();
        assert!(
            (r.start - 0.9).abs() < 1e-12 && (r.end - 3.1).abs() < 1e-12,
            "{r:?}"
        );
        assert_eq!(padded_range([2.0].into_iter()), Some(1.5..2.5));
        assert_eq!(padded_range([f64::NAN].into_iter()), None);
    }
}
