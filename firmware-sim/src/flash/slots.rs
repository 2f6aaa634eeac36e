//! Two image slots and a boot record on a [`NorFlash`] (layout in [`super::layout`],
//! records in [`super::record`]), laid out so that a power cut at any byte of a deploy
//! leaves the previous image bootable. A deploy with another layout than the one the
//! flash records is refused instead of overwriting the images at the wrong offsets, and a
//! boot needs no layout flags.
//!
//! Deploy, one verb per transition: [`Slots::write_inactive`] erases and programs the
//! slot that is not booting, [`Slots::verify`] reads it back through the caller's image
//! check, [`Slots::mark_active`] writes a boot record with the next sequence number
//! into the boot-record sector that does not hold the newest one. Boot
//! ([`Slots::boot`]) tries slots newest record first and takes the first one whose
//! image passes the check.
//!
//! Anti-rollback: each record carries the device's floor, the security counter of the
//! newest image a provisioned deploy activated ([`Slots::security_floor`], the largest
//! floor of the valid records). A deploy stands for update plus reboot: once the record
//! naming the new image is written the device has moved on to its counter, and an image
//! below it (including the older slot, as MCUboot does once it updates its counter) no
//! longer passes the device's check.

use core::fmt;

use super::layout::{FlashLayout, RECORD_SECTORS, SLOT_COUNT, SLOT_HEADER_LEN, SLOT_MAGIC};
use super::nor::{FlashError, NorFlash};
use super::record::{BootRecord, RECORD_LEN, serial_order};

/// Why a deploy did not complete.
#[derive(Debug)]
pub enum DeployError {
    /// The image is larger than a slot.
    TooLarge {
        /// Image size, bytes.
        image: usize,
        /// Slot capacity, bytes.
        capacity: usize,
    },
    /// A flash operation failed (including a simulated power cut).
    Flash(FlashError),
    /// The image read back from the slot failed the image check; the boot record was
    /// not changed.
    Rejected(String),
}

impl fmt::Display for DeployError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeployError::TooLarge { image, capacity } => {
                write!(f, "image is {image} bytes but a slot holds {capacity}")
            }
            DeployError::Flash(e) => write!(f, "flash: {e}"),
            DeployError::Rejected(why) => write!(f, "image rejected after writing: {why}"),
        }
    }
}

impl core::error::Error for DeployError {}

impl From<FlashError> for DeployError {
    fn from(e: FlashError) -> Self {
        DeployError::Flash(e)
    }
}

/// What boot found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BootChoice {
    /// Slot `slot` holds a valid image.
    Slot {
        /// The slot booted.
        slot: usize,
        /// Its boot-record sequence number (`None`: no record names it).
        sequence: Option<u32>,
        /// True when a slot with a newer record was tried first and rejected.
        fell_back: bool,
        /// The image bytes (without the slot header).
        image: Vec<u8>,
    },
    /// No slot holds a valid image: the controller must run its fallback mode.
    NoValidImage,
}

/// One slot that boot tried and rejected, with the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rejection {
    /// The slot.
    pub slot: usize,
    /// Why it was rejected.
    pub reason: String,
}

/// The outcome of [`Slots::boot`]: the choice and every rejection on the way.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BootReport {
    /// What boots.
    pub choice: BootChoice,
    /// Slots tried before it and why each was refused.
    pub rejected: Vec<Rejection>,
}

/// Two image slots and a boot record on a NOR flash.
#[derive(Clone, Debug)]
pub struct Slots {
    /// The device.
    pub flash: NorFlash,
    /// Its layout.
    pub layout: FlashLayout,
}

impl Slots {
    /// Wraps a flash of `layout.flash_size()` bytes.
    pub fn new(flash: NorFlash, layout: FlashLayout) -> Self {
        Self { flash, layout }
    }

    fn records(&self) -> [Option<BootRecord>; RECORD_SECTORS] {
        core::array::from_fn(|copy| {
            let at = self.layout.record_offset(copy);
            self.flash.read(at, RECORD_LEN).ok().and_then(BootRecord::decode)
        })
    }

    /// The newest valid boot record per slot, as (slot, sequence), newest first in
    /// serial-number order ([`serial_newer`]); slots no record names follow in slot
    /// order.
    fn boot_order(&self) -> Vec<(usize, Option<u32>)> {
        let mut best: [Option<u32>; SLOT_COUNT] = [None; SLOT_COUNT];
        for r in self.records().into_iter().flatten() {
            if serial_order(Some(r.sequence), best[r.slot]).is_gt() {
                best[r.slot] = Some(r.sequence);
            }
        }
        let mut order: Vec<(usize, Option<u32>)> = (0..SLOT_COUNT).map(|s| (s, best[s])).collect();
        // Stable: equal sequences (none) keep slot order.
        order.sort_by(|a, b| serial_order(b.1, a.1));
        order
    }

    /// The device's anti-rollback floor: the largest floor of the valid boot records (0
    /// when there is none). A provisioned device refuses images whose security counter
    /// is below it.
    pub fn security_floor(&self) -> u32 {
        self.records().into_iter().flatten().map(|r| r.floor).max().unwrap_or(0)
    }

    /// The image bytes a slot's header announces, or why there are none.
    pub fn slot_image(&self, slot: usize) -> Result<&[u8], String> {
        let at = self.layout.slot_offset(slot);
        let header = self.flash.read(at, SLOT_HEADER_LEN).map_err(|e| e.to_string())?;
        if &header[0..4] != SLOT_MAGIC {
            return Err("empty slot (no header)".into());
        }
        let len = u32::from_le_bytes([header[4], header[5], header[6], header[7]]) as usize;
        if len > self.layout.slot_capacity() {
            return Err(format!("header announces {len} bytes, more than the slot holds"));
        }
        self.flash.read(at + SLOT_HEADER_LEN, len).map_err(|e| e.to_string())
    }

    /// Boots: tries slots newest record first and takes the first whose image passes
    /// `check`; reports every rejection on the way.
    pub fn boot<E: fmt::Display>(&self, check: impl Fn(&[u8]) -> Result<(), E>) -> BootReport {
        let mut rejected = Vec::new();
        for (slot, sequence) in self.boot_order() {
            match self
                .slot_image(slot)
                .and_then(|img| check(img).map(|()| img).map_err(|e| e.to_string()))
            {
                Ok(image) => {
                    let fell_back = !rejected.is_empty();
                    let choice =
                        BootChoice::Slot { slot, sequence, fell_back, image: image.to_vec() };
                    return BootReport { choice, rejected };
                }
                Err(reason) => rejected.push(Rejection { slot, reason }),
            }
        }
        BootReport { choice: BootChoice::NoValidImage, rejected }
    }

    /// The slot a deploy writes: the one that is not booting now.
    pub fn inactive_slot<E: fmt::Display>(&self, check: impl Fn(&[u8]) -> Result<(), E>) -> usize {
        match self.boot(check).choice {
            BootChoice::Slot { slot, .. } => (slot + 1) % SLOT_COUNT,
            BootChoice::NoValidImage => 0,
        }
    }

    /// Erases `slot` and programs the header and `image` into it.
    pub fn write_inactive(&mut self, slot: usize, image: &[u8]) -> Result<(), DeployError> {
        let capacity = self.layout.slot_capacity();
        if image.len() > capacity {
            return Err(DeployError::TooLarge { image: image.len(), capacity });
        }
        let at = self.layout.slot_offset(slot);
        self.flash.erase(at, SLOT_HEADER_LEN + image.len())?;
        let mut header = [0u8; SLOT_HEADER_LEN];
        header[0..4].copy_from_slice(SLOT_MAGIC);
        header[4..8].copy_from_slice(&(image.len() as u32).to_le_bytes());
        header[8..12].copy_from_slice(&(self.layout.sector_size as u32).to_le_bytes());
        header[12..16].copy_from_slice(&(self.layout.slot_sectors as u32).to_le_bytes());
        self.flash.program(at, &header)?;
        self.flash.program(at + SLOT_HEADER_LEN, image)?;
        Ok(())
    }

    /// Reads `slot` back and checks it equals `image` and passes `check`.
    pub fn verify<E: fmt::Display>(
        &self,
        slot: usize,
        image: &[u8],
        check: impl Fn(&[u8]) -> Result<(), E>,
    ) -> Result<(), DeployError> {
        let stored = self.slot_image(slot).map_err(DeployError::Rejected)?;
        if stored != image {
            return Err(DeployError::Rejected("read-back differs from the image written".into()));
        }
        check(stored).map_err(|e| DeployError::Rejected(e.to_string()))
    }

    /// Makes `slot` the one to boot: writes a boot record with the next sequence number
    /// (modulo 2³², compared as a serial number) into the record sector that does not
    /// hold the newest record. The record's anti-rollback floor is
    /// `max(floor, security_floor())`: it never goes down.
    pub fn mark_active(&mut self, slot: usize, floor: u32) -> Result<(), DeployError> {
        let records = self.records();
        let mut newest: Option<(usize, u32)> = None;
        for (copy, r) in records.iter().enumerate() {
            if let Some(r) = r
                && serial_order(Some(r.sequence), newest.map(|n| n.1)).is_gt()
            {
                newest = Some((copy, r.sequence));
            }
        }
        let (copy, sequence) = match newest {
            Some((c, seq)) => ((c + 1) % RECORD_SECTORS, seq.wrapping_add(1)),
            None => (0, 1),
        };
        let floor = floor.max(self.security_floor());
        let record = BootRecord { slot, sequence, layout: Some(self.layout), floor };
        let at = self.layout.record_offset(copy);
        self.flash.erase(at, self.layout.sector_size)?;
        self.flash.program(at, &record.encode(self.layout))?;
        Ok(())
    }

    /// The whole deploy: write the inactive slot, verify it, flip the boot record
    /// (keeping the anti-rollback floor). Returns the slot written.
    pub fn deploy<E: fmt::Display>(
        &mut self,
        image: &[u8],
        check: impl Fn(&[u8]) -> Result<(), E>,
    ) -> Result<usize, DeployError> {
        self.deploy_with_floor(image, check, 0)
    }

    /// [`Slots::deploy`], with the new boot record raising the anti-rollback floor to
    /// `floor` (the new image's security counter, on a provisioned device).
    pub fn deploy_with_floor<E: fmt::Display>(
        &mut self,
        image: &[u8],
        check: impl Fn(&[u8]) -> Result<(), E>,
        floor: u32,
    ) -> Result<usize, DeployError> {
        let slot = self.inactive_slot(&check);
        self.write_inactive(slot, image)?;
        self.verify(slot, image, &check)?;
        self.mark_active(slot, floor)?;
        Ok(slot)
    }
}

#[cfg(test)]
mod tests {
    use sha2::{Digest, Sha256};

    use super::*;
    use crate::flash::layout::{LayoutError, MAX_FLASH_SIZE};
    use crate::flash::record::{recorded_layout, serial_newer};

    /// A stand-in image format for the flash logic: 4-byte tag, payload, 8-byte SHA-256
    /// prefix of both. The real policy image is exercised in `tests/flash_power_cut.rs`.
    fn image(tag: u8, len: usize) -> Vec<u8> {
        let mut v: Vec<u8> = (0..len).map(|i| (i as u8).wrapping_mul(31) ^ tag).collect();
        v[..4].copy_from_slice(&[b'I', b'M', b'G', tag]);
        let d = Sha256::digest(&v);
        v.extend_from_slice(&d[..8]);
        v
    }

    fn check(bytes: &[u8]) -> Result<(), String> {
        let (body, digest) = bytes.split_at(bytes.len().checked_sub(8).ok_or("too short")?);
        (body.starts_with(b"IMG") && Sha256::digest(body)[..8] == *digest)
            .then_some(())
            .ok_or_else(|| "digest mismatch".into())
    }

    fn small() -> FlashLayout {
        FlashLayout { sector_size: 256, slot_sectors: 8 }
    }

    fn booted_tag(s: &Slots) -> Option<u8> {
        match s.boot(check).choice {
            BootChoice::Slot { image, .. } => Some(image[3]),
            BootChoice::NoValidImage => None,
        }
    }

    #[test]
    fn deploys_alternate_slots_and_boot_takes_the_newest() {
        let layout = small();
        let mut s = Slots::new(layout.erased_flash(), layout);
        assert_eq!(s.boot(check).choice, BootChoice::NoValidImage);
        assert_eq!(s.deploy(&image(1, 900), check).unwrap(), 0);
        assert_eq!(s.deploy(&image(2, 700), check).unwrap(), 1);
        assert_eq!(s.deploy(&image(3, 1000), check).unwrap(), 0);
        assert_eq!(booted_tag(&s), Some(3));
        let r = s.boot(check);
        assert!(matches!(
            r.choice,
            BootChoice::Slot { slot: 0, sequence: Some(3), fell_back: false, .. }
        ));
    }

    #[test]
    fn corrupt_active_slot_falls_back_to_the_other() {
        let layout = small();
        let mut s = Slots::new(layout.erased_flash(), layout);
        s.deploy(&image(1, 900), check).unwrap();
        s.deploy(&image(2, 900), check).unwrap();
        // Flip one bit of slot 1's image (program can clear a bit that is set).
        let at = layout.slot_offset(1) + SLOT_HEADER_LEN + 100;
        let old = s.flash.read(at, 1).unwrap()[0];
        let bit = (0..8).find(|b| old & (1 << b) != 0).unwrap();
        s.flash.program(at, &[old & !(1 << bit)]).unwrap();
        let r = s.boot(check);
        assert!(matches!(r.choice, BootChoice::Slot { slot: 0, fell_back: true, .. }));
        assert_eq!(r.rejected, vec![Rejection { slot: 1, reason: "digest mismatch".into() }]);
    }

    #[test]
    fn rejected_image_does_not_flip_the_boot_record() {
        let layout = small();
        let mut s = Slots::new(layout.erased_flash(), layout);
        s.deploy(&image(1, 500), check).unwrap();
        let mut bad = image(2, 500);
        bad[10] ^= 1;
        assert!(matches!(s.deploy(&bad, check), Err(DeployError::Rejected(_))));
        assert_eq!(booted_tag(&s), Some(1));
        let too_big = image(3, layout.slot_capacity() + 1);
        assert!(matches!(s.deploy(&too_big, check), Err(DeployError::TooLarge { .. })));
    }

    /// Overwrites boot-record copy `copy` with a record naming `slot` at `sequence`.
    fn force_record(s: &mut Slots, copy: usize, slot: usize, sequence: u32) {
        let at = s.layout.record_offset(copy);
        s.flash.erase(at, s.layout.sector_size).unwrap();
        let record = BootRecord { slot, sequence, layout: Some(s.layout), floor: 0 };
        s.flash.program(at, &record.encode(s.layout)).unwrap();
    }

    #[test]
    fn serial_numbers_compare_modulo_two_to_the_32() {
        assert!(serial_newer(1, 0) && !serial_newer(0, 1));
        assert!(serial_newer(0, u32::MAX) && !serial_newer(u32::MAX, 0));
        assert!(serial_newer(5, u32::MAX - 5));
        assert!(serial_newer(0x8000_0000, 0x7FFF_FFFF));
        assert!(!serial_newer(7, 7));
        // Exactly 2³¹ apart: neither is newer (a deploy never gets there).
        assert!(!serial_newer(0x8000_0000, 0) && !serial_newer(0, 0x8000_0000));
    }

    #[test]
    fn a_deploy_after_sequence_0xffffffff_boots_the_new_slot() {
        let layout = small();
        let mut s = Slots::new(layout.erased_flash(), layout);
        s.deploy(&image(1, 500), check).unwrap();
        force_record(&mut s, 0, 0, u32::MAX);
        assert!(matches!(
            s.boot(check).choice,
            BootChoice::Slot { slot: 0, sequence: Some(u32::MAX), .. }
        ));
        // The next record wraps to sequence 0 and is the newer one.
        assert_eq!(s.deploy(&image(2, 600), check).unwrap(), 1);
        let r = s.boot(check);
        assert!(
            matches!(
                r.choice,
                BootChoice::Slot { slot: 1, sequence: Some(0), fell_back: false, .. }
            ),
            "{r:?}"
        );
        assert_eq!(booted_tag(&s), Some(2));
        // And the one after that (sequence 1, record copy 0 again) too.
        assert_eq!(s.deploy(&image(3, 700), check).unwrap(), 0);
        assert!(matches!(
            s.boot(check).choice,
            BootChoice::Slot { slot: 0, sequence: Some(1), .. }
        ));
        assert_eq!(booted_tag(&s), Some(3));
    }

    #[test]
    fn the_flash_records_the_layout_that_wrote_it() {
        // Four valid layouts of exactly 8192 bytes.
        let layouts = [(256, 15), (512, 7), (1024, 3), (2048, 1)]
            .map(|(sector, slot)| FlashLayout::new(sector, slot).unwrap());
        for layout in layouts {
            assert_eq!(layout.flash_size(), 8192);
            let mut s = Slots::new(layout.erased_flash(), layout);
            assert_eq!(recorded_layout(s.flash.bytes()), None, "erased");
            // A slot header alone (a power cut before the first record) records it...
            s.write_inactive(0, &image(1, 100)).unwrap();
            assert_eq!(recorded_layout(s.flash.bytes()), Some(layout));
            // ...and so does every boot record.
            let mut s = Slots::new(layout.erased_flash(), layout);
            s.deploy(&image(1, 100), check).unwrap();
            s.deploy(&image(2, 100), check).unwrap();
            assert_eq!(recorded_layout(s.flash.bytes()), Some(layout));
        }
        assert_eq!(recorded_layout(&[0x5A; 8192]), None);
        assert_eq!(recorded_layout(&[]), None);
    }

    #[test]
    fn layouts_are_bounded_before_anything_is_allocated() {
        assert_eq!(FlashLayout::new(4096, 512), Ok(FlashLayout::default()));
        for bad in [0, 1, 255, 3000, 128 * 1024, usize::MAX] {
            assert_eq!(FlashLayout::new(bad, 1), Err(LayoutError::SectorSize { value: bad }));
        }
        let max = FlashLayout::max_slot_sectors(4096);
        assert_eq!(max, 8191);
        assert_eq!(FlashLayout::new(4096, max).unwrap().flash_size(), MAX_FLASH_SIZE);
        for bad in [0, max + 1, 100_000_000, usize::MAX] {
            assert_eq!(
                FlashLayout::new(4096, bad),
                Err(LayoutError::SlotSectors { value: bad, max, sector_size: 4096 })
            );
        }
        let e = FlashLayout::new(4096, 100_000_000).unwrap_err().to_string();
        assert!(e.contains("100000000") && e.contains("1..=8191") && e.contains("64 MiB"), "{e}");
        let huge = FlashLayout { sector_size: usize::MAX, slot_sectors: usize::MAX };
        assert_eq!(huge.flash_size(), usize::MAX, "saturates instead of overflowing");
    }

    #[test]
    fn the_anti_rollback_floor_only_rises_with_a_complete_record() {
        let layout = small();
        let mut s = Slots::new(layout.erased_flash(), layout);
        assert_eq!(s.security_floor(), 0);
        s.deploy_with_floor(&image(1, 300), check, 5).unwrap();
        assert_eq!(s.security_floor(), 5);
        // A lower floor never lowers it; a plain deploy keeps it.
        s.deploy_with_floor(&image(2, 300), check, 2).unwrap();
        assert_eq!(s.security_floor(), 5);
        s.deploy(&image(3, 300), check).unwrap();
        assert_eq!(s.security_floor(), 5);
        // A power cut inside the record write leaves the old floor.
        let mut cut = s.clone();
        let start = cut.flash.work_done();
        let mut full = s.clone();
        full.deploy_with_floor(&image(4, 300), check, 9).unwrap();
        assert_eq!(full.security_floor(), 9);
        let total = full.flash.work_done() - start;
        cut.flash.cut_after_bytes(Some(start + total - 1));
        assert!(cut.deploy_with_floor(&image(4, 300), check, 9).is_err());
        assert_eq!(cut.security_floor(), 5);
    }

    #[test]
    fn power_cut_at_every_byte_of_a_deploy_keeps_a_whole_image() {
        let layout = small();
        let mut base = Slots::new(layout.erased_flash(), layout);
        base.deploy(&image(1, 600), check).unwrap();
        base.deploy(&image(2, 650), check).unwrap();
        let next = image(3, 1200);
        let start = base.flash.work_done();
        let mut full = base.clone();
        full.deploy(&next, check).unwrap();
        let total = full.flash.work_done() - start;
        for cut in 0..=total {
            let mut s = base.clone();
            s.flash.cut_after_bytes(Some(start + cut));
            let result = s.deploy(&next, check);
            let tag = booted_tag(&s);
            if cut < total {
                assert!(
                    matches!(result, Err(DeployError::Flash(FlashError::PowerCut))),
                    "cut {cut}"
                );
                // Until the record is complete the previous image boots; never a mix.
                assert!(
                    tag == Some(2) || (tag == Some(3) && cut >= total - RECORD_LEN),
                    "cut {cut}: {tag:?}"
                );
            } else {
                assert!(result.is_ok());
                assert_eq!(tag, Some(3));
            }
        }
    }
}
