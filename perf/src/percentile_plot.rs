//! Percentile curves of several latency distributions on one plot:
//! x = "nines" (−log10(1 − q): 1 = p90, 2 = p99, 3 = p99.9), y = latency on a
//! log axis. Tails of different transports or loops compare at a glance.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

/// The telemetry crate's bundled font (PNG text without system fonts).
static DEJAVU_SANS: &[u8] = include_bytes!("../../shared/telemetry/assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if register_font(FAMILY, style, DEJAVU_SANS).is_err() {
                panic!("bundled DejaVuSans.ttf does not parse");
            }
        }
    });
}

/// −log10(1 − q), the x coordinate of quantile `q` (capped for q = 1).
pub fn nines(q: f64) -> f64 {
    -(1.0 - q).max(1e-6).log10()
}

/// One named curve: points (nines, µs).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend text.
    pub name: String,
    /// (nines, latency µs), ascending in nines.
    pub points: Vec<(f64, f64)>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Draws `curves` into the PNG `path`.
pub fn plot_percentiles(
    path: &Path,
    title: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<(), String> {
    ensure_font();
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let ys = || {
        curves
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.1))
            .filter(|y| *y > 0.0 && y.is_finite())
    };
    let (Some(lo), Some(hi)) = (ys().reduce(f64::min), ys().reduce(f64::max)) else {
        return Err(fail(&"no positive point to plot"));
    };
    let x_max = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .fold(3.0f64, f64::max)
        .ceil();
    let root = BitMapBackend::new(path, (1000, 550)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FAMILY, 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_max, (lo / 1.5..hi * 1.5).log_scale())
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .x_desc("percentile (0 = p0, 1 = p90, 2 = p99, 3 = p99.9, 4 = p99.99)")
        .y_desc(y_label)
        .y_label_formatter(&|v| {
            if *v >= 1.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.2}")
            }
        })
        .label_style((FAMILY, 16))
        .draw()
        .map_err(|e| fail(&e))?;
    for (i, c) in curves.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = c.points.iter().copied().filter(|p| p.1 > 0.0).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| fail(&e))?
            .label(c.name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|e| fail(&e))?;
    }
    chart
        .configure_series_labels()
        .label_font((FAMILY, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| fail(&e))?;
    root.present().map_err(|e| fail(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nines_of_the_usual_percentiles() {
        assert!((nines(0.9) - 1.0).abs() < 1e-12);
        assert!((nines(0.999) - 3.0).abs() < 1e-9);
        assert_eq!(nines(0.0), 0.0);
        assert!(nines(1.0).is_finite());
    }

    #[test]
    fn writes_a_png() {
        let path = std::env::temp_dir().join(format!("etna_perf_plot_{}.png", std::process::id()));
        let c = Curve {
            name: "a".into(),
            points: vec![(0.3, 2.0), (1.0, 3.0), (2.0, 10.0)],
        };
        plot_percentiles(&path, "t", "µs", &[c]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_file(&path).unwrap();
        assert!(plot_percentiles(&path, "t", "µs", &[]).is_err());
    }
}
