//! Tolerance models: how large each installation error is, and drawing one room's
//! errors from them with a seed.
//!
//! Every error is drawn independently: zero offsets, gain errors, panel rotations and
//! translations and the AP's position and boresight from zero-mean Gaussians of the
//! stated σ (per servo, per axis); backlash is the stated dead band on every servo; each
//! wall's permittivity scale is uniform in 1 ± the stated fraction.

use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;
use tessera_shared::Scenario;

use super::{AccessPointError, Installation, PanelError, ServoSpec, TileServos, WallError};

/// The size of every installation error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tolerances {
    /// σ of each servo's zero offset, degrees.
    pub servo_offset_deg: f64,
    /// σ of each servo's gain error, a fraction.
    pub servo_gain: f64,
    /// Dead band of every servo on reversal, degrees.
    pub servo_backlash_deg: f64,
    /// σ of each panel's rotation per axis, degrees.
    pub panel_rotation_deg: f64,
    /// σ of each panel's translation per axis, metres.
    pub panel_translation_m: f64,
    /// σ of the AP's position per axis, metres.
    pub ap_position_m: f64,
    /// σ of the AP's boresight per axis (yaw, pitch), degrees.
    pub ap_boresight_deg: f64,
    /// Half-width of each wall's permittivity scale error, a fraction.
    pub wall_permittivity: f64,
}

/// A named tolerance model (`--installation NAME`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum InstallationPreset {
    /// The room exactly as modelled (today's world, the default).
    Ideal,
    /// A precision build: encoder-class servos, machined brackets, surveyed placement.
    Machined,
    /// An ordinary build: hobby servos, hand-mounted panels, a tape-measured AP.
    Hobby,
}

impl InstallationPreset {
    /// Every preset, mildest first.
    pub const ALL: [InstallationPreset; 3] = [Self::Ideal, Self::Machined, Self::Hobby];

    /// The preset's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ideal => "ideal",
            Self::Machined => "machined",
            Self::Hobby => "hobby",
        }
    }

    /// The preset named `name`, if any.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// True for the room exactly as modelled.
    pub fn is_ideal(&self) -> bool {
        *self == Self::Ideal
    }

    /// Its tolerances. `hobby`: hobby servos are specified and measured at ±1–3° absolute
    /// accuracy (σ 1° of zero offset), a few per cent of travel error (σ 2 %; one MG996R
    /// measured 205° of travel for a 180° command) and visible slack on reversal (0.5°
    /// for a metal-gear servo; plastic micro servos show up to 3°); a panel hung by
    /// hand with a spirit level is off by a degree or so (σ 0.5° per axis) and placed
    /// with a tape measure (σ 1 cm); an AP placed to a few centimetres (σ 5 cm) on a
    /// bracket aimed by eye (σ 2°); ITU-R P.2040 permittivities are typical values of
    /// material classes that measured walls spread around by ±30 % (±20 % here).
    /// `machined`: a tenth of every angular error and of the gain error, 1 mm panels
    /// and 1 cm AP placement (surveyed), the same walls.
    pub fn tolerances(self) -> Tolerances {
        match self {
            Self::Ideal => Tolerances::default(),
            Self::Hobby => Tolerances {
                servo_offset_deg: 1.0,
                servo_gain: 0.02,
                servo_backlash_deg: 0.5,
                panel_rotation_deg: 0.5,
                panel_translation_m: 0.01,
                ap_position_m: 0.05,
                ap_boresight_deg: 2.0,
                wall_permittivity: 0.2,
            },
            Self::Machined => Tolerances {
                servo_offset_deg: 0.1,
                servo_gain: 0.002,
                servo_backlash_deg: 0.05,
                panel_rotation_deg: 0.05,
                panel_translation_m: 0.001,
                ap_position_m: 0.01,
                ap_boresight_deg: 0.2,
                wall_permittivity: 0.2,
            },
        }
    }
}

/// One kind of installation error, for studying them one at a time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Each servo's zero offset.
    TileOffset,
    /// Each servo's gain error.
    ServoGain,
    /// Each servo's backlash.
    Backlash,
    /// Each panel's mounting rotation.
    PanelRotation,
    /// Each panel's mounting translation.
    PanelTranslation,
    /// The AP's position.
    ApPosition,
    /// The AP's boresight.
    ApBoresight,
    /// The walls' permittivity.
    Materials,
}

impl ErrorKind {
    /// Every kind, in the study's order.
    pub const ALL: [ErrorKind; 8] = [
        Self::TileOffset,
        Self::ServoGain,
        Self::Backlash,
        Self::PanelRotation,
        Self::PanelTranslation,
        Self::ApPosition,
        Self::ApBoresight,
        Self::Materials,
    ];

    /// Its name in files (kebab-case).
    pub fn name(self) -> &'static str {
        match self {
            Self::TileOffset => "tile-offset",
            Self::ServoGain => "servo-gain",
            Self::Backlash => "backlash",
            Self::PanelRotation => "panel-rotation",
            Self::PanelTranslation => "panel-translation",
            Self::ApPosition => "ap-position",
            Self::ApBoresight => "ap-boresight",
            Self::Materials => "materials",
        }
    }

    /// The kind named `name` ([`ErrorKind::name`]), if any.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Its name in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Self::TileOffset => "tile offset",
            Self::ServoGain => "servo gain",
            Self::Backlash => "backlash",
            Self::PanelRotation => "panel rotation",
            Self::PanelTranslation => "panel translation",
            Self::ApPosition => "AP position",
            Self::ApBoresight => "AP boresight",
            Self::Materials => "materials",
        }
    }

    /// What a size of this kind measures, with its unit.
    pub fn size_label(self) -> &'static str {
        match self {
            Self::TileOffset => "σ per servo (°)",
            Self::ServoGain => "σ per servo (%)",
            Self::Backlash => "dead band (°)",
            Self::PanelRotation => "σ per axis (°)",
            Self::PanelTranslation => "σ per axis (cm)",
            Self::ApPosition => "σ per axis (cm)",
            Self::ApBoresight => "σ per axis (°)",
            Self::Materials => "± (%)",
        }
    }

    /// Tolerances with only this error, of `size` in [`ErrorKind::size_label`]'s unit.
    pub fn tolerances(self, size: f64) -> Tolerances {
        let mut t = Tolerances::default();
        match self {
            Self::TileOffset => t.servo_offset_deg = size,
            Self::ServoGain => t.servo_gain = size / 100.0,
            Self::Backlash => t.servo_backlash_deg = size,
            Self::PanelRotation => t.panel_rotation_deg = size,
            Self::PanelTranslation => t.panel_translation_m = size / 100.0,
            Self::ApPosition => t.ap_position_m = size / 100.0,
            Self::ApBoresight => t.ap_boresight_deg = size,
            Self::Materials => t.wall_permittivity = size / 100.0,
        }
        t
    }

    /// This kind's size in `preset` (in [`ErrorKind::size_label`]'s unit).
    pub fn size_in(self, preset: InstallationPreset) -> f64 {
        let t = preset.tolerances();
        match self {
            Self::TileOffset => t.servo_offset_deg,
            Self::ServoGain => 100.0 * t.servo_gain,
            Self::Backlash => t.servo_backlash_deg,
            Self::PanelRotation => t.panel_rotation_deg,
            Self::PanelTranslation => 100.0 * t.panel_translation_m,
            Self::ApPosition => 100.0 * t.ap_position_m,
            Self::ApBoresight => t.ap_boresight_deg,
            Self::Materials => 100.0 * t.wall_permittivity,
        }
    }
}

/// A zero-mean Gaussian draw of σ `sigma` (0 without drawing when σ is 0, so a zero
/// tolerance leaves its value exactly zero).
fn gaussian(rng: &mut StdRng, sigma: f64) -> f64 {
    if sigma == 0.0 { 0.0 } else { sigma * rng.sample::<f64, _>(StandardNormal) }
}

impl Tolerances {
    /// One room's errors for `scenario` drawn with `seed`: tiles in global order (θ then
    /// φ servo: offset, gain), then arrays (rotation x, y, z; translation x, y, z), the
    /// AP (position x, y, z; yaw, pitch), then walls. Zero tolerances draw nothing.
    pub fn draw(&self, scenario: &Scenario, seed: u64) -> Installation {
        let mut rng = StdRng::seed_from_u64(seed);
        let servo = |rng: &mut StdRng| ServoSpec {
            offset_deg: gaussian(rng, self.servo_offset_deg),
            gain_error: gaussian(rng, self.servo_gain),
            backlash_deg: self.servo_backlash_deg,
        };
        let tiles = (0..scenario.tile_count())
            .map(|_| TileServos { theta: servo(&mut rng), phi: servo(&mut rng) })
            .collect();
        let triple = |rng: &mut StdRng, sigma| core::array::from_fn(|_| gaussian(rng, sigma));
        let arrays = (0..scenario.arrays.len())
            .map(|_| PanelError {
                rotation_deg: triple(&mut rng, self.panel_rotation_deg),
                translation_m: triple(&mut rng, self.panel_translation_m),
            })
            .collect();
        let access_point = AccessPointError {
            position_error_m: triple(&mut rng, self.ap_position_m),
            boresight_error_deg: core::array::from_fn(|_| {
                gaussian(&mut rng, self.ap_boresight_deg)
            }),
        };
        let walls = (0..scenario.walls.len())
            .map(|_| WallError {
                permittivity_scale: if self.wall_permittivity == 0.0 {
                    1.0
                } else {
                    1.0 + self.wall_permittivity * (2.0 * rng.random::<f64>() - 1.0)
                },
            })
            .collect();
        Installation { scenario: scenario.name.to_string(), access_point, arrays, tiles, walls }
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::Preset;

    use super::*;

    #[test]
    fn the_ideal_preset_draws_the_ideal_room_and_hobby_draws_its_spread() {
        let s = Scenario::preset(Preset::Conference2Ue);
        assert_eq!(InstallationPreset::Ideal.tolerances().draw(&s, 9), Installation::ideal(&s));
        let hobby = InstallationPreset::Hobby.tolerances().draw(&s, 1);
        assert_eq!(hobby, InstallationPreset::Hobby.tolerances().draw(&s, 1), "seeded");
        let offsets: Vec<f64> =
            hobby.tiles.iter().flat_map(|t| [t.theta.offset_deg, t.phi.offset_deg]).collect();
        let rms = (offsets.iter().map(|o| o * o).sum::<f64>() / offsets.len() as f64).sqrt();
        assert!((0.85..1.15).contains(&rms), "σ 1° drawn as {rms}° RMS over 252 servos");
        assert!(hobby.tiles.iter().all(|t| t.theta.backlash_deg == 0.5));
        assert!(hobby.walls.iter().all(|w| (0.8..=1.2).contains(&w.permittivity_scale)));
    }

    #[test]
    fn one_kind_at_a_time_touches_only_its_values() {
        let s = Scenario::preset(Preset::Conference2Ue);
        for kind in ErrorKind::ALL {
            let drawn = kind.tolerances(1.0).draw(&s, 4);
            let ideal = Installation::ideal(&s);
            let servos_moved = drawn.tiles != ideal.tiles;
            let panels_moved = drawn.arrays != ideal.arrays;
            let ap_moved = drawn.access_point != ideal.access_point;
            let walls_moved = drawn.walls != ideal.walls;
            let want = match kind {
                ErrorKind::TileOffset | ErrorKind::ServoGain | ErrorKind::Backlash => {
                    [true, false, false, false]
                }
                ErrorKind::PanelRotation | ErrorKind::PanelTranslation => {
                    [false, true, false, false]
                }
                ErrorKind::ApPosition | ErrorKind::ApBoresight => [false, false, true, false],
                ErrorKind::Materials => [false, false, false, true],
            };
            assert_eq!(
                [servos_moved, panels_moved, ap_moved, walls_moved],
                want,
                "{}",
                kind.name()
            );
            assert_eq!(kind.size_in(InstallationPreset::Ideal), 0.0);
        }
    }
}
