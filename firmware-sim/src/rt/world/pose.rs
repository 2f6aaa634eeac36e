//! The pose of a tile: its frame from the servo angles, and the angles that focus a
//! segment's tiles on a point.

use glam::DVec3;
use tessera_shared::TileAngles;
use tessera_shared::geometry::Vec3;
use tessera_shared::scenario::Tile;

/// The pose of a tile: its local axes in the world frame, the columns of Rz(φ)·Ry(θ)
/// (the frame of `tessera_shared::geometry::tile_frame`, in f64). The plate is the
/// local z = 0 plane and its normal is local +z.
///
/// It is derived here in f64 rather than taken from `tile_frame`, which is f32 (libm
/// `sinf`/`cosf`): widening that frame would move every tile integral in its low bits,
/// and so every traced figure. `tile_frame_agrees_with_the_shared_hexagon` checks that
/// the two frames agree to 1e-6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileFrame {
    /// Local x axis, world frame.
    pub x: DVec3,
    /// Local y axis, world frame.
    pub y: DVec3,
    /// Local z axis (the tile normal), world frame.
    pub normal: DVec3,
}

impl TileFrame {
    /// The frame of a tile at `angles`.
    pub fn new(angles: TileAngles) -> Self {
        let (st, ct) = f64::from(angles.theta).sin_cos();
        let (sp, cp) = f64::from(angles.phi).sin_cos();
        Self {
            x: DVec3::new(cp * ct, sp * ct, -st),
            y: DVec3::new(-sp, cp, 0.0),
            normal: DVec3::new(cp * st, sp * st, ct),
        }
    }

    /// World-frame vector `v` (relative to the tile centre) in local coordinates.
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.normal))
    }
}

/// Writes into `out` (one entry per tile of `tiles`) the servo angles that focus every
/// tile of segment l on `focal_points[l]`, or all tiles on `focal_points[0]` when fewer
/// points than segments are given, clamped to the servo limits
/// (`tessera_shared::focus::tile_angles`, AP at `access_point`). Tiles past `out.len()`
/// are left alone; with no focal point `out` is unchanged.
pub fn focus_tile_angles(
    tiles: &[Tile],
    access_point: &Vec3,
    focal_points: &[Vec3],
    out: &mut [TileAngles],
) {
    let Some(first) = focal_points.first() else { return };
    for (t, a) in tiles.iter().zip(out.iter_mut()) {
        let f = focal_points.get(t.segment).unwrap_or(first);
        *a = tessera_shared::focus::tile_angles(&t.centre, access_point, f, &t.limits);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::world::{TileModel, conference_world, dvec};

    #[test]
    fn tile_frame_agrees_with_the_shared_hexagon() {
        let w = conference_world(TileModel::GeometricOptics);
        let tile = w.tiles()[40];
        for a in [tile.limits.rest(), TileAngles::from_degrees(75.0, -20.0)] {
            let frame = TileFrame::new(a);
            assert!((frame.normal - dvec(&a.normal())).length() < 1e-6);
            let world_vertices = tessera_shared::geometry::hexagon_vertices(
                &tile.centre,
                w.scenario().tiles.circumradius_m,
                a,
            );
            for (v, want) in world_vertices.iter().zip(&w.hexagon) {
                let local = frame.to_local(dvec(v) - dvec(&tile.centre));
                assert!((local.truncate() - *want).length() < 1e-6 && local.z.abs() < 1e-6);
            }
        }
    }
}
