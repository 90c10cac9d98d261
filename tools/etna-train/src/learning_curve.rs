//! The learning curve: training and validation loss per epoch (PNG).

use crate::training::EpochLosses;
use etna_telemetry::font;
use plotters::prelude::*;
use std::path::Path;

/// Draws `history` to `path`, marking the kept (best) epoch.
pub fn plot_learning_curve(
    path: &Path,
    history: &[EpochLosses],
    best_epoch: usize,
) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let losses = || history.iter().flat_map(|h| [h.train, h.validation]);
    let hi = losses().fold(0.0, f64::max);
    if history.is_empty() || !hi.is_finite() || hi <= 0.0 {
        return Err(fail(&"no finite positive loss to plot"));
    }
    font::ensure_registered();
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "etna-train learning curve (standardised MSE)",
            (font::FAMILY, 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5f64..history.len() as f64 + 0.5, 0.0..hi * 1.05)
        .map_err(|e| fail(&e))?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("loss (targets' variance = 1)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style((font::FAMILY, 15))
        .draw()
        .map_err(|e| fail(&e))?;
    type Series<'a> = (&'a str, RGBColor, fn(&EpochLosses) -> f64);
    let series: [Series; 2] = [
        ("train (dropout on)", RGBColor(31, 119, 180), |h| h.train),
        ("validation", RGBColor(214, 39, 40), |h| h.validation),
    ];
    for (name, color, value) in series {
        chart
            .draw_series(LineSeries::new(
                history.iter().map(|h| (h.epoch as f64, value(h))),
                color.stroke_width(2),
            ))
            .map_err(|e| fail(&e))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    if let Some(b) = history.iter().find(|h| h.epoch == best_epoch) {
        chart
            .draw_series(std::iter::once(Circle::new(
                (b.epoch as f64, b.validation),
                5,
                BLACK.filled(),
            )))
            .map_err(|e| fail(&e))?
            .label(format!("kept: epoch {best_epoch}"))
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((font::FAMILY, 15))
        .draw()
        .map_err(|e| fail(&e))?;
    root.present().map_err(|e| fail(&e))
}
