//! Built-in scenarios: the conference room of the original study (DESIGN.md §2) with 2
//! or 4 users, and its aperture variants.

use heapless::{String, Vec};

use super::{
    AccessPoint, AntennaPattern, ArrayConfig, ControlConfig, LocalizationConfig, MobilityConfig,
    Normalization, Region, Scenario, Sector, ServoConfig, TileConfig, UserConfig, Wall,
};
use crate::geometry::Aabb;
use crate::material::Material;

/// A built-in scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// Conference room, 2 users, 7 × 9 tiles per array (the default).
    Conference2Ue,
    /// Conference room, 4 users, 7 × 9 tiles per array.
    Conference4Ue,
    /// 2 users, 5 × 9 = 45 tiles per array.
    R5,
    /// 2 users, 7 × 9 = 63 tiles per array (the default layout under its aperture name).
    R7,
    /// 2 users, 9 × 9 = 81 tiles per array.
    R9,
    /// 2 users, 11 × 9 = 99 tiles per array; centre lowered to z = 2.66 m so the top
    /// row stays below the 4 m ceiling.
    R11,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 6] = [
        Preset::Conference2Ue,
        Preset::Conference4Ue,
        Preset::R5,
        Preset::R7,
        Preset::R9,
        Preset::R11,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Conference2Ue => "conference-2ue",
            Preset::Conference4Ue => "conference-4ue",
            Preset::R5 => "r5",
            Preset::R7 => "r7",
            Preset::R9 => "r9",
            Preset::R11 => "r11",
        }
    }

    /// The preset called `name`, if any.
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| p.name() == name)
    }

    fn users_and_rows(self) -> (u8, u8) {
        match self {
            Preset::Conference2Ue | Preset::R7 => (2, 7),
            Preset::Conference4Ue => (4, 7),
            Preset::R5 => (2, 5),
            Preset::R9 => (2, 9),
            Preset::R11 => (2, 11),
        }
    }
}

/// Room height, metres.
const CEILING_Z: f32 = 4.0;
/// Thickness given to the floor and ceiling slabs, metres.
const SLAB: f32 = 0.2;
/// Array centre height, metres.
const ARRAY_Z: f32 = 2.86;
/// Array centre height of the 11-row variant, metres.
const ARRAY_Z_R11: f32 = 2.66;

fn wall(min: [f32; 3], max: [f32; 3], material: Material) -> Wall {
    Wall { min, max, material }
}

/// The inner room's east (x > 0) or west wall, with its two windows (wall only below
/// 1 m and above 3 m there).
fn inner_side_wall(sign: f32, walls: &mut Vec<Wall, { crate::limits::MAX_WALLS }>) {
    let (x0, x1) = if sign > 0.0 { (4.9, 5.1) } else { (-5.1, -4.9) };
    let p = Material::Plasterboard;
    let spans = [
        ([1.0, 4.8], [0.0, CEILING_Z]),
        ([-3.5, -0.5], [0.0, CEILING_Z]),
        ([-8.0, -5.0], [0.0, CEILING_Z]),
        ([-0.5, 1.0], [0.0, 1.0]),
        ([-0.5, 1.0], [3.0, CEILING_Z]),
        ([-5.0, -3.5], [0.0, 1.0]),
        ([-5.0, -3.5], [3.0, CEILING_Z]),
    ];
    for (y, z) in spans {
        let _ = walls.push(wall([x0, y[0], z[0]], [x1, y[1], z[1]], p));
    }
}

fn conference_walls() -> Vec<Wall, { crate::limits::MAX_WALLS }> {
    let mut w = Vec::new();
    let p = Material::Plasterboard;
    let c = Material::Concrete;
    let fixed = [
        wall([-8.2, -8.0, -SLAB], [8.2, 10.5, 0.0], c),
        wall([-8.2, -8.0, CEILING_Z], [8.2, 10.5, CEILING_Z + SLAB], c),
        wall([-8.3, -8.1, 0.0], [-8.1, 10.5, CEILING_Z], p),
        wall([8.1, -8.1, 0.0], [8.3, 10.5, CEILING_Z], p),
        wall([1.5, 10.5, 0.0], [8.3, 10.7, CEILING_Z], p),
        wall([-8.3, 10.5, 0.0], [-1.5, 10.7, CEILING_Z], p),
        wall([-4.0, 7.4, 0.0], [4.0, 7.6, CEILING_Z], p),
        wall([-5.1, -8.0, 0.0], [5.1, -7.8, CEILING_Z], p),
    ];
    for x in fixed {
        let _ = w.push(x);
    }
    inner_side_wall(1.0, &mut w);
    inner_side_wall(-1.0, &mut w);
    w
}

impl Scenario {
    /// The built-in scenario `preset`.
    pub fn preset(preset: Preset) -> Scenario {
        let (users, rows) = preset.users_and_rows();
        let array_z = if preset == Preset::R11 { ARRAY_Z_R11 } else { ARRAY_Z };
        let east = [7.4, 9.5, array_z];
        let west = [-7.4, 9.5, array_z];
        let mut sectors = Vec::new();
        let mut arrays = Vec::new();
        for (centre, phi0, focal_x) in [(east, -150.0, [-10.0, 6.5]), (west, -30.0, [-6.5, 10.0])] {
            let _ = sectors.push(Sector {
                power_dbm: 5.0,
                pattern: AntennaPattern::Tr38901,
                look_at: centre,
            });
            let _ = arrays.push(ArrayConfig {
                centre,
                rest_phi_deg: phi0,
                rows,
                columns: 9,
                segments: 2,
                focal_box: Aabb::new([focal_x[0], -10.0, -4.0], [focal_x[1], 10.0, 5.0]),
            });
        }
        let mut name = String::new();
        let _ = name.push_str(preset.name());
        Scenario {
            name,
            frequency_ghz: 60.0,
            access_point: AccessPoint { position: [0.0, 8.0, 3.8], sectors },
            walls: conference_walls(),
            arrays,
            tiles: TileConfig {
                circumradius_m: 0.118,
                pitch_horizontal_m: 0.25,
                pitch_vertical_m: 0.22,
            },
            servo: ServoConfig {
                theta_min_deg: 60.1,
                theta_max_deg: 119.9,
                phi_offset_min_deg: -29.9,
                phi_offset_max_deg: 29.9,
            },
            users: UserConfig {
                count: users,
                height_m: 1.5,
                region: Region { x: [-4.5, 4.5], y: [-5.5, 4.5] },
                min_separation_m: 1.0,
            },
            mobility: MobilityConfig { step_m: 0.3, every_ticks: 2 },
            localization: LocalizationConfig { sigma_m: 0.0 },
            control: ControlConfig {
                allocation_period_ticks: 10,
                episode_ticks: 100,
                evaluation_ticks: 300,
                max_focal_step_m: 0.3,
                focal_init_mean: [0.0, 0.0, 1.5],
                focal_init_variance_m2: 2.5,
                compat_distance_m: 5.0,
            },
            normalization: Normalization { centre: [0.0, 1.25, 2.0], scale: [8.2, 9.25, 2.0] },
        }
    }

    /// The built-in scenario called `name` (`conference-2ue`, `conference-4ue`, `r5`,
    /// `r7`, `r9`, `r11`).
    pub fn preset_named(name: &str) -> Option<Scenario> {
        Preset::from_name(name).map(Scenario::preset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_valid() {
        for p in Preset::ALL {
            let s = Scenario::preset(p);
            assert_eq!(s.validate(), Ok(()), "{}", p.name());
            assert_eq!(s.name.as_str(), p.name());
            assert_eq!(Scenario::preset_named(p.name()), Some(s));
        }
        assert_eq!(Scenario::preset_named("conference-3ue"), None);
    }

    #[test]
    fn tile_and_segment_counts_per_aperture() {
        for (p, per_array) in
            [(Preset::R5, 45), (Preset::R7, 63), (Preset::R9, 81), (Preset::R11, 99)]
        {
            let s = Scenario::preset(p);
            assert_eq!(s.tile_count(), 2 * per_array, "{}", p.name());
            assert_eq!(s.segment_count(), 4);
            let rows = per_array / 9;
            // 5 + 4 columns per array.
            assert_eq!(s.segment(0).unwrap().tiles.len(), 5 * rows);
            assert_eq!(s.segment(1).unwrap().tiles.len(), 4 * rows);
        }
        assert_eq!(Scenario::preset(Preset::Conference4Ue).user_count(), 4);
    }

    #[test]
    fn every_tile_stays_below_the_ceiling() {
        for p in Preset::ALL {
            let s = Scenario::preset(p);
            for i in 0..s.tile_count() {
                let top = s.tile(i).unwrap().centre.z + s.tiles.circumradius_m;
                assert!(top < CEILING_Z, "{}: tile {i} top at {top}", p.name());
            }
        }
    }
}
