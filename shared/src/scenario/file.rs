//! The scenario's TOML file form (feature `std`).

use std::format;
use std::path::Path;
use std::string::String;

use super::{Scenario, ScenarioError};

/// Why a scenario file could not be loaded.
#[derive(Debug)]
pub enum LoadError {
    /// The file could not be read.
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not a scenario: bad TOML, an unknown key or material, a wrong type.
    /// The message names the key and the line.
    Parse(String),
    /// The scenario parsed but failed a check.
    Invalid(ScenarioError),
}

impl core::fmt::Display for LoadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LoadError::Io { path, source } => write!(
                f,
                "{}: {source} (not a preset either: conference-2ue, conference-4ue, r5, r7, r9, r11)",
                path.display()
            ),
            LoadError::Parse(m) => write!(f, "invalid scenario file: {m}"),
            LoadError::Invalid(e) => write!(f, "invalid scenario: {e}"),
        }
    }
}

impl core::error::Error for LoadError {}

/// A TOML error in one line: where, the line's text (which names the key) and why. Other
/// TOML file forms of the simulated world (the installation) report the same way.
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    let Some(before) = e.span().and_then(|span| text.get(..span.start)) else { return message };
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("").trim();
    let number = before.matches('\n').count() + 1;
    format!("line {number} (`{line}`): {message}")
}

impl Scenario {
    /// Parses and validates a scenario from TOML text.
    pub fn from_toml(text: &str) -> Result<Scenario, LoadError> {
        let s: Scenario =
            toml::from_str(text).map_err(|e| LoadError::Parse(toml_error_line(text, &e)))?;
        s.validate().map_err(LoadError::Invalid)?;
        Ok(s)
    }

    /// The scenario as TOML text; [`Scenario::from_toml`] reads it back unchanged.
    pub fn to_toml(&self) -> String {
        // Every field is a plain number, string, array or table: serialization cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Loads a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, LoadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
        Scenario::from_toml(&text)
    }

    /// A preset name or a path to a scenario TOML file.
    pub fn from_name_or_path(name_or_path: &str) -> Result<Scenario, LoadError> {
        match Scenario::preset_named(name_or_path) {
            Some(s) => Ok(s),
            None => Scenario::load(Path::new(name_or_path)),
        }
    }

    /// Writes the scenario as TOML.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_toml())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Preset, Reason};
    use std::string::ToString;

    #[test]
    fn every_preset_round_trips_through_toml() {
        for p in Preset::ALL {
            let s = Scenario::preset(p);
            let text = s.to_toml();
            let back = Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", p.name()));
            assert_eq!(back, s, "{}", p.name());
            assert_eq!(back.to_toml(), text);
        }
    }

    #[test]
    fn unknown_material_names_the_key_and_the_value() {
        let text = Scenario::preset(Preset::Conference2Ue).to_toml().replacen(
            "material = \"concrete\"",
            "material = \"unobtanium\"",
            1,
        );
        let e = Scenario::from_toml(&text).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, LoadError::Parse(_)));
        assert!(msg.contains("unobtanium") && msg.contains("material"), "{msg}");
    }

    #[test]
    fn unknown_key_and_invalid_value_are_reported() {
        let base = Scenario::preset(Preset::Conference2Ue).to_toml();
        let e = Scenario::from_toml(&base.replacen("frequency_ghz", "frequency_mhz", 1));
        assert!(matches!(e, Err(LoadError::Parse(m)) if m.contains("frequency_mhz")));
        let e = Scenario::from_toml(&base.replacen("rows = 7", "rows = 0", 1));
        match e {
            Err(LoadError::Invalid(e)) => {
                assert_eq!((e.field, e.index), ("arrays[].rows", Some(0)));
                assert!(matches!(e.reason, Reason::OutOfRange(_)));
            }
            other => panic!("{other:?}"),
        }
        let e = Scenario::load(Path::new("/nonexistent/room.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/room.toml"));
    }

    #[test]
    fn fixed_size_lists_of_another_length_and_unknown_focal_box_keys_are_refused() {
        let base: toml::Table = toml::from_str(&Scenario::preset(Preset::Conference2Ue).to_toml())
            .expect("the preset's TOML");
        let edited = |edit: &dyn Fn(&mut toml::Table)| {
            let mut t = base.clone();
            edit(&mut t);
            Scenario::from_toml(&toml::to_string(&t).expect("TOML")).unwrap_err().to_string()
        };
        fn position(t: &mut toml::Table) -> &mut toml::value::Array {
            t["access_point"]["position"].as_array_mut().expect("the AP's position")
        }
        let e = edited(&|t| position(t).push(1.0.into()));
        assert!(e.contains("exactly 3 numbers") && e.contains("length 4"), "{e}");
        let e = edited(&|t| {
            position(t).pop();
        });
        assert!(e.contains("exactly 3 numbers") && e.contains("length 2"), "{e}");
        let e = edited(&|t| {
            let focal = t["arrays"][0]["focal_box"].as_table_mut().expect("a focal box");
            focal.insert("mid".into(), toml::Value::Array(toml::value::Array::new()));
        });
        assert!(e.contains("unknown field") && e.contains("mid"), "{e}");
    }
}
