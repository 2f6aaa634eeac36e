//! The power-cut matrix: a deploy of a real policy image into the simulated NOR flash
//! is cut at every sector boundary of its work and at a few hundred random byte
//! offsets; after each cut the flash boots, and what boots is always one whole image —
//! the previous one, or the new one once its boot record is complete — never a mix.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tessera_firmware_sim::flash::{
    BootChoice, DeployError, FlashError, FlashLayout, Slots, policy_image_check,
};
use tessera_shared::image::{ImageOptions, NetworkWeights, Quantization, write_image};
use tessera_shared::{Preset, Scenario};

fn image(scenario: &Scenario, seed: u64) -> Vec<u8> {
    let weights = NetworkWeights::random(scenario.segment_count(), seed);
    let options = ImageOptions { quantization: Quantization::Int8, ..ImageOptions::default() };
    write_image(scenario, &weights, &options).unwrap()
}

fn booted(slots: &Slots, scenario: &Scenario) -> Option<Vec<u8>> {
    match slots.boot(policy_image_check(scenario, None)).choice {
        BootChoice::Slot { image, .. } => Some(image),
        BootChoice::NoValidImage => None,
    }
}

#[test]
fn power_cut_anywhere_in_a_deploy_boots_a_whole_image() {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    let check = policy_image_check(&scenario, None);
    let (old, new) = (image(&scenario, 1), image(&scenario, 2));
    let layout = FlashLayout::default();
    let mut base = Slots::new(layout.erased_flash(), layout);
    base.deploy(&image(&scenario, 0), &check).unwrap();
    base.deploy(&old, &check).unwrap();
    assert_eq!(booted(&base, &scenario).as_ref(), Some(&old));

    let start = base.flash.work_done();
    let mut full = base.clone();
    full.deploy(&new, &check).unwrap();
    let total = full.flash.work_done() - start;

    let sector = layout.sector_size;
    let mut cuts: Vec<usize> = (0..=total).step_by(sector).collect();
    let mut rng = StdRng::seed_from_u64(2026);
    cuts.extend((0..300).map(|_| rng.random_range(0..total)));
    cuts.extend([total - 1, total]);
    let (mut old_boots, mut new_boots) = (0, 0);
    for cut in cuts {
        let mut slots = base.clone();
        slots.flash.cut_after_bytes(Some(start + cut));
        let result = slots.deploy(&new, &check);
        if cut < total {
            assert!(matches!(result, Err(DeployError::Flash(FlashError::PowerCut))), "cut {cut}");
        } else {
            assert!(result.is_ok());
        }
        slots.flash.cut_after_bytes(None);
        let got = booted(&slots, &scenario).unwrap_or_else(|| panic!("cut {cut}: nothing boots"));
        if got == old {
            old_boots += 1;
        } else if got == new {
            new_boots += 1;
        } else {
            panic!("cut {cut}: booted an image that is neither the old nor the new one");
        }
        if cut == total {
            assert_eq!(got, new);
        }
    }
    assert!(old_boots > 300 && new_boots >= 1, "old {old_boots}, new {new_boots}");
}

#[test]
fn a_corrupt_byte_in_the_active_slot_falls_back_to_the_other() {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    let check = policy_image_check(&scenario, None);
    let (old, new) = (image(&scenario, 1), image(&scenario, 2));
    let layout = FlashLayout::default();
    let mut slots = Slots::new(layout.erased_flash(), layout);
    slots.deploy(&old, &check).unwrap();
    let active = slots.deploy(&new, &check).unwrap();
    // Corrupt one byte of the active image as a raw flash file would be (bit rot).
    let mut raw = slots.flash.bytes().to_vec();
    let offset = (2 + active * layout.slot_sectors) * layout.sector_size + 16 + new.len() / 2;
    raw[offset] ^= 0x10;
    let corrupt = Slots::new(
        tessera_firmware_sim::flash::NorFlash::from_bytes(raw, layout.sector_size),
        layout,
    );
    let report = corrupt.boot(&check);
    match report.choice {
        BootChoice::Slot { slot, fell_back, image, .. } => {
            assert_eq!(slot, 1 - active);
            assert!(fell_back);
            assert_eq!(image, old);
        }
        BootChoice::NoValidImage => panic!("the older slot should boot"),
    }
    assert_eq!(report.rejected.len(), 1);
    assert!(report.rejected[0].reason.contains("digest"), "{}", report.rejected[0].reason);
}

#[test]
fn an_image_for_another_scenario_is_refused_at_deploy_and_at_boot() {
    let two = Scenario::preset(Preset::Conference2Ue);
    let four = Scenario::preset(Preset::Conference4Ue);
    let layout = FlashLayout::default();
    let mut slots = Slots::new(layout.erased_flash(), layout);
    let err = slots.deploy(&image(&four, 3), policy_image_check(&two, None)).unwrap_err();
    // The error names the image's scenario and the device's, by fingerprint (computed
    // here, not copied from output: the fingerprints' own pins are in
    // shared/src/fingerprint.rs).
    let (image_s, device_s) = (four.fingerprint().to_string(), two.fingerprint().to_string());
    let err = err.to_string();
    assert!(err.contains(&format!("trained for scenario {image_s}")), "{err}");
    assert!(err.contains(&device_s), "{err}");
    assert!(booted(&slots, &two).is_none());
}
