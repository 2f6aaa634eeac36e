//! The simulator's main commands through the `tessera-sim` binary: deploy, boot and
//! run, reproducible summaries, and one-line errors with a non-zero exit.

mod common;

use common::{ok, tessera_sim};

use std::path::{Path, PathBuf};

use tessera_shared::image::{ImageOptions, NetworkWeights, write_image};
use tessera_shared::{Preset, Scenario};

/// The error line of a command that must fail.
fn fails(args: &[&str]) -> String {
    let out = tessera_sim(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: not one line: {err}");
    err
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("sim-cli", name)
}

fn write_policy(dir: &Path, preset: Preset, seed: u64) -> PathBuf {
    let s = Scenario::preset(preset);
    let bytes =
        write_image(&s, &NetworkWeights::random(s.segment_count(), seed), &ImageOptions::default())
            .unwrap();
    let path = dir.join(format!("{}-{seed}.tsrf", preset.name()));
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn deploy_then_run_boots_the_new_slot_and_reports_it() {
    let d = scratch("deploy");
    let flash = d.join("flash.bin");
    let flash_s = flash.to_str().unwrap();
    for seed in [1, 2] {
        let image = write_policy(&d, Preset::Conference2Ue, seed);
        let text = ok(&["deploy", "--image", image.to_str().unwrap(), "--flash", flash_s]);
        assert!(text.contains(&format!("into slot {}", seed - 1)), "{text}");
    }
    let out = d.join("out");
    let line = ok(&[
        "run",
        "--method",
        "policy",
        "--flash",
        flash_s,
        "--steps",
        "12",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let summary: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(summary["method"], "policy");
    assert_eq!(summary["boot_slot"], 1);
    assert_eq!(summary["angle_violations"], 0);
    assert_eq!(summary["focal_violations"], 0);
    for f in ["policy_ticks.csv", "policy_summary.json", "policy_rssi.png", "policy_radiomap.png"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // A power cut during a third deploy leaves slot 1 booting.
    let image = write_policy(&d, Preset::Conference2Ue, 3);
    let text = ok(&[
        "deploy",
        "--image",
        image.to_str().unwrap(),
        "--flash",
        flash_s,
        "--cut-after-bytes",
        "5000",
    ]);
    assert!(text.contains("power cut") && text.contains("boot: slot 1"), "{text}");
}

#[test]
fn heuristic_summary_is_reproducible_bit_for_bit() {
    let d = scratch("repro");
    let run = |dir: &str| {
        let out = d.join(dir);
        ok(&[
            "run",
            "--method",
            "heuristic",
            "--seed",
            "7",
            "--steps",
            "40",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
    };
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a, b);
    let csv = |dir: &str| std::fs::read(d.join(dir).join("heuristic_ticks.csv")).unwrap();
    assert_eq!(csv("a"), csv("b"));
}

#[test]
fn bad_input_is_one_line_and_a_non_zero_exit() {
    let d = scratch("errors");
    let out = d.join("out");
    let out_s = out.to_str().unwrap();
    let missing = fails(&["run", "--flash", "/nonexistent/flash.bin", "--out", out_s]);
    assert!(missing.contains("/nonexistent/flash.bin"), "{missing}");

    let short = d.join("short.bin");
    std::fs::write(&short, [0xFFu8; 1000]).unwrap();
    let e = fails(&["run", "--flash", short.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("short.bin") && e.contains("1000 bytes"), "{e}");

    // A flash of the right size with garbage in both slots: no valid policy.
    let junk = d.join("junk.bin");
    std::fs::write(
        &junk,
        vec![0x5Au8; tessera_firmware_sim::flash::FlashLayout::default().flash_size()],
    )
    .unwrap();
    let e = fails(&["run", "--flash", junk.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("no valid policy image") && e.contains("slot 0"), "{e}");

    let other = write_policy(&d, Preset::Conference4Ue, 5);
    let e = fails(&["run", "--image", other.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("trained for scenario"), "{e}");
    let e = fails(&[
        "deploy",
        "--image",
        other.to_str().unwrap(),
        "--flash",
        d.join("f.bin").to_str().unwrap(),
    ]);
    assert!(e.contains("trained for scenario"), "{e}");

    let e = String::from_utf8(tessera_sim(&["run", "--method", "greedy"]).stderr).unwrap();
    assert!(e.contains("greedy") && e.contains("heuristic"), "{e}");

    let toml = d.join("room.toml");
    let text =
        Scenario::preset(Preset::Conference2Ue).to_toml().replacen("rows = 7", "rows = 0", 1);
    std::fs::write(&toml, text).unwrap();
    let e =
        fails(&["run", "--method", "static", "--scenario", toml.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("arrays[0].rows: must be within 1 to 255"), "{e}");
}
