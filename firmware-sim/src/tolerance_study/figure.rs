//! The study's figure of one room: one panel per error kind, the loss (dB) against the
//! error's size, one line per method with the spread between installation draws as
//! error bars. SVG text, so the committed figure diffs and a test can compare it.

use anyhow::anyhow;
use plotters::prelude::*;

use super::Loss;
use crate::control_loop::Method;
use crate::report::font;
use crate::report::rssi_plot::palette;
use crate::world::ErrorKind;

/// One method's losses against one error kind's size.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The error kind (its panel).
    pub kind: ErrorKind,
    /// The method (its colour).
    pub method: Method,
    /// (size, loss) per studied size that is complete.
    pub points: Vec<(f64, Loss)>,
}

/// Panels per row of the figure.
const COLUMNS: usize = 4;

/// The figure of `title`'s room as SVG text.
pub fn plot_losses(title: &str, curves: &[Curve]) -> anyhow::Result<String> {
    font::register();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1400, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(&format!("{title}: loss against the ideal room"), (font::FAMILY, 22))
            .map_err(|e| anyhow!("{e}"))?;
        let rows = ErrorKind::ALL.len().div_ceil(COLUMNS);
        let panels = root.split_evenly((rows, COLUMNS));
        for (panel, kind) in panels.iter().zip(ErrorKind::ALL) {
            let mine: Vec<&Curve> = curves.iter().filter(|c| c.kind == kind).collect();
            let points = mine.iter().flat_map(|c| c.points.iter());
            let x_max = points.clone().map(|(s, _)| *s).fold(0.0, f64::max).max(1e-3) * 1.05;
            let y_max = points.map(|(_, l)| l.mean_db + l.spread_db).fold(1.0, f64::max).ceil();
            let mut chart = ChartBuilder::on(panel)
                .caption(kind.label(), (font::FAMILY, 16))
                .margin(8)
                .x_label_area_size(34)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0..x_max, -0.5..y_max)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(kind.size_label())
                .y_desc("loss (dB)")
                .label_style((font::FAMILY, 11))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            for curve in mine {
                let i = super::METHODS.iter().position(|m| *m == curve.method).unwrap_or(0);
                let colour = palette(i);
                let line = core::iter::once((0.0, 0.0))
                    .chain(curve.points.iter().map(|(s, l)| (*s, l.mean_db)));
                chart
                    .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(curve.method.name())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(curve.points.iter().map(|(s, l)| {
                        ErrorBar::new_vertical(
                            *s,
                            l.mean_db - l.spread_db,
                            l.mean_db,
                            l.mean_db + l.spread_db,
                            colour.filled(),
                            6,
                        )
                    }))
                    .map_err(|e| anyhow!("{e}"))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font((font::FAMILY, 11))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK.mix(0.3))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}
