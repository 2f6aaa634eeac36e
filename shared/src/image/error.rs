//! Why an image was refused: [`ImageError`], one variant per check of
//! [`Image::new_checked`](super::Image::new_checked) in check order, and the shape and
//! control setting a mismatch names.

use core::fmt;

use super::{FIRST_RELATIVE_OBS_VERSION, VERSION};

/// Which shape in the header disagrees with the scenario or with [`nets`](crate::nets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// K differs from the scenario's user count.
    Users,
    /// L differs from the scenario's segment count (or exceeds
    /// [`MAX_SEGMENTS`](crate::limits::MAX_SEGMENTS)).
    Segments,
    /// D, H, P or the policy width differs from [`nets`](crate::nets).
    NetworkWidth,
    /// The weights section's length differs from what the shapes need.
    WeightsLength,
}

/// A control setting the image header repeats from its scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlSetting {
    /// K, the number of users.
    Users,
    /// L, the number of segments.
    Segments,
    /// T, ticks between two allocations.
    AllocationPeriod,
    /// δmax, the largest focal move per tick, metres.
    MaxFocalStep,
    /// σ of the localization error the user tracking assumes, metres.
    LocalizationSigma,
    /// The users' step the tracking assumes, metres (compared when σ > 0).
    MobilityStep,
    /// Ticks between two user steps the tracking assumes (compared when σ > 0).
    MobilityEvery,
}

impl ControlSetting {
    /// The setting as a reader knows it, and its unit.
    fn name_and_unit(self) -> (&'static str, &'static str) {
        match self {
            ControlSetting::Users => ("K (users)", ""),
            ControlSetting::Segments => ("L (segments)", ""),
            ControlSetting::AllocationPeriod => ("T (allocation period)", " ticks"),
            ControlSetting::MaxFocalStep => ("δmax (max focal step)", " m"),
            ControlSetting::LocalizationSigma => ("localization σ (localization.sigma_m)", " m"),
            ControlSetting::MobilityStep => ("the users' step (mobility.step_m)", " m"),
            ControlSetting::MobilityEvery => ("ticks per user step (mobility.every_ticks)", ""),
        }
    }

    /// Whether the values are f32 bit patterns.
    fn is_real(self) -> bool {
        matches!(
            self,
            ControlSetting::MaxFocalStep
                | ControlSetting::LocalizationSigma
                | ControlSetting::MobilityStep
        )
    }
}

/// Why an image was refused: one variant per check of
/// [`Image::new_checked`](super::Image::new_checked) (in check order), then the signature
/// checks of [`Image::verify_signature`](super::Image::verify_signature).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ImageError {
    /// The first four bytes are not [`MAGIC`](super::MAGIC) (or the buffer is shorter than
    /// four bytes).
    BadMagic,
    /// The format version is not [`VERSION`](super::VERSION).
    UnsupportedVersion {
        /// The version the image declares.
        found: u16,
    },
    /// The buffer is shorter than the sections the prefix declares, or a declared
    /// length is impossible (header over [`MAX_HEADER_LEN`](super::MAX_HEADER_LEN),
    /// signature neither 0 nor 64).
    Truncated {
        /// Bytes the image needs (saturated at `usize::MAX`).
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// The SHA-256 of prefix, header and weights differs from the stored digest.
    DigestMismatch,
    /// The postcard header does not decode, or does not fill its section exactly.
    BadHeader,
    /// The header decodes but one of its own numbers is NaN, infinite or negative.
    HeaderValue {
        /// The header field ([`ImageHeader::invalid_value`](super::ImageHeader::invalid_value)).
        field: &'static str,
    },
    /// The image was trained for another scenario (the fingerprints differ).
    FingerprintMismatch {
        /// The image's fingerprint.
        image: u64,
        /// The running scenario's fingerprint.
        scenario: u64,
    },
    /// The fingerprints agree but one of the control settings the image was trained
    /// with (K, L, T, δmax, or the user tracking's σ and mobility) differs from the
    /// scenario's.
    ControlMismatch {
        /// Which setting.
        setting: ControlSetting,
        /// The image's value (metres as f32 bits).
        image: u32,
        /// The scenario's value (metres as f32 bits).
        scenario: u32,
    },
    /// A network shape differs from the scenario or from [`nets`](crate::nets).
    ShapeMismatch(Shape),
    /// A stored f32 (weight, scale, bias or vector entry) is NaN or infinite.
    NonFiniteWeight {
        /// Byte offset of the first bad value in the image.
        offset: usize,
    },
    /// An int8 weight is −128 (outside the symmetric range [−127, 127]).
    Int8OutOfRange {
        /// Byte offset of the first bad value in the image.
        offset: usize,
    },
    /// A verifying key was given but the image carries no signature.
    Unsigned,
    /// The signature does not verify under the given key.
    BadSignature,
    /// The image's security counter is below the device's anti-rollback floor (the
    /// counter of the image it booted last), from
    /// [`Image::check_security_counter`](super::Image::check_security_counter).
    RolledBack {
        /// The image's [`ImageHeader::security_counter`](super::ImageHeader::security_counter).
        counter: u32,
        /// The device's floor.
        floor: u32,
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ImageError::BadMagic => write!(f, "not a Tessera policy image (bad magic)"),
            ImageError::UnsupportedVersion { found } if found < FIRST_RELATIVE_OBS_VERSION => {
                write!(
                    f,
                    "image format version {found} is older than this build's {VERSION}: its \
                     policies read another observation layout; retrain the policy"
                )
            }
            ImageError::UnsupportedVersion { found } if found < VERSION => write!(
                f,
                "image format version {found} is older than this build's {VERSION} (its \
                 header lacks the user tracking settings{}): re-export the policy with \
                 `tessera-train export`",
                if found < 3 { " and the security counter" } else { "" }
            ),
            ImageError::UnsupportedVersion { found } => {
                write!(
                    f,
                    "image format version {found} is not supported (this build reads {VERSION})"
                )
            }
            ImageError::Truncated { needed, available } => {
                write!(f, "image truncated: needs {needed} bytes, {available} available")
            }
            ImageError::DigestMismatch => write!(f, "image digest mismatch (corrupted)"),
            ImageError::BadHeader => write!(f, "image header does not decode"),
            ImageError::HeaderValue { field } => {
                write!(f, "image header field `{field}` is NaN, infinite or negative")
            }
            ImageError::FingerprintMismatch { image, scenario } => write!(
                f,
                "image was trained for scenario {image:016x}, this one is {scenario:016x}"
            ),
            ImageError::ControlMismatch { setting, image, scenario } => {
                let (what, unit) = setting.name_and_unit();
                write!(f, "image was trained with {what} ")?;
                if setting.is_real() {
                    let (i, s) = (f32::from_bits(image), f32::from_bits(scenario));
                    write!(f, "{i}{unit}, this scenario has {s}{unit}")
                } else {
                    write!(f, "{image}{unit}, this scenario has {scenario}{unit}")
                }
            }
            ImageError::ShapeMismatch(shape) => {
                write!(f, "image network shape mismatch: {shape:?}")
            }
            ImageError::NonFiniteWeight { offset } => {
                write!(f, "non-finite weight at image byte {offset}")
            }
            ImageError::Int8OutOfRange { offset } => {
                write!(f, "int8 weight -128 at image byte {offset}")
            }
            ImageError::Unsigned => write!(f, "a signature is required but the image is unsigned"),
            ImageError::BadSignature => write!(f, "image signature does not verify"),
            ImageError::RolledBack { counter, floor } => write!(
                f,
                "image security counter {counter} is below the device's anti-rollback floor \
                 {floor} (the counter of the image it booted last): refusing a rollback"
            ),
        }
    }
}

impl core::error::Error for ImageError {}
