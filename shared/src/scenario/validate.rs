//! [`Scenario::validate`]: every check a scenario must pass, each failure naming the
//! field and the reason.

use core::fmt;

use super::{Scenario, ServoConfig};
use crate::geometry::{Aabb, Vec3};
use crate::limits::{MAX_SEGMENTS, MAX_TILES, MAX_USERS};
use crate::material::Material;

/// Why a field is invalid.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Reason {
    /// A count that must be at least 1 is 0.
    Zero,
    /// A number is NaN or infinite.
    NotFinite,
    /// A length or scale that must be > 0 is not.
    NotPositive,
    /// A quantity that must be ≥ 0 is negative.
    Negative,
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
    /// A number outside the range the product supports.
    OutOfRange {
        /// Lowest allowed value (in the field's unit).
        min: f32,
        /// Highest allowed value.
        max: f32,
    },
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
            Reason::Zero => f.write_str("must be at least 1"),
            Reason::NotFinite => f.write_str("must be a finite number"),
            Reason::NotPositive => f.write_str("must be greater than 0"),
            Reason::Negative => f.write_str("must not be negative"),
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
            Reason::OutOfRange { min, max } => write!(f, "must be within {min} to {max}"),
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

/// Largest length, coordinate or spread a scenario may hold, metres: a room, not a city.
pub const MAX_LENGTH_M: f32 = 1000.0;

/// Largest tile radius or pitch, metres.
pub const MAX_TILE_SIZE_M: f32 = 1.0;

/// Sector transmit power range, dBm (a 60 GHz AP radiates ≈ 10–40 dBm).
pub const MAX_POWER_RANGE_DBM: (f32, f32) = (-50.0, 60.0);

fn fail(field: &'static str, index: Option<usize>, reason: Reason) -> Check {
    Err(ScenarioError { field, index, reason })
}

fn finite(field: &'static str, index: Option<usize>, values: &[f32]) -> Check {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        fail(field, index, Reason::NotFinite)
    }
}

fn positive(field: &'static str, index: Option<usize>, v: f32) -> Check {
    finite(field, index, &[v])?;
    if v > 0.0 { Ok(()) } else { fail(field, index, Reason::NotPositive) }
}

fn non_negative(field: &'static str, index: Option<usize>, v: f32) -> Check {
    finite(field, index, &[v])?;
    if v >= 0.0 { Ok(()) } else { fail(field, index, Reason::Negative) }
}

fn at_least_one(field: &'static str, index: Option<usize>, v: u32) -> Check {
    if v >= 1 { Ok(()) } else { fail(field, index, Reason::Zero) }
}

fn ordered(field: &'static str, index: Option<usize>, lo: f32, hi: f32) -> Check {
    finite(field, index, &[lo, hi])?;
    if lo <= hi { Ok(()) } else { fail(field, index, Reason::Inverted) }
}

fn within(field: &'static str, index: Option<usize>, v: f32, min: f32, max: f32) -> Check {
    finite(field, index, &[v])?;
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        fail(field, index, Reason::OutOfRange { min, max })
    }
}

fn aabb(field: &'static str, index: Option<usize>, b: &Aabb) -> Check {
    (0..3).try_for_each(|a| ordered(field, index, b.min[a], b.max[a]))
}

impl Scenario {
    /// Checks every field; the first failure is returned, naming the field and reason.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        positive("frequency_ghz", None, self.frequency_ghz)?;
        self.validate_access_point()?;
        self.validate_walls()?;
        self.validate_arrays()?;
        self.validate_servo(&self.servo)?;
        self.validate_users()?;
        self.validate_placement()?;
        let m = &self.mobility;
        within("mobility.step_m", None, m.step_m, 0.0, MAX_LENGTH_M)?;
        at_least_one("mobility.every_ticks", None, m.every_ticks.into())?;
        within("localization.sigma_m", None, self.localization.sigma_m, 0.0, MAX_LENGTH_M)?;
        let c = &self.control;
        at_least_one("control.allocation_period_ticks", None, c.allocation_period_ticks.into())?;
        at_least_one("control.episode_ticks", None, c.episode_ticks.into())?;
        at_least_one("control.evaluation_ticks", None, c.evaluation_ticks.into())?;
        positive("control.max_focal_step_m", None, c.max_focal_step_m)?;
        within("control.max_focal_step_m", None, c.max_focal_step_m, 0.0, MAX_LENGTH_M)?;
        for v in c.focal_init_mean {
            within("control.focal_init_mean", None, v, -MAX_LENGTH_M, MAX_LENGTH_M)?;
        }
        let variance = c.focal_init_variance_m2;
        within("control.focal_init_variance_m2", None, variance, 0.0, MAX_LENGTH_M * MAX_LENGTH_M)?;
        positive("control.compat_distance_m", None, c.compat_distance_m)?;
        within("control.compat_distance_m", None, c.compat_distance_m, 0.0, MAX_LENGTH_M)?;
        for v in self.normalization.centre {
            within("normalization.centre", None, v, -MAX_LENGTH_M, MAX_LENGTH_M)?;
        }
        for s in self.normalization.scale {
            positive("normalization.scale", None, s)?;
            within("normalization.scale", None, s, 0.0, MAX_LENGTH_M)?;
        }
        Ok(())
    }

    /// The building is the box around every wall (floor and ceiling included): the AP and
    /// every tile centre lie inside it and outside every wall's solid; the users' region
    /// and height lie inside it.
    fn validate_placement(&self) -> Check {
        let Some(building) = self.building() else { return Ok(()) };
        let solid = |p: &Vec3| {
            self.walls.iter().position(|w| (0..3).all(|a| p[a] > w.min[a] && p[a] < w.max[a]))
        };
        let placed = |field: &'static str, index: Option<usize>, p: &Vec3| -> Check {
            if !building.contains(p) {
                return fail(field, index, Reason::OutsideBuilding);
            }
            match solid(p) {
                Some(wall) => fail(field, index, Reason::InsideWall { wall }),
                None => Ok(()),
            }
        };
        placed("access_point.position", None, &self.access_point())?;
        for i in 0..self.tile_count() {
            if let Some(tile) = self.tile(i) {
                placed("arrays[]", Some(tile.array), &tile.centre)?;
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
    fn building(&self) -> Option<Aabb> {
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
        finite("access_point.position", None, &ap.position)?;
        if ap.sectors.is_empty() {
            return fail("access_point.sectors", None, Reason::Empty);
        }
        for (i, s) in ap.sectors.iter().enumerate() {
            let (lo, hi) = MAX_POWER_RANGE_DBM;
            within("access_point.sectors[].power_dbm", Some(i), s.power_dbm, lo, hi)?;
            finite("access_point.sectors[].look_at", Some(i), &s.look_at)?;
            if s.look_at == ap.position {
                return fail("access_point.sectors[].look_at", Some(i), Reason::LooksAtItself);
            }
        }
        Ok(())
    }

    fn validate_walls(&self) -> Check {
        for (i, w) in self.walls.iter().enumerate() {
            aabb("walls[]", Some(i), &w.aabb())?;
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
        positive("tiles.circumradius_m", None, t.circumradius_m)?;
        positive("tiles.pitch_horizontal_m", None, t.pitch_horizontal_m)?;
        positive("tiles.pitch_vertical_m", None, t.pitch_vertical_m)?;
        within("tiles.circumradius_m", None, t.circumradius_m, 0.0, MAX_TILE_SIZE_M)?;
        within("tiles.pitch_horizontal_m", None, t.pitch_horizontal_m, 0.0, MAX_TILE_SIZE_M)?;
        within("tiles.pitch_vertical_m", None, t.pitch_vertical_m, 0.0, MAX_TILE_SIZE_M)?;
        // Flat-topped hexagons in staggered columns touch at 1.5 R across and √3 R up.
        if t.pitch_horizontal_m < 1.5 * t.circumradius_m {
            return fail("tiles.pitch_horizontal_m", None, Reason::TilesOverlap);
        }
        if t.pitch_vertical_m < libm::sqrtf(3.0) * t.circumradius_m {
            return fail("tiles.pitch_vertical_m", None, Reason::TilesOverlap);
        }
        for (i, a) in self.arrays.iter().enumerate() {
            let i = Some(i);
            finite("arrays[].centre", i, &a.centre)?;
            within("arrays[].rest_phi_deg", i, a.rest_phi_deg, -360.0, 360.0)?;
            at_least_one("arrays[].rows", i, a.rows.into())?;
            at_least_one("arrays[].columns", i, a.columns.into())?;
            at_least_one("arrays[].segments", i, a.segments.into())?;
            if a.segments > a.columns {
                return fail("arrays[].segments", i, Reason::MoreSegmentsThanColumns);
            }
            aabb("arrays[].focal_box", i, &a.focal_box)?;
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
        within("servo.theta_min_deg", None, s.theta_min_deg, 0.0, 180.0)?;
        within("servo.theta_max_deg", None, s.theta_max_deg, 0.0, 180.0)?;
        within("servo.phi_offset_min_deg", None, s.phi_offset_min_deg, -180.0, 180.0)?;
        within("servo.phi_offset_max_deg", None, s.phi_offset_max_deg, -180.0, 180.0)?;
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
        let u = &self.users;
        at_least_one("users.count", None, u.count.into())?;
        if u.count as usize > MAX_USERS {
            return fail("users.count", None, Reason::TooMany { max: MAX_USERS });
        }
        finite("users.height_m", None, &[u.height_m])?;
        for (field, r) in [("users.region.x", u.region.x), ("users.region.y", u.region.y)] {
            ordered(field, None, r[0], r[1])?;
            within(field, None, r[0], -MAX_LENGTH_M, MAX_LENGTH_M)?;
            within(field, None, r[1], -MAX_LENGTH_M, MAX_LENGTH_M)?;
        }
        if u.region.x[0] == u.region.x[1] || u.region.y[0] == u.region.y[1] {
            return fail("users.region", None, Reason::Empty);
        }
        non_negative("users.min_separation_m", None, u.min_separation_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Preset;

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
        expect(&s, "arrays[].rows", Some(1), Reason::Zero);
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
    fn empty_user_region() {
        let mut s = base();
        s.users.region.x = [1.0, 1.0];
        expect(&s, "users.region", None, Reason::Empty);
    }

    #[test]
    fn negative_radius() {
        let mut s = base();
        s.tiles.circumradius_m = -0.1;
        expect(&s, "tiles.circumradius_m", None, Reason::NotPositive);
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
        let mut s = base();
        s.walls[2].min[1] = 20.0;
        expect(&s, "walls[]", Some(2), Reason::Inverted);
    }

    #[test]
    fn too_many_users_and_segments() {
        let mut s = base();
        s.users.count = 9;
        expect(&s, "users.count", None, Reason::TooMany { max: MAX_USERS });
        let mut s = base();
        s.arrays[0].segments = 7;
        expect(&s, "arrays[].segments", None, Reason::TooMany { max: MAX_SEGMENTS });
        s.arrays[0].segments = 10;
        expect(&s, "arrays[].segments", Some(0), Reason::MoreSegmentsThanColumns);
    }

    #[test]
    fn overlapping_tiles_and_zero_users() {
        let mut s = base();
        s.tiles.pitch_vertical_m = 0.15;
        expect(&s, "tiles.pitch_vertical_m", None, Reason::TilesOverlap);
        let mut s = base();
        s.users.count = 0;
        expect(&s, "users.count", None, Reason::Zero);
    }

    #[test]
    fn out_of_range_numbers_name_their_own_field_and_the_range() {
        let mut s = base();
        s.servo.theta_max_deg = 200.0;
        expect(&s, "servo.theta_max_deg", None, Reason::OutOfRange { min: 0.0, max: 180.0 });
        let mut s = base();
        s.servo.phi_offset_min_deg = -400.0;
        let phi = Reason::OutOfRange { min: -180.0, max: 180.0 };
        expect(&s, "servo.phi_offset_min_deg", None, phi);
        let mut s = base();
        s.access_point.sectors[1].power_dbm = 1e30;
        let power = Reason::OutOfRange { min: -50.0, max: 60.0 };
        expect(&s, "access_point.sectors[].power_dbm", Some(1), power);
        // A region whose width overflows f32 is refused before anyone samples from it.
        let mut s = base();
        s.users.region.x = [-3e38, 3e38];
        let length = Reason::OutOfRange { min: -MAX_LENGTH_M, max: MAX_LENGTH_M };
        expect(&s, "users.region.x", None, length);
        let mut s = base();
        s.localization.sigma_m = 1e20;
        expect(&s, "localization.sigma_m", None, Reason::OutOfRange { min: 0.0, max: 1000.0 });
    }

    #[test]
    fn the_ap_tiles_and_users_must_be_inside_the_building_and_outside_the_walls() {
        let mut s = base();
        s.access_point.position = [0.0, 7.5, 2.0];
        expect(&s, "access_point.position", None, Reason::InsideWall { wall: 6 });
        s.access_point.position = [0.0, 50.0, 2.0];
        expect(&s, "access_point.position", None, Reason::OutsideBuilding);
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
        let e = ScenarioError { field: "arrays[].rows", index: Some(1), reason: Reason::Zero };
        let mut buf = heapless::String::<64>::new();
        core::fmt::write(&mut buf, format_args!("{e}")).unwrap();
        assert_eq!(buf.as_str(), "arrays[1].rows: must be at least 1");
    }
}
