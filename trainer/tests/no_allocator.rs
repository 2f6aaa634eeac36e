//! The `no-allocator` baseline through the command line: `train` writes a complete run
//! without a flash image, `eval --run` runs its central actor in the evaluation protocol,
//! and `export` refuses with a reason.

use std::fs;

use tessera_trainer::cli::{self, Command, TRAINED_MARKER};

fn run(argv: &[&str]) -> Command {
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
        "--quiet",
        "--out",
        out.as_str(),
    ];
    let Command::Train(args) = run(&train) else { unreachable!() };
    cli::train(&args).expect("train");
    for file in ["args.toml", "metrics.csv", "curve.png", TRAINED_MARKER, "checkpoint"] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
    assert!(!dir.join("policy.tsrf").exists(), "no-allocator has no device image");
    let rows = fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().count();
    assert_eq!(rows, 1 + 2, "header + one row per iteration (4 episodes / 2 per iteration)");

    let Command::Eval(eval) =
        run(&["eval", "--run", out.as_str(), "--compare=", "--seeds=0", "--tile-model=go"])
    else {
        unreachable!()
    };
    let json = cli::eval(&eval).expect("eval");
    let summary = &json[0];
    assert_eq!(summary["method"], "no-allocator");
    let rssi = summary["mean_rssi_dbm"].as_f64().unwrap();
    assert!((-160.0..-30.0).contains(&rssi), "{rssi} dBm");
    assert_eq!(summary["angle_violations"], 0);
    assert_eq!(summary["focal_violations"], 0);

    let Command::Export(export) = run(&["export", "--run", out.as_str()]) else { unreachable!() };
    let err = cli::export(&export).expect_err("no image for a central actor").to_string();
    assert!(err.contains("no flash image"), "{err}");
    let _ = fs::remove_dir_all(&dir);
}
