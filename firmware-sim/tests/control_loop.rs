//! The control loop end to end: every method against the tracer, reproducibility,
//! invariants, localization error and servo faults.

use tessera_firmware_sim::control_loop::{Method, RunConfig, RunResult, commander_for, run};
use tessera_firmware_sim::rt::{TracerOptions, World};
use tessera_firmware_sim::world::ServoFault;
use tessera_shared::image::{ImageOptions, NetworkWeights, write_image};
use tessera_shared::{Preset, Scenario};

const TICKS: u32 = 60;

fn world() -> World {
    World::new(&Scenario::preset(Preset::Conference2Ue), TracerOptions::default()).unwrap()
}

fn config(world: &World, seed: u64) -> RunConfig {
    RunConfig { ticks: TICKS, ..RunConfig::evaluation(world, seed) }
}

fn run_method(
    world: &World,
    method: Method,
    image: Option<&'static [u8]>,
    config: &RunConfig,
) -> RunResult {
    let (mut commander, _) = commander_for(method, world.scenario(), image, None);
    run(world, commander.as_mut(), config).unwrap()
}

#[test]
fn every_method_keeps_the_invariants() {
    let world = world();
    let image: &'static [u8] = Box::leak(
        write_image(world.scenario(), &NetworkWeights::random(4, 9), &ImageOptions::default())
            .unwrap()
            .into_boxed_slice(),
    );
    let cfg =
        RunConfig { ticks: 25, loc_sigma_m: 0.5, dropout_probability: 0.2, ..config(&world, 3) };
    for method in Method::ALL {
        let r = run_method(&world, method, Some(image), &cfg);
        assert_eq!(r.ticks.len(), 25);
        assert_eq!((r.violations.angle, r.violations.focal), (0, 0), "{method}");
        assert!(
            r.ticks.iter().flat_map(|t| &t.rssi_dbm).all(|v| v.is_finite() && *v >= -150.0),
            "{method}"
        );
    }
}

#[test]
fn heuristic_run_is_reproducible_bit_for_bit() {
    let world = world();
    let a = run_method(&world, Method::Heuristic, None, &config(&world, 11));
    let b = run_method(&world, Method::Heuristic, None, &config(&world, 11));
    assert_eq!(a, b);
    let c = run_method(&world, Method::Heuristic, None, &config(&world, 12));
    assert_ne!(a.ticks[0].users, c.ticks[0].users);
}

#[test]
fn methods_on_one_seed_see_the_same_users_and_rank_as_physics_says() {
    let world = world();
    let cfg = config(&world, 5);
    let heuristic = run_method(&world, Method::Heuristic, None, &cfg);
    let fixed = run_method(&world, Method::Static, None, &cfg);
    let none = run_method(&world, Method::None, None, &cfg);
    for ((h, s), n) in heuristic.ticks.iter().zip(&fixed.ticks).zip(&none.ticks) {
        assert_eq!(h.users, s.users);
        assert_eq!(h.users, n.users);
    }
    let (h, s, n) = (heuristic.mean_std_dbm().0, fixed.mean_std_dbm().0, none.mean_std_dbm().0);
    assert!(h > s + 5.0, "heuristic {h:.2} vs static {s:.2}");
    assert!(s > n, "static {s:.2} vs none {n:.2}");
}

#[test]
fn localization_error_costs_the_heuristic_power() {
    let world = world();
    let exact = run_method(&world, Method::Heuristic, None, &config(&world, 21));
    let noisy = RunConfig { loc_sigma_m: 1.0, ..config(&world, 21) };
    let noisy = run_method(&world, Method::Heuristic, None, &noisy);
    let (e, n) = (exact.mean_std_dbm().0, noisy.mean_std_dbm().0);
    assert!(n < e, "σ = 1 m: {n:.2} dBm, σ = 0: {e:.2} dBm");
}

#[test]
fn a_stuck_and_a_dead_tile_lower_the_power_without_a_crash() {
    let world = world();
    let healthy = run_method(&world, Method::Heuristic, None, &config(&world, 8));
    let faults: Vec<(usize, ServoFault)> = (0..world.tile_count())
        .step_by(3)
        .map(|t| (t, if t % 2 == 0 { ServoFault::Stuck } else { ServoFault::Dead }))
        .collect();
    let broken = RunConfig { faults, ..config(&world, 8) };
    let broken = run_method(&world, Method::Heuristic, None, &broken);
    assert_eq!(broken.violations.angle, 0);
    let (h, b) = (healthy.mean_std_dbm().0, broken.mean_std_dbm().0);
    assert!(b < h - 0.5, "faulty {b:.2} dBm vs healthy {h:.2} dBm");
}

#[test]
fn the_allocation_references_aim_like_the_heuristic_and_allocate_better() {
    let world = world();
    let noisy = RunConfig { loc_sigma_m: 0.5, ..config(&world, 4) };
    let heuristic = run_method(&world, Method::Heuristic, None, &noisy);
    let h = heuristic.mean_std_dbm().0;
    for method in [Method::OracleAllocation, Method::ModelAllocation] {
        let r = run_method(&world, method, None, &noisy);
        let mut same_allocation = 0;
        for (h, o) in heuristic.ticks.iter().zip(&r.ticks) {
            assert_eq!(h.users, o.users);
            if h.allocation == o.allocation {
                assert_eq!(h.focal_points, o.focal_points, "{method}, tick {}", h.tick);
                same_allocation += 1;
            }
        }
        assert!(same_allocation > 0 && same_allocation < TICKS, "{method}: {same_allocation}");
        let o = r.mean_std_dbm().0;
        assert!(o > h, "{method} {o:.2} dBm vs heuristic {h:.2} dBm at σ = 0.5 m");
    }
}

#[test]
fn with_exact_fixes_the_model_allocation_is_the_oracle_allocation() {
    let world = world();
    let cfg = config(&world, 6);
    let truth = run_method(&world, Method::OracleAllocation, None, &cfg);
    let model = run_method(&world, Method::ModelAllocation, None, &cfg);
    assert_eq!(truth.ticks, model.ticks);
    let heuristic = run_method(&world, Method::Heuristic, None, &cfg);
    assert_ne!(truth.ticks, heuristic.ticks);
}
