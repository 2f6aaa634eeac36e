//! The radio-map figure: a top view of the scene with the received power as a heat map,
//! the walls cut at the map height, the access point, the reflector tiles and the users,
//! and a dBm colour bar. PNG, or SVG when the path ends in `.svg`. No physics here.

use std::path::Path;

use anyhow::{Context, anyhow, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use tessera_shared::geometry::Vec3;

use crate::probe::{Reflectors, parse_points};
use crate::rt::radio_map::{RadioMap, Resolution, compute_radio_map};
use crate::rt::{TileModel, TracerOptions, World};
use crate::world::{AsBuiltRoom, Origin};

/// Dynamic range shown by the colour bar, dB below the strongest cell.
const RANGE_DB: f64 = 80.0;
/// The grid of the `radiomap` command: 0.1 m cells, at most 200 × 200 of them (a
/// building over 20 m on a side gets coarser cells, so the map's work is bounded).
pub const RESOLUTION: Resolution = Resolution { cell_m: 0.1, max_cells: 40_000 };

/// `tessera-sim radiomap`: traces `scenario` as built (`room`) with the tiles focused on
/// `focus` (`X,Y[,Z];…`, one per segment or one for all; empty for rest angles; aimed
/// from the nominal model, held by the servos as built) using tile model `tile_model`
/// and writes the figure to `out`.
pub fn radio_map_command(
    room: &AsBuiltRoom,
    scenario: &tessera_shared::Scenario,
    focus: &str,
    tile_model: TileModel,
    out: &Path,
) -> anyhow::Result<()> {
    let writable = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png") || e.eq_ignore_ascii_case("svg"));
    if !writable {
        bail!("--out {}: the radio map is written as .png or .svg", out.display());
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty() && !d.is_dir()) {
        bail!("--out {}: the folder {} does not exist", out.display(), dir.display());
    }
    let world = room.world(scenario, TracerOptions::with_tile_model(tile_model))?;
    let height = scenario.users.height_m;
    let points = parse_points(focus, height)?;
    let reflectors =
        if points.is_empty() { Reflectors::Rest } else { Reflectors::Focus(points.clone()) };
    let angles = reflectors.angles(&world)?.map(|a| room.held_angles(&world, a));
    let map = compute_radio_map(&world, angles.as_deref(), f64::from(height), RESOLUTION);
    let mut marked: Vec<Vec3> = Vec::new();
    for p in &points {
        if !marked.contains(p) {
            marked.push(*p);
        }
    }
    let focus_text = if marked.is_empty() {
        "tiles at rest".to_string()
    } else {
        let list: Vec<String> =
            marked.iter().map(|p| format!("({:.1}, {:.1})", p.x, p.y)).collect();
        format!("focused on {}", list.join(", "))
    };
    let mut title = format!("{}, {}, z = {height} m, {focus_text}", scenario.name, tile_model);
    if room.origin != Origin::IDEAL {
        title += &format!(", as built: {}", room.origin.describe());
    }
    plot_radio_map(out, &title, &world, &map, &marked)
}

/// A perceptually ordered colour for `t` in [0, 1] (dark blue → green → yellow).
fn colour(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let i = STOPS.iter().rposition(|(s, _)| *s <= t).unwrap_or(0).min(STOPS.len() - 2);
    let (t0, c0) = STOPS[i];
    let (t1, c1) = STOPS[i + 1];
    let f = (t - t0) / (t1 - t0);
    let mix = |a: usize| (c0[a] + (c1[a] - c0[a]) * f).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// Writes the radio map `map` of `world` to `path` (PNG, or SVG for `.svg`), with
/// `users` marked and `title` on top.
pub fn plot_radio_map(
    path: &Path,
    title: &str,
    world: &World,
    map: &RadioMap,
    users: &[Vec3],
) -> anyhow::Result<()> {
    super::font::register();
    let size = (980, 960);
    let is_svg = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if is_svg {
        draw(SVGBackend::new(path, size).into_drawing_area(), title, world, map, users)?;
    } else {
        draw(BitMapBackend::new(path, size).into_drawing_area(), title, world, map, users)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    world: &World,
    map: &RadioMap,
    users: &[Vec3],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    root.fill(&WHITE).map_err(err)?;
    let (hi, lo) = match map.power_range_dbm() {
        Some((lo, hi)) => (hi.ceil(), (hi.ceil() - RANGE_DB).max(lo.floor())),
        None => (0.0, -RANGE_DB),
    };
    let span = (hi - lo).max(1.0);
    let (plot_area, bar_area) = root.split_horizontally(860);
    let x_range = map.x_min_m..map.x_min_m + map.columns as f64 * map.cell_m;
    let y_range = map.y_min_m..map.y_min_m + map.rows as f64 * map.cell_m;
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(title, (super::font::FAMILY, 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x_range, y_range)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((super::font::FAMILY, 14))
        .draw()
        .map_err(err)?;
    let c = map.cell_m;
    chart
        .draw_series(
            (0..map.rows).flat_map(|row| (0..map.columns).map(move |col| (row, col))).filter_map(
                |(row, col)| {
                    let p = map.power_dbm[row * map.columns + col]?;
                    let (x, y) = map.cell_centre(col, row);
                    let fill = colour((p - lo) / span).filled();
                    Some(Rectangle::new(
                        [(x - c / 2.0, y - c / 2.0), (x + c / 2.0, y + c / 2.0)],
                        fill,
                    ))
                },
            ),
        )
        .map_err(err)?;
    // Walls cut by the map plane.
    let h = map.height_m;
    chart
        .draw_series(world.scene().walls().iter().filter(|w| w.min.z <= h && w.max.z >= h).map(
            |w| {
                Rectangle::new(
                    [(w.min.x, w.min.y), (w.max.x, w.max.y)],
                    RGBColor(60, 60, 60).filled(),
                )
            },
        ))
        .map_err(err)?;
    chart
        .draw_series(world.tiles().iter().map(|t| {
            Circle::new((f64::from(t.centre.x), f64::from(t.centre.y)), 2, BLACK.filled())
        }))
        .map_err(err)?;
    let ap = world.scenario().access_point();
    let (ax, ay) = (f64::from(ap.x), f64::from(ap.y));
    chart
        .draw_series([EmptyElement::at((ax, ay))
            + TriangleMarker::new((0, 0), 9, RED.filled())
            + Text::new("AP", (10, -8), (super::font::FAMILY, 16).into_font().color(&RED))])
        .map_err(err)?;
    chart
        .draw_series(users.iter().enumerate().map(|(k, u)| {
            EmptyElement::at((f64::from(u.x), f64::from(u.y)))
                + Circle::new((0, 0), 7, WHITE.filled())
                + Circle::new((0, 0), 7, BLACK.stroke_width(2))
                + Text::new(
                    format!("user {k}"),
                    (10, -8),
                    (super::font::FAMILY, 15).into_font().color(&WHITE),
                )
        }))
        .map_err(err)?;

    // Colour bar.
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(40)
        .margin_bottom(50)
        .margin_right(10)
        .y_label_area_size(70)
        .caption("dBm", (super::font::FAMILY, 16))
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style((super::font::FAMILY, 14))
        .draw()
        .map_err(err)?;
    let steps = 200;
    bar.draw_series((0..steps).map(|i| {
        let v0 = lo + span * i as f64 / steps as f64;
        let v1 = lo + span * (i + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, v0), (1.0, v1)], colour((v0 - lo) / span).filled())
    }))
    .map_err(err)?;
    root.present().with_context(|| "cannot write the radio map".to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::{Preset, Scenario};

    #[test]
    fn figures_are_written_as_png_and_svg() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let options = TracerOptions {
            reflection_order: 1,
            ..TracerOptions::with_tile_model(TileModel::GeometricOptics)
        };
        let w = World::new(&s, options).unwrap();
        let user = Vec3::new(1.0, -2.0, 1.5);
        let angles = w.focus_angles(&[user]);
        let map =
            compute_radio_map(&w, Some(&angles), 1.5, Resolution { cell_m: 0.5, max_cells: 2_000 });
        let dir = std::env::temp_dir().join(format!("tessera-radiomap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (png, svg) = (dir.join("map.png"), dir.join("map.svg"));
        plot_radio_map(&png, "test", &w, &map, &[user]).unwrap();
        plot_radio_map(&svg, "test", &w, &map, &[user]).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.contains("dBm") && text.contains("user 0"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn colour_scale_runs_dark_to_bright() {
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(f64::NAN), colour(0.0));
        assert_eq!(colour(2.0), colour(1.0));
        let lum = |c: RGBColor| 0.3 * c.0 as f64 + 0.59 * c.1 as f64 + 0.11 * c.2 as f64;
        let mut last = -1.0;
        for i in 0..=20 {
            let l = lum(colour(i as f64 / 20.0));
            assert!(l > last, "{i}");
            last = l;
        }
    }
}
