//! Radio map: received power on a horizontal grid over the scene at one height (the
//! coverage heat map users expect), evaluated cell by cell through the same
//! [`World`] API as everything else, rows in parallel.

use rayon::prelude::*;
use tessera_shared::TileAngles;
use tessera_shared::geometry::Vec3;

use crate::rt::world::{PowerReport, World, mw_to_dbm};

/// Received power on a grid of square cells, world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RadioMap {
    /// x of the lower-left corner of cell (0, 0), metres.
    pub x_min_m: f64,
    /// y of the lower-left corner of cell (0, 0), metres.
    pub y_min_m: f64,
    /// Cell edge, metres.
    pub cell_m: f64,
    /// Cells along x.
    pub columns: usize,
    /// Cells along y.
    pub rows: usize,
    /// Height of the map plane, metres.
    pub height_m: f64,
    /// Power at each cell centre, dBm, row-major (`row · columns + column`, row 0 at
    /// `y_min_m`); `None` where a user cannot be (inside a wall, on a tile).
    pub power_dbm: Vec<Option<f64>>,
}

impl RadioMap {
    /// The centre of cell (`column`, `row`), metres.
    pub fn cell_centre(&self, column: usize, row: usize) -> (f64, f64) {
        (
            self.x_min_m + (column as f64 + 0.5) * self.cell_m,
            self.y_min_m + (row as f64 + 0.5) * self.cell_m,
        )
    }

    /// (lowest, highest) power over the traced cells, dBm, or `None` when none is.
    pub fn power_range_dbm(&self) -> Option<(f64, f64)> {
        self.power_dbm.iter().flatten().fold(None, |r, &p| match r {
            None => Some((p, p)),
            Some((lo, hi)) => Some((lo.min(p), hi.max(p))),
        })
    }
}

/// How finely a radio map samples the building: the cell edge it aims for and the most
/// cells it may have. Over a building too large for `max_cells` cells of `cell_m`, the
/// (square) cells grow until the grid fits, so a map's work and memory are bounded by
/// `max_cells` whatever the walls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resolution {
    /// Cell edge over a building small enough, metres (at least 1 mm).
    pub cell_m: f64,
    /// Most cells of the grid (at least 1).
    pub max_cells: usize,
}

/// The smallest cell edge of the grid.
const MIN_CELL_M: f64 = 1e-3;

/// Each growth step of a cell that does not fit yet, as a factor.
const CELL_GROWTH: f64 = 1.01;

/// Cells of edge `cell_m` along `extent_m` (at least 1).
fn cells_along(extent_m: f64, cell_m: f64) -> usize {
    ((extent_m / cell_m).ceil() as usize).max(1)
}

impl Resolution {
    /// (cell edge in metres, columns, rows) of the grid over a `width_m` × `depth_m`
    /// rectangle: `cell_m` when that gives at most `max_cells` cells, else the cell
    /// grown in steps of 1 % from the edge that would fit without rounding, until it
    /// does (within 1 % of the finest grid that fits).
    pub fn grid(&self, width_m: f64, depth_m: f64) -> (f64, usize, usize) {
        let (w, d) = (width_m.max(0.0), depth_m.max(0.0));
        let n = self.max_cells.max(1);
        let fits = |c: f64| cells_along(w, c).saturating_mul(cells_along(d, c)) <= n;
        let mut cell = self.cell_m.max(MIN_CELL_M);
        if !fits(cell) {
            // Neither w·d / c² nor max(w, d) / c may exceed n; from there rounding up the
            // counts costs at most a few steps.
            cell = cell.max((w * d / n as f64).sqrt()).max(w.max(d) / n as f64);
            while !fits(cell) {
                cell *= CELL_GROWTH;
            }
        }
        (cell, cells_along(w, cell), cells_along(d, cell))
    }
}

/// The radio map of `world` over the box bounding its walls, at `height_m`, on the grid
/// `resolution` gives that box. `angles` are the tile angles (one per tile), or `None`
/// for no reflectors (wall paths only).
pub fn compute_radio_map(
    world: &World,
    angles: Option<&[TileAngles]>,
    height_m: f64,
    resolution: Resolution,
) -> RadioMap {
    let (lo, hi) = world.scene().bounds();
    let (cell_m, columns, rows) = resolution.grid(hi.x - lo.x, hi.y - lo.y);
    let mut map = RadioMap {
        x_min_m: lo.x,
        y_min_m: lo.y,
        cell_m,
        columns,
        rows,
        height_m,
        power_dbm: vec![None; columns * rows],
    };
    let template = map.clone();
    map.power_dbm.par_chunks_mut(columns).enumerate().for_each(|(row, cells)| {
        let mut report = PowerReport::default();
        for (column, cell) in cells.iter_mut().enumerate() {
            let (x, y) = template.cell_centre(column, row);
            let Ok(link) = world.link(&Vec3::new(x as f32, y as f32, height_m as f32)) else {
                continue;
            };
            *cell = Some(match angles {
                Some(a) => match world.received_power(core::slice::from_ref(&link), a, &mut report)
                {
                    Ok(()) => report.power_dbm[0],
                    Err(_) => continue,
                },
                None => mw_to_dbm(link.empty_room_power_mw()),
            });
        }
    });
    map
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::world::{TileModel, TracerOptions};
    use tessera_shared::{Preset, Scenario};

    #[test]
    fn map_covers_the_scene_and_skips_walls() {
        let w = World::new(
            &Scenario::preset(Preset::Conference2Ue),
            TracerOptions {
                reflection_order: 1,
                ..TracerOptions::with_tile_model(TileModel::GeometricOptics)
            },
        )
        .unwrap();
        let rest = w.rest_angles();
        let fine = Resolution { cell_m: 1.0, max_cells: 1000 };
        let map = compute_radio_map(&w, Some(&rest), 1.5, fine);
        assert_eq!((map.columns, map.rows), (17, 19));
        assert_eq!(map.power_dbm.len(), 17 * 19);
        // Untraced cells are exactly those a user cannot occupy (walls, tiles).
        assert!(map.power_dbm.iter().any(Option::is_none));
        for row in 0..map.rows {
            for column in 0..map.columns {
                let (x, y) = map.cell_centre(column, row);
                let free = w.is_free(&Vec3::new(x as f32, y as f32, 1.5));
                assert_eq!(map.power_dbm[row * map.columns + column].is_some(), free);
            }
        }
        let (lo, hi) = map.power_range_dbm().unwrap();
        assert!(lo >= crate::rt::POWER_FLOOR_DBM && hi > lo && hi < 0.0, "{lo} {hi}");
        // Arrays at rest add power, except in the few cells whose wall paths they
        // shadow.
        let empty_room = compute_radio_map(&w, None, 1.5, fine);
        let pairs: Vec<(f64, f64)> = map
            .power_dbm
            .iter()
            .zip(&empty_room.power_dbm)
            .filter_map(|(a, b)| Some(((*a)?, (*b)?)))
            .collect();
        let shadowed = pairs.iter().filter(|(a, b)| a < b).count();
        assert!(shadowed * 10 < pairs.len(), "{shadowed} of {} cells lose power", pairs.len());
        let mean =
            |f: fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / pairs.len() as f64;
        assert!(mean(|p| p.0) > mean(|p| p.1) + 1.0);
    }

    #[test]
    fn the_grid_keeps_its_cell_where_it_fits_and_coarsens_to_the_cap_where_not() {
        let r = Resolution { cell_m: 0.25, max_cells: 6_400 };
        // The conference room's building, 16.6 m × 18.8 m, keeps its 0.25 m cells.
        assert_eq!(r.grid(16.6, 18.8), (0.25, 67, 76));
        // 2 km square: 80 × 80 cells of 25 m.
        let (cell, columns, rows) = r.grid(2000.0, 2000.0);
        assert_eq!((columns, rows), (80, 80));
        assert!((25.0..25.0 * 1.0101).contains(&cell), "{cell}");
        for (w, d, cap) in [
            (2000.0, 0.0, 6_400),
            (2000.0, 0.2, 100),
            (1e30, 1e30, 40_000),
            (f64::MAX, 1.0, 1),
            (0.0, 0.0, 0),
            (1234.5, 3.25, 7),
        ] {
            let r = Resolution { cell_m: 0.1, max_cells: cap };
            let (cell, columns, rows) = r.grid(w, d);
            assert!(columns * rows <= cap.max(1), "{w} × {d}, cap {cap}: {columns} × {rows}");
            assert!(columns as f64 * cell >= w && rows as f64 * cell >= d, "{w} × {d}");
            assert!(cell >= 0.1);
        }
    }

    #[test]
    fn the_largest_building_maps_on_a_bounded_grid() {
        let mut s = Scenario::preset(Preset::Conference2Ue);
        for wall in &mut s.walls[..2] {
            (wall.min[0], wall.min[1], wall.max[0], wall.max[1]) =
                (-1000.0, -1000.0, 1000.0, 1000.0);
        }
        let options = TracerOptions {
            reflection_order: 1,
            ..TracerOptions::with_tile_model(TileModel::GeometricOptics)
        };
        let w = World::new(&s, options).unwrap();
        let map = compute_radio_map(&w, None, 1.5, Resolution { cell_m: 0.1, max_cells: 64 });
        assert_eq!((map.columns, map.rows), (8, 8));
        assert_eq!(map.power_dbm.len(), 64);
        assert!(map.power_dbm.iter().flatten().all(|p| p.is_finite()));
    }
}
