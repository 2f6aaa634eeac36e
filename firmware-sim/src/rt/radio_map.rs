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

/// The radio map of `world` over the box bounding its walls, at `height_m`, with cells
/// of `cell_m`. `angles` are the tile angles (one per tile), or `None` for no
/// reflectors (wall paths only).
pub fn compute_radio_map(
    world: &World,
    angles: Option<&[TileAngles]>,
    height_m: f64,
    cell_m: f64,
) -> RadioMap {
    let (lo, hi) = world.scene().bounds();
    let cell_m = cell_m.max(1e-3);
    let columns = (((hi.x - lo.x) / cell_m).ceil() as usize).max(1);
    let rows = (((hi.y - lo.y) / cell_m).ceil() as usize).max(1);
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
        let map = compute_radio_map(&w, Some(&rest), 1.5, 1.0);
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
        let empty_room = compute_radio_map(&w, None, 1.5, 1.0);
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
}
