//! The policy image the no_std link proof (`tests/nostd-proof/`) boots: conference-2ue,
//! int8, seeded random weights (seed 2026). This test regenerates it and checks the
//! committed file is byte-identical; `TESSERA_BLESS=1` rewrites the file instead.

use tessera_shared::image::{Image, ImageOptions, NetworkWeights, Quantization, write_image};
use tessera_shared::{Preset, Scenario};

const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/nostd-proof/policy.tsrf");

#[test]
fn nostd_proof_image_is_reproducible() {
    let s = Scenario::preset(Preset::Conference2Ue);
    let w = NetworkWeights::random(s.segment_count(), 2026);
    let opts = ImageOptions { quantization: Quantization::Int8, ..ImageOptions::default() };
    let bytes = write_image(&s, &w, &opts).unwrap();
    assert!(Image::new_checked(&bytes[..], &s).is_ok());
    if std::env::var_os("TESSERA_BLESS").is_some() {
        std::fs::write(PATH, &bytes).unwrap();
    }
    let committed =
        std::fs::read(PATH).expect("tests/nostd-proof/policy.tsrf (TESSERA_BLESS=1 writes it)");
    assert!(
        committed == bytes,
        "policy.tsrf differs from the generator; rerun with TESSERA_BLESS=1"
    );
}
