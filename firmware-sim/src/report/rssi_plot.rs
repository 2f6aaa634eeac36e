//! RSSI-versus-tick figures in the paper's style: solid lines per user (or per method),
//! the mean dashed, the spread shaded. PNG output; no physics here.

use std::path::Path;

use anyhow::{Context, anyhow};
use plotters::prelude::*;

/// One curve family: a label and the RSSI per tick per user, dBm (`rssi[tick][user]`).
#[derive(Clone, Copy, Debug)]
pub struct RssiSeries<'a> {
    /// Legend text (a user or a method name).
    pub label: &'a str,
    /// RSSI per tick per user, dBm.
    pub rssi_dbm: &'a [Vec<f64>],
}

/// Mean and standard deviation over users at each tick.
pub fn mean_and_std_per_tick(rssi_dbm: &[Vec<f64>]) -> Vec<(f64, f64)> {
    rssi_dbm
        .iter()
        .map(|users| {
            let n = users.len().max(1) as f64;
            let mean = users.iter().sum::<f64>() / n;
            let var = users.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
            (mean, var.sqrt())
        })
        .collect()
}

/// The `i`-th series' colour (matplotlib's tab10: ten distinct colours, so a figure of
/// every method, references included, never repeats one).
pub(crate) fn palette(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 10] = [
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
    COLOURS[i % COLOURS.len()]
}

fn y_range(series: &[RssiSeries<'_>]) -> (f64, f64) {
    let values = series.iter().flat_map(|s| s.rssi_dbm.iter().flatten().copied());
    let (lo, hi) =
        values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo.is_finite() && hi.is_finite() {
        (lo.floor() - 2.0, hi.ceil() + 2.0)
    } else {
        (-150.0, 0.0)
    }
}

/// Draws one run: a solid line per user, the mean over users dashed, mean ± std shaded.
pub fn plot_rssi_per_user(path: &Path, title: &str, rssi_dbm: &[Vec<f64>]) -> anyhow::Result<()> {
    let users = rssi_dbm.first().map_or(0, Vec::len);
    let per_user: Vec<Vec<f64>> =
        (0..users).map(|k| rssi_dbm.iter().map(|t| t[k]).collect()).collect();
    let labels: Vec<String> = (0..users).map(|k| format!("user {k}")).collect();
    let range = y_range(&[RssiSeries { label: "", rssi_dbm }]);
    draw(path, title, rssi_dbm.len(), range, |chart| {
        for (k, line) in per_user.iter().enumerate() {
            let c = palette(k);
            chart
                .draw_series(LineSeries::new(
                    line.iter().enumerate().map(|(t, &v)| (t as f64, v)),
                    c.stroke_width(1),
                ))?
                .label(labels[k].as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
        }
        let stats = mean_and_std_per_tick(rssi_dbm);
        draw_band(chart, &stats, RGBColor(90, 90, 90))?;
        chart
            .draw_series(DashedLineSeries::new(
                stats.iter().enumerate().map(|(t, &(m, _))| (t as f64, m)),
                6,
                4,
                BLACK.stroke_width(2),
            ))?
            .label("mean ± std")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK.stroke_width(2)));
        Ok(())
    })
}

/// Draws several methods on one figure: each method's mean over users as a solid line
/// and its mean ± std band shaded.
pub fn plot_rssi_comparison(
    path: &Path,
    title: &str,
    series: &[RssiSeries<'_>],
) -> anyhow::Result<()> {
    let ticks = series.iter().map(|s| s.rssi_dbm.len()).max().unwrap_or(0);
    draw(path, title, ticks, y_range(series), |chart| {
        for (i, s) in series.iter().enumerate() {
            let c = palette(i);
            let stats = mean_and_std_per_tick(s.rssi_dbm);
            draw_band(chart, &stats, c)?;
            chart
                .draw_series(LineSeries::new(
                    stats.iter().enumerate().map(|(t, &(m, _))| (t as f64, m)),
                    c.stroke_width(2),
                ))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
        }
        Ok(())
    })
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_band(
    chart: &mut Chart<'_, '_>,
    stats: &[(f64, f64)],
    colour: RGBColor,
) -> anyhow::Result<()> {
    let upper = stats.iter().enumerate().map(|(t, &(m, s))| (t as f64, m + s));
    let lower = stats.iter().enumerate().rev().map(|(t, &(m, s))| (t as f64, m - s));
    let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
    chart.draw_series(core::iter::once(Polygon::new(outline, colour.mix(0.12).filled())))?;
    Ok(())
}

fn draw(
    path: &Path,
    title: &str,
    ticks: usize,
    (lo, hi): (f64, f64),
    body: impl FnOnce(&mut Chart<'_, '_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    super::font::register();
    let ticks = ticks.max(2) as f64;
    let root = BitMapBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (super::font::FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..ticks - 1.0, lo..hi)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("tick")
        .y_desc("RSSI (dBm)")
        .label_style((super::font::FAMILY, 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    body(&mut chart)?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((super::font::FAMILY, 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_std_over_users() {
        let s = mean_and_std_per_tick(&[vec![-60.0, -70.0], vec![-65.0, -65.0]]);
        assert_eq!(s, vec![(-65.0, 5.0), (-65.0, 0.0)]);
    }

    #[test]
    fn the_nine_methods_of_a_comparison_get_nine_colours() {
        // policy/allocator, the learned baselines and every reference fit in one figure.
        let colours: Vec<RGBColor> = (0..10).map(palette).collect();
        for (i, a) in colours.iter().enumerate() {
            assert!(colours[..i].iter().all(|b| b != a), "series {i} repeats a colour");
        }
    }

    #[test]
    fn figures_are_written_as_png() {
        let dir = std::env::var_os("TESSERA_KEEP_PLOTS").map_or_else(
            || std::env::temp_dir().join(format!("tessera-plot-{}", std::process::id())),
            std::path::PathBuf::from,
        );
        std::fs::create_dir_all(&dir).unwrap();
        let run: Vec<Vec<f64>> = (0..50).map(|t| vec![-70.0 + t as f64 * 0.1, -75.0]).collect();
        let one = dir.join("one.png");
        plot_rssi_per_user(&one, "test", &run).unwrap();
        let other: Vec<Vec<f64>> =
            run.iter().map(|u| u.iter().map(|v| v - 5.0).collect()).collect();
        let both = dir.join("both.png");
        let series = [
            RssiSeries { label: "a", rssi_dbm: &run },
            RssiSeries { label: "b", rssi_dbm: &other },
        ];
        plot_rssi_comparison(&both, "compare", &series).unwrap();
        for p in [one, both] {
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        }
        if std::env::var_os("TESSERA_KEEP_PLOTS").is_none() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}
