//! The tiles as obstacles: every tile's hexagon at its rest pose in a parry3d BVH, so a
//! wall path (direct or reflected) that crosses a reflector array is blocked by its
//! metal.
//!
//! The plates stand at rest (θ = 90°, φ = φ0) whatever the current angles: wall paths
//! are cached per user position, and a tilt moves a hexagon's rim by at most
//! R·sin 30° ≈ 6 cm, while a path crossing an array almost always meets some tile. The
//! wall legs of wall–tile paths are tested too; the direct tile legs (AP → tile,
//! tile → user) are not tested against the other tiles.

use glam::{DVec2, DVec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;

use crate::rt::path::WallPath;
use crate::rt::world::TileFrame;

/// How far short of its own tile's centre (metres) a wall leg's cast stops.
const OWN_TILE_GAP_M: f64 = 0.01;

/// The tiles' hexagons at rest, world frame, metres.
#[derive(Clone)]
pub struct TilePlates {
    mesh: Option<TriMesh>,
}

impl core::fmt::Debug for TilePlates {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let triangles = self.mesh.as_ref().map_or(0, |m| m.indices().len());
        f.debug_struct("TilePlates").field("triangles", &triangles).finish()
    }
}

impl TilePlates {
    /// The plates of the tiles at `rest` (each tile's centre, metres, and its frame at
    /// rest), each the hexagon `hexagon` (local x-y vertices, metres).
    pub fn new(
        rest: impl ExactSizeIterator<Item = (DVec3, TileFrame)>,
        hexagon: &[DVec2; 6],
    ) -> Self {
        let mut vertices = Vec::with_capacity(7 * rest.len());
        let mut indices = Vec::with_capacity(6 * rest.len());
        for (centre, frame) in rest {
            let base = vertices.len() as u32;
            vertices.push(centre.as_vec3());
            vertices
                .extend(hexagon.iter().map(|v| (centre + frame.x * v.x + frame.y * v.y).as_vec3()));
            indices.extend((0..6u32).map(|m| [base, base + 1 + m, base + 1 + (m + 1) % 6]));
        }
        let mesh = (!indices.is_empty()).then(|| TriMesh::new(vertices, indices).ok()).flatten();
        Self { mesh }
    }

    /// True when the open segment `from → to` (metres) crosses a tile.
    pub fn blocks(&self, from: DVec3, to: DVec3) -> bool {
        let Some(mesh) = &self.mesh else { return false };
        let d = to - from;
        if d.length_squared() == 0.0 {
            return false;
        }
        mesh.intersects_local_ray(&Ray::new(from.as_vec3(), d.as_vec3()), 1.0)
    }

    /// True when the wall leg `end` → `wall_point` → `tile_centre` (metres) crosses a
    /// tile other than the one at `tile_centre` (the cast stops 1 cm short of it).
    pub fn blocks_leg(&self, end: DVec3, wall_point: DVec3, tile_centre: DVec3) -> bool {
        let short = tile_centre + (wall_point - tile_centre).normalize_or_zero() * OWN_TILE_GAP_M;
        self.blocks(end, wall_point) || self.blocks(wall_point, short)
    }

    /// True when some leg of `path` from `transmitter` to `receiver` crosses a tile.
    pub fn blocks_path(&self, transmitter: DVec3, path: &WallPath, receiver: DVec3) -> bool {
        let points = &path.reflection_points[..path.reflections];
        let mut from = transmitter;
        for &p in points.iter().chain(core::iter::once(&receiver)) {
            if self.blocks(from, p) {
                return true;
            }
            from = p;
        }
        false
    }
}
