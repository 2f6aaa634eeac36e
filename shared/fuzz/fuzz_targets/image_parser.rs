//! Feeds arbitrary bytes to `Image::new_checked` for the conference-2ue scenario. It
//! must never panic; whatever it accepts must read back in full without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tessera_shared::image::Image;
use tessera_shared::{Preset, Scenario};

fuzz_target!(|data: &[u8]| {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    if let Ok(image) = Image::new_checked(data, &scenario) {
        assert!(image.len() <= data.len());
        let a = image.allocator();
        assert_eq!(a.embed.inputs(), tessera_shared::nets::ENTITY_INPUT);
        for l in 0..usize::from(image.header().segments) {
            assert!(image.policy(l).is_some());
        }
    }
});
