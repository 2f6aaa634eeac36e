//! Where things sit on the flash: two boot-record sectors, then slot 0 and slot 1,
//! `slot_sectors` each ([`FlashLayout`]); every slot starts with a 16-byte header
//! (`"TSLT"`, image length u32 LE, sector size u32 LE, slot sectors u32 LE) followed by
//! the image. Layouts are built from untrusted numbers only through
//! [`FlashLayout::new`], which bounds them before anything is allocated.

use core::fmt;

use super::nor::NorFlash;

/// Sector layout of the flash. Build one from untrusted numbers with
/// [`FlashLayout::new`], which enforces the bounds below.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlashLayout {
    /// Erase-sector size, bytes: a power of two in
    /// [`MIN_SECTOR_SIZE`]`..=`[`MAX_SECTOR_SIZE`].
    pub sector_size: usize,
    /// Sectors per image slot: `1..=`[`FlashLayout::max_slot_sectors`].
    pub slot_sectors: usize,
}

/// Smallest erase sector, bytes.
pub const MIN_SECTOR_SIZE: usize = 256;
/// Largest erase sector, bytes (64 KiB).
pub const MAX_SECTOR_SIZE: usize = 64 * 1024;
/// Largest whole device (boot-record sectors and both slots), bytes (64 MiB).
pub const MAX_FLASH_SIZE: usize = 64 * 1024 * 1024;

/// Why [`FlashLayout::new`] refused its numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// The sector size is not a power of two in `MIN_SECTOR_SIZE..=MAX_SECTOR_SIZE`.
    SectorSize {
        /// The size given, bytes.
        value: usize,
    },
    /// The slot size is 0 or makes the device larger than [`MAX_FLASH_SIZE`].
    SlotSectors {
        /// The sectors per slot given.
        value: usize,
        /// The largest allowed with this sector size.
        max: usize,
        /// The (valid) sector size, bytes.
        sector_size: usize,
    },
}

impl fmt::Display for LayoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LayoutError::SectorSize { value } => write!(
                f,
                "sector size {value} is not a power of two in \
                 {MIN_SECTOR_SIZE}..={MAX_SECTOR_SIZE} bytes"
            ),
            LayoutError::SlotSectors { value, max, sector_size } => write!(
                f,
                "{value} sectors per slot is outside 1..={max} for {sector_size} B sectors \
                 (the whole flash, {RECORD_SECTORS} boot-record sectors and {SLOT_COUNT} slots, \
                 is at most {} MiB)",
                MAX_FLASH_SIZE >> 20
            ),
        }
    }
}

impl core::error::Error for LayoutError {}

impl fmt::Display for FlashLayout {
    /// `4096 B sectors, 512 sectors per slot`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} B sectors, {} sectors per slot", self.sector_size, self.slot_sectors)
    }
}

impl Default for FlashLayout {
    /// 4 KiB sectors and 2 MiB slots: room for the conference-4ue f32 image.
    fn default() -> Self {
        Self { sector_size: 4096, slot_sectors: 512 }
    }
}

/// Bytes of the slot header in front of the image.
pub const SLOT_HEADER_LEN: usize = 16;
/// The first bytes of a slot header.
pub(super) const SLOT_MAGIC: &[u8; 4] = b"TSLT";
/// Number of slots.
pub const SLOT_COUNT: usize = 2;
/// Number of boot-record sectors (the record is written to them alternately).
pub const RECORD_SECTORS: usize = 2;

/// The sector sizes [`FlashLayout::new`] accepts, smallest first.
pub(super) fn sector_sizes() -> impl Iterator<Item = usize> {
    (MIN_SECTOR_SIZE.trailing_zeros()..=MAX_SECTOR_SIZE.trailing_zeros()).map(|b| 1usize << b)
}

impl FlashLayout {
    /// A layout, if `sector_size` is a power of two in
    /// `MIN_SECTOR_SIZE..=MAX_SECTOR_SIZE` and `slot_sectors` is in
    /// `1..=max_slot_sectors(sector_size)` (the device at most [`MAX_FLASH_SIZE`]).
    /// Checked before anything is allocated, so absurd flags are an error, not an abort.
    pub fn new(sector_size: usize, slot_sectors: usize) -> Result<Self, LayoutError> {
        let valid_sector = sector_size.is_power_of_two()
            && (MIN_SECTOR_SIZE..=MAX_SECTOR_SIZE).contains(&sector_size);
        if !valid_sector {
            return Err(LayoutError::SectorSize { value: sector_size });
        }
        let max = Self::max_slot_sectors(sector_size);
        if !(1..=max).contains(&slot_sectors) {
            return Err(LayoutError::SlotSectors { value: slot_sectors, max, sector_size });
        }
        Ok(Self { sector_size, slot_sectors })
    }

    /// The most sectors per slot that keep a device of `sector_size` sectors within
    /// [`MAX_FLASH_SIZE`] (0 for a zero sector size).
    pub fn max_slot_sectors(sector_size: usize) -> usize {
        (MAX_FLASH_SIZE.checked_div(sector_size).unwrap_or(0).saturating_sub(RECORD_SECTORS))
            / SLOT_COUNT
    }

    /// The valid layout of `sector_size` sectors whose device is exactly `flash_size`
    /// bytes, if any.
    pub(super) fn of_size(flash_size: usize, sector_size: usize) -> Option<Self> {
        if !flash_size.is_multiple_of(sector_size) {
            return None;
        }
        let slot_total = (flash_size / sector_size).checked_sub(RECORD_SECTORS)?;
        if !slot_total.is_multiple_of(SLOT_COUNT) {
            return None;
        }
        Self::new(sector_size, slot_total / SLOT_COUNT).ok()
    }

    /// Total device size, bytes (saturating: only a layout that [`FlashLayout::new`]
    /// refuses can get near `usize::MAX`).
    pub fn flash_size(&self) -> usize {
        self.slot_sectors
            .saturating_mul(SLOT_COUNT)
            .saturating_add(RECORD_SECTORS)
            .saturating_mul(self.sector_size)
    }

    /// Largest image a slot holds, bytes.
    pub fn slot_capacity(&self) -> usize {
        self.slot_sectors.saturating_mul(self.sector_size).saturating_sub(SLOT_HEADER_LEN)
    }

    pub(super) fn slot_offset(&self, slot: usize) -> usize {
        (RECORD_SECTORS + slot * self.slot_sectors) * self.sector_size
    }

    pub(super) fn record_offset(&self, copy: usize) -> usize {
        copy * self.sector_size
    }

    /// A fresh, fully erased device with this layout.
    pub fn erased_flash(&self) -> NorFlash {
        NorFlash::erased(RECORD_SECTORS + SLOT_COUNT * self.slot_sectors, self.sector_size)
    }
}
