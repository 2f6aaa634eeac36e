//! [`Scenario::validate`]: every check a scenario must pass, each failure naming the
//! field and the reason.

use core::fmt;

use super::{Scenario, ServoConfig};
use crate::geometry::Aabb;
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
        let m = &self.mobility;
        non_negative("mobility.step_m", None, m.step_m)?;
        at_least_one("mobility.every_ticks", None, m.every_ticks.into())?;
        non_negative("localization.sigma_m", None, self.localization.sigma_m)?;
        let c = &self.control;
        at_least_one("control.allocation_period_ticks", None, c.allocation_period_ticks.into())?;
        at_least_one("control.episode_ticks", None, c.episode_ticks.into())?;
        at_least_one("control.evaluation_ticks", None, c.evaluation_ticks.into())?;
        positive("control.max_focal_step_m", None, c.max_focal_step_m)?;
        finite("control.focal_init_mean", None, &c.focal_init_mean)?;
        non_negative("control.focal_init_variance_m2", None, c.focal_init_variance_m2)?;
        positive("control.compat_distance_m", None, c.compat_distance_m)?;
        finite("normalization.centre", None, &self.normalization.centre)?;
        for s in self.normalization.scale {
            positive("normalization.scale", None, s)?;
        }
        Ok(())
    }

    fn validate_access_point(&self) -> Check {
        let ap = &self.access_point;
        finite("access_point.position", None, &ap.position)?;
        if ap.sectors.is_empty() {
            return fail("access_point.sectors", None, Reason::Empty);
        }
        for (i, s) in ap.sectors.iter().enumerate() {
            finite("access_point.sectors[].power_dbm", Some(i), &[s.power_dbm])?;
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
            finite("arrays[].rest_phi_deg", i, &[a.rest_phi_deg])?;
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
        ordered("servo.theta_min_deg", None, s.theta_min_deg, s.theta_max_deg)?;
        ordered("servo.phi_offset_min_deg", None, s.phi_offset_min_deg, s.phi_offset_max_deg)?;
        if !(s.theta_min_deg >= 0.0 && s.theta_max_deg <= 180.0) {
            return fail("servo.theta_min_deg", None, Reason::Inverted);
        }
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
        ordered("users.region.x", None, u.region.x[0], u.region.x[1])?;
        ordered("users.region.y", None, u.region.y[0], u.region.y[1])?;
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
    fn display_names_field_index_and_reason() {
        let e = ScenarioError { field: "arrays[].rows", index: Some(1), reason: Reason::Zero };
        let mut buf = heapless::String::<64>::new();
        core::fmt::write(&mut buf, format_args!("{e}")).unwrap();
        assert_eq!(buf.as_str(), "arrays[1].rows: must be at least 1");
    }
}
