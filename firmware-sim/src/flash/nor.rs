//! A NOR flash device: erase sets a whole sector to `0xFF`, programming can only clear
//! bits, and power can be cut after a given amount of work to test what survives.

use core::fmt;

/// Value of an erased byte.
pub const ERASED: u8 = 0xFF;

/// Why a flash operation failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlashError {
    /// The access runs past the end of the device.
    OutOfBounds {
        /// First byte asked for.
        offset: usize,
        /// Bytes asked for.
        len: usize,
        /// Device size, bytes.
        size: usize,
    },
    /// An erase that does not start on a sector boundary.
    Unaligned {
        /// The offset given.
        offset: usize,
    },
    /// Programming would have to set a bit that is 0 (the byte was not erased).
    NotErased {
        /// Offset of the first offending byte.
        offset: usize,
    },
    /// The simulated power cut happened during this operation; it was left half done.
    PowerCut,
}

impl fmt::Display for FlashError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlashError::OutOfBounds { offset, len, size } => {
                write!(f, "flash access {offset}+{len} is past the end ({size} bytes)")
            }
            FlashError::Unaligned { offset } => {
                write!(f, "erase at {offset} is not on a sector boundary")
            }
            FlashError::NotErased { offset } => {
                write!(f, "programming byte {offset} would set bits that are not erased")
            }
            FlashError::PowerCut => f.write_str("power was cut during the operation"),
        }
    }
}

impl core::error::Error for FlashError {}

/// A simulated NOR flash. Work is counted in bytes (one per byte programmed, one per
/// byte erased); with [`NorFlash::cut_after_bytes`] set, power fails once that much
/// work is done, leaving the operation in progress partly applied.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NorFlash {
    bytes: Vec<u8>,
    sector_size: usize,
    work_done: usize,
    cut_after_bytes: Option<usize>,
}

impl NorFlash {
    /// A fully erased device of `sectors` sectors of `sector_size` bytes.
    pub fn erased(sectors: usize, sector_size: usize) -> Self {
        Self::from_bytes(vec![ERASED; sectors * sector_size], sector_size)
    }

    /// A device with the given contents (e.g. read from a flash file); `bytes.len()`
    /// should be a whole number of sectors.
    pub fn from_bytes(bytes: Vec<u8>, sector_size: usize) -> Self {
        Self { bytes, sector_size: sector_size.max(1), work_done: 0, cut_after_bytes: None }
    }

    /// Device size, bytes.
    pub fn size(&self) -> usize {
        self.bytes.len()
    }

    /// Erase-sector size, bytes.
    pub fn sector_size(&self) -> usize {
        self.sector_size
    }

    /// The whole contents.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Bytes of work (programmed + erased) done since creation.
    pub fn work_done(&self) -> usize {
        self.work_done
    }

    /// Cut power once `limit` bytes of work have been done in all (`None`: never).
    pub fn cut_after_bytes(&mut self, limit: Option<usize>) {
        self.cut_after_bytes = limit;
    }

    fn check(&self, offset: usize, len: usize) -> Result<(), FlashError> {
        match offset.checked_add(len) {
            Some(end) if end <= self.bytes.len() => Ok(()),
            _ => Err(FlashError::OutOfBounds { offset, len, size: self.bytes.len() }),
        }
    }

    /// How much of `len` bytes of work can still be done before the cut.
    fn budget(&self, len: usize) -> usize {
        self.cut_after_bytes.map_or(len, |limit| limit.saturating_sub(self.work_done).min(len))
    }

    /// Reads `len` bytes at `offset`.
    pub fn read(&self, offset: usize, len: usize) -> Result<&[u8], FlashError> {
        self.check(offset, len)?;
        Ok(&self.bytes[offset..offset + len])
    }

    /// Erases the sectors covering `offset..offset + len`; `offset` must be on a sector
    /// boundary. A power cut leaves the sector in progress erased only up to the cut.
    pub fn erase(&mut self, offset: usize, len: usize) -> Result<(), FlashError> {
        if !offset.is_multiple_of(self.sector_size) {
            return Err(FlashError::Unaligned { offset });
        }
        let len = len.div_ceil(self.sector_size) * self.sector_size;
        self.check(offset, len)?;
        let allowed = self.budget(len);
        self.bytes[offset..offset + allowed].fill(ERASED);
        self.work_done += allowed;
        if allowed < len { Err(FlashError::PowerCut) } else { Ok(()) }
    }

    /// Programs `data` at `offset`. Every byte must be erasable-compatible (no bit may
    /// go from 0 to 1); the check is made before anything is written. A power cut
    /// leaves only the bytes before it programmed.
    pub fn program(&mut self, offset: usize, data: &[u8]) -> Result<(), FlashError> {
        self.check(offset, data.len())?;
        let allowed = self.budget(data.len());
        let target = &mut self.bytes[offset..offset + data.len()];
        if let Some(i) = target.iter().zip(data).position(|(&old, &new)| old & new != new) {
            return Err(FlashError::NotErased { offset: offset + i });
        }
        for (old, &new) in target.iter_mut().zip(data).take(allowed) {
            *old &= new;
        }
        self.work_done += allowed;
        if allowed < data.len() { Err(FlashError::PowerCut) } else { Ok(()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn programming_only_clears_bits() {
        let mut f = NorFlash::erased(2, 16);
        f.program(3, &[0b1010_1010]).unwrap();
        // Clearing more bits of the same byte is allowed...
        f.program(3, &[0b1000_1000]).unwrap();
        assert_eq!(f.read(3, 1).unwrap(), &[0b1000_1000]);
        // ...setting one back is not, and nothing is written.
        assert_eq!(f.program(2, &[0x00, 0xFF]), Err(FlashError::NotErased { offset: 3 }));
        assert_eq!(f.read(2, 1).unwrap(), &[0xFF]);
        f.erase(0, 1).unwrap();
        assert!(f.read(0, 16).unwrap().iter().all(|&b| b == ERASED));
    }

    #[test]
    fn bounds_and_alignment_are_errors() {
        let mut f = NorFlash::erased(2, 16);
        assert_eq!(f.erase(8, 16), Err(FlashError::Unaligned { offset: 8 }));
        assert!(matches!(f.program(30, &[0, 0, 0]), Err(FlashError::OutOfBounds { .. })));
        assert!(matches!(f.read(usize::MAX, 2), Err(FlashError::OutOfBounds { .. })));
    }

    #[test]
    fn power_cut_leaves_the_operation_half_done() {
        let mut f = NorFlash::erased(2, 16);
        f.cut_after_bytes(Some(5));
        assert_eq!(f.program(0, &[0; 8]), Err(FlashError::PowerCut));
        assert_eq!(f.read(0, 8).unwrap(), &[0, 0, 0, 0, 0, 0xFF, 0xFF, 0xFF]);
        assert_eq!(f.program(8, &[0]), Err(FlashError::PowerCut));
        assert_eq!(f.read(8, 1).unwrap(), &[0xFF]);
        let mut f = NorFlash::from_bytes(vec![0; 32], 16);
        f.cut_after_bytes(Some(20));
        assert_eq!(f.erase(0, 32), Err(FlashError::PowerCut));
        assert!(f.read(0, 20).unwrap().iter().all(|&b| b == ERASED));
        assert!(f.read(20, 12).unwrap().iter().all(|&b| b == 0));
    }
}
