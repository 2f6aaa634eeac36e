//! The static scene: the scenario's wall boxes as slabs of radio material, their faces
//! (the reflecting surfaces of the image method) and their triangles in a parry3d BVH
//! (the occlusion test of every path segment). World frame, metres, z up.

use core::fmt;

use glam::{DVec3, Vec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use tessera_shared::material::Material;
use tessera_shared::scenario::Wall;

use crate::rt::material::RadioMaterial;

/// A path end on a surface is moved this far off it (metres) before an occlusion cast,
/// so the surface it lies on does not block it.
pub const SURFACE_OFFSET_M: f64 = 1e-4;

/// Why a scene could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneError {
    /// A wall's (or the tiles') material has no P.2040 fit at the scenario frequency.
    MaterialOutOfRange {
        /// Index of the wall in the scenario; `None` for the metal of the tiles.
        wall: Option<usize>,
        /// Its material.
        material: Material,
        /// Lowest valid frequency, GHz.
        min_ghz: f32,
        /// Highest valid frequency, GHz.
        max_ghz: f32,
        /// The scenario frequency, GHz.
        frequency_ghz: f32,
    },
    /// The scenario failed validation.
    InvalidScenario(tessera_shared::ScenarioError),
    /// The triangle mesh could not be built.
    Mesh(String),
    /// The scene has no walls at all.
    NoWalls,
    /// The access point lies inside wall `wall`.
    AccessPointInsideWall {
        /// Index of the wall.
        wall: usize,
    },
    /// The access point lies outside the box that bounds all walls.
    AccessPointOutsideScene,
    /// Sector `sector` looks at its own position.
    SectorWithoutBoresight {
        /// Index of the sector.
        sector: usize,
    },
    /// The as-built room lists another number of tiles, sectors or walls than the
    /// scenario has.
    AsBuiltMismatch {
        /// What was counted.
        what: &'static str,
        /// How many the scenario has.
        expected: usize,
        /// How many the as-built room has.
        got: usize,
    },
    /// More reflections per path than the image method supports.
    ReflectionOrderTooHigh {
        /// What was asked for.
        order: usize,
        /// The largest supported order.
        max: usize,
    },
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneError::MaterialOutOfRange { wall, material, min_ghz, max_ghz, frequency_ghz } => {
                match wall {
                    Some(w) => write!(f, "wall {w}: ")?,
                    None => f.write_str("tiles: ")?,
                }
                write!(
                    f,
                    "material `{}` is defined for {min_ghz}–{max_ghz} GHz only, not {frequency_ghz} GHz",
                    material.name()
                )
            }
            SceneError::InvalidScenario(e) => write!(f, "invalid scenario: {e}"),
            SceneError::Mesh(m) => write!(f, "cannot build the scene mesh: {m}"),
            SceneError::NoWalls => f.write_str("the scene has no walls"),
            SceneError::AccessPointInsideWall { wall } => {
                write!(f, "the access point lies inside wall {wall}")
            }
            SceneError::AccessPointOutsideScene => {
                f.write_str("the access point lies outside the scene's walls")
            }
            SceneError::SectorWithoutBoresight { sector } => {
                write!(f, "sector {sector} looks at its own position")
            }
            SceneError::AsBuiltMismatch { what, expected, got } => {
                write!(f, "the as-built room has {got} {what} where the scenario has {expected}")
            }
            SceneError::ReflectionOrderTooHigh { order, max } => {
                write!(f, "reflection order {order} is above the supported maximum {max}")
            }
        }
    }
}

impl core::error::Error for SceneError {}

/// One wall box as a slab of material, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallSlab {
    /// Lower corner, metres.
    pub min: DVec3,
    /// Upper corner, metres.
    pub max: DVec3,
    /// The material at the scenario frequency.
    pub material: RadioMaterial,
}

impl WallSlab {
    /// True when `p` lies inside the box or on its boundary.
    pub fn contains_point(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The part of the segment `from → to` inside the box, as parameters
    /// `(t_enter, t_exit, entry_axis)` with 0 ≤ t_enter < t_exit ≤ 1, or `None` when the
    /// segment misses the box (or only touches it).
    pub fn clip_segment(&self, from: DVec3, to: DVec3) -> Option<(f64, f64, usize)> {
        let d = to - from;
        let (mut t0, mut t1, mut axis) = (0.0f64, 1.0f64, 0usize);
        for a in 0..3 {
            if d[a].abs() < 1e-15 {
                if from[a] <= self.min[a] || from[a] >= self.max[a] {
                    return None;
                }
                continue;
            }
            let (mut lo, mut hi) = ((self.min[a] - from[a]) / d[a], (self.max[a] - from[a]) / d[a]);
            if lo > hi {
                core::mem::swap(&mut lo, &mut hi);
            }
            if lo > t0 {
                (t0, axis) = (lo, a);
            }
            t1 = t1.min(hi);
        }
        (t1 - t0 > 1e-12).then_some((t0, t1, axis))
    }
}

/// One face of a wall box: an axis-aligned rectangle with an outward normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    /// Index of the wall the face belongs to.
    pub wall: usize,
    /// The axis of the normal (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// +1 when the outward normal points along +axis, −1 along −axis.
    pub sign: f64,
    /// Coordinate of the face plane on `axis`, metres.
    pub offset_m: f64,
    /// Lower corner of the rectangle (its `axis` coordinate equals `offset_m`).
    pub min: DVec3,
    /// Upper corner of the rectangle.
    pub max: DVec3,
}

impl Face {
    /// Unit outward normal.
    pub fn normal(&self) -> DVec3 {
        let mut n = DVec3::ZERO;
        n[self.axis] = self.sign;
        n
    }

    /// Signed distance of `p` in front of the face plane, metres (> 0 on the outward
    /// side).
    pub fn height_of(&self, p: DVec3) -> f64 {
        self.sign * (p[self.axis] - self.offset_m)
    }

    /// The mirror image of `p` in the face plane.
    pub fn mirror(&self, p: DVec3) -> DVec3 {
        let mut m = p;
        m[self.axis] = 2.0 * self.offset_m - p[self.axis];
        m
    }

    /// True when the in-plane coordinates of `p` lie on the rectangle (bounds included).
    pub fn contains_in_plane(&self, p: DVec3) -> bool {
        (0..3).filter(|&a| a != self.axis).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }

    /// Where the segment `from → to` crosses the face plane, or `None` when it does not.
    pub fn intersect_segment(&self, from: DVec3, to: DVec3) -> Option<DVec3> {
        let (h0, h1) = (self.height_of(from), self.height_of(to));
        let denom = h0 - h1;
        if h0 * h1 > 0.0 || denom == 0.0 {
            return None;
        }
        let mut p = from + (to - from) * (h0 / denom);
        p[self.axis] = self.offset_m;
        Some(p)
    }
}

/// The scene: wall slabs, reflecting faces and the occlusion BVH.
#[derive(Clone)]
pub struct Scene {
    walls: Vec<WallSlab>,
    faces: Vec<Face>,
    mesh: TriMesh,
    bounds_min: DVec3,
    bounds_max: DVec3,
}

impl fmt::Debug for Scene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scene")
            .field("walls", &self.walls.len())
            .field("faces", &self.faces.len())
            .field("triangles", &self.mesh.indices().len())
            .finish()
    }
}

/// The 12 triangles of a box, as indices into its 8 corners (corner bit 0 = x, 1 = y,
/// 2 = z), wound counter-clockwise seen from outside.
const BOX_TRIANGLES: [[u32; 3]; 12] = [
    [0, 2, 3],
    [0, 3, 1], // z = min
    [4, 5, 7],
    [4, 7, 6], // z = max
    [0, 1, 5],
    [0, 5, 4], // y = min
    [2, 6, 7],
    [2, 7, 3], // y = max
    [0, 4, 6],
    [0, 6, 2], // x = min
    [1, 3, 7],
    [1, 7, 5], // x = max
];

impl Scene {
    /// Builds the scene from wall boxes at `frequency_ghz`. A material without a fit at
    /// that frequency is an error naming the wall, the material and its range.
    pub fn new(walls: &[Wall], frequency_ghz: f64) -> Result<Scene, SceneError> {
        if walls.is_empty() {
            return Err(SceneError::NoWalls);
        }
        let mut slabs = Vec::with_capacity(walls.len());
        for (i, w) in walls.iter().enumerate() {
            let material = RadioMaterial::at_frequency(w.material, frequency_ghz).map_err(|e| {
                let c = e.material.coefficients();
                SceneError::MaterialOutOfRange {
                    wall: Some(i),
                    material: e.material,
                    min_ghz: c.min_ghz,
                    max_ghz: c.max_ghz,
                    frequency_ghz: e.frequency_ghz,
                }
            })?;
            slabs.push(WallSlab {
                min: DVec3::from_array(w.min.map(f64::from)),
                max: DVec3::from_array(w.max.map(f64::from)),
                material,
            });
        }
        let mut vertices = Vec::with_capacity(8 * slabs.len());
        let mut indices = Vec::with_capacity(12 * slabs.len());
        for (i, s) in slabs.iter().enumerate() {
            for corner in 0..8u32 {
                let pick = |bit: u32, a: usize| if corner & bit != 0 { s.max[a] } else { s.min[a] };
                vertices.push(Vec3::new(pick(1, 0) as f32, pick(2, 1) as f32, pick(4, 2) as f32));
            }
            let base = 8 * i as u32;
            indices.extend(BOX_TRIANGLES.iter().map(|t| t.map(|v| v + base)));
        }
        let mesh = TriMesh::new(vertices, indices).map_err(|e| SceneError::Mesh(e.to_string()))?;
        let bounds_min = slabs.iter().fold(DVec3::INFINITY, |m, s| m.min(s.min));
        let bounds_max = slabs.iter().fold(DVec3::NEG_INFINITY, |m, s| m.max(s.max));
        let faces = exposed_faces(&slabs);
        Ok(Scene { walls: slabs, faces, mesh, bounds_min, bounds_max })
    }

    /// The wall slabs, in scenario order.
    pub fn walls(&self) -> &[WallSlab] {
        &self.walls
    }

    /// Multiplies wall i's complex relative permittivity by `scales[i]` (the room as
    /// built: materials off their P.2040 values); walls past `scales` keep theirs.
    pub fn scale_permittivity(&mut self, scales: &[f64]) {
        for (slab, &k) in self.walls.iter_mut().zip(scales) {
            if k != 1.0 {
                slab.material.relative_permittivity *= k;
            }
        }
    }

    /// The reflecting faces (box faces not buried inside another box).
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// The triangle mesh the BVH is built on.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// (lower, upper) corner of the box bounding every wall, metres.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        (self.bounds_min, self.bounds_max)
    }

    /// True when `p` lies inside the bounding box of the walls.
    pub fn contains_point(&self, p: DVec3) -> bool {
        p.cmpge(self.bounds_min).all() && p.cmple(self.bounds_max).all()
    }

    /// The first wall whose box contains `p`, if any.
    pub fn wall_containing(&self, p: DVec3) -> Option<usize> {
        self.walls.iter().position(|w| w.contains_point(p))
    }

    /// True when the open segment `from → to` crosses a wall triangle (a BVH ray cast).
    pub fn is_blocked(&self, from: DVec3, to: DVec3) -> bool {
        let d = to - from;
        if d.length_squared() == 0.0 {
            return false;
        }
        let ray = Ray::new(from.as_vec3(), d.as_vec3());
        self.mesh.intersects_local_ray(&ray, 1.0)
    }

    /// True when nothing blocks the segment between `a` and `b`.
    pub fn line_of_sight(&self, a: DVec3, b: DVec3) -> bool {
        !self.is_blocked(a, b)
    }
}

/// The faces of every box, minus those buried in another box (the bottom face of a wall
/// standing on the floor slab, say): a face is buried when a point just in front of it,
/// over its whole rectangle, lies inside one other box.
fn exposed_faces(walls: &[WallSlab]) -> Vec<Face> {
    let mut faces = Vec::with_capacity(6 * walls.len());
    for (i, w) in walls.iter().enumerate() {
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let offset_m = if sign > 0.0 { w.max[axis] } else { w.min[axis] };
                let (mut min, mut max) = (w.min, w.max);
                min[axis] = offset_m;
                max[axis] = offset_m;
                let face = Face { wall: i, axis, sign, offset_m, min, max };
                let buried = walls.iter().enumerate().any(|(j, other)| {
                    if j == i {
                        return false;
                    }
                    let front = offset_m + sign * SURFACE_OFFSET_M;
                    let covers_plane = front > other.min[axis] && front < other.max[axis];
                    covers_plane
                        && (0..3)
                            .filter(|&a| a != axis)
                            .all(|a| other.min[a] <= min[a] && other.max[a] >= max[a])
                });
                if !buried {
                    faces.push(face);
                }
            }
        }
    }
    faces
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::{Preset, Scenario};

    fn wall(min: [f32; 3], max: [f32; 3]) -> Wall {
        Wall { min, max, material: Material::Concrete }
    }

    #[test]
    fn a_box_blocks_segments_through_it_and_not_beside_it() {
        let s = Scene::new(&[wall([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])], 60.0).unwrap();
        assert_eq!(s.mesh().indices().len(), 12);
        assert!(s.is_blocked(DVec3::new(-1.0, 0.5, 0.5), DVec3::new(2.0, 0.5, 0.5)));
        assert!(!s.is_blocked(DVec3::new(-1.0, 1.5, 0.5), DVec3::new(2.0, 1.5, 0.5)));
        // Stops short of the box.
        assert!(!s.is_blocked(DVec3::new(-1.0, 0.5, 0.5), DVec3::new(-0.01, 0.5, 0.5)));
        assert_eq!(s.wall_containing(DVec3::splat(0.5)), Some(0));
        assert!(s.contains_point(DVec3::splat(1.0)) && !s.contains_point(DVec3::splat(1.1)));
    }

    #[test]
    fn faces_buried_in_another_box_are_dropped() {
        // A wall standing on a floor slab: its bottom face lies on the floor's top face.
        let s = Scene::new(
            &[wall([-5.0, -5.0, -0.2], [5.0, 5.0, 0.0]), wall([0.0, 0.0, 0.0], [0.2, 2.0, 3.0])],
            60.0,
        )
        .unwrap();
        assert_eq!(s.faces().len(), 11);
        assert!(!s.faces().iter().any(|f| f.wall == 1 && f.axis == 2 && f.sign < 0.0));
        // The floor's top face stays: only part of it is covered.
        assert!(s.faces().iter().any(|f| f.wall == 0 && f.axis == 2 && f.sign > 0.0));
    }

    #[test]
    fn clip_segment_reports_the_entry_axis() {
        let w = Scene::new(&[wall([0.0, 0.0, 0.0], [0.25, 4.0, 4.0])], 60.0).unwrap().walls()[0];
        let (t0, t1, axis) =
            w.clip_segment(DVec3::new(-1.0, 1.0, 1.0), DVec3::new(1.0, 2.0, 1.0)).unwrap();
        assert_eq!(axis, 0);
        assert!((t0 - 0.5).abs() < 1e-12 && (t1 - 0.625).abs() < 1e-12);
        assert!(w.clip_segment(DVec3::new(-1.0, 5.0, 1.0), DVec3::new(1.0, 5.0, 1.0)).is_none());
    }

    #[test]
    fn out_of_range_material_names_the_wall() {
        let bad = Wall { min: [0.0; 3], max: [1.0; 3], material: Material::Floorboard };
        let e = Scene::new(&[wall([2.0; 3], [3.0; 3]), bad], 28.0).unwrap_err();
        assert!(matches!(e, SceneError::MaterialOutOfRange { wall: Some(1), .. }), "{e:?}");
        assert!(e.to_string().contains("floorboard") && e.to_string().contains("50–100 GHz"));
    }

    #[test]
    fn conference_room_builds() {
        let sc = Scenario::preset(Preset::Conference2Ue);
        let s = Scene::new(&sc.walls, 60.0).unwrap();
        assert_eq!(s.walls().len(), sc.walls.len());
        assert!(s.faces().len() < 6 * sc.walls.len());
    }
}
