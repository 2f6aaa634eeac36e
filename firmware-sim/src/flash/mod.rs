//! The simulated flash: a NOR device ([`nor`]) holding two policy-image slots and a
//! boot record ([`slots`]), stored on the host as a plain file of the raw flash bytes.

pub mod nor;
pub mod slots;

use std::path::Path;

use anyhow::{Context, bail};
use tessera_shared::Scenario;
use tessera_shared::image::{Image, ImageError, VerifyingKey};

pub use nor::{FlashError, NorFlash};
pub use slots::{BootChoice, BootReport, DeployError, FlashLayout, Rejection, Slots};

/// The check a slot's bytes must pass to boot or to complete a deploy: a valid policy
/// image for `scenario` (digest, fingerprint, shapes, finite weights) and, when a key
/// is provisioned, signed by it.
pub fn policy_image_check<'a>(
    scenario: &'a Scenario,
    key: Option<&'a VerifyingKey>,
) -> impl Fn(&[u8]) -> Result<(), ImageError> + 'a {
    move |bytes| {
        let image = Image::new_checked(bytes, scenario)?;
        match key {
            Some(k) => image.verify_signature(k),
            None => Ok(()),
        }
    }
}

/// Loads a flash file; its size must match `layout`.
pub fn load_flash_file(path: &Path, layout: FlashLayout) -> anyhow::Result<Slots> {
    let bytes = std::fs::read(path)
        .with_context(|| format!("cannot read flash file {}", path.display()))?;
    if bytes.len() != layout.flash_size() {
        bail!(
            "flash file {} is {} bytes, but the layout ({} B sectors, {} sectors per slot) needs {}",
            path.display(),
            bytes.len(),
            layout.sector_size,
            layout.slot_sectors,
            layout.flash_size()
        );
    }
    Ok(Slots::new(NorFlash::from_bytes(bytes, layout.sector_size), layout))
}

/// Writes the raw flash bytes to `path` (via a temporary file and a rename, so a
/// crash of the host never leaves a half-written flash file).
pub fn save_flash_file(path: &Path, slots: &Slots) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, slots.flash.bytes())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flash_file_round_trip_and_size_check() {
        let dir = std::env::temp_dir().join(format!("tessera-flash-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let layout = FlashLayout { sector_size: 256, slot_sectors: 4 };
        let mut slots = Slots::new(layout.erased_flash(), layout);
        slots.write_inactive(1, b"hello").unwrap();
        let path = dir.join("f.bin");
        save_flash_file(&path, &slots).unwrap();
        let back = load_flash_file(&path, layout).unwrap();
        assert_eq!(back.flash.bytes(), slots.flash.bytes());
        let other = FlashLayout { sector_size: 256, slot_sectors: 5 };
        let e = load_flash_file(&path, other).unwrap_err().to_string();
        assert!(e.contains("needs") && e.contains("f.bin"), "{e}");
        let e = load_flash_file(&dir.join("missing.bin"), layout).unwrap_err().to_string();
        assert!(e.contains("missing.bin"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
