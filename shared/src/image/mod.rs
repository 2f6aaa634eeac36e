//! The flash image of a trained policy (format v4): the allocator and the L low-level
//! policies with their scenario fingerprint, an anti-rollback security counter, an
//! integrity digest and an optional Ed25519 signature. The byte table and the
//! versioning rule are in the crate README.
//!
//! Parse untrusted bytes (a flash slot) with [`Image::new_checked`]: it runs every
//! check in a fixed order (magic → version → lengths → digest → header → fingerprint →
//! shapes → weights) and the first that fails is the returned [`ImageError`]. Once it
//! returns `Ok`, no getter panics and every view covers exactly its parameter. Weights
//! are never copied: the views read little-endian values in place, so an image in
//! memory-mapped flash costs no RAM. The writer (feature `std`) is [`write_image`].

mod error;
mod view;
#[cfg(feature = "std")]
mod write;

use ed25519_dalek::Signature;
pub use ed25519_dalek::VerifyingKey;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

#[cfg(feature = "std")]
pub use ed25519_dalek::SigningKey;
pub use error::{ControlSetting, ImageError, Shape};
use view::ParamView;
pub use view::{AllocatorView, DenseView, LeF32s, Matrix, PolicyView, Quantization};
#[cfg(feature = "std")]
pub use write::{
    AllocatorWeights, DenseWeights, ImageOptions, NetworkWeights, PolicyWeights, WriteError,
    write_image,
};

use crate::limits::MAX_SEGMENTS;
use crate::nets;
use crate::scenario::Scenario;

/// The first four bytes of every image.
pub const MAGIC: [u8; 4] = *b"TSRF";
/// The format version this parser reads (and the writer writes). Version 4: the header
/// also carries the user tracking the policy was trained with (localization σ and the
/// users' mobility, [`ImageHeader::loc_sigma_m`]). Versions 3 (no tracking settings) and
/// 2 (no security counter either) have the same networks and observations; version 1
/// (absolute low-level observations) does not. All are refused with
/// [`ImageError::UnsupportedVersion`].
pub const VERSION: u16 = 4;
/// The first version whose networks read the current observation layout: older images
/// need a retraining, newer ones below [`VERSION`] only a re-export.
const FIRST_RELATIVE_OBS_VERSION: u16 = 2;
/// Bytes of the SHA-256 digest.
pub const DIGEST_LEN: usize = 32;
/// Bytes of an Ed25519 signature.
pub const SIGNATURE_LEN: usize = 64;
/// Most bytes the postcard header may take (its v4 encoding needs at most 55).
pub const MAX_HEADER_LEN: usize = 64;

/// Named byte ranges of the fixed prefix (little-endian integers), and the variable
/// sections after it.
mod field {
    use core::ops::Range;

    pub type Field = Range<usize>;

    pub const MAGIC: Field = 0..4;
    pub const VERSION: Field = 4..6;
    pub const HEADER_LEN: Field = 6..8;
    pub const WEIGHTS_LEN: Field = 8..12;
    pub const SIGNATURE_LEN: Field = 12..14;
    pub const PREFIX_LEN: usize = SIGNATURE_LEN.end;

    pub const fn header(header_len: usize) -> Field {
        PREFIX_LEN..PREFIX_LEN + header_len
    }

    pub const fn weights(header_len: usize, weights_len: usize) -> Field {
        let start = header(header_len).end;
        start..start + weights_len
    }

    pub const fn digest(header_len: usize, weights_len: usize) -> Field {
        let start = weights(header_len, weights_len).end;
        start..start + super::DIGEST_LEN
    }

    pub const fn signature(header_len: usize, weights_len: usize, signature_len: usize) -> Field {
        let start = digest(header_len, weights_len).end;
        start..start + signature_len
    }
}

/// Bytes of the fixed prefix (magic, version, section lengths).
pub const PREFIX_LEN: usize = field::PREFIX_LEN;

/// The structured part of an image, postcard-encoded after the prefix.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageHeader {
    /// [`Scenario::fingerprint`] of the scenario the policy was trained for.
    pub fingerprint: u64,
    /// K: users.
    pub users: u8,
    /// L: segments (one low-level policy each).
    pub segments: u8,
    /// T: ticks between two allocations.
    pub allocation_period_ticks: u16,
    /// δmax: largest focal-point move per tick and axis, metres.
    pub max_focal_step_m: f32,
    /// g: the geometric move toward the user per tick and axis, metres, added to the
    /// policy's action (`tessera_shared::steering`); 0 is the paper's action. Finite, ≥ 0.
    pub tracking_step_m: f32,
    /// Whether the decision adds the compatibility prior `α · Σ_l C[b_l, l]`.
    pub compat_prior: bool,
    /// α of the compatibility prior at the end of training (used when `compat_prior`).
    pub compat_alpha: f32,
    /// How the weight matrices are stored.
    pub quantization: Quantization,
    /// D, the allocator's width ([`nets::MODEL_DIM`]).
    pub model_dim: u16,
    /// H, attention heads ([`nets::HEADS`]).
    pub heads: u8,
    /// P, the pair network's width ([`nets::PAIR_HIDDEN`]).
    pub pair_hidden: u16,
    /// Hidden width of the low-level policies ([`nets::POLICY_HIDDEN`]).
    pub policy_hidden: u16,
    /// Anti-rollback security counter (MCUboot's "security counter"): a device that
    /// verifies signatures refuses an image whose counter is below that of the image it
    /// booted last ([`Image::check_security_counter`]). Covered by the digest, so by the
    /// signature.
    pub security_counter: u32,
    /// σ of the localization error the device's user tracking assumes, metres per
    /// horizontal axis (the scenario's `localization.sigma_m`; 0: a held position is the
    /// last fix). With the two mobility fields it fixes the tracking gain
    /// (`tessera_shared::tracking::gain_for`).
    pub loc_sigma_m: f32,
    /// The users' random-walk step the tracking assumes, metres (`mobility.step_m`).
    pub mobility_step_m: f32,
    /// Ticks between two user steps the tracking assumes (`mobility.every_ticks`).
    pub mobility_every_ticks: u16,
}

impl ImageHeader {
    /// The first of the header's own numbers that is unusable (NaN, infinite or
    /// negative), by field name: `compat_alpha` (α), `tracking_step_m` (g),
    /// `loc_sigma_m` (σ) or `mobility_step_m`; `None` when all four are finite and ≥ 0.
    pub fn invalid_value(&self) -> Option<&'static str> {
        let values = [
            ("compat_alpha", self.compat_alpha),
            ("tracking_step_m", self.tracking_step_m),
            ("loc_sigma_m", self.loc_sigma_m),
            ("mobility_step_m", self.mobility_step_m),
        ];
        values.into_iter().find(|(_, x)| !(x.is_finite() && *x >= 0.0)).map(|(field, _)| field)
    }

    /// Bytes the weights section must have for this header's shapes.
    pub const fn weights_len(&self) -> usize {
        self.quantization.weights_bytes(self.segments as usize)
    }
}

/// A checked policy image over any byte buffer (typically `&'static [u8]` in flash).
/// Bytes after the image's end (an erased slot tail) are ignored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Image<T: AsRef<[u8]>> {
    buffer: T,
    header: ImageHeader,
    header_len: usize,
    weights_len: usize,
    signature_len: usize,
}

fn le_u16(bytes: &[u8], f: field::Field) -> u16 {
    let mut b = [0; 2];
    if let Some(s) = bytes.get(f) {
        b.copy_from_slice(s);
    }
    u16::from_le_bytes(b)
}

fn le_u32(bytes: &[u8], f: field::Field) -> u32 {
    let mut b = [0; 4];
    if let Some(s) = bytes.get(f) {
        b.copy_from_slice(s);
    }
    u32::from_le_bytes(b)
}

impl<T: AsRef<[u8]>> Image<T> {
    /// Parses and checks `buffer` as an image for `scenario`. The checks run in the
    /// order of [`ImageError`]'s variants; the first failure is returned. Work is one
    /// SHA-256 over the image plus one pass over the weights.
    pub fn new_checked(buffer: T, scenario: &Scenario) -> Result<Self, ImageError> {
        let bytes = buffer.as_ref();
        if bytes.get(field::MAGIC) != Some(&MAGIC[..]) {
            return Err(ImageError::BadMagic);
        }
        let available = bytes.len();
        if available < PREFIX_LEN {
            return Err(ImageError::Truncated { needed: PREFIX_LEN, available });
        }
        let version = le_u16(bytes, field::VERSION);
        if version != VERSION {
            return Err(ImageError::UnsupportedVersion { found: version });
        }
        let header_len = usize::from(le_u16(bytes, field::HEADER_LEN));
        let weights_len = le_u32(bytes, field::WEIGHTS_LEN) as usize;
        let signature_len = usize::from(le_u16(bytes, field::SIGNATURE_LEN));
        let needed = PREFIX_LEN
            .saturating_add(header_len)
            .saturating_add(weights_len)
            .saturating_add(DIGEST_LEN)
            .saturating_add(signature_len);
        let plausible =
            header_len <= MAX_HEADER_LEN && (signature_len == 0 || signature_len == SIGNATURE_LEN);
        if !plausible || needed > available {
            return Err(ImageError::Truncated { needed, available });
        }
        let signed_part = bytes.get(..field::weights(header_len, weights_len).end);
        let digest = bytes.get(field::digest(header_len, weights_len));
        if signed_part.map(Sha256::digest).as_deref() != digest {
            return Err(ImageError::DigestMismatch);
        }
        let header_bytes = bytes.get(field::header(header_len)).unwrap_or_default();
        let header = match postcard::take_from_bytes::<ImageHeader>(header_bytes) {
            Ok((h, [])) => h,
            _ => return Err(ImageError::BadHeader),
        };
        if let Some(field) = header.invalid_value() {
            return Err(ImageError::HeaderValue { field });
        }
        check_scenario(&header, scenario)?;
        check_shapes(&header, scenario, weights_len)?;
        let image = Image { buffer, header, header_len, weights_len, signature_len };
        image.check_weights()?;
        Ok(image)
    }

    fn check_weights(&self) -> Result<(), ImageError> {
        let weights = self.weights_bytes();
        let base = field::weights(self.header_len, self.weights_len).start;
        let offset_of = |s: &[u8]| base + (s.as_ptr() as usize - weights.as_ptr() as usize);
        let q = self.header.quantization;
        let mut rest = weights;
        let check = |views: &[ParamView<'_>]| {
            for v in views {
                for floats in v.floats() {
                    if let Some(i) = floats.iter().position(|x| !x.is_finite()) {
                        let at = floats.slice(i, 1).as_bytes();
                        return Err(ImageError::NonFiniteWeight { offset: offset_of(at) });
                    }
                }
                let ints = v.int8_values();
                if let Some(i) = ints.iter().position(|&b| b == 0x80) {
                    return Err(ImageError::Int8OutOfRange { offset: offset_of(ints) + i });
                }
            }
            Ok(())
        };
        let shape_err = ImageError::ShapeMismatch(Shape::WeightsLength);
        let (alloc, r) = view::split_params(rest, &nets::ALLOCATOR_PARAMS, q).ok_or(shape_err)?;
        check(&alloc)?;
        rest = r;
        for _ in 0..self.header.segments {
            let (policy, r) = view::split_params(rest, &nets::POLICY_PARAMS, q).ok_or(shape_err)?;
            check(&policy)?;
            rest = r;
        }
        Ok(())
    }

    /// The decoded header.
    pub fn header(&self) -> &ImageHeader {
        &self.header
    }

    /// Total bytes of the image (prefix to signature), ≤ the buffer's length.
    pub fn len(&self) -> usize {
        field::signature(self.header_len, self.weights_len, self.signature_len).end
    }

    /// Always false: an image has at least a prefix and a digest.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The image's own bytes, without any slot tail after it.
    pub fn as_bytes(&self) -> &[u8] {
        self.buffer.as_ref().get(..self.len()).unwrap_or_default()
    }

    /// The stored SHA-256 digest of prefix, header and weights.
    pub fn digest(&self) -> [u8; DIGEST_LEN] {
        let mut d = [0; DIGEST_LEN];
        if let Some(s) = self.buffer.as_ref().get(field::digest(self.header_len, self.weights_len))
        {
            d.copy_from_slice(s);
        }
        d
    }

    /// The signature bytes, when the image is signed.
    pub fn signature(&self) -> Option<[u8; SIGNATURE_LEN]> {
        let f = field::signature(self.header_len, self.weights_len, self.signature_len);
        let s = self.buffer.as_ref().get(f)?;
        let mut out = [0; SIGNATURE_LEN];
        (s.len() == SIGNATURE_LEN).then(|| {
            out.copy_from_slice(s);
            out
        })
    }

    /// Checks the Ed25519 signature (over the 32 digest bytes) against `key`, with
    /// strict verification (no malleable or small-order encodings).
    pub fn verify_signature(&self, key: &VerifyingKey) -> Result<(), ImageError> {
        let sig = self.signature().ok_or(ImageError::Unsigned)?;
        key.verify_strict(&self.digest(), &Signature::from_bytes(&sig))
            .map_err(|_| ImageError::BadSignature)
    }

    /// Anti-rollback: `Ok` when the image's [`ImageHeader::security_counter`] is at
    /// least `floor` (the counter of the image the device booted last), else
    /// [`ImageError::RolledBack`]. Only meaningful after [`Image::verify_signature`]: an
    /// unsigned counter is anyone's to raise.
    pub fn check_security_counter(&self, floor: u32) -> Result<(), ImageError> {
        let counter = self.header.security_counter;
        if counter < floor { Err(ImageError::RolledBack { counter, floor }) } else { Ok(()) }
    }

    fn weights_bytes(&self) -> &[u8] {
        self.buffer
            .as_ref()
            .get(field::weights(self.header_len, self.weights_len))
            .unwrap_or_default()
    }

    /// The allocator's layers, read in place.
    pub fn allocator(&self) -> AllocatorView<'_> {
        let q = self.header.quantization;
        match view::split_params(self.weights_bytes(), &nets::ALLOCATOR_PARAMS, q) {
            Some((p, _)) => AllocatorView::from_params(&p),
            // Unreachable for a checked image: the weights length was verified.
            None => AllocatorView::from_params(
                &[ParamView::Vector(LeF32s::default()); nets::ALLOCATOR_PARAMS.len()],
            ),
        }
    }

    /// The low-level policy of segment `l`, read in place; `None` for l ≥ L.
    pub fn policy(&self, l: usize) -> Option<PolicyView<'_>> {
        if l >= usize::from(self.header.segments) {
            return None;
        }
        let q = self.header.quantization;
        let start = q.allocator_bytes() + l * q.policy_bytes();
        let bytes = self.weights_bytes().get(start..)?;
        let (p, _) = view::split_params(bytes, &nets::POLICY_PARAMS, q)?;
        Some(PolicyView::from_params(&p))
    }

    /// The underlying buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }
}

fn check_scenario(h: &ImageHeader, s: &Scenario) -> Result<(), ImageError> {
    let fingerprint = s.fingerprint().0;
    if h.fingerprint != fingerprint {
        return Err(ImageError::FingerprintMismatch {
            image: h.fingerprint,
            scenario: fingerprint,
        });
    }
    let c = &s.control;
    let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    let settings = [
        (ControlSetting::Users, u32::from(h.users), count(s.user_count())),
        (ControlSetting::Segments, u32::from(h.segments), count(s.segment_count())),
        (
            ControlSetting::AllocationPeriod,
            u32::from(h.allocation_period_ticks),
            u32::from(c.allocation_period_ticks),
        ),
        (ControlSetting::MaxFocalStep, h.max_focal_step_m.to_bits(), c.max_focal_step_m.to_bits()),
        (
            ControlSetting::LocalizationSigma,
            h.loc_sigma_m.to_bits(),
            s.localization.sigma_m.to_bits(),
        ),
    ];
    // The mobility only enters the tracking gain when fixes are noisy (σ > 0).
    let tracked = [
        (ControlSetting::MobilityStep, h.mobility_step_m.to_bits(), s.mobility.step_m.to_bits()),
        (
            ControlSetting::MobilityEvery,
            u32::from(h.mobility_every_ticks),
            u32::from(s.mobility.every_ticks),
        ),
    ];
    let tracked = if h.loc_sigma_m > 0.0 { &tracked[..] } else { &[] };
    let mut settings = settings.iter().chain(tracked).copied();
    match settings.find(|(_, image, scenario)| image != scenario) {
        Some((setting, image, scenario)) => {
            Err(ImageError::ControlMismatch { setting, image, scenario })
        }
        None => Ok(()),
    }
}

fn check_shapes(h: &ImageHeader, s: &Scenario, weights_len: usize) -> Result<(), ImageError> {
    let fail = |shape| Err(ImageError::ShapeMismatch(shape));
    if usize::from(h.users) != s.user_count() || usize::from(h.users) > crate::limits::MAX_USERS {
        return fail(Shape::Users);
    }
    if usize::from(h.segments) != s.segment_count() || usize::from(h.segments) > MAX_SEGMENTS {
        return fail(Shape::Segments);
    }
    let widths_agree = usize::from(h.model_dim) == nets::MODEL_DIM
        && usize::from(h.heads) == nets::HEADS
        && usize::from(h.pair_hidden) == nets::PAIR_HIDDEN
        && usize::from(h.policy_hidden) == nets::POLICY_HIDDEN;
    if !widths_agree {
        return fail(Shape::NetworkWidth);
    }
    if weights_len != h.weights_len() {
        return fail(Shape::WeightsLength);
    }
    Ok(())
}

#[cfg(all(test, feature = "std"))]
mod tests;
