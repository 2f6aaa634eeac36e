//! Device parity of an exported policy (issue 5 item 6).
//!
//! A policy is briefly trained with `tessera-train train` (GO tracer, a few iterations),
//! exported through the real path (`TrainedRun::image` → `write_image`), parsed with
//! `Image::new_checked` and then:
//!
//! 1. the controller's kernels on the image (`allocator_forward`, `policy_mean`) equal the
//!    trainer's burn forward to 1e-5 on many random states;
//! 2. the deployed controller (`DeviceCommander` booted from the image, in
//!    `control_loop::run`) reproduces the trainer's `eval` of the burn networks: the same
//!    allocation on every tick, focal points within 1e-4 m and the mean RSSI within 0.01 dB.
//!    Why not bit-equal: the two forward passes round differently (≈ 5e-7 relative), which
//!    moves focal points by ≈ 1e-6 m over 300 ticks. Measured caveat: with a policy trained
//!    briefly at a 15× learning rate the focal dynamics amplified that to 2 mm by tick 190
//!    and a Q near-tie (1e-5 apart at −90) flipped one allocation — rounding, not a
//!    contract break; this test therefore trains at the default rates, where the
//!    gap stays at 1e-6 m.

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tessera_controller::{Controller, Scratch, allocator_forward, policy_mean};
use tessera_firmware_sim::control_loop::{DeviceCommander, RunConfig, run};
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_firmware_sim::world::AsBuiltRoom;
use tessera_shared::geometry::Vec3;
use tessera_shared::image::{Image, Quantization};
use tessera_shared::obs::{GlobalState, low_level_observation};
use tessera_trainer::algos::allocator_q::{allocation_tensor, enumerate_allocations};
use tessera_trainer::args::ExportArgs;
use tessera_trainer::cli;
use tessera_trainer::envs::reflector::segments;
use tessera_trainer::nets::tensor_to_vec;
use tessera_trainer::run_dir::{self, TrainedRun};
use tessera_trainer::{eval, export, train};

fn trained_run(dir: &std::path::Path) -> TrainedRun {
    trained_run_with(dir, &["--episodes", "8"])
}

/// [`trained_run`] with other or further training flags.
fn trained_run_with(dir: &std::path::Path, extra: &[&str]) -> TrainedRun {
    let argv: Vec<String> = [
        "tessera-train",
        "train",
        "--num-envs",
        "2",
        "--num-steps",
        "100",
        "--update-epochs",
        "2",
        "--num-minibatches",
        "2",
        "--tile-model",
        "go",
        "--quiet",
    ]
    .iter()
    .chain(extra)
    .chain(&["--out"])
    .map(|s| s.to_string())
    .chain([dir.display().to_string()])
    .collect();
    let cli::Command::Train(args) = cli::parse(argv).expect("parse").command else {
        unreachable!()
    };
    train::train(&args).expect("train");
    run_dir::load_run(dir, &Device::flex().autodiff()).expect("load")
}

#[test]
fn exported_policy_matches_the_controller_forward_and_closed_loop() {
    let dir = std::env::temp_dir().join(format!("tessera-parity-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let trained = trained_run(&dir);
    let scenario = trained.scenario.clone();
    let bytes: &'static [u8] =
        Box::leak(trained.image(Quantization::F32).expect("export").into_boxed_slice());
    let image = Image::new_checked(bytes, &scenario).expect("the image parses and matches");

    // 1. Forward passes on random states.
    let device = Device::flex();
    let (allocator, learner) = trained.hierarchical().expect("a hierarchical method");
    let alloc = allocator.expect("allocator method").net.valid();
    let actors: Vec<_> = learner.actors.iter().map(|a| a.valid()).collect();
    let segs = segments(&scenario);
    let centroids: Vec<Vec3> = segs.iter().map(|s| s.centroid).collect();
    let (k_n, l_n) = (scenario.user_count(), segs.len());
    let all = enumerate_allocations(k_n, l_n).expect("2^4 allocations");
    let mut rng = StdRng::seed_from_u64(7);
    let mut scratch = Scratch::new();
    let mut worst = 0.0f32;
    let mut close = |a: f32, b: f32| {
        let e = (a - b).abs() / b.abs().max(1.0);
        worst = worst.max(e);
        assert!(e <= 1e-5, "{a} vs {b}");
    };
    for _ in 0..64 {
        let mut p = || {
            Vec3::new(
                rng.random_range(-6.0..6.0),
                rng.random_range(-8.0..8.0),
                rng.random_range(0.0..3.0),
            )
        };
        let users: Vec<Vec3> = (0..k_n).map(|_| p()).collect();
        let focal: Vec<Vec3> = (0..l_n).map(|_| p()).collect();
        let state = GlobalState::encode(&scenario.normalization, &users, &centroids, &focal);
        let dev = allocator_forward(&image.allocator(), &state, &mut scratch);
        let flat: Vec<f32> = state.rows().iter().flatten().copied().collect();
        let x = Tensor::<3>::from_data(TensorData::new(flat, [1, k_n + l_n, 8]), &device);
        let heads = alloc.forward(x, k_n);
        let logits = tensor_to_vec(heads.proposal_logits.clone());
        let pairs = tensor_to_vec(heads.pair_scores.clone());
        for l in 0..l_n {
            for k in 0..k_n {
                close(dev.logits[l][k], logits[l * k_n + k]);
                close(dev.pair_scores[l][k], pairs[l * k_n + k]);
            }
        }
        close(dev.value, tensor_to_vec(heads.state_value.clone())[0]);
        let q =
            tensor_to_vec(heads.q_values(allocation_tensor(core::slice::from_ref(&all), &device)));
        for (b, qb) in all.iter().zip(&q) {
            close(dev.q_value(b), *qb);
        }
        for (l, actor) in actors.iter().enumerate() {
            let obs = low_level_observation(
                &scenario.normalization,
                &users[l % k_n],
                &centroids[l],
                &focal[l],
                scenario.control.max_focal_step_m,
            );
            let mu_dev = policy_mean(&image.policy(l).expect("policy"), &obs, &mut scratch);
            let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [1, 9]), &device);
            let mu = tensor_to_vec(actor.mean(x));
            for (a, b) in mu_dev.iter().zip(&mu) {
                close(*a, *b);
            }
        }
    }
    eprintln!("largest relative forward difference: {worst:e}");

    // 2. Closed loop: the deployed controller against the trainer's evaluation.
    let world = World::new(&scenario, TracerOptions::with_tile_model(TileModel::GeometricOptics))
        .expect("world");
    let seeds = [0, 1];
    let ideal = AsBuiltRoom::ideal(&scenario);
    let at = eval::EvalRoom { world: &world, room: &ideal, loc_sigma: None };
    let trainer_runs = eval::eval_trained(&trained, &at, &seeds).expect("eval");
    for (&seed, (ours, _)) in seeds.iter().zip(&trainer_runs) {
        let (controller, _) = Controller::boot(bytes, &scenario, None);
        let mut device_commander = DeviceCommander::new("policy", controller);
        let theirs =
            run(&world, &mut device_commander, &RunConfig::evaluation(&world, seed)).expect("run");
        let mut focal_gap = 0.0f32;
        for (a, b) in ours.ticks.iter().zip(&theirs.ticks) {
            for (fa, fb) in a.focal_points.iter().zip(&b.focal_points) {
                focal_gap = focal_gap.max((fa - fb).norm());
            }
            if a.allocation != b.allocation {
                // Diagnose: the device's scores of both allocations on the device's state.
                let t = a.tick as usize;
                let prev = &theirs.ticks[t - 1];
                let state = GlobalState::encode(
                    &scenario.normalization,
                    &a.users,
                    &centroids,
                    &prev.focal_points,
                );
                let dev = allocator_forward(&image.allocator(), &state, &mut scratch);
                eprintln!(
                    "tick {t}: focal gap so far {focal_gap:e} m; Q(ours) {} Q(device) {}",
                    dev.q_value(&a.allocation),
                    dev.q_value(&b.allocation)
                );
            }
            assert_eq!(a.allocation, b.allocation, "allocation at tick {}", a.tick);
        }
        eprintln!("seed {seed}: largest focal-point gap {focal_gap:e} m");
        assert!(focal_gap < 1e-4, "focal points drifted apart by {focal_gap} m");
        let (m_ours, _) = ours.mean_std_dbm();
        let (m_dev, _) = theirs.mean_std_dbm();
        eprintln!("seed {seed}: trainer eval {m_ours:.4} dBm, deployed controller {m_dev:.4} dBm");
        assert!((m_ours - m_dev).abs() < 0.01, "seed {seed}: {m_ours} vs {m_dev}");
        assert_eq!(theirs.violations.angle + theirs.violations.focal, 0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The whole chain a user runs (issue 13 item 5): a policy trained with `train`, written
/// by `export`, deployed into the simulated NOR flash (saved as a file), booted from that
/// file by the session code `tessera-sim run --flash` uses, and run as the `policy`
/// method: it reproduces the trainer's own evaluation of the run — the same allocation
/// every tick, focal points within 1e-4 m (measured ≈ 1e-6, as above), the same RSSI to
/// 0.01 dB.
#[test]
fn train_export_deploy_boot_from_flash_and_run_reproduce_the_trainers_evaluation() {
    use tessera_firmware_sim::control_loop::{Method, commander_for};
    use tessera_firmware_sim::session::{PolicySource, boot_policy};
    let dir = std::env::temp_dir().join(format!("tessera-chain-{}", std::process::id()));
    let trained = trained_run(&dir);
    let scenario = trained.scenario.clone();
    let image = dir.join("exported.tsrf");
    let export = ExportArgs {
        run: dir.clone(),
        out: Some(image.clone()),
        int8: false,
        signing: Default::default(),
    };
    assert_eq!(export::export(&export).expect("export"), image);
    // Deploy into a fresh flash file, then boot from the file as `run --flash` does.
    let device = dir.join("device");
    std::fs::create_dir_all(&device).unwrap();
    boot_policy(&PolicySource::Image(image.clone()), &scenario, None, &device).expect("deploy");
    let flash = device.join("flash.bin");
    let boot = boot_policy(&PolicySource::Flash(flash.clone()), &scenario, None, &dir)
        .expect("boot from the flash file");
    assert_eq!(boot.image, Some(&std::fs::read(&image).unwrap()[..]), "the booted slot");
    let world = World::new(&scenario, TracerOptions::with_tile_model(TileModel::GeometricOptics))
        .expect("world");
    let seeds = [0, 2];
    let ideal = AsBuiltRoom::ideal(&scenario);
    let at = eval::EvalRoom { world: &world, room: &ideal, loc_sigma: None };
    let trainer_runs = eval::eval_trained(&trained, &at, &seeds).expect("eval");
    for (&seed, (ours, _)) in seeds.iter().zip(&trainer_runs) {
        let (mut policy, outcome) = commander_for(Method::Policy, &scenario, boot.image, None);
        assert!(
            matches!(outcome, Some(tessera_controller::BootOutcome::Policy { .. })),
            "{outcome:?}"
        );
        let cfg = RunConfig::evaluation(&world, seed);
        let theirs = run(&world, policy.as_mut(), &cfg).expect("run");
        assert_eq!(ours.ticks.len(), theirs.ticks.len());
        for (a, b) in ours.ticks.iter().zip(&theirs.ticks) {
            assert_eq!(a.allocation, b.allocation, "seed {seed}, tick {}", a.tick);
            for (fa, fb) in a.focal_points.iter().zip(&b.focal_points) {
                assert!((fa - fb).norm() < 1e-4, "seed {seed}, tick {}: {fa} vs {fb}", a.tick);
            }
        }
        let (m_ours, m_dev) = (ours.mean_std_dbm().0, theirs.mean_std_dbm().0);
        assert!((m_ours - m_dev).abs() < 0.01, "seed {seed}: {m_ours} vs {m_dev}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A policy trained to track noisy fixes (`--track-fixes true --loc-sigma 0.5`) learned
/// with the tracking gain of σ = 0.5 m; on a σ = 0 scenario the device would run gain 1.
/// Its exported image is refused there — at deploy and at boot — naming σ, and boots on
/// the scenario it was trained for.
#[test]
fn a_fix_tracking_image_is_refused_on_a_scenario_without_localization_error() {
    use tessera_controller::BootOutcome;
    use tessera_firmware_sim::session::{PolicySource, boot_policy};
    use tessera_shared::image::{ControlSetting, ImageError};
    use tessera_shared::{Preset, Scenario};
    let dir = std::env::temp_dir().join(format!("tessera-tracked-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let trained =
        trained_run_with(&dir, &["--episodes", "2", "--track-fixes", "true", "--loc-sigma", "0.5"]);
    assert_eq!(trained.scenario.localization.sigma_m, 0.5);
    let image = dir.join("tracked.tsrf");
    let export = ExportArgs {
        run: dir.clone(),
        out: Some(image.clone()),
        int8: true,
        signing: Default::default(),
    };
    export::export(&export).expect("export");
    let untracked = Scenario::preset(Preset::Conference2Ue);
    assert_eq!(untracked.localization.sigma_m, 0.0);
    let device = dir.join("device");
    std::fs::create_dir_all(&device).unwrap();
    let refused = boot_policy(&PolicySource::Image(image.clone()), &untracked, None, &device)
        .map(|_| ())
        .expect_err("deploying a σ = 0.5 image for a σ = 0 scenario");
    let why = format!("{refused:#}");
    assert!(why.contains("localization σ") && why.contains("0.5 m"), "{why}");
    assert!(!device.join("flash.bin").exists(), "nothing was written");
    let bytes: &'static [u8] = Box::leak(std::fs::read(&image).unwrap().into_boxed_slice());
    let (_, outcome) = Controller::boot(bytes, &untracked, None);
    assert_eq!(
        outcome,
        BootOutcome::Fallback(ImageError::ControlMismatch {
            setting: ControlSetting::LocalizationSigma,
            image: 0.5f32.to_bits(),
            scenario: 0.0f32.to_bits(),
        })
    );
    let (_, outcome) = Controller::boot(bytes, &trained.scenario, None);
    assert!(matches!(outcome, BootOutcome::Policy { .. }), "{outcome:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `eval --decompose` swaps the heuristic's halves into a trained commander; with both
/// swapped (greedy allocation, focal points on the users) it must be the heuristic — the
/// controller's fallback — tick for tick. With only the allocation swapped it keeps the
/// learned focal points, so it differs.
#[test]
fn the_decomposition_hybrids_are_exact_halves_of_the_heuristic() {
    use tessera_firmware_sim::control_loop::{Method, commander_for};
    use tessera_trainer::commander::LowLevel;
    let dir = std::env::temp_dir().join(format!("tessera-decompose-{}", std::process::id()));
    let trained = trained_run(&dir);
    let scenario = trained.scenario.clone();
    let world = World::new(&scenario, TracerOptions::with_tile_model(TileModel::GeometricOptics))
        .expect("world");
    let cfg = RunConfig::evaluation(&world, 3);
    let hybrid = |greedy, low| {
        let c = trained.hierarchical_commander(3).expect("allocator run");
        let mut c = c.hybrid("hybrid", greedy, low);
        run(&world, &mut c, &cfg).expect("run")
    };
    let (mut heuristic, _) = commander_for(Method::Heuristic, &scenario, None, None);
    let reference = run(&world, heuristic.as_mut(), &cfg).expect("run");
    let both = hybrid(true, LowLevel::OnUser);
    for (a, b) in both.ticks.iter().zip(&reference.ticks) {
        assert_eq!(a.allocation, b.allocation, "tick {}", a.tick);
        assert_eq!(a.focal_points, b.focal_points, "tick {}", a.tick);
    }
    assert_eq!(both.mean_std_dbm(), reference.mean_std_dbm());
    let allocation_only = hybrid(true, LowLevel::Learned);
    assert!(
        allocation_only
            .ticks
            .iter()
            .zip(&reference.ticks)
            .all(|(a, b)| a.allocation == b.allocation)
    );
    assert_ne!(allocation_only.mean_std_dbm(), reference.mean_std_dbm());
    let _ = std::fs::remove_dir_all(&dir);
}
