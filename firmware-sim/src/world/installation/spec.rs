//! What a user asks for with `--installation`: a tolerance model and a seed, or a file;
//! and the simulated room that comes of it (the traced world and the servo errors).

use std::path::PathBuf;

use serde_json::{Value, json};
use tessera_shared::{Scenario, TileAngles};

use super::{Installation, InstallationError, InstallationPreset};
use crate::rt::{SceneError, TracerOptions, World};
use crate::world::{ServoBank, ServoModel, TileServoErrors};

/// The room as built on the command line (`--installation`, `--installation-seed`), for
/// every command that simulates the room.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct InstallationArgs {
    /// The room as built: `ideal` (exactly as modelled, the default), `machined` or
    /// `hobby` (tolerance models, drawn with --installation-seed; docs/TOLERANCES.md
    /// lists their values), or an installation TOML file that lists the values
    /// (`tessera-sim installation` writes one). The device never sees it.
    #[arg(long, default_value = "ideal", value_name = "MODEL|FILE")]
    pub installation: String,
    /// Seed of the draw from a tolerance model.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub installation_seed: u64,
}

impl Default for InstallationArgs {
    fn default() -> Self {
        Self { installation: InstallationPreset::Ideal.name().into(), installation_seed: 1 }
    }
}

impl InstallationArgs {
    /// What the flags ask for.
    pub fn spec(&self) -> InstallationSpec {
        InstallationSpec::parse(&self.installation, self.installation_seed)
    }

    /// The room the flags describe for `scenario`.
    pub fn resolve(&self, scenario: &Scenario) -> Result<AsBuiltRoom, InstallationError> {
        self.spec().resolve(scenario)
    }
}

/// `--installation`: a tolerance model's name, or the path of an installation file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InstallationSpec {
    /// Drawn from a tolerance model with a seed.
    Preset {
        /// The model.
        preset: InstallationPreset,
        /// The draw's seed.
        seed: u64,
    },
    /// Read from a TOML file that lists the values.
    File(PathBuf),
}

/// Where an installation came from, as reports name it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Origin {
    /// Drawn from a tolerance model (`ideal` draws nothing and has no seed).
    Preset {
        /// The model.
        preset: InstallationPreset,
        /// The draw's seed (`None` for `ideal`).
        seed: Option<u64>,
    },
    /// Read from a file.
    File {
        /// The file as given.
        path: PathBuf,
        /// The first 16 hex digits of the file's SHA-256.
        digest: String,
    },
}

impl Origin {
    /// The ideal room.
    pub const IDEAL: Origin = Origin::Preset { preset: InstallationPreset::Ideal, seed: None };

    /// The origin as JSON: `{"preset": "hobby", "seed": 1}`, `{"preset": "ideal"}` or
    /// `{"file": "as-built.toml", "sha256": "…"}`.
    pub fn to_json(&self) -> Value {
        match self {
            Origin::Preset { preset, seed: None } => json!({ "preset": preset.name() }),
            Origin::Preset { preset, seed: Some(s) } => {
                json!({ "preset": preset.name(), "seed": s })
            }
            Origin::File { path, digest } => {
                json!({ "file": path.display().to_string(), "sha256": digest })
            }
        }
    }

    /// The origin in a few words: `hobby (seed 1)`, `ideal`, `as-built.toml (sha256 …)`.
    pub fn describe(&self) -> String {
        match self {
            Origin::Preset { preset, seed: None } => preset.name().into(),
            Origin::Preset { preset, seed: Some(s) } => format!("{} (seed {s})", preset.name()),
            Origin::File { path, digest } => format!("{} (sha256 {digest})", path.display()),
        }
    }
}

/// The simulated room as built: its values and where they came from.
#[derive(Clone, Debug, PartialEq)]
pub struct AsBuiltRoom {
    /// The values.
    pub installation: Installation,
    /// Where they came from.
    pub origin: Origin,
}

impl InstallationSpec {
    /// `name` as a tolerance model (with `seed`) or, when it names none, a file path.
    pub fn parse(name: &str, seed: u64) -> Self {
        match InstallationPreset::named(name) {
            Some(preset) => InstallationSpec::Preset { preset, seed },
            None => InstallationSpec::File(PathBuf::from(name)),
        }
    }

    /// The room this spec describes for `scenario`: drawn, or read and checked.
    pub fn resolve(&self, scenario: &Scenario) -> Result<AsBuiltRoom, InstallationError> {
        Ok(match self {
            InstallationSpec::Preset { preset: InstallationPreset::Ideal, .. } => {
                AsBuiltRoom { installation: Installation::ideal(scenario), origin: Origin::IDEAL }
            }
            InstallationSpec::Preset { preset, seed } => AsBuiltRoom {
                installation: preset.tolerances().draw(scenario, *seed),
                origin: Origin::Preset { preset: *preset, seed: Some(*seed) },
            },
            InstallationSpec::File(path) => {
                let (installation, digest) = Installation::load(path, scenario)?;
                AsBuiltRoom { installation, origin: Origin::File { path: path.clone(), digest } }
            }
        })
    }
}

impl AsBuiltRoom {
    /// The ideal room of `scenario`.
    pub fn ideal(scenario: &Scenario) -> Self {
        Self { installation: Installation::ideal(scenario), origin: Origin::IDEAL }
    }

    /// The traced world of `scenario` as built (the nominal world when ideal).
    pub fn world(&self, scenario: &Scenario, options: TracerOptions) -> Result<World, SceneError> {
        self.installation.world(scenario, options)
    }

    /// The servo errors of every tile, or `None` when every servo is ideal.
    pub fn servo_errors(&self) -> Option<Vec<TileServoErrors>> {
        self.installation.servo_model_errors()
    }

    /// The tiles' real angles when the servos of `world` hold `commanded` (one per tile,
    /// radians), reached without a reversal: the command through each servo's gain and
    /// offset (unchanged for ideal servos).
    pub fn held_angles(&self, world: &World, commanded: Vec<TileAngles>) -> Vec<TileAngles> {
        let Some(errors) = self.servo_errors() else { return commanded };
        let limits: Vec<_> = world.tiles().iter().map(|t| t.limits).collect();
        ServoBank::new(ServoModel::default(), commanded)
            .with_errors(errors, &limits)
            .real()
            .to_vec()
    }
}
