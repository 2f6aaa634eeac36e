//! The boot record and what a flash records about itself. A record (version 2) is
//! `"TSBR"`, version u8 = 2, slot u8, 2 zero bytes, sequence u32 LE, sector size u32 LE,
//! slot sectors u32 LE, anti-rollback floor u32 LE, then the first 8 bytes of the SHA-256
//! of those 24 bytes (32 bytes in all); version-1 records (20 bytes: no layout, no floor)
//! are still read. Sequence numbers compare as serial numbers modulo 2³² (RFC 1982,
//! [`serial_newer`]), so the record after sequence `0xFFFF_FFFF` (sequence 0) is the
//! newer one. The layout is recorded in every boot record and slot header, so a flash
//! file says which layout wrote it ([`recorded_layout`]).

use sha2::{Digest, Sha256};

use super::layout::{
    FlashLayout, RECORD_SECTORS, SLOT_COUNT, SLOT_HEADER_LEN, SLOT_MAGIC, sector_sizes,
};

pub(super) const RECORD_MAGIC: &[u8; 4] = b"TSBR";
/// The boot-record version written (version 1 is still read).
const RECORD_VERSION: u8 = 2;
const RECORD_V1_BODY_LEN: usize = 12;
const RECORD_BODY_LEN: usize = 24;
const RECORD_CHECK_LEN: usize = 8;
/// Bytes of a (version-2) boot record.
pub const RECORD_LEN: usize = RECORD_BODY_LEN + RECORD_CHECK_LEN;

/// Whether sequence number `a` is newer than `b` in serial-number arithmetic modulo
/// 2³² (RFC 1982): `a` follows `b` by 1..2³¹ steps. So 0 is newer than `0xFFFF_FFFF`,
/// and a wrap of the 32-bit sequence never makes the newest record look oldest. (Two
/// records exactly 2³¹ apart are unordered; a deploy only ever writes `newest + 1`.)
pub fn serial_newer(a: u32, b: u32) -> bool {
    a != b && a.wrapping_sub(b) < 1 << 31
}

/// `Some` sequence numbers in serial order, `None` (no record) oldest of all.
pub(super) fn serial_order(a: Option<u32>, b: Option<u32>) -> core::cmp::Ordering {
    use core::cmp::Ordering;
    match (a, b) {
        (Some(a), Some(b)) if serial_newer(a, b) => Ordering::Greater,
        (Some(a), Some(b)) if serial_newer(b, a) => Ordering::Less,
        (Some(_), Some(_)) | (None, None) => Ordering::Equal,
        (Some(_), None) => Ordering::Greater,
        (None, Some(_)) => Ordering::Less,
    }
}

pub(super) fn le_u32(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// A valid boot record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct BootRecord {
    pub(super) slot: usize,
    pub(super) sequence: u32,
    /// The layout that wrote it (`None` for a version-1 record).
    pub(super) layout: Option<FlashLayout>,
    /// The device's anti-rollback floor (0 in a version-1 record).
    pub(super) floor: u32,
}

impl BootRecord {
    /// Encodes a version-2 record of `layout`.
    pub(super) fn encode(&self, layout: FlashLayout) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        out[0..4].copy_from_slice(RECORD_MAGIC);
        out[4] = RECORD_VERSION;
        out[5] = self.slot as u8;
        out[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        out[12..16].copy_from_slice(&(layout.sector_size as u32).to_le_bytes());
        out[16..20].copy_from_slice(&(layout.slot_sectors as u32).to_le_bytes());
        out[20..24].copy_from_slice(&self.floor.to_le_bytes());
        let check = Sha256::digest(&out[..RECORD_BODY_LEN]);
        out[RECORD_BODY_LEN..].copy_from_slice(&check[..RECORD_CHECK_LEN]);
        out
    }

    /// Decodes a version-2 or version-1 record from the front of `bytes`.
    pub(super) fn decode(bytes: &[u8]) -> Option<BootRecord> {
        let body_len = match bytes.get(4)? {
            1 => RECORD_V1_BODY_LEN,
            2 => RECORD_BODY_LEN,
            _ => return None,
        };
        let bytes = bytes.get(..body_len + RECORD_CHECK_LEN)?;
        let check = Sha256::digest(&bytes[..body_len]);
        let valid = &bytes[0..4] == RECORD_MAGIC
            && (bytes[5] as usize) < SLOT_COUNT
            && bytes[body_len..] == check[..RECORD_CHECK_LEN];
        if !valid {
            return None;
        }
        let (layout, floor) = if body_len == RECORD_BODY_LEN {
            let (sector, slot) = (le_u32(bytes, 12) as usize, le_u32(bytes, 16) as usize);
            (Some(FlashLayout::new(sector, slot).ok()?), le_u32(bytes, 20))
        } else {
            (None, 0)
        };
        Some(BootRecord { slot: bytes[5] as usize, sequence: le_u32(bytes, 8), layout, floor })
    }
}

/// The layout a flash image records, found from its bytes alone: among the valid
/// layouts of exactly `bytes.len()` bytes (one per sector size), the one that a boot
/// record (checked by its SHA-256 prefix) names, else the one a slot header names.
/// `None` for a flash no deploy has written (erased, foreign bytes, or written only by
/// version-1 records and headers, which record no layout).
pub fn recorded_layout(bytes: &[u8]) -> Option<FlashLayout> {
    let candidates = || sector_sizes().filter_map(|s| FlashLayout::of_size(bytes.len(), s));
    let in_record = |l: &FlashLayout| {
        (0..RECORD_SECTORS).any(|copy| {
            let record = bytes.get(l.record_offset(copy)..).and_then(BootRecord::decode);
            record.and_then(|r| r.layout) == Some(*l)
        })
    };
    let in_slot_header = |l: &FlashLayout| {
        (0..SLOT_COUNT).any(|slot| {
            let at = l.slot_offset(slot);
            bytes.get(at..at + SLOT_HEADER_LEN).is_some_and(|h| {
                &h[0..4] == SLOT_MAGIC
                    && le_u32(h, 8) as usize == l.sector_size
                    && le_u32(h, 12) as usize == l.slot_sectors
            })
        })
    };
    candidates().find(in_record).or_else(|| candidates().find(in_slot_header))
}
