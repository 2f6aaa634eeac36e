//! The scenario: everything that defines one deployment (room, access point, arrays,
//! tiles, servo limits, users, mobility, localization error, control timing), as a
//! serde type with a TOML file form (behind `std`) and built-in presets.
//!
//! Units are metres, degrees in the file (fields end in `_deg`), GHz, dBm; world z up.
//! Call [`Scenario::validate`] on anything that did not come from a preset: every
//! other method assumes a valid scenario and stays panic-free regardless.

mod presets;
mod ranges;
mod validate;

#[cfg(feature = "std")]
mod file;

use core::ops::Range;

use heapless::{String, Vec};
use serde::{Deserialize, Serialize};

use crate::angles::ServoLimits;
use crate::geometry::{Aabb, ArrayGeometry, Vec3, vec3};
use crate::limits::{MAX_ARRAYS, MAX_SECTORS, MAX_WALLS};
use crate::material::Material;

#[cfg(feature = "std")]
pub use file::{LoadError, toml_error_line};
pub use presets::Preset;
pub use ranges::{FIELD_RANGES, FieldRange, MAX_LENGTH_M, MAX_POWER_RANGE_DBM, MAX_TILE_SIZE_M};
pub use validate::{Reason, ScenarioError};

/// One deployment: room, access point, reflector arrays, users and control timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (the preset name for built-ins).
    pub name: String<32>,
    /// Carrier frequency, GHz.
    pub frequency_ghz: f32,
    /// The access point and its sectors.
    pub access_point: AccessPoint,
    /// Walls, floor and ceiling as axis-aligned boxes.
    pub walls: Vec<Wall, MAX_WALLS>,
    /// The reflector arrays.
    pub arrays: Vec<ArrayConfig, MAX_ARRAYS>,
    /// Tile shape and packing, shared by all arrays.
    pub tiles: TileConfig,
    /// Servo range of every tile.
    pub servo: ServoConfig,
    /// Users: how many, where, how high.
    pub users: UserConfig,
    /// User motion in the evaluation protocol.
    pub mobility: MobilityConfig,
    /// Localization error on the positions the agents observe.
    pub localization: LocalizationConfig,
    /// Control timing and focal-point dynamics.
    pub control: ControlConfig,
    /// Observation normalization: `(x − centre) / scale` per axis.
    pub normalization: Normalization,
}

/// The access point, metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessPoint {
    /// Position (x, y, z), metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub position: [f32; 3],
    /// Sectors; each radiates its own power towards its own look-at point.
    pub sectors: Vec<Sector, MAX_SECTORS>,
}

/// One access-point sector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sector {
    /// Transmit power, dBm.
    pub power_dbm: f32,
    /// Element pattern.
    pub pattern: AntennaPattern,
    /// The point the boresight aims at, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub look_at: [f32; 3],
}

/// An antenna element pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntennaPattern {
    /// 0 dBi in every direction.
    Isotropic,
    /// 3GPP TR 38.901 element: 8 dBi peak, 65° half-power beamwidth.
    Tr38901,
}

/// One wall, floor or ceiling: an axis-aligned box of one material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Lower corner, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub min: [f32; 3],
    /// Upper corner, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub max: [f32; 3],
    /// ITU-R P.2040 material.
    pub material: Material,
}

impl Wall {
    /// The wall's box.
    pub fn aabb(&self) -> Aabb {
        Aabb::new(self.min, self.max)
    }
}

/// One reflector array.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArrayConfig {
    /// Centre of the array, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub centre: [f32; 3],
    /// Rest azimuth φ0 of the tile normals, degrees; the array plane is perpendicular
    /// to (cos φ0, sin φ0, 0) and the rest elevation is θ = 90°.
    pub rest_phi_deg: f32,
    /// Tile rows.
    pub rows: u8,
    /// Tile columns.
    pub columns: u8,
    /// Column groups (segments), each steered by one focal point.
    pub segments: u8,
    /// Where this array's segments may put their focal points, metres.
    pub focal_box: Aabb,
}

/// Tile shape and packing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileConfig {
    /// Circumradius of the flat regular hexagon, metres.
    pub circumradius_m: f32,
    /// Horizontal centre pitch between columns, metres.
    pub pitch_horizontal_m: f32,
    /// Vertical centre pitch between rows, metres.
    pub pitch_vertical_m: f32,
}

/// Servo range of each tile: θ absolute, φ relative to the array's φ0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoConfig {
    /// Lowest θ, degrees.
    pub theta_min_deg: f32,
    /// Highest θ, degrees.
    pub theta_max_deg: f32,
    /// Lowest φ − φ0, degrees.
    pub phi_offset_min_deg: f32,
    /// Highest φ − φ0, degrees.
    pub phi_offset_max_deg: f32,
}

/// A horizontal rectangle, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// [x_min, x_max], metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub x: [f32; 2],
    /// [y_min, y_max], metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub y: [f32; 2],
}

impl Region {
    /// True when (x, y) of `p` lies in the rectangle (bounds included).
    pub fn contains_xy(&self, p: &Vec3) -> bool {
        p.x >= self.x[0] && p.x <= self.x[1] && p.y >= self.y[0] && p.y <= self.y[1]
    }
}

/// The users.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserConfig {
    /// Number of users K.
    pub count: u8,
    /// Antenna height above the floor, metres.
    pub height_m: f32,
    /// Where users are sampled and may move.
    pub region: Region,
    /// Least distance between two users when sampled, metres.
    pub min_separation_m: f32,
}

/// User mobility of the evaluation protocol.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MobilityConfig {
    /// Distance a user moves per move, metres, in a uniformly random direction.
    pub step_m: f32,
    /// Ticks between moves.
    pub every_ticks: u16,
}

/// Localization error on what agents observe (never on the physics).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizationConfig {
    /// Standard deviation of the Gaussian error per horizontal axis, metres.
    pub sigma_m: f32,
}

/// Control timing and focal-point dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// T: ticks between two high-level allocations.
    pub allocation_period_ticks: u16,
    /// Ticks per training episode.
    pub episode_ticks: u16,
    /// Ticks of one evaluation run.
    pub evaluation_ticks: u16,
    /// δmax: largest focal-point move per tick and axis, metres.
    pub max_focal_step_m: f32,
    /// Mean of the initial focal point, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub focal_init_mean: [f32; 3],
    /// Variance of the initial focal point per axis, m².
    pub focal_init_variance_m2: f32,
    /// d0 of the compatibility matrix, metres.
    pub compat_distance_m: f32,
}

/// Observation normalization: `(x − centre) / scale` per axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// Subtracted per axis, metres.
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub centre: [f32; 3],
    /// Divided by per axis, metres (positive).
    #[serde(deserialize_with = "crate::exact_len::array")]
    pub scale: [f32; 3],
}

impl Normalization {
    /// Normalizes a position; non-finite coordinates become 0 and the result is
    /// bounded to ±[`Normalization::BOUND`], so observations are always finite.
    pub fn apply(&self, p: &Vec3) -> [f32; 3] {
        core::array::from_fn(|a| {
            let v = (p[a] - self.centre[a]) / self.scale[a];
            if v.is_nan() { 0.0 } else { v.clamp(-Self::BOUND, Self::BOUND) }
        })
    }

    /// Largest magnitude of a normalized coordinate.
    pub const BOUND: f32 = 8.0;
}

/// One segment of the layout, in global numbering (arrays in order, then their
/// segments).
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Index of the array the segment belongs to.
    pub array: usize,
    /// Global tile index range of its tiles.
    pub tiles: Range<usize>,
    /// Mean of its tile centres, metres.
    pub centroid: Vec3,
    /// Where its focal point may go, metres.
    pub focal_box: Aabb,
    /// Servo limits of its tiles.
    pub limits: ServoLimits,
}

/// One tile of the layout, in global numbering (arrays in order, column-major inside).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tile {
    /// Index of its array.
    pub array: usize,
    /// Global index of its segment.
    pub segment: usize,
    /// Centre, metres.
    pub centre: Vec3,
    /// Servo limits.
    pub limits: ServoLimits,
}

impl Scenario {
    /// Number of users K.
    pub fn user_count(&self) -> usize {
        self.users.count as usize
    }

    /// Access-point position, metres.
    pub fn access_point(&self) -> Vec3 {
        vec3(self.access_point.position)
    }

    /// The geometry of array `a`.
    pub fn array_geometry(&self, a: usize) -> Option<ArrayGeometry> {
        let c = self.arrays.get(a)?;
        Some(ArrayGeometry {
            centre: vec3(c.centre),
            rest_phi: c.rest_phi_deg.to_radians(),
            rows: c.rows as usize,
            columns: c.columns as usize,
            segments: c.segments as usize,
            pitch_horizontal_m: self.tiles.pitch_horizontal_m,
            pitch_vertical_m: self.tiles.pitch_vertical_m,
        })
    }

    /// Servo limits of the tiles of array `a`, radians.
    pub fn servo_limits(&self, a: usize) -> Option<ServoLimits> {
        let rest_phi = self.arrays.get(a)?.rest_phi_deg.to_radians();
        Some(ServoLimits {
            theta_min: self.servo.theta_min_deg.to_radians(),
            theta_max: self.servo.theta_max_deg.to_radians(),
            phi_min: rest_phi + self.servo.phi_offset_min_deg.to_radians(),
            phi_max: rest_phi + self.servo.phi_offset_max_deg.to_radians(),
            rest_phi,
        })
    }

    /// Total number of tiles.
    pub fn tile_count(&self) -> usize {
        self.arrays.iter().map(|a| a.rows as usize * a.columns as usize).sum()
    }

    /// Total number of segments L.
    pub fn segment_count(&self) -> usize {
        self.arrays.iter().map(|a| a.segments as usize).sum()
    }

    /// (array, first global tile, first global segment) of the array holding global
    /// tile `tile` — or of the array holding global segment `segment`.
    fn locate(&self, tile: Option<usize>, segment: Option<usize>) -> Option<(usize, usize, usize)> {
        let (mut first_tile, mut first_segment) = (0, 0);
        for (a, c) in self.arrays.iter().enumerate() {
            let tiles = c.rows as usize * c.columns as usize;
            let segments = c.segments as usize;
            let here = tile.is_some_and(|t| t < first_tile + tiles)
                || segment.is_some_and(|s| s < first_segment + segments);
            if here {
                return Some((a, first_tile, first_segment));
            }
            first_tile += tiles;
            first_segment += segments;
        }
        None
    }

    /// Global segment `l`, or `None` past the last one.
    pub fn segment(&self, l: usize) -> Option<Segment> {
        let (a, first_tile, first_segment) = self.locate(None, Some(l))?;
        let g = self.array_geometry(a)?;
        let local = g.segment_tiles(l - first_segment)?;
        Some(Segment {
            array: a,
            tiles: first_tile + local.start..first_tile + local.end,
            centroid: g.segment_centroid(l - first_segment)?,
            focal_box: self.arrays[a].focal_box,
            limits: self.servo_limits(a)?,
        })
    }

    /// Global tile `i`, or `None` past the last one.
    pub fn tile(&self, i: usize) -> Option<Tile> {
        let (a, first_tile, first_segment) = self.locate(Some(i), None)?;
        let g = self.array_geometry(a)?;
        Some(Tile {
            array: a,
            segment: first_segment + g.segment_of_tile(i - first_tile)?,
            centre: g.tile_centre(i - first_tile)?,
            limits: self.servo_limits(a)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn global_numbering_runs_over_arrays_in_order() {
        let s = Scenario::preset(Preset::Conference2Ue);
        assert_eq!(s.tile_count(), 126);
        assert_eq!(s.segment_count(), 4);
        let seg = s.segment(2).unwrap();
        assert_eq!(seg.array, 1);
        assert_eq!(seg.tiles, 63..98);
        assert_eq!(s.segment(3).unwrap().tiles, 98..126);
        assert!(s.segment(4).is_none());
        let t = s.tile(100).unwrap();
        assert_eq!((t.array, t.segment), (1, 3));
        assert!(s.tile(126).is_none());
        // Segment centroids sit on their own half of the array.
        for l in 0..4 {
            let seg = s.segment(l).unwrap();
            for i in seg.tiles.clone() {
                assert_eq!(s.tile(i).unwrap().segment, l);
            }
        }
    }

    #[test]
    fn normalization_is_bounded_and_finite() {
        let n = Scenario::preset(Preset::Conference2Ue).normalization;
        let v = n.apply(&Vec3::new(f32::NAN, f32::INFINITY, -1e30));
        assert_eq!(v, [0.0, Normalization::BOUND, -Normalization::BOUND]);
    }
}
