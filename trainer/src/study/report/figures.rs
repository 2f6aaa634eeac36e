//! The report's figures: training curves and the localization loss against σ.

use std::path::Path;

use anyhow::Context;

use crate::study::plan::PAPER_LOC_SIGMAS;
use crate::study::report::paper::PAPER_LOC_LOSS;
use crate::study::report::tables::Report;

impl Report {
    /// Loss against σ per method and tracking, next to the paper's.
    pub(super) fn plot_localization_loss(&self, path: &Path) -> anyhow::Result<()> {
        use plotters::prelude::*;
        use tessera_firmware_sim::report::font;
        let sigmas = PAPER_LOC_SIGMAS;
        let series = |method: &str, tracked: bool| -> Vec<(f64, f64)> {
            sigmas
                .iter()
                .filter_map(|&s| Some((f64::from(s), self.localization_loss(method, s, tracked)?)))
                .collect()
        };
        type Line = (String, Vec<(f64, f64)>, RGBColor);
        let mut lines: Vec<Line> = vec![
            ("allocator, held".into(), series("allocator", false), RGBColor(31, 119, 180)),
            ("allocator, tracked".into(), series("allocator", true), RGBColor(255, 127, 14)),
            ("heuristic, held".into(), series("heuristic", false), RGBColor(44, 160, 44)),
            ("heuristic, tracked".into(), series("heuristic", true), RGBColor(214, 39, 40)),
        ];
        let paper = core::iter::once((0.0, 0.0))
            .chain(PAPER_LOC_LOSS.iter().map(|p| (f64::from(p.0), p.1)));
        lines.push(("paper (allocator)".into(), paper.collect(), RGBColor(80, 80, 80)));
        let hi = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1)).fold(1.0, f64::max);
        let lo = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1)).fold(0.0, f64::min);
        font::register();
        let root = BitMapBackend::new(path, (960, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Loss against σ = 0 (dB)", (font::FAMILY, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..3.1f64, (lo - 1.0)..(hi + 1.0))?;
        chart
            .configure_mesh()
            .x_desc("localization σ per axis (m)")
            .y_desc("loss (dB)")
            .label_style((font::FAMILY, 14))
            .draw()?;
        for (label, points, color) in &lines {
            let style = ShapeStyle::from(color).stroke_width(2);
            chart
                .draw_series(LineSeries::new(points.iter().copied(), style))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, style.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((font::FAMILY, 14))
            .draw()?;
        root.present()?;
        Ok(())
    }
}

/// A line chart of several training curves (episodic return against episodes).
pub(super) fn plot_training(
    path: &Path,
    title: &str,
    curves: &[(String, &[(f64, f64)])],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let points = || curves.iter().flat_map(|c| c.1.iter());
    let x_max = points().map(|p| p.0).fold(1.0, f64::max);
    let lo = points().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = points().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(0.1);
    font::register();
    let root = BitMapBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("episodes")
        .y_desc("episodic return")
        .label_style((font::FAMILY, 14))
        .draw()?;
    for (i, (label, curve)) in curves.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(curve.iter().copied(), c.stroke_width(2)))?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((font::FAMILY, 14))
        .draw()?;
    root.present().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
