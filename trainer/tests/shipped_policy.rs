//! The policy shipped as `firmware-sim/policies/conference-2ue.tsrf` (the default of
//! `cargo sim` and `tessera-sim run --method policy`): it parses, matches the current
//! conference-2ue scenario (fingerprint, sizes) and, deployed on the controller in the
//! control loop (PO tracer, evaluation protocol, seed 0), beats the tiles at rest.
//! Regenerate it with the command in `trainer/README.md` ("Shipped policy").

use tessera_controller::{BootOutcome, Controller};
use tessera_firmware_sim::control_loop::{DeviceCommander, RestCommander, RunConfig, run};
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_firmware_sim::session::SHIPPED_POLICY;
use tessera_shared::image::Image;
use tessera_shared::scenario::{Preset, Scenario};

#[test]
fn shipped_policy_parses_matches_the_scenario_and_beats_static() {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    let bytes: &'static [u8] = Box::leak(
        std::fs::read(SHIPPED_POLICY).expect("the shipped policy exists").into_boxed_slice(),
    );
    Image::new_checked(bytes, &scenario).expect("parses and matches the scenario fingerprint");
    let (controller, outcome) = Controller::boot(bytes, &scenario, None);
    assert!(matches!(outcome, BootOutcome::Policy { .. }), "{outcome:?}");

    let world = World::new(&scenario, TracerOptions::with_tile_model(TileModel::PhysicalOptics))
        .expect("world");
    let cfg = RunConfig::evaluation(&world, 0);
    let policy = run(&world, &mut DeviceCommander::new("policy", controller), &cfg).expect("run");
    let mut rest_pose = RestCommander::STATIC;
    let rest = run(&world, &mut rest_pose, &cfg).expect("run");
    let (p, _) = policy.mean_std_dbm();
    let (s, _) = rest.mean_std_dbm();
    eprintln!("shipped policy {p:.2} dBm, static {s:.2} dBm");
    assert!(p > s, "policy {p:.2} dBm does not beat static {s:.2} dBm");
    assert_eq!(policy.violations.angle + policy.violations.focal, 0);
}
