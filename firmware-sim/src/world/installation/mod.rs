//! The room as built: the installation errors of one real room, read only by the
//! simulated world — never by the controller or the policy image, which keep the nominal
//! scenario.
//!
//! An [`Installation`] lists drawn values: per tile its two servos' zero offset, gain
//! error and backlash; per array its mounting pose (three rotations about the array
//! centre, three translations); the access point's position and boresight error; per
//! wall a permittivity scale. It comes from a named tolerance model and a seed
//! ([`Tolerances::draw`], `--installation hobby --installation-seed 1`) or from a TOML
//! file that lists the values (`--installation FILE`, [`Installation::from_toml`]).
//!
//! It reaches the tracer as an [`AsBuilt`] geometry ([`Installation::as_built`]: tile
//! mounts, AP, materials) and the servo model as [`TileServoErrors`]
//! ([`Installation::servo_errors`]: offset, gain, backlash). An installation whose every
//! value is zero ([`Installation::ideal`]) changes nothing, bit for bit.

mod file;
mod spec;
mod tolerances;

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use tessera_shared::Scenario;

pub use file::InstallationError;
pub use spec::{AsBuiltRoom, InstallationArgs, InstallationSpec, Origin};
pub use tolerances::{ErrorKind, InstallationPreset, Tolerances};

use super::servos::{ServoError, TileServoErrors};
use crate::rt::world::{AsBuilt, TileMount};
use crate::rt::{SceneError, TracerOptions, World};

/// The installation errors of one room as built (the values, not their spread).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Installation {
    /// The scenario these values belong to (its name).
    pub scenario: String,
    /// The access point's placement error.
    pub access_point: AccessPointError,
    /// One mounting error per array, scenario order.
    pub arrays: Vec<PanelError>,
    /// One entry per tile, global numbering: its two servos' errors.
    pub tiles: Vec<TileServos>,
    /// One entry per wall, scenario order.
    pub walls: Vec<WallError>,
}

/// Where the access point really stands and points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessPointError {
    /// Displacement of the AP (and of every sector's boresight with it), metres, world
    /// (x, y, z).
    pub position_error_m: [f64; 3],
    /// Turn of every sector's boresight about the AP, degrees: [yaw about world z, pitch
    /// about the horizontal axis across the boresight, positive up].
    pub boresight_error_deg: [f64; 2],
}

/// How one reflector array (panel) is really mounted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PanelError {
    /// Rotation of the panel about its centre, degrees: about world x, then y, then z
    /// (R = Rz·Ry·Rx).
    pub rotation_deg: [f64; 3],
    /// Displacement of the panel, metres, world (x, y, z).
    pub translation_m: [f64; 3],
}

/// One tile's servos as built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TileServos {
    /// The θ (elevation) servo.
    pub theta: ServoSpec,
    /// The φ (azimuth) servo.
    pub phi: ServoSpec,
}

/// One servo as built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Zero offset, degrees.
    pub offset_deg: f64,
    /// Gain error, a fraction (0.02 turns 2 % too far from the range's centre).
    pub gain_error: f64,
    /// Backlash: the dead band on reversal, degrees (≥ 0).
    pub backlash_deg: f64,
}

/// One wall's material as built.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallError {
    /// Its complex relative permittivity over the P.2040 value (1 = as modelled).
    pub permittivity_scale: f64,
}

impl Default for WallError {
    fn default() -> Self {
        Self { permittivity_scale: 1.0 }
    }
}

impl Installation {
    /// The room exactly as `scenario` describes it: every error zero.
    pub fn ideal(scenario: &Scenario) -> Self {
        Self {
            scenario: scenario.name.to_string(),
            access_point: AccessPointError::default(),
            arrays: vec![PanelError::default(); scenario.arrays.len()],
            tiles: vec![TileServos::default(); scenario.tile_count()],
            walls: vec![WallError::default(); scenario.walls.len()],
        }
    }

    /// True when every value is zero (every scale one): the ideal room.
    pub fn is_ideal(&self) -> bool {
        self.access_point == AccessPointError::default()
            && self.arrays.iter().all(|a| *a == PanelError::default())
            && self.tiles.iter().all(|t| *t == TileServos::default())
            && self.walls.iter().all(|w| *w == WallError::default())
    }

    /// The traced geometry of `scenario` built with these errors: tile centres and
    /// mounts moved by their panel's pose (about the array's centre), the AP and its
    /// sectors' boresights moved and turned, wall permittivities scaled. Values that are
    /// zero leave the nominal numbers untouched. Lists longer or shorter than the
    /// scenario's are the caller's to refuse ([`Installation::check`]).
    pub fn as_built(&self, scenario: &Scenario) -> AsBuilt {
        let mut built = AsBuilt::nominal(scenario);
        let tiles: Vec<_> = (0..scenario.tile_count()).filter_map(|i| scenario.tile(i)).collect();
        for (a, panel) in self.arrays.iter().enumerate() {
            let (Some(config), true) = (scenario.arrays.get(a), *panel != PanelError::default())
            else {
                continue;
            };
            let centre = DVec3::from_array(config.centre.map(f64::from));
            let rotation = panel.rotation();
            let shift = DVec3::from_array(panel.translation_m);
            let on_panel = tiles.iter().zip(&mut built.tiles).filter(|(t, _)| t.array == a);
            for (_, mount) in on_panel {
                *mount = TileMount {
                    centre: centre + shift + rotation * (mount.centre - centre),
                    rotation: Some(rotation),
                };
            }
        }
        let ap = self.access_point;
        if ap != AccessPointError::default() {
            let nominal = built.access_point;
            built.access_point = nominal + DVec3::from_array(ap.position_error_m);
            for look_at in &mut built.sector_look_at {
                let turned = ap.boresight_rotation(*look_at - nominal) * (*look_at - nominal);
                *look_at = built.access_point + turned;
            }
        }
        for (scale, wall) in built.wall_permittivity_scale.iter_mut().zip(&self.walls) {
            *scale = wall.permittivity_scale;
        }
        built
    }

    /// Every tile's servo errors (radians and fractions), global numbering.
    pub fn servo_errors(&self) -> Vec<TileServoErrors> {
        self.tiles
            .iter()
            .map(|t| TileServoErrors { theta: t.theta.error(), phi: t.phi.error() })
            .collect()
    }

    /// The servo errors the servo model applies, or `None` when every servo is ideal.
    pub fn servo_model_errors(&self) -> Option<Vec<TileServoErrors>> {
        self.tiles.iter().any(|t| *t != TileServos::default()).then(|| self.servo_errors())
    }

    /// The traced world of `scenario` built with these errors (the nominal world,
    /// [`World::new`], when ideal).
    pub fn world(&self, scenario: &Scenario, options: TracerOptions) -> Result<World, SceneError> {
        if self.is_ideal() {
            return World::new(scenario, options);
        }
        World::as_built(scenario, &self.as_built(scenario), options)
    }
}

impl PanelError {
    /// The panel's rotation R = Rz·Ry·Rx.
    pub fn rotation(&self) -> DMat3 {
        let [x, y, z] = self.rotation_deg.map(f64::to_radians);
        DMat3::from_rotation_z(z) * DMat3::from_rotation_y(y) * DMat3::from_rotation_x(x)
    }
}

impl AccessPointError {
    /// The turn of a boresight `boresight` (AP → look-at, metres): yaw about world z,
    /// then pitch about the horizontal axis across it (world x for a vertical one).
    pub fn boresight_rotation(&self, boresight: DVec3) -> DMat3 {
        let [yaw, pitch] = self.boresight_error_deg.map(f64::to_radians);
        let yawed = DMat3::from_rotation_z(yaw) * boresight;
        let across = yawed.cross(DVec3::Z).try_normalize().unwrap_or(DVec3::X);
        DMat3::from_axis_angle(across, pitch) * DMat3::from_rotation_z(yaw)
    }
}

impl ServoSpec {
    /// The servo model's view of this servo.
    fn error(&self) -> ServoError {
        ServoError {
            offset_rad: self.offset_deg.to_radians() as f32,
            gain_error: self.gain_error as f32,
            backlash_rad: self.backlash_deg.to_radians() as f32,
        }
    }
}
