//! The installation's TOML file form (`--installation FILE`), checked like a scenario
//! file: every value finite and in its stated range, one entry per array, tile and wall
//! of the scenario it names; a refusal is one line naming the field.

use core::fmt;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use tessera_shared::Scenario;
use tessera_shared::scenario::toml_error_line;

use super::{Installation, ServoSpec};

/// Largest servo zero offset, degrees.
pub const MAX_OFFSET_DEG: f64 = 10.0;
/// Largest servo gain error, a fraction.
pub const MAX_GAIN_ERROR: f64 = 0.5;
/// Largest servo backlash, degrees.
pub const MAX_BACKLASH_DEG: f64 = 10.0;
/// Largest panel rotation per axis, degrees.
pub const MAX_PANEL_ROTATION_DEG: f64 = 10.0;
/// Largest panel or AP displacement per axis, metres.
pub const MAX_DISPLACEMENT_M: f64 = 1.0;
/// Largest AP boresight error per axis, degrees.
pub const MAX_BORESIGHT_DEG: f64 = 45.0;
/// Permittivity scales allowed: [lowest, highest].
pub const PERMITTIVITY_SCALE_RANGE: [f64; 2] = [0.1, 10.0];

/// Why an installation could not be used.
#[derive(Debug)]
pub enum InstallationError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not an installation (bad TOML, an unknown key, a wrong type).
    Parse(String),
    /// A value is out of range or a list does not fit the scenario.
    Invalid {
        /// The field, e.g. `tiles[3].theta.offset_deg`.
        field: String,
        /// Why.
        reason: String,
    },
}

impl fmt::Display for InstallationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(
                f,
                "{}: {source} (not a tolerance model either: ideal, machined, hobby)",
                path.display()
            ),
            Self::Parse(m) => write!(f, "invalid installation file: {m}"),
            Self::Invalid { field, reason } => write!(f, "invalid installation: {field}: {reason}"),
        }
    }
}

impl core::error::Error for InstallationError {}

fn invalid(field: String, reason: String) -> InstallationError {
    InstallationError::Invalid { field, reason }
}

/// `value` finite and within `[lo, hi]`, or the refusal naming `field`.
fn within(
    field: impl FnOnce() -> String,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<(), InstallationError> {
    if !value.is_finite() {
        return Err(invalid(field(), "must be a finite number".into()));
    }
    if !(lo..=hi).contains(&value) {
        return Err(invalid(field(), format!("must be within {lo}–{hi} (got {value})")));
    }
    Ok(())
}

fn count(field: &str, got: usize, want: usize, what: &str) -> Result<(), InstallationError> {
    if got == want {
        return Ok(());
    }
    Err(invalid(field.into(), format!("has {got} entries, the scenario has {want} {what}")))
}

impl ServoSpec {
    fn check(&self, field: &str) -> Result<(), InstallationError> {
        within(|| format!("{field}.offset_deg"), self.offset_deg, -MAX_OFFSET_DEG, MAX_OFFSET_DEG)?;
        within(|| format!("{field}.gain_error"), self.gain_error, -MAX_GAIN_ERROR, MAX_GAIN_ERROR)?;
        within(|| format!("{field}.backlash_deg"), self.backlash_deg, 0.0, MAX_BACKLASH_DEG)
    }
}

impl Installation {
    /// Why these values cannot be `scenario`'s installation: another scenario's name, a
    /// list of another length, or a value outside its range.
    pub fn check(&self, scenario: &Scenario) -> Result<(), InstallationError> {
        if self.scenario != scenario.name.as_str() {
            return Err(invalid(
                "scenario".into(),
                format!("the file is for `{}`, not `{}`", self.scenario, scenario.name),
            ));
        }
        count("arrays", self.arrays.len(), scenario.arrays.len(), "arrays")?;
        count("tiles", self.tiles.len(), scenario.tile_count(), "tiles")?;
        count("walls", self.walls.len(), scenario.walls.len(), "walls")?;
        let ap = &self.access_point;
        for (axis, v) in ["x", "y", "z"].iter().zip(ap.position_error_m) {
            let field = || format!("access_point.position_error_m.{axis}");
            within(field, v, -MAX_DISPLACEMENT_M, MAX_DISPLACEMENT_M)?;
        }
        for (axis, v) in ["yaw", "pitch"].iter().zip(ap.boresight_error_deg) {
            let field = || format!("access_point.boresight_error_deg.{axis}");
            within(field, v, -MAX_BORESIGHT_DEG, MAX_BORESIGHT_DEG)?;
        }
        for (a, panel) in self.arrays.iter().enumerate() {
            for (axis, (r, t)) in
                ["x", "y", "z"].iter().zip(panel.rotation_deg.iter().zip(panel.translation_m))
            {
                let max = MAX_PANEL_ROTATION_DEG;
                within(|| format!("arrays[{a}].rotation_deg.{axis}"), *r, -max, max)?;
                let max = MAX_DISPLACEMENT_M;
                within(|| format!("arrays[{a}].translation_m.{axis}"), t, -max, max)?;
            }
        }
        for (i, t) in self.tiles.iter().enumerate() {
            t.theta.check(&format!("tiles[{i}].theta"))?;
            t.phi.check(&format!("tiles[{i}].phi"))?;
        }
        let [lo, hi] = PERMITTIVITY_SCALE_RANGE;
        for (w, wall) in self.walls.iter().enumerate() {
            within(|| format!("walls[{w}].permittivity_scale"), wall.permittivity_scale, lo, hi)?;
        }
        Ok(())
    }

    /// Parses installation TOML text and checks it against `scenario`.
    pub fn from_toml(text: &str, scenario: &Scenario) -> Result<Self, InstallationError> {
        let installation: Installation = toml::from_str(text)
            .map_err(|e| InstallationError::Parse(toml_error_line(text, &e)))?;
        installation.check(scenario)?;
        Ok(installation)
    }

    /// The installation as TOML text; [`Installation::from_toml`] reads it back unchanged.
    pub fn to_toml(&self) -> String {
        // Plain numbers, strings, arrays and tables only: serialization cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Loads an installation file for `scenario`, with the file's digest (the first 16
    /// hex digits of its SHA-256) that names it in reports.
    pub fn load(path: &Path, scenario: &Scenario) -> Result<(Self, String), InstallationError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| InstallationError::Io { path: path.to_path_buf(), source })?;
        let digest: String =
            Sha256::digest(text.as_bytes()).iter().take(8).map(|b| format!("{b:02x}")).collect();
        Ok((Self::from_toml(&text, scenario)?, digest))
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::Preset;

    use super::*;
    use crate::world::installation::InstallationPreset;

    #[test]
    fn a_drawn_installation_round_trips_through_toml_exactly() {
        let s = Scenario::preset(Preset::Conference4Ue);
        let drawn = InstallationPreset::Hobby.tolerances().draw(&s, 3);
        let text = drawn.to_toml();
        let back = Installation::from_toml(&text, &s).unwrap();
        assert_eq!(back, drawn);
        assert_eq!(back.to_toml(), text);
    }

    #[test]
    fn bad_values_are_refused_naming_the_field() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let good = InstallationPreset::Hobby.tolerances().draw(&s, 1);
        type Mutation = fn(&mut Installation);
        let cases: [(&str, Mutation); 7] = [
            ("tiles[5].phi.offset_deg: must be within -10–10 (got 40)", |i| {
                i.tiles[5].phi.offset_deg = 40.0
            }),
            ("tiles[0].theta.backlash_deg: must be within 0–10 (got -0.5)", |i| {
                i.tiles[0].theta.backlash_deg = -0.5
            }),
            ("arrays[1].rotation_deg.z: must be a finite number", |i| {
                i.arrays[1].rotation_deg[2] = f64::NAN
            }),
            ("access_point.position_error_m.y: must be within -1–1 (got 3)", |i| {
                i.access_point.position_error_m[1] = 3.0
            }),
            ("walls[2].permittivity_scale: must be within 0.1–10 (got 0)", |i| {
                i.walls[2].permittivity_scale = 0.0
            }),
            ("tiles: has 125 entries, the scenario has 126 tiles", |i| {
                i.tiles.pop();
            }),
            ("scenario: the file is for `r9`, not `conference-2ue`", |i| i.scenario = "r9".into()),
        ];
        for (want, mutate) in cases {
            let mut bad = good.clone();
            mutate(&mut bad);
            let e = Installation::from_toml(&bad.to_toml(), &s).unwrap_err().to_string();
            assert_eq!(e, format!("invalid installation: {want}"));
        }
        let unknown = good.to_toml().replacen("offset_deg", "ofset_deg", 1);
        let e = Installation::from_toml(&unknown, &s).unwrap_err().to_string();
        assert!(
            e.starts_with("invalid installation file: line ") && e.contains("ofset_deg"),
            "{e}"
        );
    }
}
