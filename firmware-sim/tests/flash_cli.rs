//! Flash safety and signed, anti-rollback deploys through the `tessera-sim` binary:
//! layout flags bounded and recorded in the flash, a unique temporary file per save,
//! `keygen`, and a device provisioned with `--public-key` that refuses unsigned, wrongly
//! signed, tampered, rolled-back and old-format images, the old slot still booting.

mod common;

use common::{ok, tessera_sim};

use std::path::{Path, PathBuf};
use std::process::Output;

use tessera_firmware_sim::flash::FlashLayout;
use tessera_firmware_sim::keys::{read_signing_key, write_key_pair};
use tessera_shared::image::{ImageOptions, NetworkWeights, SigningKey, write_image};
use tessera_shared::{Preset, Scenario};

/// The error line of a command that must fail with exit code 1 (an error, not a panic).
fn fails(args: &[&str]) -> String {
    let out = tessera_sim(args);
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: not one line: {err}");
    err
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("flash-cli", name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A conference-2ue image of seeded random weights, signed by `key` when given.
fn write_policy(
    dir: &Path,
    name: &str,
    seed: u64,
    key: Option<&SigningKey>,
    security_counter: u32,
) -> PathBuf {
    let sc = Scenario::preset(Preset::Conference2Ue);
    let options = ImageOptions { signing_key: key, security_counter, ..ImageOptions::default() };
    let bytes =
        write_image(&sc, &NetworkWeights::random(sc.segment_count(), seed), &options).unwrap();
    let path = dir.join(format!("{name}.tsrf"));
    std::fs::write(&path, bytes).unwrap();
    path
}

fn deploy(image: &Path, flash: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["deploy", "--image", s(image), "--flash", s(flash)];
    args.extend_from_slice(extra);
    tessera_sim(&args)
}

/// `run --method policy` for 2 ticks, one JSON summary line.
fn run_policy(flash: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["run", "--method", "policy", "--flash", s(flash), "--steps", "2", "--json"];
    args.extend_from_slice(&["--out", s(out)]);
    args.extend_from_slice(extra);
    serde_json::from_str(ok(&args).trim()).unwrap()
}

#[test]
fn absurd_layout_flags_are_one_line_errors_and_nothing_is_written() {
    let d = scratch("layout-flags");
    let image = write_policy(&d, "a", 1, None, 0);
    let flash = d.join("flash.bin");
    for (flags, want) in [
        (["--sector-size", "18446744073709551615"], "--sector-size 18446744073709551615"),
        (["--sector-size", "3000"], "--sector-size 3000"),
        (["--sector-size", "0"], "--sector-size 0"),
        (["--slot-sectors", "100000000"], "--slot-sectors 100000000"),
        (["--slot-sectors", "0"], "--slot-sectors 0"),
    ] {
        let mut args = vec!["deploy", "--image", s(&image), "--flash", s(&flash)];
        args.extend_from_slice(&flags);
        let e = fails(&args);
        assert!(e.contains(want), "{e}");
        assert!(e.contains("256..=65536") || e.contains("1..=8191"), "names the range: {e}");
        assert!(!flash.exists(), "{flags:?} wrote the flash file");
    }
    let help = ok(&["deploy", "--help"]);
    assert!(help.contains("256–65536") && help.contains("64 MiB"), "{help}");
}

#[test]
fn a_deploy_with_another_layout_is_refused_and_run_finds_the_recorded_layout() {
    let d = scratch("layout");
    let flash = d.join("flash.bin");
    let first = write_policy(&d, "first", 1, None, 0);
    let second = write_policy(&d, "second", 2, None, 0);
    assert!(deploy(&first, &flash, &[]).status.success());
    let before = std::fs::read(&flash).unwrap();
    // 2048 B × (2 + 2 × 1025) sectors is exactly the default flash's size.
    let other = FlashLayout::new(2048, 1025).unwrap();
    assert_eq!(other.flash_size(), FlashLayout::default().flash_size());
    let out = deploy(&second, &flash, &["--sector-size", "2048", "--slot-sectors", "1025"]);
    let e = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(
        e.contains(&FlashLayout::default().to_string()) && e.contains(&other.to_string()),
        "{e}"
    );
    assert!(e.contains("nothing written"), "{e}");
    assert_eq!(std::fs::read(&flash).unwrap(), before, "the refused deploy changed the flash");
    assert_eq!(run_policy(&flash, &d.join("out"), &[])["boot_slot"], 0);

    // A flash deployed with non-default layout flags boots with `run`, which has none.
    let odd = d.join("odd.bin");
    let flags = ["--sector-size", "8192", "--slot-sectors", "200"];
    for image in [&first, &second] {
        let out = deploy(image, &odd, &flags);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    assert_eq!(std::fs::metadata(&odd).unwrap().len(), (2 + 400) * 8192);
    assert_eq!(run_policy(&odd, &d.join("out-odd"), &[])["boot_slot"], 1);
    // Deploying to it again needs its own flags; the defaults are refused.
    let e = String::from_utf8(deploy(&first, &odd, &[]).stderr).unwrap();
    assert!(e.contains("8192 B sectors, 200 sectors per slot"), "{e}");
    assert!(e.contains("--sector-size 8192 --slot-sectors 200"), "{e}");
}

#[test]
fn deploy_leaves_an_unrelated_tmp_file_beside_the_flash_alone() {
    let d = scratch("tmp-name");
    let keep = d.join("keep.tmp");
    std::fs::write(&keep, b"notes, not a flash").unwrap();
    let image = write_policy(&d, "a", 1, None, 0);
    for _ in 0..2 {
        assert!(deploy(&image, &d.join("keep.bin"), &[]).status.success());
    }
    assert_eq!(std::fs::read(&keep).unwrap(), b"notes, not a flash");
    let mut names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["a.tsrf", "keep.bin", "keep.tmp"]);
}

#[test]
fn keygen_writes_a_key_pair_and_never_overwrites_one() {
    let d = scratch("keygen");
    let keys = d.join("keys");
    let text = ok(&["keygen", "--out", s(&keys)]);
    assert!(text.contains("signing.key") && text.contains("public.key"), "{text}");
    let secret = std::fs::read_to_string(keys.join("signing.key")).unwrap();
    let public = std::fs::read_to_string(keys.join("public.key")).unwrap();
    for line in [&secret, &public] {
        assert_eq!(line.len(), 65, "{line:?}");
        assert!(line.trim_end().chars().all(|c| c.is_ascii_hexdigit()), "{line:?}");
    }
    let key = read_signing_key(&keys.join("signing.key")).unwrap();
    let hex: String = key.verifying_key().to_bytes().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(public.trim_end(), hex, "public.key is the signing key's public half");
    let e = fails(&["keygen", "--out", s(&keys)]);
    assert!(e.contains("signing.key already exists"), "{e}");
    assert_eq!(std::fs::read_to_string(keys.join("signing.key")).unwrap(), secret);
}

#[test]
fn a_provisioned_deploy_refuses_bad_images_and_the_old_slot_keeps_booting() {
    let d = scratch("signed");
    let keys = d.join("keys");
    let key = SigningKey::from_bytes(&[11; 32]);
    write_key_pair(&keys, &key).unwrap();
    let public = keys.join("public.key");
    let pk = ["--public-key", s(&public)];
    let flash = d.join("flash.bin");

    let v1 = write_policy(&d, "v1", 1, Some(&key), 1);
    let v2 = write_policy(&d, "v2", 2, Some(&key), 2);
    let text = String::from_utf8(deploy(&v1, &flash, &pk).stdout).unwrap();
    assert!(text.contains("into slot 0"), "{text}");
    let text = String::from_utf8(deploy(&v2, &flash, &pk).stdout).unwrap();
    assert!(text.contains("into slot 1") && text.contains("boot: slot 1"), "{text}");
    let good = std::fs::read(&flash).unwrap();

    // Each refusal names its reason and leaves the flash byte for byte as it was.
    let unsigned = write_policy(&d, "unsigned", 3, None, 5);
    let other_key = SigningKey::from_bytes(&[12; 32]);
    let wrong = write_policy(&d, "wrong", 4, Some(&other_key), 5);
    let tampered = d.join("tampered.tsrf");
    let mut bytes = std::fs::read(write_policy(&d, "t", 5, Some(&key), 5)).unwrap();
    bytes[5000] ^= 0x01; // A weight: the digest no longer matches.
    std::fs::write(&tampered, &bytes).unwrap();
    let rolled_back = write_policy(&d, "rollback", 6, Some(&key), 1);
    let old_format = d.join("v2-format.tsrf");
    let mut bytes = std::fs::read(&v2).unwrap();
    bytes[4..6].copy_from_slice(&2u16.to_le_bytes());
    std::fs::write(&old_format, &bytes).unwrap();
    for (image, reason) in [
        (&unsigned, "a signature is required but the image is unsigned"),
        (&wrong, "image signature does not verify"),
        (&tampered, "image digest mismatch"),
        (&rolled_back, "security counter 1 is below the device's anti-rollback floor 2"),
        (&old_format, "format version 2 is older than this build's 4"),
    ] {
        let out = deploy(image, &flash, &pk);
        let e = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(1), "{image:?}: {e}");
        assert!(e.contains(reason) && e.contains(s(image)), "{image:?}: {e}");
        assert_eq!(std::fs::read(&flash).unwrap(), good, "{image:?} changed the flash");
    }
    // A wrongly signed image whose digest was recomputed is caught by the signature.
    let mut bytes = std::fs::read(&v2).unwrap();
    let n = bytes.len();
    bytes[n - 1] ^= 0x01;
    std::fs::write(&tampered, &bytes).unwrap();
    let e = String::from_utf8(deploy(&tampered, &flash, &pk).stderr).unwrap();
    assert!(e.contains("signature does not verify"), "{e}");

    // The device boots the last good image, its signature verified by the controller.
    let summary = run_policy(&flash, &d.join("out"), &pk);
    assert_eq!(summary["boot_slot"], 1);
    let boot = summary["boot"].as_str().unwrap();
    assert!(boot.contains("signature verified"), "{boot}");
    // An equal counter is no rollback.
    let v2b = write_policy(&d, "v2b", 7, Some(&key), 2);
    assert!(deploy(&v2b, &flash, &pk).status.success());
    // `run --image` with a key refuses an unsigned image too.
    let e = fails(&[
        "run",
        "--image",
        s(&unsigned),
        "--out",
        s(&d.join("o2")),
        "--public-key",
        s(&public),
    ]);
    assert!(e.contains("unsigned"), "{e}");
}

#[test]
fn a_provisioned_boot_skips_slots_that_fail_the_key_or_the_floor() {
    let d = scratch("boot-skip");
    let keys = d.join("keys");
    let key = SigningKey::from_bytes(&[21; 32]);
    write_key_pair(&keys, &key).unwrap();
    let public = keys.join("public.key");
    let pk = ["--public-key", s(&public)];
    let flash = d.join("flash.bin");
    assert!(deploy(&write_policy(&d, "v3", 1, Some(&key), 3), &flash, &pk).status.success());
    // An updater without the key (or anyone with the flash) writes an unsigned image
    // into the other slot; it is the newest, and an unprovisioned device would boot it.
    let unsigned = write_policy(&d, "unsigned", 2, None, 9);
    let text = String::from_utf8(deploy(&unsigned, &flash, &[]).stdout).unwrap();
    assert!(text.contains("into slot 1") && text.contains("boot: slot 1"), "{text}");
    assert_eq!(run_policy(&flash, &d.join("o1"), &[])["boot_slot"], 1);
    // The provisioned device skips it, says why, and boots slot 0.
    let summary = run_policy(&flash, &d.join("o2"), &pk);
    assert_eq!(summary["boot_slot"], 0);
    let boot = summary["boot"].as_str().unwrap();
    assert!(boot.contains("slot 1 rejected: a signature is required"), "{boot}");
    assert!(boot.contains("fell back"), "{boot}");
    // A signed image below the floor (3), written the same way over slot 0 (the slot an
    // unprovisioned updater sees as inactive), is skipped for the rollback it is.
    let old = write_policy(&d, "v1", 3, Some(&key), 1);
    assert!(deploy(&old, &flash, &[]).status.success());
    let out = tessera_sim(&[
        "run",
        "--method",
        "policy",
        "--flash",
        s(&flash),
        "--steps",
        "2",
        "--out",
        s(&d.join("o3")),
        "--public-key",
        s(&public),
    ]);
    let e = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("no valid policy image"), "{e}");
    assert!(e.contains("security counter 1 is below the device's anti-rollback floor 3"), "{e}");
    assert!(e.contains("unsigned"), "{e}");
}
