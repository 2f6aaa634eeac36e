//! The training curve of a run (`curve.png`): episodic return and mean RSSI against
//! episodes, from its `metrics.csv`.

use std::fs;
use std::path::Path;

use anyhow::bail;

use crate::metrics::{Column, MetricsCsv};

/// The training curve: episodic return and mean RSSI against episodes.
pub fn training_curve(metrics: &Path, png: &Path, episode_ticks: u64) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let text = fs::read_to_string(metrics)?;
    let mut ret = Vec::new();
    let mut rssi = Vec::new();
    for row in MetricsCsv::parse(&text).rows() {
        let Some(step) = row.get::<f64>(Column::GlobalStep) else { continue };
        let ep = step / episode_ticks as f64;
        if let Some(r) = row.get::<f64>(Column::EpisodicReturn) {
            ret.push((ep, r));
        }
        if let Some(r) = row.get::<f64>(Column::MeanRssiDbm) {
            rssi.push((ep, r));
        }
    }
    if ret.is_empty() {
        bail!("{}: no finished episodes to plot", metrics.display());
    }
    font::register();
    let root = BitMapBackend::new(png, (960, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(360);
    let x_max = ret.last().map_or(1.0, |p| p.0).max(1.0);
    for (area, series, label) in
        [(&top, &ret, "episodic return (normalized reward)"), (&bottom, &rssi, "mean RSSI (dBm)")]
    {
        let lo = series.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = series.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.05).max(0.1);
        let mut chart = ChartBuilder::on(area)
            .caption(label, (font::FAMILY, 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))?;
        chart.configure_mesh().x_desc("episodes").label_style((font::FAMILY, 14)).draw()?;
        chart.draw_series(LineSeries::new(series.iter().copied(), &BLUE))?;
    }
    root.present()?;
    Ok(())
}
