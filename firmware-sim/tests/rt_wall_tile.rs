//! Tiles and walls together, checked against physics rather than against output: tile
//! paths with a wall reflection beside the tile (AP → wall → tile → user and
//! AP → tile → wall → user) in the mirror-image limit and under reciprocity, and the
//! tiles as obstacles of the wall paths.

use tessera_firmware_sim::rt::fresnel::power_reflectance;
use tessera_firmware_sim::rt::material::{RadioMaterial, wavelength_m};
use tessera_firmware_sim::rt::path::friis_gain;
use tessera_firmware_sim::rt::{PowerReport, TileModel, TracerOptions, World};
use tessera_shared::geometry::Vec3;
use tessera_shared::material::Material;
use tessera_shared::scenario::AntennaPattern;
use tessera_shared::{Preset, Scenario, TileAngles};

/// The ceiling's lower face, metres.
const CEILING_Z: f32 = 4.0;

/// conference-2ue with isotropic AP sectors (so the radiated power does not depend on
/// the direction) and the AP at `ap`.
fn isotropic_scenario(ap: Vec3) -> Scenario {
    let mut s = Scenario::preset(Preset::Conference2Ue);
    s.access_point.position = [ap.x, ap.y, ap.z];
    for sector in s.access_point.sectors.iter_mut() {
        sector.pattern = AntennaPattern::Isotropic;
    }
    s
}

/// Power user `user` receives through the tiles of segment `segment`, mW, with only
/// `tile` at `angles` (every other tile switched off), with and without the wall–tile
/// paths.
fn tile_power_mw(s: &Scenario, user: Vec3, tile: usize, angles: TileAngles) -> (f64, f64) {
    let mut all = vec![TileAngles { theta: f32::NAN, phi: f32::NAN }; s.tile_count()];
    all[tile] = angles;
    let segment = s.tile(tile).unwrap().segment;
    let power = |wall_tile_paths| {
        let options = TracerOptions {
            wall_tile_paths,
            ..TracerOptions::with_tile_model(TileModel::GeometricOptics)
        };
        let w = World::new(s, options).unwrap();
        let mut r = PowerReport::default();
        w.received_power(&[w.link(&user).unwrap()], &all, &mut r).unwrap();
        r.segment_power_mw[0][segment]
    };
    (power(true), power(false))
}

fn db(x: f64) -> f64 {
    10.0 * x.log10()
}

/// A tile aimed so that it mirrors the AP's image in the ceiling onto a user: the
/// wall–tile power equals a tile lit by an AP at the image position (the Friis gain over
/// the unfolded length) times the ceiling's reflectance at the wall point; the metal
/// tile's own loss is below 0.02 dB.
#[test]
fn a_tile_lit_through_the_ceiling_is_a_tile_lit_by_the_mirrored_ap() {
    let ap = Vec3::new(0.0, 8.0, 3.8);
    let s = isotropic_scenario(ap);
    let image = Vec3::new(ap.x, ap.y, 2.0 * CEILING_Z - ap.z);
    let eirp_mw: f64 =
        s.access_point.sectors.iter().map(|x| 10f64.powf(x.power_dbm as f64 / 10.0)).sum();
    let concrete = RadioMaterial::at_frequency(Material::Concrete, 60.0).unwrap();
    let mut checked = 0;
    for (tile, user) in [(0, Vec3::new(-2.0, 1.0, 1.5)), (70, Vec3::new(2.0, -1.0, 1.5))] {
        let t = s.tile(tile).unwrap();
        let angles = tessera_shared::focus::tile_angles(&t.centre, &image, &user, &t.limits);
        let (with, without) = tile_power_mw(&s, user, tile, angles);
        let through_ceiling = with - without;
        let c = [t.centre.x as f64, t.centre.y as f64, t.centre.z as f64];
        let (i, u) = (
            [image.x as f64, image.y as f64, image.z as f64],
            [user.x as f64, user.y as f64, user.z as f64],
        );
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let (d1, d2) = (dist(i, c), dist(c, u));
        let cos_incidence = (i[2] - c[2]).abs() / d1;
        let want = eirp_mw
            * power_reflectance(concrete.relative_permittivity, cos_incidence)
            * friis_gain(wavelength_m(60.0), d1 + d2);
        assert!(
            (db(through_ceiling) - db(want)).abs() < 0.05,
            "tile {tile}: {} dBm through the ceiling, mirror image says {} dBm",
            db(through_ceiling),
            db(want)
        );
        checked += 1;
    }
    assert_eq!(checked, 2);
}

/// Swapping the AP and the user swaps AP → wall → tile → user with
/// AP → tile → wall → user: with isotropic antennas the wall–tile power is the same.
#[test]
fn wall_tile_paths_are_reciprocal() {
    let (a, u) = (Vec3::new(0.0, 8.0, 3.8), Vec3::new(-2.0, 1.0, 1.5));
    let forward = isotropic_scenario(a);
    let backward = isotropic_scenario(u);
    let tile = 0;
    let t = forward.tile(tile).unwrap();
    let image = Vec3::new(a.x, a.y, 2.0 * CEILING_Z - a.z);
    let angles = tessera_shared::focus::tile_angles(&t.centre, &image, &u, &t.limits);
    let (f_with, f_without) = tile_power_mw(&forward, u, tile, angles);
    let (b_with, b_without) = tile_power_mw(&backward, a, tile, angles);
    let (f, b) = (f_with - f_without, b_with - b_without);
    assert!(f > 0.0, "the wall–tile path exists");
    assert!((f / b - 1.0).abs() < 1e-9, "forward {} dBm, backward {} dBm", db(f), db(b));
}

/// A reflector array casts a shadow: a user just behind a tile, on the line from the
/// AP, has no direct path, while the same distance in front of the tile it does; the
/// room without its arrays keeps the path.
#[test]
fn a_tile_shadows_the_direct_path_behind_it() {
    let s = Scenario::preset(Preset::Conference2Ue);
    let w = World::new(&s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).unwrap();
    let (ap, c) = (s.access_point(), s.tile(0).unwrap().centre);
    let along = (c - ap).normalize() * 0.3;
    let direct =
        |user: Vec3| w.link(&user).unwrap().wall_paths().iter().any(|p| p.reflections == 0);
    assert!(direct(c - along), "in front of the tile the AP is in sight");
    assert!(!direct(c + along), "behind the tile its metal blocks the AP");
    // Taken away, the arrays block nothing.
    let behind = w.link(&(c + along)).unwrap();
    assert!(behind.empty_room_power_mw() > behind.wall_power_mw());
}
