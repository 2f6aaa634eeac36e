//! The simulated flash: a NOR device ([`nor`]) holding two policy-image slots and a
//! boot record ([`slots`]), stored on the host as a plain file of the raw flash bytes.

pub mod layout;
pub mod nor;
pub mod record;
pub mod slots;

use std::io::Read as _;
use std::path::Path;

use anyhow::{Context, bail};
use tessera_shared::Scenario;
use tessera_shared::image::{Image, ImageError, VerifyingKey};

use crate::atomic_write;

pub use layout::{FlashLayout, LayoutError, MAX_FLASH_SIZE, MAX_SECTOR_SIZE, MIN_SECTOR_SIZE};
pub use nor::{FlashError, NorFlash};
pub use record::{recorded_layout, serial_newer};
pub use slots::{BootChoice, BootReport, DeployError, Rejection, Slots};

/// The check a slot's bytes must pass to boot or to complete a deploy: a valid policy
/// image for `scenario` (digest, fingerprint, shapes, finite weights) and, when a key
/// is provisioned, signed by it. No anti-rollback floor (see [`device_image_check`]).
pub fn policy_image_check<'a>(
    scenario: &'a Scenario,
    key: Option<&'a VerifyingKey>,
) -> impl Fn(&[u8]) -> Result<(), ImageError> + 'a {
    device_image_check(scenario, key, 0)
}

/// The device's check: [`policy_image_check`] and, when a key is provisioned, the
/// anti-rollback rule: the image's security counter must be at least `floor` (the
/// device's [`Slots::security_floor`]). Without a key the counter is not trusted, so
/// it is not checked.
pub fn device_image_check<'a>(
    scenario: &'a Scenario,
    key: Option<&'a VerifyingKey>,
    floor: u32,
) -> impl Fn(&[u8]) -> Result<(), ImageError> + 'a {
    move |bytes| {
        let image = Image::new_checked(bytes, scenario)?;
        match key {
            Some(k) => {
                image.verify_signature(k)?;
                image.check_security_counter(floor)
            }
            None => Ok(()),
        }
    }
}

/// Boots `slots` as a device provisioned with `key` would: [`device_image_check`] with
/// the floor recorded in the flash (none without a key).
pub fn device_boot(slots: &Slots, scenario: &Scenario, key: Option<&VerifyingKey>) -> BootReport {
    let floor = if key.is_some() { slots.security_floor() } else { 0 };
    slots.boot(device_image_check(scenario, key, floor))
}

/// Reads a whole file of at most `limit` bytes; a longer one (or a device file that
/// never ends) is an error naming `what` and the path, before more than `limit + 1`
/// bytes are buffered.
pub fn read_file_bounded(path: &Path, limit: usize, what: &str) -> anyhow::Result<Vec<u8>> {
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(limit as u64 + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    if bytes.len() > limit {
        bail!("{what} {} is larger than {limit} bytes, the most this accepts", path.display());
    }
    Ok(bytes)
}

/// Loads a flash file. Its layout is the one recorded in it ([`recorded_layout`]);
/// `requested` (a deploy's `--sector-size` / `--slot-sectors`) must agree with it, else
/// the load is refused naming both. A file that records no layout (never deployed to,
/// or written before layouts were recorded) takes `requested`, or the default layout
/// when none is requested. Its size must match the layout.
pub fn load_flash_file(path: &Path, requested: Option<FlashLayout>) -> anyhow::Result<Slots> {
    let bytes = read_file_bounded(path, MAX_FLASH_SIZE, "flash file")?;
    let recorded = recorded_layout(&bytes);
    let layout = match (recorded, requested) {
        (Some(r), Some(q)) if r != q => bail!(
            "flash file {} was written with layout ({r}), but this deploy asks for ({q}): \
             refusing, nothing written (deploy with --sector-size {} --slot-sectors {}, or \
             to a new flash file)",
            path.display(),
            r.sector_size,
            r.slot_sectors
        ),
        (Some(r), _) => r,
        (None, q) => q.unwrap_or_default(),
    };
    if bytes.len() != layout.flash_size() {
        bail!(
            "flash file {} is {} bytes, but the layout ({layout}) needs {}{}",
            path.display(),
            bytes.len(),
            layout.flash_size(),
            if requested.is_none() { " (the file records no layout of its own)" } else { "" }
        );
    }
    Ok(Slots::new(NorFlash::from_bytes(bytes, layout.sector_size), layout))
}

/// Writes the raw flash bytes to `path` atomically ([`atomic_write::write_file`]): a
/// crash of the host never leaves a half-written flash file, and no other file (say
/// `flash.tmp`) is touched.
pub fn save_flash_file(path: &Path, slots: &Slots) -> anyhow::Result<()> {
    atomic_write::write_file(path, slots.flash.bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("tessera-flash-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn flash_file_round_trip_and_layout_checks() {
        let dir = scratch("round-trip");
        let layout = FlashLayout { sector_size: 256, slot_sectors: 4 };
        let mut slots = Slots::new(layout.erased_flash(), layout);
        slots.write_inactive(1, b"hello").unwrap();
        let path = dir.join("f.bin");
        save_flash_file(&path, &slots).unwrap();
        let back = load_flash_file(&path, Some(layout)).unwrap();
        assert_eq!(back.flash.bytes(), slots.flash.bytes());
        // The recorded layout is found without being asked for...
        assert_eq!(load_flash_file(&path, None).unwrap().layout, layout);
        // ...and another one is refused, naming both.
        let other = FlashLayout { sector_size: 256, slot_sectors: 5 };
        let e = load_flash_file(&path, Some(other)).unwrap_err().to_string();
        assert!(e.contains("f.bin") && e.contains(&layout.to_string()), "{e}");
        assert!(e.contains(&other.to_string()) && e.contains("nothing written"), "{e}");
        // A file recording no layout must have the requested (or default) size.
        let blank = dir.join("blank.bin");
        std::fs::write(&blank, vec![0xFF; 1000]).unwrap();
        let e = load_flash_file(&blank, Some(layout)).unwrap_err().to_string();
        assert!(e.contains("needs 2560") && e.contains("1000 bytes"), "{e}");
        let e = load_flash_file(&blank, None).unwrap_err().to_string();
        assert!(e.contains("records no layout"), "{e}");
        let e = load_flash_file(&dir.join("missing.bin"), Some(layout)).unwrap_err().to_string();
        assert!(e.contains("missing.bin"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn save_uses_a_unique_temporary_file_and_leaves_neighbours_alone() {
        let dir = scratch("temp-name");
        let keep_tmp = dir.join("keep.tmp");
        std::fs::write(&keep_tmp, b"an unrelated file").unwrap();
        let layout = FlashLayout { sector_size: 256, slot_sectors: 4 };
        let slots = Slots::new(layout.erased_flash(), layout);
        let path = dir.join("keep.bin");
        save_flash_file(&path, &slots).unwrap();
        save_flash_file(&path, &slots).unwrap();
        assert_eq!(std::fs::read(&keep_tmp).unwrap(), b"an unrelated file");
        assert_eq!(std::fs::read(&path).unwrap(), slots.flash.bytes());
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["keep.bin", "keep.tmp"], "no temporary file left behind");
        // A missing directory is an error naming the file.
        let e = save_flash_file(&dir.join("missing-dir").join("f.bin"), &slots).unwrap_err();
        assert!(e.to_string().contains("f.bin"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn oversized_files_are_refused_before_they_are_buffered() {
        let dir = scratch("bounded");
        let path = dir.join("big.bin");
        std::fs::write(&path, vec![0u8; 101]).unwrap();
        let e = read_file_bounded(&path, 100, "image").unwrap_err().to_string();
        assert!(e.contains("big.bin") && e.contains("larger than 100 bytes"), "{e}");
        assert_eq!(read_file_bounded(&path, 101, "image").unwrap().len(), 101);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
