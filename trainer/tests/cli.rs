//! The `tessera-train` binary's command line: help and usage errors.

use std::process::Command;

mod common;
use common::TINY_TRAIN;

fn tessera_train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tessera-train")).args(args).output().unwrap()
}

#[test]
fn help_prints_usage_on_stdout_and_succeeds() {
    for args in [&["--help"][..], &["train", "--help"], &["sweep", "--help"]] {
        let out = tessera_train(args);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stdout}");
        assert!(stdout.contains("Usage: tessera-train"), "{args:?}: {stdout}");
        assert!(!stdout.contains("Error"), "{args:?}: {stdout}");
        assert!(out.stderr.is_empty(), "{args:?}");
    }
}

#[test]
fn a_bad_flag_is_a_usage_error() {
    let out = tessera_train(&["train", "--episodes", "many"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("invalid value 'many'"), "{stderr}");
    assert!(!stderr.contains("Stack backtrace"), "{stderr}");
}

#[test]
fn a_missing_config_file_names_the_file() {
    let out = tessera_train(&["train", "--config", "/nonexistent/run.toml"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot read /nonexistent/run.toml"), "{stderr}");
}

/// A bad scenario file is one line naming the file, the line and the key — the same
/// message as `tessera-sim` gives — never a Debug dump of the error value.
#[test]
fn a_bad_scenario_file_is_one_readable_line() {
    let dir =
        std::env::temp_dir().join(format!("tessera-train-bad-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("room.toml");
    std::fs::write(&file, "name = \"room\"\n[control]\nmax_focal_step_m = \"far\"\n").unwrap();
    let out = tessera_train(&["train", "--scenario", file.to_str().unwrap(), "--quiet"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("room.toml"), "{stderr}");
    assert!(!stderr.contains("Toml {") && !stderr.contains("Parse("), "a Debug dump: {stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Reads a file holding one number of seconds.
fn seconds(path: &std::path::Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap();
    text.trim().parse().unwrap_or_else(|_| panic!("{}: {text:?}", path.display()))
}

/// Runs `tessera-train` and returns its output and the seconds it took seen from here: an
/// upper bound of any time the process measures on the same monotonic clock, on any
/// machine at any load.
fn timed(args: &[&str]) -> (std::process::Output, f64) {
    let start = std::time::Instant::now();
    let out = tessera_train(args);
    (out, start.elapsed().as_secs_f64())
}

/// The training seconds a killed first attempt would have left in its checkpoint: an
/// hour, with more digits than one decimal keeps.
const KILLED_ATTEMPT_S: f64 = 3_600.123_456_789;

#[test]
fn a_resumed_run_counts_the_training_time_of_every_attempt() {
    // Every assertion compares recorded seconds with each other or with bounds measured
    // around the processes, never with how long training takes, so a fast idle machine
    // and a slow loaded one pass alike.
    let out = std::env::temp_dir().join(format!("tessera-cli-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let out_s = out.display().to_string();
    let tiny = [&TINY_TRAIN[..], &["--checkpoint-every=1"]].concat();
    // First attempt: two one-episode iterations, a checkpoint after each.
    let (first, first_outside_s) =
        timed(&[&["train", "--episodes=2", "--out", &out_s][..], &tiny[..]].concat());
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let first_s = seconds(&out.join("wall_time_s.txt"));
    let at_checkpoint_s = seconds(&out.join("checkpoint/train_s.txt"));
    assert!(
        0.0 <= at_checkpoint_s && at_checkpoint_s <= first_s && first_s <= first_outside_s,
        "checkpoint {at_checkpoint_s} s, total {first_s} s, process {first_outside_s} s"
    );

    // Pretend the first attempt had trained for an hour before it was killed: the resumed
    // run must start its count from exactly what the checkpoint holds.
    std::fs::write(out.join("checkpoint/train_s.txt"), format!("{KILLED_ATTEMPT_S}\n")).unwrap();
    let config = out.join("args.toml").display().to_string();
    let (resumed, resumed_outside_s) = timed(
        &[&["train", "--config", &config, "--resume", "--episodes=3"][..], &tiny[..]].concat(),
    );
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let checkpoint_s = seconds(&out.join("checkpoint/train_s.txt"));
    let total_s = seconds(&out.join("wall_time_s.txt"));
    // earlier attempts ≤ the new checkpoint ≤ the total ≤ earlier + this process's life.
    assert!(
        KILLED_ATTEMPT_S <= checkpoint_s
            && checkpoint_s <= total_s
            && total_s <= KILLED_ATTEMPT_S + resumed_outside_s,
        "earlier {KILLED_ATTEMPT_S} s, checkpoint {checkpoint_s} s, total {total_s} s, \
         resumed process {resumed_outside_s} s"
    );
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 1 + 3, "{metrics}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_random_run_has_no_image_and_export_says_why() {
    // `random` learned no allocator: an image would carry an untrained one, so the device
    // would not run what training did. `train` writes none, `export` refuses by name.
    let out = std::env::temp_dir().join(format!("tessera-cli-random-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let out_s = out.display().to_string();
    let train = tessera_train(
        &[&["train", "--method=random", "--episodes=1", "--out", &out_s][..], &TINY_TRAIN].concat(),
    );
    assert!(train.status.success(), "{}", String::from_utf8_lossy(&train.stderr));
    assert!(out.join("checkpoint").is_dir(), "the run is complete");
    assert!(!out.join("policy.tsrf").exists(), "a random run wrote a device image");
    let export = tessera_train(&["export", "--run", &out_s]);
    assert!(!export.status.success(), "export of a random run succeeded");
    let err = String::from_utf8_lossy(&export.stderr);
    assert!(err.contains("`random` has no flash image"), "{err}");
    assert!(!out.join("policy.tsrf").exists(), "the refused export left a file");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bench_json_splits_an_iteration_and_counts_the_update_from_the_layer_shapes() {
    let out = tessera_train(&[
        "bench",
        "--json",
        "--tile-model",
        "go",
        "--steps",
        "2",
        "--iterations",
        "1",
        "--num-envs",
        "2",
        "--num-steps",
        "100",
        "--update-epochs",
        "2",
        "--num-minibatches",
        "2",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_str(&stdout).expect("bench --json is JSON");
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {stdout}"));
    assert_eq!((f("batch"), f("iterations"), f("paper_run_iterations")), (200.0, 1.0, 1600.0));
    assert!(f("rollout_s") > 0.0 && f("update_s") > 0.0);
    assert!((f("iteration_s") - f("rollout_s") - f("update_s")).abs() < 1e-9);
    assert!((f("paper_run_s") - 1600.0 * f("iteration_s")).abs() < 1e-6 * f("paper_run_s"));
    // Four 9 → 256 → 256 → 3 actors (68,608 forward + 134,912 backward multiply-adds per
    // sample) and the entity critic of 2 users + 4 segments (237,568 + 472,064), 2 epochs
    // × 2 minibatches of 100 samples, 2 FLOP per multiply-add.
    let macs = 4 * (68_608 + 134_912) + 237_568 + 472_064;
    assert_eq!(f("update_gflop"), (2 * macs * 4 * 100) as f64 / 1e9);
    assert!(
        (f("update_gflops") - f("update_gflop") / f("update_s")).abs() < 1e-6 * f("update_gflops")
    );
    let fraction = f("update_gflops") / f("gemm_gflops");
    assert!((f("update_fraction_of_gemm") - fraction).abs() < 1e-9);
    assert!(f("gemm_gflops") > 0.0 && f("gemm_gflops_one_core") > 0.0);
    // The update's arithmetic at the rate of its own largest product, and the iteration.
    let at_rate = f("update_gflop") / f("gemm_gflops_update_shape");
    assert!((f("update_at_gemm_rate_s") - at_rate).abs() < 1e-9 * at_rate);
    let iteration = f("rollout_s") + f("update_at_gemm_rate_s");
    assert!((f("iteration_at_gemm_rate_s") - iteration).abs() < 1e-9);
    // The critic's step timed both ways, and the fused one's rate from its arithmetic
    // (237,568 + 472,064 multiply-adds per sample, minibatches of 100).
    assert!(f("critic_step_burn_s") > 0.0 && f("critic_step_fused_s") > 0.0);
    let critic_gflop = (2 * (237_568 + 472_064) * 100) as f64 / 1e9;
    let rate = critic_gflop / f("critic_step_fused_s");
    assert!((f("critic_step_fused_gflops") - rate).abs() < 1e-9 * rate);
}
