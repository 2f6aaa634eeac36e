//! The room as built, from physics: a servo offset turns the specular direction by twice
//! itself, a panel rotation is the same offset on every tile of the panel, backlash
//! follows the direction of approach, and the ideal installation is today's world bit
//! for bit.

use glam::DVec3;
use tessera_firmware_sim::control_loop::{Method, RunConfig, commander_for, run};
use tessera_firmware_sim::rt::world::{AsBuilt, TileMount};
use tessera_firmware_sim::rt::{PowerReport, TileModel, TracerOptions, World};
use tessera_firmware_sim::world::installation::PanelError;
use tessera_firmware_sim::world::{
    Installation, InstallationPreset, ServoBank, ServoError, ServoModel, TileServoErrors,
};
use tessera_shared::{Preset, Scenario, ServoLimits, TileAngles, Vec3};

/// The mirror image of direction `d` in the plane with unit normal `n`.
fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d - 2.0 * d.dot(n) * n
}

fn limits() -> ServoLimits {
    ServoLimits::symmetric(0.4, 29.9f32.to_radians())
}

/// The real angles of one tile whose servos hold `command` with `errors`.
fn held(command: TileAngles, errors: TileServoErrors) -> TileAngles {
    let bank = ServoBank::new(ServoModel::default(), vec![command]);
    bank.with_errors(vec![errors], &[limits()]).real()[0]
}

#[test]
fn a_servo_offset_of_delta_turns_the_specular_direction_by_two_delta() {
    let rest = limits().rest();
    let frame = TileMount { centre: DVec3::ZERO, rotation: None }.frame(rest);
    // An incidence in the plane each servo turns the normal in: θ turns it about the
    // tile's local y, φ about world z.
    let in_theta_plane = (-frame.normal * 0.8 + DVec3::Z * 0.6).normalize();
    let in_phi_plane = (-frame.normal * 0.8 + frame.y * 0.6).normalize();
    for delta_deg in [0.25f32, 0.5, 1.0, 2.0] {
        let delta = delta_deg.to_radians();
        let offset = ServoError { offset_rad: delta, ..ServoError::default() };
        let cases = [
            (TileServoErrors { theta: offset, ..TileServoErrors::default() }, in_theta_plane),
            (TileServoErrors { phi: offset, ..TileServoErrors::default() }, in_phi_plane),
        ];
        for (errors, incidence) in cases {
            let turned =
                TileMount { centre: DVec3::ZERO, rotation: None }.frame(held(rest, errors));
            let before = reflect(incidence, frame.normal);
            let after = reflect(incidence, turned.normal);
            let angle = before.angle_between(after);
            assert!(
                (angle - 2.0 * f64::from(delta)).abs() < 1e-6,
                "{delta_deg}°: the reflection turned by {}°",
                angle.to_degrees()
            );
        }
    }
}

#[test]
fn backlash_follows_the_direction_of_approach_and_gain_scales_from_the_centre() {
    let l = limits();
    let half = 0.25f32.to_radians();
    let errors = TileServoErrors {
        theta: ServoError { backlash_rad: 2.0 * half, ..ServoError::default() },
        phi: ServoError { gain_error: 0.02, ..ServoError::default() },
    };
    let centre_phi = 0.5 * (l.phi_min + l.phi_max);
    let mut bank = ServoBank::new(ServoModel { max_slew_deg_per_s: 1e9 }, vec![l.rest()])
        .with_errors(vec![errors], &[l]);
    let target = TileAngles::new(l.rest().theta, centre_phi + 0.2);
    let up = TileAngles::new(target.theta + 0.1, target.phi);
    let down = TileAngles::new(target.theta - 0.1, target.phi);
    for (from, lag) in [(down, -half), (up, half), (down, -half)] {
        bank.advance(&[from], &[l], 0.1);
        bank.advance(&[target], &[l], 0.1);
        let real = bank.real()[0];
        assert!((real.theta - (target.theta + lag)).abs() < 1e-6, "approached with lag {lag}");
        assert!((real.phi - (centre_phi + 1.02 * 0.2)).abs() < 1e-6);
        assert_eq!(bank.actual()[0], target, "the gear train stands where it was told");
    }
}

fn conference() -> Scenario {
    Scenario::preset(Preset::Conference2Ue)
}

fn users() -> Vec<Vec3> {
    vec![Vec3::new(1.0, -2.0, 1.5), Vec3::new(-2.0, 1.0, 1.5), Vec3::new(2.5, 2.0, 1.5)]
}

/// Every user's power in `world` with the tiles at `angles`, dBm.
fn powers(world: &World, angles: &[TileAngles]) -> Vec<f64> {
    let links: Vec<_> = users().iter().map(|u| world.link(u).unwrap()).collect();
    let mut report = PowerReport::default();
    world.received_power(&links, angles, &mut report).unwrap();
    report.power_dbm[..links.len()].to_vec()
}

#[test]
fn a_panel_rotation_equals_the_same_offset_on_every_tile_of_the_panel() {
    let s = conference();
    let options = TracerOptions::with_tile_model(TileModel::PhysicalOptics);
    let ideal = World::new(&s, options).unwrap();
    let aim = ideal.focus_angles(&users()[..1]);
    let delta_deg = 0.5;
    let mut rotated = Installation::ideal(&s);
    rotated.arrays[0] = PanelError { rotation_deg: [0.0, 0.0, delta_deg], ..PanelError::default() };
    let rotated_world = rotated.world(&s, options).unwrap();
    // The same turn as a φ offset of every tile of array 0, in the nominal world.
    let offset: Vec<TileAngles> = aim
        .iter()
        .zip(ideal.tiles())
        .map(|(a, t)| {
            let dphi = if t.array == 0 { (delta_deg as f32).to_radians() } else { 0.0 };
            TileAngles::new(a.theta, a.phi + dphi)
        })
        .collect();
    let (by_panel, by_offset, nominal) =
        (powers(&rotated_world, &aim), powers(&ideal, &offset), powers(&ideal, &aim));
    for k in 0..users().len() {
        assert!(
            (by_panel[k] - by_offset[k]).abs() < 0.25,
            "user {k}: panel {} dBm, offsets {} dBm",
            by_panel[k],
            by_offset[k]
        );
    }
    assert!(
        nominal[0] - by_panel[0] > 1.0,
        "a 0.5° turn of the serving panel costs the focused user"
    );
}

#[test]
fn the_ideal_installation_is_todays_world_bit_for_bit() {
    let s = conference();
    for model in [TileModel::PhysicalOptics, TileModel::GeometricOptics] {
        let options = TracerOptions::with_tile_model(model);
        let today = World::new(&s, options).unwrap();
        let nominal = World::as_built(&s, &AsBuilt::nominal(&s), options).unwrap();
        let ideal = Installation::ideal(&s).world(&s, options).unwrap();
        let drawn = InstallationPreset::Ideal.tolerances().draw(&s, 7).world(&s, options).unwrap();
        for angles in [today.rest_angles(), today.focus_angles(&users()[1..2])] {
            let want = powers(&today, &angles);
            for world in [&nominal, &ideal, &drawn] {
                let got = powers(world, &angles);
                assert!(
                    want.iter().zip(&got).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{model}: {want:?} vs {got:?}"
                );
            }
        }
    }
    // The control loop with the ideal room's servos (none) is the loop of today.
    let world = World::new(&s, TracerOptions::default()).unwrap();
    let room = Installation::ideal(&s);
    let config = RunConfig { ticks: 20, ..RunConfig::evaluation(&world, 4) };
    let as_built = RunConfig { servo_errors: room.servo_model_errors(), ..config.clone() };
    assert_eq!(as_built, config);
}

#[test]
fn the_hobby_room_costs_every_method_and_keeps_the_invariants() {
    let s = conference();
    let options = TracerOptions::with_tile_model(TileModel::GeometricOptics);
    let ideal = World::new(&s, options).unwrap();
    let hobby = InstallationPreset::Hobby.tolerances().draw(&s, 1);
    let world = hobby.world(&s, options).unwrap();
    assert_eq!(world.scenario(), &s, "the device's model stays the nominal scenario");
    assert_eq!(world.focus_angles(&users()), ideal.focus_angles(&users()), "aimed from the model");
    let base = RunConfig { ticks: 40, ..RunConfig::evaluation(&ideal, 2) };
    let built = RunConfig { servo_errors: hobby.servo_model_errors(), ..base.clone() };
    for method in [Method::Heuristic, Method::Oracle] {
        let mean = |world: &World, config: &RunConfig| {
            let (mut c, _) = commander_for(method, &s, None, None);
            let r = run(world, c.as_mut(), config).unwrap();
            assert_eq!((r.violations.angle, r.violations.focal), (0, 0), "{method}");
            r.mean_std_dbm().0
        };
        let loss = mean(&ideal, &base) - mean(&world, &built);
        assert!(loss > 3.0, "{method}: the hobby room costs only {loss} dB");
    }
}
