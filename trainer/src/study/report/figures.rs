//! The report's figures: the methods, apertures and reward exponents as bars with their
//! seed spread beside the paper's values, training curves as a mean over seeds with
//! their band, and the localization loss against σ.

use std::path::Path;

use anyhow::Context;

use crate::study::plan::Experiment;
use crate::study::plan::PAPER_LOC_SIGMAS;
use crate::study::report::paper::{PAPER_APERTURES, PAPER_LOC_LOSS, PAPER_METHODS};
use crate::study::report::results::Entry;
use crate::study::report::tables::Report;

impl Report {
    /// The methods rows at `users` users as bars ([`plot_bars`]), the paper's value where
    /// it has one. `false` (nothing written) while no row at `users` has results.
    pub(super) fn plot_methods(&self, users: usize, path: &Path) -> anyhow::Result<bool> {
        let rows = self.of(Experiment::Methods).filter(|e| e.row.users == users);
        let bars: Vec<Bar> = rows
            .filter_map(|e| {
                let paper = PAPER_METHODS.iter().find(|p| p.0 == e.row.method && p.1 == users);
                Bar::of(e, e.row.method.clone(), paper.map(|p| p.2))
            })
            .collect();
        let title = format!("Methods, {users} users: mean RSSI ± std between training seeds");
        plot_bars(path, &title, &bars)
    }

    /// The aperture experiment's `allocator` rows as bars ([`plot_bars`]) beside the
    /// paper's RSSI per aperture. `false` while none has results.
    pub(super) fn plot_aperture(&self, path: &Path) -> anyhow::Result<bool> {
        let rows = self.of(Experiment::Aperture).filter(|e| e.row.method == "allocator");
        let bars: Vec<Bar> = rows
            .filter_map(|e| {
                let paper = PAPER_APERTURES.iter().find(|p| p.0 == e.row.aperture_rows);
                let label = format!("r{} ({} tiles)", e.row.aperture_rows, e.row.tiles_per_array);
                Bar::of(e, label, paper.map(|p| p.1))
            })
            .collect();
        plot_bars(path, "Aperture (allocator, 2 users): mean RSSI ± std between seeds", &bars)
    }

    /// The reward-exponent rows as bars ([`plot_bars`]; the paper gives only their band).
    /// `false` while none has results.
    pub(super) fn plot_reward_exponent(&self, path: &Path) -> anyhow::Result<bool> {
        let bars: Vec<Bar> = self
            .of(Experiment::RewardExponent)
            .filter_map(|e| {
                let n = e.row.reward_exponent.map_or_else(|| "—".into(), |n| n.to_string());
                Bar::of(e, format!("n = {n}"), None)
            })
            .collect();
        plot_bars(
            path,
            "Reward exponent (allocator, r7, 2 users): mean RSSI ± std between seeds",
            &bars,
        )
    }

    /// Loss against σ per method and tracking, next to the paper's; the learned points
    /// with ± the seed spread of the loss ([`Report::localization_loss_spread`]).
    pub(super) fn plot_localization_loss(&self, path: &Path) -> anyhow::Result<()> {
        use plotters::prelude::*;
        use tessera_firmware_sim::report::font;
        let sigmas = PAPER_LOC_SIGMAS;
        // (σ, loss, its seed spread) of every σ with a loss.
        let series = |method: &str, tracked: bool| -> Vec<(f64, f64, Option<f64>)> {
            sigmas
                .iter()
                .filter_map(|&s| {
                    let loss = self.localization_loss(method, s, tracked)?;
                    Some((f64::from(s), loss, self.localization_loss_spread(method, s, tracked)))
                })
                .collect()
        };
        type Line = (String, Vec<(f64, f64, Option<f64>)>, RGBColor);
        let mut lines: Vec<Line> = vec![
            ("allocator, held".into(), series("allocator", false), RGBColor(31, 119, 180)),
            ("allocator, tracked".into(), series("allocator", true), RGBColor(255, 127, 14)),
            ("heuristic, held".into(), series("heuristic", false), RGBColor(44, 160, 44)),
            ("heuristic, tracked".into(), series("heuristic", true), RGBColor(214, 39, 40)),
        ];
        let paper = core::iter::once((0.0, 0.0, None))
            .chain(PAPER_LOC_LOSS.iter().map(|p| (f64::from(p.0), p.1, None)));
        lines.push(("paper (allocator)".into(), paper.collect(), RGBColor(80, 80, 80)));
        let ends = || {
            lines.iter().flat_map(|l| l.1.iter()).flat_map(|p| {
                let s = p.2.unwrap_or(0.0);
                [p.1 - s, p.1 + s]
            })
        };
        let (lo, hi) = (ends().fold(0.0, f64::min), ends().fold(1.0, f64::max));
        font::register();
        let root = BitMapBackend::new(path, (960, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Loss against σ = 0 (dB), learned ± seed spread", (font::FAMILY, 22))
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
                .draw_series(LineSeries::new(points.iter().map(|p| (p.0, p.1)), style))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
            chart.draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 3, style.filled())))?;
            for &(x, y, spread) in points {
                let Some(s) = spread else { continue };
                chart.draw_series(whisker(x, y - s, y + s, 0.04, style))?;
            }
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

/// A training curve: (episodes, episodic return) points.
pub(super) type Curve<'a> = &'a [(f64, f64)];
/// A method's label and its training runs' curves, one per training seed.
pub(super) type SeedCurves<'a> = (String, Vec<Curve<'a>>);
/// A point of a seed band: (x, mean, min, max).
type BandPoint = (f64, f64, f64, f64);

/// The mean over `runs` of curves sampled at the same x, with the min and max at each
/// point: `(x, mean, min, max)` over the points every run has (the shortest run's length).
fn seed_band(runs: &[Curve<'_>]) -> Vec<BandPoint> {
    let len = runs.iter().map(|r| r.len()).min().unwrap_or(0);
    (0..len)
        .map(|i| {
            let ys = runs.iter().map(|r| r[i].1);
            let mean = ys.clone().sum::<f64>() / runs.len() as f64;
            let lo = ys.clone().fold(f64::INFINITY, f64::min);
            let hi = ys.fold(f64::NEG_INFINITY, f64::max);
            (runs[0][i].0, mean, lo, hi)
        })
        .collect()
}

/// A line chart of training curves (episodic return against episodes): per method the
/// mean over its training seeds, shaded between their min and max where it has several.
pub(super) fn plot_training(
    path: &Path,
    title: &str,
    curves: &[SeedCurves<'_>],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let bands: Vec<(String, usize, Vec<BandPoint>)> =
        curves.iter().map(|(label, runs)| (label.clone(), runs.len(), seed_band(runs))).collect();
    let points = || bands.iter().flat_map(|b| b.2.iter());
    let x_max = points().map(|p| p.0).fold(1.0, f64::max);
    let lo = points().map(|p| p.2).fold(f64::INFINITY, f64::min);
    let hi = points().map(|p| p.3).fold(f64::NEG_INFINITY, f64::max);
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
    for (i, (label, seeds, band)) in bands.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        if *seeds > 1 {
            let outline: Vec<(f64, f64)> = band
                .iter()
                .map(|p| (p.0, p.3))
                .chain(band.iter().rev().map(|p| (p.0, p.2)))
                .collect();
            chart.draw_series([Polygon::new(outline, c.mix(0.2).filled())])?;
        }
        let label = if *seeds > 1 {
            format!("{label} (mean of {seeds} seeds, min–max)")
        } else {
            label.clone()
        };
        chart
            .draw_series(LineSeries::new(band.iter().map(|p| (p.0, p.1)), c.stroke_width(2)))?
            .label(label)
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

/// An error bar at `x` from `bottom` to `top` (data units), its caps `half_width` wide.
fn whisker(
    x: f64,
    bottom: f64,
    top: f64,
    half_width: f64,
    style: plotters::style::ShapeStyle,
) -> [plotters::element::PathElement<(f64, f64)>; 3] {
    use plotters::element::PathElement;
    [
        PathElement::new([(x, bottom), (x, top)], style),
        PathElement::new([(x - half_width, bottom), (x + half_width, bottom)], style),
        PathElement::new([(x - half_width, top), (x + half_width, top)], style),
    ]
}

/// One bar of [`plot_bars`].
struct Bar {
    label: String,
    /// Mean RSSI, dBm.
    mean: f64,
    /// Between-seed std, dB (learned rows with two or more seeds).
    seed_std: Option<f64>,
    /// The paper's RSSI, dBm.
    paper: Option<f64>,
    /// A learned row (a reference method trains nothing).
    learned: bool,
}

impl Bar {
    /// `entry` as a bar named `label` (`None` while it has no results).
    fn of(entry: &Entry, label: String, paper: Option<f64>) -> Option<Self> {
        Some(Self {
            label,
            mean: entry.stats?.mean,
            seed_std: entry.shown_seed_std(),
            paper,
            learned: !entry.training_seeds.is_empty(),
        })
    }
}

/// A bar chart of mean RSSI: learned rows blue with ± their between-seed std, reference
/// rows grey, the paper's values as red markers. `false` (nothing written) without bars.
fn plot_bars(path: &Path, title: &str, bars: &[Bar]) -> anyhow::Result<bool> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let values = || {
        bars.iter().flat_map(|b| {
            let s = b.seed_std.unwrap_or(0.0);
            [Some(b.mean - s), Some(b.mean + s), b.paper].into_iter().flatten()
        })
    };
    let lo = values().fold(f64::INFINITY, f64::min) - 3.0;
    let hi = values().fold(f64::NEG_INFINITY, f64::max) + 3.0;
    if bars.is_empty() || !(lo.is_finite() && hi.is_finite()) {
        return Ok(false);
    }
    font::register();
    let root = BitMapBackend::new(path, (1100, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = bars.len();
    let label = |x: &f64| {
        let i = x.round();
        let on_bar = (x - i).abs() < 1e-6 && i >= 0.0;
        on_bar.then(|| bars.get(i as usize).map(|b| b.label.clone())).flatten().unwrap_or_default()
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&label)
        .y_desc("RSSI (dBm)")
        .label_style((font::FAMILY, 14))
        .draw()?;
    for (learned, name, color) in
        [(true, "learned", RGBColor(31, 119, 180)), (false, "reference", RGBColor(150, 150, 150))]
    {
        let kind: Vec<(usize, &Bar)> =
            bars.iter().enumerate().filter(|(_, b)| b.learned == learned).collect();
        if kind.is_empty() {
            continue;
        }
        let drawn = chart.draw_series(kind.into_iter().map(|(i, b)| {
            let x = i as f64;
            Rectangle::new([(x - 0.35, lo), (x + 0.35, b.mean)], color.mix(0.8).filled())
        }))?;
        drawn.label(name).legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.mix(0.8).filled())
        });
    }
    let black = ShapeStyle::from(&BLACK).stroke_width(2);
    for (i, b) in bars.iter().enumerate() {
        let Some(s) = b.seed_std else { continue };
        chart.draw_series(whisker(i as f64, b.mean - s, b.mean + s, 0.1, black))?;
    }
    if bars.iter().any(|b| b.paper.is_some()) {
        let paper_color = RGBColor(214, 39, 40);
        chart
            .draw_series(bars.iter().enumerate().filter_map(|(i, b)| {
                Some(TriangleMarker::new((i as f64, b.paper?), 9, paper_color.filled()))
            }))?
            .label("paper")
            .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 7, paper_color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((font::FAMILY, 14))
        .draw()?;
    root.present().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::seed_band;

    #[test]
    fn the_seed_band_is_the_mean_and_range_over_the_points_every_run_has() {
        let a = [(0.0, 1.0), (10.0, 3.0), (20.0, 5.0)];
        let b = [(0.0, 3.0), (10.0, -1.0)];
        let band = seed_band(&[&a, &b]);
        assert_eq!(band, vec![(0.0, 2.0, 1.0, 3.0), (10.0, 1.0, -1.0, 3.0)]);
        assert_eq!(
            seed_band(&[&a]),
            vec![(0.0, 1.0, 1.0, 1.0), (10.0, 3.0, 3.0, 3.0), (20.0, 5.0, 5.0, 5.0)]
        );
        assert!(seed_band(&[]).is_empty());
    }
}
