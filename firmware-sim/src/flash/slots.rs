//! Two image slots and a boot record on a [`NorFlash`], laid out so that a power cut
//! at any byte of a deploy leaves the previous image bootable.
//!
//! Layout (offsets in sectors): `0` and `1` hold the boot record, written alternately;
//! then slot 0 and slot 1, `slot_sectors` each. A slot starts with a 16-byte header
//! (`"TSLT"`, image length u32 LE, 8 zero bytes) followed by the image. A boot record is
//! `"TSBR"`, version 1, slot u8, 2 zero bytes, sequence u32 LE, then the first 8 bytes
//! of the SHA-256 of those 12 bytes.
//!
//! Deploy, one verb per transition: [`Slots::write_inactive`] erases and programs the
//! slot that is not booting, [`Slots::verify`] reads it back through the caller's image
//! check, [`Slots::mark_active`] writes a boot record with the next sequence number
//! into the boot-record sector that does not hold the newest one. Boot
//! ([`Slots::boot`]) tries slots newest record first and takes the first one whose
//! image passes the check.

use core::fmt;

use sha2::{Digest, Sha256};

use super::nor::{FlashError, NorFlash};

/// Sector layout of the flash.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlashLayout {
    /// Erase-sector size, bytes.
    pub sector_size: usize,
    /// Sectors per image slot.
    pub slot_sectors: usize,
}

impl Default for FlashLayout {
    /// 4 KiB sectors and 2 MiB slots: room for the conference-4ue f32 image.
    fn default() -> Self {
        Self { sector_size: 4096, slot_sectors: 512 }
    }
}

/// Bytes of the slot header in front of the image.
pub const SLOT_HEADER_LEN: usize = 16;
const SLOT_MAGIC: &[u8; 4] = b"TSLT";
const RECORD_MAGIC: &[u8; 4] = b"TSBR";
const RECORD_VERSION: u8 = 1;
const RECORD_BODY_LEN: usize = 12;
const RECORD_LEN: usize = RECORD_BODY_LEN + 8;
/// Number of slots.
pub const SLOT_COUNT: usize = 2;
const RECORD_SECTORS: usize = 2;

impl FlashLayout {
    /// Total device size, bytes.
    pub fn flash_size(&self) -> usize {
        (RECORD_SECTORS + SLOT_COUNT * self.slot_sectors) * self.sector_size
    }

    /// Largest image a slot holds, bytes.
    pub fn slot_capacity(&self) -> usize {
        self.slot_sectors * self.sector_size - SLOT_HEADER_LEN
    }

    fn slot_offset(&self, slot: usize) -> usize {
        (RECORD_SECTORS + slot * self.slot_sectors) * self.sector_size
    }

    fn record_offset(&self, copy: usize) -> usize {
        copy * self.sector_size
    }

    /// A fresh, fully erased device with this layout.
    pub fn erased_flash(&self) -> NorFlash {
        NorFlash::erased(RECORD_SECTORS + SLOT_COUNT * self.slot_sectors, self.sector_size)
    }
}

/// A valid boot record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct BootRecord {
    slot: usize,
    sequence: u32,
}

impl BootRecord {
    fn encode(&self) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        out[0..4].copy_from_slice(RECORD_MAGIC);
        out[4] = RECORD_VERSION;
        out[5] = self.slot as u8;
        out[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        let check = Sha256::digest(&out[..RECORD_BODY_LEN]);
        out[RECORD_BODY_LEN..].copy_from_slice(&check[..8]);
        out
    }

    fn decode(bytes: &[u8]) -> Option<BootRecord> {
        let bytes = bytes.get(..RECORD_LEN)?;
        let check = Sha256::digest(&bytes[..RECORD_BODY_LEN]);
        let valid = &bytes[0..4] == RECORD_MAGIC
            && bytes[4] == RECORD_VERSION
            && (bytes[5] as usize) < SLOT_COUNT
            && bytes[RECORD_BODY_LEN..] == check[..8];
        valid.then(|| BootRecord {
            slot: bytes[5] as usize,
            sequence: u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]),
        })
    }
}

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

    /// The newest valid boot record per slot, as (slot, sequence), newest first; slots
    /// no record names follow in slot order.
    fn boot_order(&self) -> Vec<(usize, Option<u32>)> {
        let mut best: [Option<u32>; SLOT_COUNT] = [None; SLOT_COUNT];
        for r in self.records().into_iter().flatten() {
            best[r.slot] = best[r.slot].max(Some(r.sequence));
        }
        let mut order: Vec<(usize, Option<u32>)> = (0..SLOT_COUNT).map(|s| (s, best[s])).collect();
        order.sort_by_key(|&(slot, seq)| (core::cmp::Reverse(seq), slot));
        order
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
    /// into the record sector that does not hold the newest record.
    pub fn mark_active(&mut self, slot: usize) -> Result<(), DeployError> {
        let records = self.records();
        let newest = (0..RECORD_SECTORS).max_by_key(|&c| records[c].map(|r| r.sequence));
        let (copy, sequence) = match newest.and_then(|c| records[c].map(|r| (c, r.sequence))) {
            Some((c, seq)) => ((c + 1) % RECORD_SECTORS, seq.wrapping_add(1)),
            None => (0, 1),
        };
        let at = self.layout.record_offset(copy);
        self.flash.erase(at, self.layout.sector_size)?;
        self.flash.program(at, &BootRecord { slot, sequence }.encode())?;
        Ok(())
    }

    /// The whole deploy: write the inactive slot, verify it, flip the boot record.
    /// Returns the slot written.
    pub fn deploy<E: fmt::Display>(
        &mut self,
        image: &[u8],
        check: impl Fn(&[u8]) -> Result<(), E>,
    ) -> Result<usize, DeployError> {
        let slot = self.inactive_slot(&check);
        self.write_inactive(slot, image)?;
        self.verify(slot, image, &check)?;
        self.mark_active(slot)?;
        Ok(slot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
