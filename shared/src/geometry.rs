//! Reflector geometry in the world frame (metres, z up): axis-aligned boxes, the
//! hex-packed tile layout of an array, segments (column groups) and the hexagon of a
//! tilted tile.
//!
//! Tiles of an array are numbered column-major (`index = column · rows + row`), so the
//! tiles of one segment form a contiguous index range.

use core::ops::Range;

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::angles::TileAngles;
pub use crate::vector::{Vec3, vec3};

/// An axis-aligned box in the world frame, metres. `min ≤ max` on every axis once the
/// scenario has been validated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    /// Lower corner (x, y, z), metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub min: [f32; 3],
    /// Upper corner (x, y, z), metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub max: [f32; 3],
}

impl Aabb {
    /// A box from its two corners.
    pub const fn new(min: [f32; 3], max: [f32; 3]) -> Self {
        Self { min, max }
    }

    /// Centre of the box.
    pub fn centre(&self) -> Vec3 {
        (vec3(self.min) + vec3(self.max)) * 0.5
    }

    /// True when `p` lies inside or on the box. Non-finite points are never inside.
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }

    /// The point of the box nearest to `p`, per axis (±∞ goes to the bound); a NaN
    /// coordinate maps to the box centre on that axis, so the result is always inside.
    pub fn clamp_point(&self, p: &Vec3) -> Vec3 {
        let mut out = Vec3::zeros();
        for a in 0..3 {
            out[a] = if p[a].is_nan() {
                0.5 * (self.min[a] + self.max[a])
            } else {
                p[a].clamp(self.min[a], self.max[a])
            };
        }
        out
    }
}

/// Flat regular hexagon vertices in the tile's local x-y plane, at angles 90° + 60°·m.
const HEX_VERTEX_COUNT: usize = 6;

/// The rotation Rz(φ)·Ry(θ) that takes a tile's local frame (normal = local z) to the
/// world frame.
pub fn tile_frame(angles: TileAngles) -> Matrix3<f32> {
    let (st, ct) = (libm::sinf(angles.theta), libm::cosf(angles.theta));
    let (sp, cp) = (libm::sinf(angles.phi), libm::cosf(angles.phi));
    let rz = Matrix3::new(cp, -sp, 0.0, sp, cp, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(ct, 0.0, st, 0.0, 1.0, 0.0, -st, 0.0, ct);
    rz * ry
}

/// The six vertices, in world coordinates (metres), of a hexagonal tile of
/// circumradius `circumradius_m` centred at `centre` and tilted to `angles`.
pub fn hexagon_vertices(
    centre: &Vec3,
    circumradius_m: f32,
    angles: TileAngles,
) -> [Vec3; HEX_VERTEX_COUNT] {
    let frame = tile_frame(angles);
    core::array::from_fn(|m| {
        let a = core::f32::consts::FRAC_PI_2 + (m as f32) * core::f32::consts::FRAC_PI_3;
        let local = Vec3::new(circumradius_m * libm::cosf(a), circumradius_m * libm::sinf(a), 0.0);
        centre + frame * local
    })
}

/// The layout of one reflector array: `rows × columns` tiles hex-packed in the plane
/// perpendicular to the rest normal (cos φ0, sin φ0, 0), split into `segments` groups
/// of whole columns.
///
/// The hexagons have a vertex on the horizontal in-plane axis at rest, so columns are
/// straight and every odd column is shifted up by half the vertical pitch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArrayGeometry {
    /// Centre of the array (the mean of its tile centres), metres.
    pub centre: Vec3,
    /// Rest azimuth φ0, radians.
    pub rest_phi: f32,
    /// Tile rows (vertical).
    pub rows: usize,
    /// Tile columns (horizontal).
    pub columns: usize,
    /// Number of column groups (segments) this array is split into.
    pub segments: usize,
    /// Horizontal centre-to-centre pitch between columns, metres.
    pub pitch_horizontal_m: f32,
    /// Vertical centre-to-centre pitch between rows, metres.
    pub pitch_vertical_m: f32,
}

impl ArrayGeometry {
    /// Number of tiles.
    pub fn tile_count(&self) -> usize {
        self.rows * self.columns
    }

    /// Unit rest normal (cos φ0, sin φ0, 0).
    pub fn rest_normal(&self) -> Vec3 {
        Vec3::new(libm::cosf(self.rest_phi), libm::sinf(self.rest_phi), 0.0)
    }

    /// Unit horizontal in-plane axis ẑ × n0 = (-sin φ0, cos φ0, 0): the direction in
    /// which column numbers grow.
    pub fn horizontal_axis(&self) -> Vec3 {
        Vec3::new(-libm::sinf(self.rest_phi), libm::cosf(self.rest_phi), 0.0)
    }

    /// (row, column) of tile `index` (column-major), or `None` past the last tile.
    pub fn row_column(&self, index: usize) -> Option<(usize, usize)> {
        (index < self.tile_count()).then(|| (index % self.rows, index / self.rows))
    }

    /// Centre of tile `index` in the world frame, metres, or `None` past the last tile.
    pub fn tile_centre(&self, index: usize) -> Option<Vec3> {
        let (row, column) = self.row_column(index)?;
        let half_pitch = 0.5 * self.pitch_vertical_m;
        // Mean of the odd-column shift over all columns, so the centroid is `centre`.
        let odd_columns = (self.columns / 2) as f32;
        let mean_shift = half_pitch * odd_columns / self.columns as f32;
        let u = (column as f32 - 0.5 * (self.columns as f32 - 1.0)) * self.pitch_horizontal_m;
        let shift = if column % 2 == 1 { half_pitch } else { 0.0 };
        let w = (row as f32 - 0.5 * (self.rows as f32 - 1.0)) * self.pitch_vertical_m + shift
            - mean_shift;
        Some(self.centre + self.horizontal_axis() * u + Vec3::z() * w)
    }

    /// The columns of segment `segment`: columns are split as evenly as possible, the
    /// earlier segments taking the extra column (9 columns in 2 segments: 5 + 4).
    pub fn segment_columns(&self, segment: usize) -> Option<Range<usize>> {
        (segment < self.segments).then(|| {
            let start = (segment * self.columns).div_ceil(self.segments);
            let end = ((segment + 1) * self.columns).div_ceil(self.segments);
            start..end
        })
    }

    /// The tile indices (column-major) of segment `segment`.
    pub fn segment_tiles(&self, segment: usize) -> Option<Range<usize>> {
        let columns = self.segment_columns(segment)?;
        Some(columns.start * self.rows..columns.end * self.rows)
    }

    /// The segment that tile `index` belongs to.
    pub fn segment_of_tile(&self, index: usize) -> Option<usize> {
        let (_, column) = self.row_column(index)?;
        (0..self.segments).find(|&s| self.segment_columns(s).is_some_and(|c| c.contains(&column)))
    }

    /// Centroid (mean tile centre) of segment `segment`, metres.
    pub fn segment_centroid(&self, segment: usize) -> Option<Vec3> {
        let tiles = self.segment_tiles(segment)?;
        let count = tiles.len() as f32;
        let sum = tiles.filter_map(|i| self.tile_centre(i)).fold(Vec3::zeros(), |a, c| a + c);
        Some(sum / count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn east_r7() -> ArrayGeometry {
        ArrayGeometry {
            centre: Vec3::new(7.4, 9.5, 2.86),
            rest_phi: -150f32.to_radians(),
            rows: 7,
            columns: 9,
            segments: 2,
            pitch_horizontal_m: 0.25,
            pitch_vertical_m: 0.22,
        }
    }

    #[test]
    fn tile_centres_average_to_the_array_centre_and_lie_in_its_plane() {
        let a = east_r7();
        let mut sum = Vec3::zeros();
        for i in 0..a.tile_count() {
            let c = a.tile_centre(i).unwrap();
            assert!((c - a.centre).dot(&a.rest_normal()).abs() < 1e-5);
            sum += c;
        }
        assert!((sum / a.tile_count() as f32 - a.centre).norm() < 1e-5);
        assert!(a.tile_centre(a.tile_count()).is_none());
    }

    #[test]
    fn neighbouring_tiles_are_one_pitch_apart() {
        let a = east_r7();
        let c00 = a.tile_centre(0).unwrap();
        let c10 = a.tile_centre(1).unwrap(); // row 1, column 0
        let c01 = a.tile_centre(7).unwrap(); // row 0, column 1 (shifted up half a pitch)
        assert!(((c10 - c00).norm() - 0.22).abs() < 1e-5);
        let d = c01 - c00;
        assert!((d.z - 0.11).abs() < 1e-5);
        assert!((d.dot(&a.horizontal_axis()) - 0.25).abs() < 1e-5);
    }

    #[test]
    fn nine_columns_split_five_and_four() {
        let a = east_r7();
        assert_eq!(a.segment_columns(0), Some(0..5));
        assert_eq!(a.segment_columns(1), Some(5..9));
        assert_eq!(a.segment_columns(2), None);
        assert_eq!(a.segment_tiles(1), Some(35..63));
        assert_eq!(a.segment_of_tile(34), Some(0));
        assert_eq!(a.segment_of_tile(35), Some(1));
    }

    #[test]
    fn tile_frame_at_rest_maps_local_z_to_the_rest_normal() {
        let a = east_r7();
        let rest = TileAngles::new(core::f32::consts::FRAC_PI_2, a.rest_phi);
        let n = tile_frame(rest) * Vec3::z();
        assert!((n - a.rest_normal()).norm() < 1e-6);
        // Vertex 0 (local +y) lies on the horizontal in-plane axis at rest.
        let v = hexagon_vertices(&Vec3::zeros(), 0.118, rest);
        assert!((v[0] - a.horizontal_axis() * 0.118).norm() < 1e-6);
        for p in v {
            assert!((p.norm() - 0.118).abs() < 1e-6);
            assert!(p.dot(&n).abs() < 1e-6);
        }
    }

    #[test]
    fn clamp_point_keeps_points_inside_and_maps_nan_to_centre() {
        let b = Aabb::new([-1.0, -2.0, 0.0], [1.0, 2.0, 4.0]);
        let p = b.clamp_point(&Vec3::new(f32::NAN, 10.0, f32::NEG_INFINITY));
        assert_eq!(p, Vec3::new(0.0, 2.0, 0.0));
        assert!(b.contains(&p));
        assert!(!b.contains(&Vec3::new(f32::NAN, 0.0, 0.0)));
    }
}
