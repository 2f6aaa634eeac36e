//! The `no-allocator` baseline through the command line: `train` writes a complete run
//! without a flash image (with the slot-map warm start's chosen map), `eval --run` runs its trained central actor in the evaluation
//! protocol, and `export` refuses with a reason.
//!
//! A smoke-length run cannot show the method learning (at paper scale it ends near the
//! rest pose; a few episodes move its RSSI by ± several dB either way), so the run is
//! checked against what holds for any policy and what only a trained one does: reflectors
//! add power to the walls' (every tick at least the `none` reference's on the same users),
//! and the actor `eval` runs is the trained one (its focal points differ from those of the
//! same network before training, which a lost or zeroed update would leave unchanged).

use std::fs;

use burn::prelude::*;
use tessera_firmware_sim::control_loop::{RestCommander, RunConfig, RunResult, run};
use tessera_firmware_sim::rt::world::mw_to_dbm;
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_firmware_sim::world::AsBuiltRoom;
use tessera_trainer::algos::central_ppo;
use tessera_trainer::cli::{self, Command};
use tessera_trainer::run_dir::{self, TRAINED_MARKER, TrainedPolicy, TrainedRun};
use tessera_trainer::{eval, export, train};

fn parse(argv: &[&str]) -> Command {
    let argv = core::iter::once("tessera-train").chain(argv.iter().copied()).map(String::from);
    cli::parse(argv.collect()).expect("parse").command
}

#[test]
fn no_allocator_trains_evaluates_and_has_no_image() {
    let dir = std::env::temp_dir().join(format!("tessera-no-allocator-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    let out = dir.display().to_string();
    let train = [
        "train",
        "--method=no-allocator",
        "--episodes=4",
        "--num-envs=2",
        "--num-steps=100",
        "--update-epochs=2",
        "--num-minibatches=2",
        "--tile-model=go",
        "--central-frame=relative-sorted",
        "--central-step-m=1.5",
        "--central-expert=slot-map",
        "--imitation-iterations=1",
        "--quiet",
        "--out",
        out.as_str(),
    ];
    let Command::Train(args) = parse(&train) else { unreachable!() };
    train::train(&args).expect("train");
    for file in ["args.toml", "metrics.csv", "curve.png", TRAINED_MARKER, "checkpoint"] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
    assert!(!dir.join("policy.tsrf").exists(), "no-allocator has no device image");
    // The warm start's slot map: four segments, both users served, its trial score.
    let slot: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("slot_map.json")).unwrap()).unwrap();
    let map: Vec<u64> =
        slot["map"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(map.len(), 4);
    assert!(map.contains(&0) && map.contains(&1), "{map:?}");
    let trial_dbm = slot["mean_rssi_dbm"].as_f64().unwrap();
    assert!(trial_dbm.is_finite() && trial_dbm < 0.0, "{trial_dbm}");
    let rows = fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().count();
    assert_eq!(rows, 1 + 2, "header + one row per iteration (4 episodes / 2 per iteration)");

    let Command::Eval(eval) =
        parse(&["eval", "--run", out.as_str(), "--compare=", "--seeds=0", "--tile-model=go"])
    else {
        unreachable!()
    };
    let summaries = eval::eval(&eval).expect("eval");
    let summary = &summaries[0];
    assert_eq!(summary.method, "no-allocator");
    assert_eq!(summary.angle_violations, 0);
    assert_eq!(summary.focal_violations, 0);

    // The same evaluation in process, next to the untrained network and the walls alone.
    let device = Device::flex().autodiff();
    let trained = run_dir::load_run(&dir, &device).expect("load the run");
    let world =
        World::new(&trained.scenario, TracerOptions::with_tile_model(TileModel::GeometricOptics))
            .expect("world");
    let ideal = AsBuiltRoom::ideal(&trained.scenario);
    let at = eval::EvalRoom { world: &world, room: &ideal, loc_sigma: None };
    let evaluate = |r: &TrainedRun| -> RunResult {
        eval::eval_trained(r, &at, &[0]).expect("eval").remove(0).0
    };
    let ours = evaluate(&trained);
    assert_eq!(summary.mean_rssi_dbm, ours.mean_std_dbm().0);
    // The network training started from (burn's RNG is process-wide, and this binary's one
    // test is all that draws from it, so the same seed gives the same initialisation).
    let a = &trained.args;
    let start = central_ppo::learner(
        &trained.scenario,
        &a.central,
        a.critic_hidden,
        a.init_log_std,
        &device,
        a.ppo.seed,
    );
    let untrained = TrainedRun {
        args: a.clone(),
        scenario: trained.scenario.clone(),
        policy: TrainedPolicy::Central { learner: Box::new(start) },
    };
    let focal =
        |r: &RunResult| -> Vec<_> { r.ticks.iter().map(|t| t.focal_points.clone()).collect() };
    assert!(
        focal(&ours) != focal(&evaluate(&untrained)),
        "the evaluated actor moves the focal points exactly as the untrained one does: \
         training left it unchanged, or eval did not load the checkpoint"
    );
    let mut no_reflectors = RestCommander::NONE;
    let walls = run(&world, &mut no_reflectors, &RunConfig::evaluation(&world, 0)).expect("none");
    assert_eq!(ours.ticks.len(), walls.ticks.len());
    let mut above = 0;
    for (t, w) in ours.ticks.iter().zip(&walls.ticks) {
        assert_eq!(t.users, w.users, "tick {}: the same seed moves the same users", t.tick);
        // The tiles add to the wall paths they leave open (they may shadow others).
        for (k, (p, u)) in t.rssi_dbm.iter().zip(&t.users).enumerate() {
            let floor = mw_to_dbm(world.link(u).expect("link").wall_power_mw());
            assert!(*p >= floor, "tick {} user {k}: {p} dBm below the walls' {floor} dBm", t.tick);
            above += usize::from(*p > floor + 1.0);
        }
    }
    assert!(above > 0, "the tiles sent nothing on any tick");

    let Command::Export(export) = parse(&["export", "--run", out.as_str()]) else { unreachable!() };
    let err = export::export(&export).expect_err("no image for a central actor").to_string();
    assert!(err.contains("no flash image"), "{err}");
    let _ = fs::remove_dir_all(&dir);
}
