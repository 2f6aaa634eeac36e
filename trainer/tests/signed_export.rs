//! Signed export: `tessera-train train|export --signing-key FILE --security-counter N`
//! write an image signed by the `tessera-sim keygen` key file with the counter in its
//! signed header, which a device provisioned with the public half accepts; an unreadable
//! key is refused before anything is trained or written.

use std::path::Path;
use std::process::{Command, Output};

use tessera_firmware_sim::keys::write_key_pair;
use tessera_shared::image::{Image, ImageError, SigningKey};
use tessera_shared::{Preset, Scenario};

mod common;
use common::TINY_TRAIN;

fn tessera_train(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tessera-train")).args(args).output().unwrap()
}

fn checked<'a>(bytes: &'a [u8], scenario: &Scenario) -> Image<&'a [u8]> {
    Image::new_checked(bytes, scenario).expect("a valid image")
}

#[test]
fn train_and_export_sign_with_the_key_file_and_carry_the_counter() {
    let dir = std::env::temp_dir().join(format!("tessera-signed-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let key = SigningKey::from_bytes(&[31; 32]);
    let files = write_key_pair(&dir.join("keys"), &key).unwrap();
    let signing = files.signing.to_str().unwrap();
    let run = dir.join("run");
    let run_s = run.to_str().unwrap();
    let train = |extra: &[&str]| {
        let mut args = vec!["train", "--method=allocator", "--episodes=1", "--out", run_s];
        args.extend_from_slice(&TINY_TRAIN);
        args.extend_from_slice(extra);
        tessera_train(&args)
    };
    // A missing key file is refused before training starts.
    let missing = dir.join("missing.key");
    let out = train(&["--signing-key", missing.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("missing.key"), "{err}");
    assert!(!run.exists(), "the refused train created its run folder");

    let out = train(&["--signing-key", signing]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let scenario = Scenario::preset(Preset::Conference2Ue);
    let public = key.verifying_key();
    let trained = std::fs::read(run.join("policy.tsrf")).unwrap();
    let img = checked(&trained, &scenario);
    assert_eq!(img.verify_signature(&public), Ok(()));
    assert_eq!(img.header().security_counter, 0);

    let export = |out: &Path, extra: &[&str]| {
        let mut args = vec!["export", "--run", run_s, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        tessera_train(&args)
    };
    let signed = dir.join("signed.tsrf");
    let out = export(&signed, &["--signing-key", signing, "--security-counter", "7"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&signed).unwrap();
    let img = checked(&bytes, &scenario);
    assert_eq!(img.verify_signature(&public), Ok(()));
    assert_eq!(img.header().security_counter, 7);
    assert_eq!(img.check_security_counter(8), Err(ImageError::RolledBack { counter: 7, floor: 8 }));
    // Same weights as train's image: only the counter and the signature differ.
    assert_eq!(img.allocator(), checked(&trained, &scenario).allocator());

    // Unsigned by default (counter 0); a malformed key file is refused, nothing written.
    let plain = dir.join("plain.tsrf");
    assert!(export(&plain, &[]).status.success());
    let bytes = std::fs::read(&plain).unwrap();
    assert_eq!(checked(&bytes, &scenario).verify_signature(&public), Err(ImageError::Unsigned));
    let bad = dir.join("bad.key");
    std::fs::write(&bad, "not a key\n").unwrap();
    let refused = dir.join("refused.tsrf");
    let out = export(&refused, &["--signing-key", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.key") && err.contains("64 hexadecimal digits"), "{err}");
    assert!(!refused.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
