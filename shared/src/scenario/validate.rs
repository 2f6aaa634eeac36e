//! [`Scenario::validate`]: every check a scenario must pass, each failure naming the
//! field and the reason. Every number is first checked against its stated range
//! ([`super::ranges`]); then come the checks that relate fields to each other (bounds in
//! order, lists not empty, tiles that fit, placement inside the building).

use core::fmt;

use super::ranges::FieldRange;
use super::{Scenario, ServoConfig};
use crate::geometry::{Aabb, Vec3};
use crate::limits::{MAX_SEGMENTS, MAX_TILES};
use crate::material::Material;

/// Why a field is invalid.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Reason {
    /// A number is NaN or infinite.
    NotFinite,
    /// A number outside the range the product supports (the field's [`FieldRange`]).
    OutOfRange(FieldRange),
    /// A lower bound is above its upper bound.
    Inverted,
    /// A region or list that must not be empty is.
    Empty,
    /// More items than the device buffers hold.
    TooMany {
        /// The capacity.
        max: usize,
    },
    /// The material's P.2040 fit does not cover the scenario frequency.
    MaterialOutOfRange {
        /// The material.
        material: Material,
        /// Lowest valid frequency, GHz.
        min_ghz: f32,
        /// Highest valid frequency, GHz.
        max_ghz: f32,
    },
    /// The rest orientation (θ = 90°, φ = φ0) is outside the servo range.
    RestOutsideLimits,
    /// The pitch is too small for neighbouring hexagons not to overlap.
    TilesOverlap,
    /// More segments than columns to split.
    MoreSegmentsThanColumns,
    /// A sector looks at its own position.
    LooksAtItself,
    /// A position outside the building (the box around every wall).
    OutsideBuilding,
    /// A position inside the solid of a wall.
    InsideWall {
        /// The wall's index.
        wall: usize,
    },
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::NotFinite => f.write_str("must be a finite number"),
            Reason::OutOfRange(r) if r.min_excluded => write!(f, "must be {}", r.bounds()),
            Reason::OutOfRange(r) => write!(f, "must be within {}", r.bounds()),
            Reason::Inverted => f.write_str("lower bound is above the upper bound"),
            Reason::Empty => f.write_str("must not be empty"),
            Reason::TooMany { max } => write!(f, "at most {max} allowed"),
            Reason::MaterialOutOfRange { material, min_ghz, max_ghz } => write!(
                f,
                "material `{}` is defined for {min_ghz}–{max_ghz} GHz only",
                material.name()
            ),
            Reason::RestOutsideLimits => {
                f.write_str("the rest orientation (θ = 90°, φ = φ0) is outside the range")
            }
            Reason::TilesOverlap => f.write_str("too small: neighbouring hexagons overlap"),
            Reason::MoreSegmentsThanColumns => f.write_str("more segments than columns"),
            Reason::LooksAtItself => f.write_str("look-at point equals the AP position"),
            Reason::OutsideBuilding => {
                f.write_str("lies outside the building (the box around every wall)")
            }
            Reason::InsideWall { wall } => write!(f, "lies inside wall {wall}"),
        }
    }
}

/// A failed scenario check: which field, which item of a list, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScenarioError {
    /// Dotted field path with `[]` where a list index goes, e.g. `"arrays[].rows"`.
    pub field: &'static str,
    /// Index into the list of `field`, when it is a list item.
    pub index: Option<usize>,
    /// What is wrong.
    pub reason: Reason,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.index, self.field.split_once("[]")) {
            (Some(i), Some((list, rest))) => write!(f, "{list}[{i}]{rest}: {}", self.reason),
            _ => write!(f, "{}: {}", self.field, self.reason),
        }
    }
}

impl core::error::Error for ScenarioError {}

type Check = Result<(), ScenarioError>;

fn fail(field: &'static str, index: Option<usize>, reason: Reason) -> Check {
    Err(ScenarioError { field, index, reason })
}

/// `lo ≤ hi` (both already checked finite).
fn ordered(field: &'static str, index: Option<usize>, lo: f32, hi: f32) -> Check {
    if lo <= hi { Ok(()) } else { fail(field, index, Reason::Inverted) }
}

/// Every axis of the box `b` in order; a failure names `field` (its lower corner).
fn aabb(field: &'static str, index: Option<usize>, b: &Aabb) -> Check {
    (0..3).try_for_each(|a| ordered(field, index, b.min[a], b.max[a]))
}

impl Scenario {
    /// Checks every field; the first failure is returned, naming the field and reason.
    /// Every number is checked against its range first ([`super::FIELD_RANGES`]), so a
    /// number outside it is reported before any check that relates two fields.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.check_ranges()?;
        self.validate_access_point()?;
        self.validate_walls()?;
        self.validate_arrays()?;
        self.validate_servo(&self.servo)?;
        self.validate_users()?;
        self.validate_placement()
    }

    /// The building is the box around every wall (floor and ceiling included): the AP and
    /// every tile centre lie inside it and outside every wall's solid (the AP off its
    /// faces too: the tracer cannot radiate from a surface); the users' region and height
    /// lie inside it.
    fn validate_placement(&self) -> Check {
        let Some(building) = self.building() else { return fail("walls", None, Reason::Empty) };
        let placed = |field: &'static str, index: Option<usize>, p: &Vec3, on_face: bool| {
            if !building.contains(p) {
                return fail(field, index, Reason::OutsideBuilding);
            }
            let inside = |w: &super::Wall| {
                (0..3).all(|a| {
                    let (lo, hi) = (w.min[a], w.max[a]);
                    if on_face { p[a] >= lo && p[a] <= hi } else { p[a] > lo && p[a] < hi }
                })
            };
            match self.walls.iter().position(inside) {
                Some(wall) => fail(field, index, Reason::InsideWall { wall }),
                None => Ok(()),
            }
        };
        placed("access_point.position", None, &self.access_point(), true)?;
        for i in 0..self.tile_count() {
            if let Some(tile) = self.tile(i) {
                placed("arrays[]", Some(tile.array), &tile.centre, false)?;
            }
        }
        let u = &self.users;
        let inside = |v: [f32; 2], a: usize| v[0] >= building.min[a] && v[1] <= building.max[a];
        if !inside(u.region.x, 0) {
            return fail("users.region.x", None, Reason::OutsideBuilding);
        }
        if !inside(u.region.y, 1) {
            return fail("users.region.y", None, Reason::OutsideBuilding);
        }
        if !inside([u.height_m, u.height_m], 2) {
            return fail("users.height_m", None, Reason::OutsideBuilding);
        }
        Ok(())
    }

    /// The box around every wall, metres; `None` without walls.
    pub fn building(&self) -> Option<Aabb> {
        let mut walls = self.walls.iter();
        let first = walls.next()?;
        Some(walls.fold(first.aabb(), |b, w| {
            Aabb::new(
                core::array::from_fn(|a| b.min[a].min(w.min[a])),
                core::array::from_fn(|a| b.max[a].max(w.max[a])),
            )
        }))
    }

    fn validate_access_point(&self) -> Check {
        let ap = &self.access_point;
        if ap.sectors.is_empty() {
            return fail("access_point.sectors", None, Reason::Empty);
        }
        match ap.sectors.iter().position(|s| s.look_at == ap.position) {
            Some(i) => fail("access_point.sectors[].look_at", Some(i), Reason::LooksAtItself),
            None => Ok(()),
        }
    }

    fn validate_walls(&self) -> Check {
        if self.walls.is_empty() {
            return fail("walls", None, Reason::Empty);
        }
        for (i, w) in self.walls.iter().enumerate() {
            aabb("walls[].min", Some(i), &w.aabb())?;
            if let Err(e) = w.material.properties(self.frequency_ghz) {
                let c = e.material.coefficients();
                let reason = Reason::MaterialOutOfRange {
                    material: e.material,
                    min_ghz: c.min_ghz,
                    max_ghz: c.max_ghz,
                };
                return fail("walls[].material", Some(i), reason);
            }
        }
        Ok(())
    }

    fn validate_arrays(&self) -> Check {
        if self.arrays.is_empty() {
            return fail("arrays", None, Reason::Empty);
        }
        let t = &self.tiles;
        // Flat-topped hexagons in staggered columns touch at 1.5 R across and √3 R up.
        if t.pitch_horizontal_m < 1.5 * t.circumradius_m {
            return fail("tiles.pitch_horizontal_m", None, Reason::TilesOverlap);
        }
        if t.pitch_vertical_m < libm::sqrtf(3.0) * t.circumradius_m {
            return fail("tiles.pitch_vertical_m", None, Reason::TilesOverlap);
        }
        for (i, a) in self.arrays.iter().enumerate() {
            let i = Some(i);
            if a.segments > a.columns {
                return fail("arrays[].segments", i, Reason::MoreSegmentsThanColumns);
            }
            aabb("arrays[].focal_box.min", i, &a.focal_box)?;
        }
        if self.tile_count() > MAX_TILES {
            return fail("arrays", None, Reason::TooMany { max: MAX_TILES });
        }
        if self.segment_count() > MAX_SEGMENTS {
            return fail("arrays[].segments", None, Reason::TooMany { max: MAX_SEGMENTS });
        }
        Ok(())
    }

    fn validate_servo(&self, s: &ServoConfig) -> Check {
        ordered("servo.theta_min_deg", None, s.theta_min_deg, s.theta_max_deg)?;
        ordered("servo.phi_offset_min_deg", None, s.phi_offset_min_deg, s.phi_offset_max_deg)?;
        let theta_rest = s.theta_min_deg <= 90.0 && 90.0 <= s.theta_max_deg;
        let phi_rest = s.phi_offset_min_deg <= 0.0 && 0.0 <= s.phi_offset_max_deg;
        if !(theta_rest && phi_rest) {
            return fail("servo", None, Reason::RestOutsideLimits);
        }
        Ok(())
    }

    fn validate_users(&self) -> Check {
        let r = &self.users.region;
        ordered("users.region.x", None, r.x[0], r.x[1])?;
        ordered("users.region.y", None, r.y[0], r.y[1])?;
        if r.x[0] == r.x[1] || r.y[0] == r.y[1] {
            return fail("users.region", None, Reason::Empty);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Preset;
    use crate::scenario::ranges::*;

    fn base() -> Scenario {
        Scenario::preset(Preset::Conference2Ue)
    }

    fn expect(s: &Scenario, field: &'static str, index: Option<usize>, reason: Reason) {
        assert_eq!(s.validate(), Err(ScenarioError { field, index, reason }));
    }

    #[test]
    fn zero_rows() {
        let mut s = base();
        s.arrays[1].rows = 0;
        expect(&s, "arrays[].rows", Some(1), Reason::OutOfRange(ARRAY_ROWS));
    }

    #[test]
    fn inverted_servo_limits() {
        let mut s = base();
        s.servo.theta_min_deg = 120.0;
        s.servo.theta_max_deg = 60.0;
        expect(&s, "servo.theta_min_deg", None, Reason::Inverted);
    }

    #[test]
    fn rest_outside_servo_limits() {
        let mut s = base();
        s.servo.phi_offset_min_deg = 5.0;
        expect(&s, "servo", None, Reason::RestOutsideLimits);
    }

    #[test]
    fn empty_user_region_and_empty_lists() {
        let mut s = base();
        s.users.region.x = [1.0, 1.0];
        expect(&s, "users.region", None, Reason::Empty);
        let mut s = base();
        s.walls.clear();
        expect(&s, "walls", None, Reason::Empty);
        let mut s = base();
        s.access_point.sectors.clear();
        expect(&s, "access_point.sectors", None, Reason::Empty);
    }

    #[test]
    fn negative_radius() {
        let mut s = base();
        s.tiles.circumradius_m = -0.1;
        expect(&s, "tiles.circumradius_m", None, Reason::OutOfRange(TILE_RADIUS));
    }

    #[test]
    fn material_out_of_its_range() {
        let mut s = base();
        s.walls[3].material = Material::Marble;
        s.frequency_ghz = 70.0;
        // Wall 0 (concrete) is fine at 70 GHz, wall 3 (marble, ≤ 60 GHz) is not.
        expect(
            &s,
            "walls[].material",
            Some(3),
            Reason::MaterialOutOfRange { material: Material::Marble, min_ghz: 1.0, max_ghz: 60.0 },
        );
    }

    #[test]
    fn nan_frequency_and_inverted_wall() {
        let mut s = base();
        s.frequency_ghz = f32::NAN;
        expect(&s, "frequency_ghz", None, Reason::NotFinite);
        // Below the tiles' metal fit, whatever the walls are made of.
        s.frequency_ghz = 0.5;
        expect(&s, "frequency_ghz", None, Reason::OutOfRange(FREQUENCY));
        let mut s = base();
        s.walls[2].min[1] = 20.0;
        expect(&s, "walls[].min", Some(2), Reason::Inverted);
    }

    #[test]
    fn too_many_users_and_segments() {
        let mut s = base();
        s.users.count = 9;
        expect(&s, "users.count", None, Reason::OutOfRange(USER_COUNT));
        let mut s = base();
        s.arrays[0].segments = 7;
        expect(&s, "arrays[].segments", None, Reason::TooMany { max: MAX_SEGMENTS });
        s.arrays[0].segments = 10;
        expect(&s, "arrays[].segments", Some(0), Reason::OutOfRange(ARRAY_SEGMENTS));
        s.arrays[0].segments = 8;
        s.arrays[0].columns = 6;
        expect(&s, "arrays[].segments", Some(0), Reason::MoreSegmentsThanColumns);
    }

    #[test]
    fn overlapping_tiles_and_zero_users() {
        let mut s = base();
        s.tiles.pitch_vertical_m = 0.15;
        expect(&s, "tiles.pitch_vertical_m", None, Reason::TilesOverlap);
        let mut s = base();
        s.users.count = 0;
        expect(&s, "users.count", None, Reason::OutOfRange(USER_COUNT));
    }

    #[test]
    fn out_of_range_numbers_name_their_own_field_and_the_range() {
        let mut s = base();
        s.servo.theta_max_deg = 200.0;
        expect(&s, "servo.theta_max_deg", None, Reason::OutOfRange(THETA_MAX));
        let mut s = base();
        s.servo.phi_offset_min_deg = -400.0;
        expect(&s, "servo.phi_offset_min_deg", None, Reason::OutOfRange(PHI_MIN));
        let mut s = base();
        s.access_point.sectors[1].power_dbm = 1e30;
        expect(&s, "access_point.sectors[].power_dbm", Some(1), Reason::OutOfRange(SECTOR_POWER));
        // A region whose width overflows f32 is refused before anyone samples from it.
        let mut s = base();
        s.users.region.x = [-3e38, 3e38];
        expect(&s, "users.region.x", None, Reason::OutOfRange(USER_REGION_X));
        let mut s = base();
        s.localization.sigma_m = 1e20;
        expect(&s, "localization.sigma_m", None, Reason::OutOfRange(LOCALIZATION_SIGMA));
        let mut s = base();
        s.users.min_separation_m = 1e30;
        expect(&s, "users.min_separation_m", None, Reason::OutOfRange(USER_SEPARATION));
    }

    #[test]
    fn walls_focal_boxes_and_sectors_are_range_checked_before_any_other_check() {
        let mut s = base();
        s.walls[0].min[0] = -1e30;
        expect(&s, "walls[].min", Some(0), Reason::OutOfRange(WALL_MIN));
        s.walls[0].min[0] = -2000.0;
        expect(&s, "walls[].min", Some(0), Reason::OutOfRange(WALL_MIN));
        // The largest building the ranges allow is valid.
        s.walls[0].min = [-1000.0, -1000.0, -1000.0];
        assert_eq!(s.validate(), Ok(()));
        let mut s = base();
        s.walls[1].max[2] = 1e30;
        expect(&s, "walls[].max", Some(1), Reason::OutOfRange(WALL_MAX));
        let mut s = base();
        s.arrays[0].focal_box.min[0] = -1e30;
        expect(&s, "arrays[].focal_box.min", Some(0), Reason::OutOfRange(FOCAL_BOX_MIN));
        let mut s = base();
        s.arrays[1].focal_box.max[2] = f32::NAN;
        expect(&s, "arrays[].focal_box.max", Some(1), Reason::NotFinite);
        let mut s = base();
        s.access_point.sectors[0].look_at[0] = 1e30;
        let look_at = Reason::OutOfRange(SECTOR_LOOK_AT);
        expect(&s, "access_point.sectors[].look_at", Some(0), look_at);
        // A number out of range wins over the inverted box it also makes.
        let mut s = base();
        s.walls[4].max[0] = -1e30;
        expect(&s, "walls[].max", Some(4), Reason::OutOfRange(WALL_MAX));
    }

    #[test]
    fn the_ap_tiles_and_users_must_be_inside_the_building_and_outside_the_walls() {
        let mut s = base();
        s.access_point.position = [0.0, 7.5, 2.0];
        expect(&s, "access_point.position", None, Reason::InsideWall { wall: 6 });
        s.access_point.position = [0.0, 50.0, 2.0];
        expect(&s, "access_point.position", None, Reason::OutsideBuilding);
        // On the floor's top face: the tracer refuses a source on a surface.
        s.access_point.position = [0.0, 0.0, 0.0];
        expect(&s, "access_point.position", None, Reason::InsideWall { wall: 0 });
        // 9 rows at 1 m pitch: an array 9 m tall pierces the 4 m ceiling.
        let mut s = base();
        s.tiles.pitch_vertical_m = 1.0;
        expect(&s, "arrays[]", Some(0), Reason::OutsideBuilding);
        // A one-tile array moved into the partition's solid.
        let mut s = base();
        (s.arrays[1].rows, s.arrays[1].columns, s.arrays[1].segments) = (1, 1, 1);
        s.arrays[1].centre = [0.0, 7.5, 2.0];
        expect(&s, "arrays[]", Some(1), Reason::InsideWall { wall: 6 });
        let mut s = base();
        s.users.region.y = [-8.0, 30.0];
        expect(&s, "users.region.y", None, Reason::OutsideBuilding);
        let mut s = base();
        s.users.height_m = 9.0;
        expect(&s, "users.height_m", None, Reason::OutsideBuilding);
        for p in Preset::ALL {
            assert_eq!(Scenario::preset(p).validate(), Ok(()), "{}", p.name());
        }
    }

    #[test]
    fn display_names_field_index_and_reason() {
        let show = |e: ScenarioError| {
            let mut buf = heapless::String::<96>::new();
            core::fmt::write(&mut buf, format_args!("{e}")).unwrap();
            buf
        };
        let e = ScenarioError {
            field: "walls[].min",
            index: Some(0),
            reason: Reason::OutOfRange(WALL_MIN),
        };
        assert_eq!(show(e).as_str(), "walls[0].min: must be within -1000 to 1000 m");
        let e = ScenarioError {
            field: "tiles.circumradius_m",
            index: None,
            reason: Reason::OutOfRange(TILE_RADIUS),
        };
        assert_eq!(show(e).as_str(), "tiles.circumradius_m: must be above 0, at most 1 m");
        let e = ScenarioError {
            field: "arrays[].rows",
            index: Some(1),
            reason: Reason::OutOfRange(ARRAY_ROWS),
        };
        assert_eq!(show(e).as_str(), "arrays[1].rows: must be within 1 to 255");
    }
}
