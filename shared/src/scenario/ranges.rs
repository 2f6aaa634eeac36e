//! The stated range of every number in a scenario file: one [`FieldRange`] per field,
//! all of them in [`FIELD_RANGES`] in the order of the scenario's fields.
//! [`Scenario::validate`] checks every number against its range before any check that
//! relates two fields, so a number outside its range is always the error reported,
//! naming that field.

use core::fmt;

use super::Scenario;
use super::validate::{Reason, ScenarioError};
use crate::limits::{MAX_SEGMENTS, MAX_USERS};
use crate::material::{ItuCoefficients, Material};

/// Largest length, coordinate or spread a scenario may hold, metres: a building, not a
/// city. Every coordinate (walls, AP, look-at points, arrays, focal boxes, users,
/// normalization) lies within ±`MAX_LENGTH_M`.
pub const MAX_LENGTH_M: f32 = 1000.0;

/// Largest tile radius or pitch, metres.
pub const MAX_TILE_SIZE_M: f32 = 1.0;

/// Sector transmit power range, dBm (a 60 GHz AP radiates ≈ 10–40 dBm).
pub const MAX_POWER_RANGE_DBM: (f32, f32) = (-50.0, 60.0);

/// The range of one numeric scenario field. A field holding several numbers (a point,
/// a box corner, an interval) bounds each of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldRange {
    /// Dotted path of the field with `[]` where a list index goes, e.g. `"walls[].min"`.
    pub field: &'static str,
    /// Lowest allowed value, in the field's unit.
    pub min: f32,
    /// True when `min` itself is not allowed (a length that must be > 0).
    pub min_excluded: bool,
    /// Highest allowed value, in the field's unit.
    pub max: f32,
    /// The unit as printed after a number (`" m"`, `"°"`, `""` for counts).
    pub unit: &'static str,
}

impl FieldRange {
    /// True when `v` is a finite number within the range.
    pub fn contains(&self, v: f32) -> bool {
        let above = if self.min_excluded { v > self.min } else { v >= self.min };
        above && v <= self.max
    }

    /// The range in words, e.g. `-1000 to 1000 m` or `above 0, at most 1 m`.
    pub fn bounds(&self) -> impl fmt::Display + '_ {
        Bounds(self)
    }

    /// Checks each of `values`: the first that is not finite or not within the range
    /// is an error naming this field and item `index` of its list.
    pub(super) fn check(&self, index: Option<usize>, values: &[f32]) -> Result<(), ScenarioError> {
        let fail = |reason| Err(ScenarioError { field: self.field, index, reason });
        for &v in values {
            if !v.is_finite() {
                return fail(Reason::NotFinite);
            }
            if !self.contains(v) {
                return fail(Reason::OutOfRange(*self));
            }
        }
        Ok(())
    }

    /// Checks a count or tick number (every integer field fits an `f32` exactly).
    pub(super) fn check_count(&self, index: Option<usize>, v: u16) -> Result<(), ScenarioError> {
        self.check(index, &[f32::from(v)])
    }
}

struct Bounds<'a>(&'a FieldRange);

impl fmt::Display for Bounds<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        if r.min_excluded {
            write!(f, "above {}, at most {}{}", r.min, r.max, r.unit)
        } else {
            write!(f, "{} to {}{}", r.min, r.max, r.unit)
        }
    }
}

impl fmt::Display for FieldRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.bounds())
    }
}

const fn range(field: &'static str, min: f32, max: f32, unit: &'static str) -> FieldRange {
    FieldRange { field, min, min_excluded: false, max, unit }
}

/// A coordinate, metres.
const fn coordinate(field: &'static str) -> FieldRange {
    range(field, -MAX_LENGTH_M, MAX_LENGTH_M, " m")
}

/// A distance that may be 0, metres.
const fn distance(field: &'static str) -> FieldRange {
    range(field, 0.0, MAX_LENGTH_M, " m")
}

/// A length that must be above 0, metres.
const fn length(field: &'static str, max: f32) -> FieldRange {
    FieldRange { field, min: 0.0, min_excluded: true, max, unit: " m" }
}

/// A number of ticks, 1 to the largest `u16`.
const fn ticks(field: &'static str) -> FieldRange {
    range(field, 1.0, u16::MAX as f32, " ticks")
}

/// The frequency range of the tiles' metal (ITU-R P.2040), which every wall material
/// must cover too.
const METAL: ItuCoefficients = Material::Metal.coefficients();

pub(super) const FREQUENCY: FieldRange =
    range("frequency_ghz", METAL.min_ghz, METAL.max_ghz, " GHz");
pub(super) const AP_POSITION: FieldRange = coordinate("access_point.position");
pub(super) const SECTOR_POWER: FieldRange =
    range("access_point.sectors[].power_dbm", MAX_POWER_RANGE_DBM.0, MAX_POWER_RANGE_DBM.1, " dBm");
pub(super) const SECTOR_LOOK_AT: FieldRange = coordinate("access_point.sectors[].look_at");
pub(super) const WALL_MIN: FieldRange = coordinate("walls[].min");
pub(super) const WALL_MAX: FieldRange = coordinate("walls[].max");
pub(super) const ARRAY_CENTRE: FieldRange = coordinate("arrays[].centre");
pub(super) const ARRAY_REST_PHI: FieldRange = range("arrays[].rest_phi_deg", -360.0, 360.0, "°");
pub(super) const ARRAY_ROWS: FieldRange = range("arrays[].rows", 1.0, u8::MAX as f32, "");
pub(super) const ARRAY_COLUMNS: FieldRange = range("arrays[].columns", 1.0, u8::MAX as f32, "");
pub(super) const ARRAY_SEGMENTS: FieldRange =
    range("arrays[].segments", 1.0, MAX_SEGMENTS as f32, "");
pub(super) const FOCAL_BOX_MIN: FieldRange = coordinate("arrays[].focal_box.min");
pub(super) const FOCAL_BOX_MAX: FieldRange = coordinate("arrays[].focal_box.max");
pub(super) const TILE_RADIUS: FieldRange = length("tiles.circumradius_m", MAX_TILE_SIZE_M);
pub(super) const TILE_PITCH_H: FieldRange = length("tiles.pitch_horizontal_m", MAX_TILE_SIZE_M);
pub(super) const TILE_PITCH_V: FieldRange = length("tiles.pitch_vertical_m", MAX_TILE_SIZE_M);
pub(super) const THETA_MIN: FieldRange = range("servo.theta_min_deg", 0.0, 180.0, "°");
pub(super) const THETA_MAX: FieldRange = range("servo.theta_max_deg", 0.0, 180.0, "°");
pub(super) const PHI_MIN: FieldRange = range("servo.phi_offset_min_deg", -180.0, 180.0, "°");
pub(super) const PHI_MAX: FieldRange = range("servo.phi_offset_max_deg", -180.0, 180.0, "°");
pub(super) const USER_COUNT: FieldRange = range("users.count", 1.0, MAX_USERS as f32, "");
pub(super) const USER_HEIGHT: FieldRange = coordinate("users.height_m");
pub(super) const USER_SEPARATION: FieldRange = distance("users.min_separation_m");
pub(super) const USER_REGION_X: FieldRange = coordinate("users.region.x");
pub(super) const USER_REGION_Y: FieldRange = coordinate("users.region.y");
pub(super) const MOBILITY_STEP: FieldRange = distance("mobility.step_m");
pub(super) const MOBILITY_EVERY: FieldRange = ticks("mobility.every_ticks");
pub(super) const LOCALIZATION_SIGMA: FieldRange = distance("localization.sigma_m");
pub(super) const ALLOCATION_PERIOD: FieldRange = ticks("control.allocation_period_ticks");
pub(super) const EPISODE_TICKS: FieldRange = ticks("control.episode_ticks");
pub(super) const EVALUATION_TICKS: FieldRange = ticks("control.evaluation_ticks");
pub(super) const MAX_FOCAL_STEP: FieldRange = length("control.max_focal_step_m", MAX_LENGTH_M);
pub(super) const FOCAL_INIT_MEAN: FieldRange = coordinate("control.focal_init_mean");
pub(super) const FOCAL_INIT_VARIANCE: FieldRange =
    range("control.focal_init_variance_m2", 0.0, MAX_LENGTH_M * MAX_LENGTH_M, " m²");
pub(super) const COMPAT_DISTANCE: FieldRange = length("control.compat_distance_m", MAX_LENGTH_M);
pub(super) const NORMALIZATION_CENTRE: FieldRange = coordinate("normalization.centre");
pub(super) const NORMALIZATION_SCALE: FieldRange = length("normalization.scale", MAX_LENGTH_M);

/// Every numeric field of a scenario file and its range, in the order of the fields.
pub const FIELD_RANGES: [FieldRange; 37] = [
    FREQUENCY,
    AP_POSITION,
    SECTOR_POWER,
    SECTOR_LOOK_AT,
    WALL_MIN,
    WALL_MAX,
    ARRAY_CENTRE,
    ARRAY_REST_PHI,
    ARRAY_ROWS,
    ARRAY_COLUMNS,
    ARRAY_SEGMENTS,
    FOCAL_BOX_MIN,
    FOCAL_BOX_MAX,
    TILE_RADIUS,
    TILE_PITCH_H,
    TILE_PITCH_V,
    THETA_MIN,
    THETA_MAX,
    PHI_MIN,
    PHI_MAX,
    USER_COUNT,
    USER_HEIGHT,
    USER_REGION_X,
    USER_REGION_Y,
    USER_SEPARATION,
    MOBILITY_STEP,
    MOBILITY_EVERY,
    LOCALIZATION_SIGMA,
    ALLOCATION_PERIOD,
    EPISODE_TICKS,
    EVALUATION_TICKS,
    MAX_FOCAL_STEP,
    FOCAL_INIT_MEAN,
    FOCAL_INIT_VARIANCE,
    COMPAT_DISTANCE,
    NORMALIZATION_CENTRE,
    NORMALIZATION_SCALE,
];

impl Scenario {
    /// Checks every number against its [`FIELD_RANGES`] entry, in field order.
    pub(super) fn check_ranges(&self) -> Result<(), ScenarioError> {
        FREQUENCY.check(None, &[self.frequency_ghz])?;
        let ap = &self.access_point;
        AP_POSITION.check(None, &ap.position)?;
        for (i, s) in ap.sectors.iter().enumerate() {
            SECTOR_POWER.check(Some(i), &[s.power_dbm])?;
            SECTOR_LOOK_AT.check(Some(i), &s.look_at)?;
        }
        for (i, w) in self.walls.iter().enumerate() {
            WALL_MIN.check(Some(i), &w.min)?;
            WALL_MAX.check(Some(i), &w.max)?;
        }
        for (i, a) in self.arrays.iter().enumerate() {
            let i = Some(i);
            ARRAY_CENTRE.check(i, &a.centre)?;
            ARRAY_REST_PHI.check(i, &[a.rest_phi_deg])?;
            ARRAY_ROWS.check_count(i, a.rows.into())?;
            ARRAY_COLUMNS.check_count(i, a.columns.into())?;
            ARRAY_SEGMENTS.check_count(i, a.segments.into())?;
            FOCAL_BOX_MIN.check(i, &a.focal_box.min)?;
            FOCAL_BOX_MAX.check(i, &a.focal_box.max)?;
        }
        let t = &self.tiles;
        TILE_RADIUS.check(None, &[t.circumradius_m])?;
        TILE_PITCH_H.check(None, &[t.pitch_horizontal_m])?;
        TILE_PITCH_V.check(None, &[t.pitch_vertical_m])?;
        let s = &self.servo;
        THETA_MIN.check(None, &[s.theta_min_deg])?;
        THETA_MAX.check(None, &[s.theta_max_deg])?;
        PHI_MIN.check(None, &[s.phi_offset_min_deg])?;
        PHI_MAX.check(None, &[s.phi_offset_max_deg])?;
        let u = &self.users;
        USER_COUNT.check_count(None, u.count.into())?;
        USER_HEIGHT.check(None, &[u.height_m])?;
        USER_REGION_X.check(None, &u.region.x)?;
        USER_REGION_Y.check(None, &u.region.y)?;
        USER_SEPARATION.check(None, &[u.min_separation_m])?;
        MOBILITY_STEP.check(None, &[self.mobility.step_m])?;
        MOBILITY_EVERY.check_count(None, self.mobility.every_ticks)?;
        LOCALIZATION_SIGMA.check(None, &[self.localization.sigma_m])?;
        let c = &self.control;
        ALLOCATION_PERIOD.check_count(None, c.allocation_period_ticks)?;
        EPISODE_TICKS.check_count(None, c.episode_ticks)?;
        EVALUATION_TICKS.check_count(None, c.evaluation_ticks)?;
        MAX_FOCAL_STEP.check(None, &[c.max_focal_step_m])?;
        FOCAL_INIT_MEAN.check(None, &c.focal_init_mean)?;
        FOCAL_INIT_VARIANCE.check(None, &[c.focal_init_variance_m2])?;
        COMPAT_DISTANCE.check(None, &[c.compat_distance_m])?;
        NORMALIZATION_CENTRE.check(None, &self.normalization.centre)?;
        NORMALIZATION_SCALE.check(None, &self.normalization.scale)
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use std::format;

    #[test]
    fn the_crate_readme_states_every_range() {
        let readme = include_str!("../../README.md");
        for r in FIELD_RANGES {
            let row = format!("| `{}` | {} |", r.field, r.bounds());
            assert!(readme.contains(&row), "shared/README.md lacks the row {row}");
        }
    }

    #[test]
    fn every_field_has_one_range_and_an_excluded_minimum_is_zero() {
        for (i, r) in FIELD_RANGES.iter().enumerate() {
            assert!(FIELD_RANGES[..i].iter().all(|o| o.field != r.field), "{} twice", r.field);
            assert!(r.min < r.max && (!r.min_excluded || r.min == 0.0), "{r}");
            assert!(!r.contains(f32::NAN) && !r.contains(f32::INFINITY), "{r}");
        }
        assert!(TILE_RADIUS.contains(1.0) && !TILE_RADIUS.contains(0.0));
        assert!(WALL_MIN.contains(-MAX_LENGTH_M) && !WALL_MIN.contains(-1000.001));
    }
}
