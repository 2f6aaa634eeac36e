//! The image writer (feature `std`): what the trainer's export calls. Its input is
//! plain `Vec<f32>` per layer in the `docs/NETWORKS.md` order.

use std::vec::Vec;

use ed25519_dalek::{Signer, SigningKey};
use sha2::{Digest, Sha256};

use super::{
    AllocatorView, DIGEST_LEN, DenseView, MAGIC, MAX_HEADER_LEN, PREFIX_LEN, PolicyView,
    Quantization, SIGNATURE_LEN, VERSION,
};
use crate::nets::{self, Param};
use crate::rng::SplitMix64;
use crate::scenario::Scenario;

/// One dense layer `y = W x + b`: `weight` row-major `[outputs][inputs]`, `bias`
/// `[outputs]`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct DenseWeights {
    /// Row-major `[outputs][inputs]`.
    pub weight: Vec<f32>,
    /// `[outputs]`.
    pub bias: Vec<f32>,
}

/// The allocator's parameters, fields named as in `docs/NETWORKS.md` (shapes in
/// [`nets::ALLOCATOR_PARAMS`]).
#[derive(Clone, Debug, PartialEq, Default)]
#[allow(missing_docs)] // Field names are the parameter names of `docs/NETWORKS.md`.
pub struct AllocatorWeights {
    pub embed: DenseWeights,
    pub q: DenseWeights,
    pub k: DenseWeights,
    pub v: DenseWeights,
    pub o: DenseWeights,
    pub ln_gamma: Vec<f32>,
    pub ln_beta: Vec<f32>,
    pub ps: DenseWeights,
    pub pu: DenseWeights,
    pub qs: DenseWeights,
    pub qu: DenseWeights,
    pub pair: DenseWeights,
    pub v0: DenseWeights,
    pub count_table: Vec<f32>,
}

/// One low-level policy's parameters (shapes in [`nets::POLICY_PARAMS`]).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PolicyWeights {
    /// `Dense(9→256)`.
    pub l1: DenseWeights,
    /// `Dense(256→256)`.
    pub l2: DenseWeights,
    /// `Dense(256→3)`, the mean head.
    pub l3: DenseWeights,
}

impl DenseWeights {
    /// The layer an image stores, read back (int8 weights dequantized).
    pub fn from_view(view: &DenseView<'_>) -> Self {
        let (rows, cols) = (view.outputs(), view.inputs());
        let weight = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| view.weight_at(r, c).unwrap_or(0.0)))
            .collect();
        Self { weight, bias: view.bias().iter().collect() }
    }
}

impl AllocatorWeights {
    /// The allocator an image stores, read back (int8 weights dequantized).
    pub fn from_view(v: &AllocatorView<'_>) -> Self {
        let dense = DenseWeights::from_view;
        Self {
            embed: dense(&v.embed),
            q: dense(&v.q),
            k: dense(&v.k),
            v: dense(&v.v),
            o: dense(&v.o),
            ln_gamma: v.ln_gamma.iter().collect(),
            ln_beta: v.ln_beta.iter().collect(),
            ps: dense(&v.ps),
            pu: dense(&v.pu),
            qs: dense(&v.qs),
            qu: dense(&v.qu),
            pair: dense(&v.pair),
            v0: dense(&v.v0),
            count_table: v.count_table.iter().collect(),
        }
    }
}

impl PolicyWeights {
    /// A low-level policy an image stores, read back (int8 weights dequantized).
    pub fn from_view(v: &PolicyView<'_>) -> Self {
        let dense = DenseWeights::from_view;
        Self { l1: dense(&v.l1), l2: dense(&v.l2), l3: dense(&v.l3) }
    }
}

/// Everything an image stores: the allocator and one policy per segment, in order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct NetworkWeights {
    /// The high-level allocator.
    pub allocator: AllocatorWeights,
    /// The low-level policies, segment order (L of them).
    pub policies: Vec<PolicyWeights>,
}

/// A stored parameter's values, borrowed from the weight structs.
enum Values<'a> {
    Dense(&'a DenseWeights),
    Vector(&'a [f32]),
}

impl AllocatorWeights {
    fn values(&self) -> [Values<'_>; nets::ALLOCATOR_PARAMS.len()] {
        use Values::{Dense as D, Vector as V};
        [
            D(&self.embed),
            D(&self.q),
            D(&self.k),
            D(&self.v),
            D(&self.o),
            V(&self.ln_gamma),
            V(&self.ln_beta),
            D(&self.ps),
            D(&self.pu),
            D(&self.qs),
            D(&self.qu),
            D(&self.pair),
            D(&self.v0),
            V(&self.count_table),
        ]
    }

    /// Seeded random parameters (uniform ±1/√inputs, layer-norm γ near 1): for tests
    /// and benchmarks until a trained policy exists.
    pub fn random(seed: u64) -> Self {
        let mut r = SplitMix64::new(seed ^ 0xa11c_a70e);
        let mut p =
            nets::ALLOCATOR_PARAMS.iter().map(|(name, param)| random_param(&mut r, name, *param));
        let mut d = || p.next().unwrap_or_default();
        let (embed, q, k, v, o) = (d(), d(), d(), d(), d());
        let (ln_gamma, ln_beta) = (d().bias, d().bias);
        let (ps, pu, qs, qu, pair, v0) = (d(), d(), d(), d(), d(), d());
        let count_table = d().bias;
        Self { embed, q, k, v, o, ln_gamma, ln_beta, ps, pu, qs, qu, pair, v0, count_table }
    }
}

impl PolicyWeights {
    fn values(&self) -> [Values<'_>; nets::POLICY_PARAMS.len()] {
        [Values::Dense(&self.l1), Values::Dense(&self.l2), Values::Dense(&self.l3)]
    }

    /// Seeded random parameters (uniform ±1/√inputs).
    pub fn random(seed: u64) -> Self {
        let mut r = SplitMix64::new(seed ^ 0x9017_c1e5);
        let mut p =
            nets::POLICY_PARAMS.iter().map(|(name, param)| random_param(&mut r, name, *param));
        let mut d = || p.next().unwrap_or_default();
        Self { l1: d(), l2: d(), l3: d() }
    }
}

impl NetworkWeights {
    /// Seeded random networks for `segments` policies.
    pub fn random(segments: usize, seed: u64) -> Self {
        Self {
            allocator: AllocatorWeights::random(seed),
            policies: (0..segments as u64)
                .map(|l| PolicyWeights::random(seed.wrapping_add(l + 1)))
                .collect(),
        }
    }
}

/// A seeded random parameter; vectors come back in `bias` (γ near 1, others small).
fn random_param(r: &mut SplitMix64, name: &str, param: Param) -> DenseWeights {
    match param {
        Param::Dense { inputs, outputs } => {
            let bound = 1.0 / (inputs as f32).sqrt();
            DenseWeights {
                weight: (0..inputs * outputs).map(|_| r.next_signed_f32() * bound).collect(),
                bias: (0..outputs).map(|_| r.next_signed_f32() * bound).collect(),
            }
        }
        Param::Vector { len } => {
            let centre = if name == "ln.gamma" { 1.0 } else { 0.0 };
            DenseWeights {
                weight: Vec::new(),
                bias: (0..len).map(|_| centre + 0.1 * r.next_signed_f32()).collect(),
            }
        }
    }
}

/// How to write an image.
#[derive(Clone, Copy, Debug)]
pub struct ImageOptions<'k> {
    /// f32 or int8 weight matrices.
    pub quantization: Quantization,
    /// Whether the device adds the compatibility prior to the allocator's Q.
    pub compat_prior: bool,
    /// α of the prior at the end of training.
    pub compat_alpha: f32,
    /// g, the geometric move toward the user per tick and axis, metres (0: the paper's
    /// action; see `tessera_shared::steering`).
    pub tracking_step_m: f32,
    /// The anti-rollback security counter written into the header
    /// ([`ImageHeader::security_counter`](super::ImageHeader::security_counter)).
    pub security_counter: u32,
    /// Signs the digest when set.
    pub signing_key: Option<&'k SigningKey>,
}

impl Default for ImageOptions<'_> {
    /// f32, compatibility prior on with α = 1, the paper's action (g = 0), security
    /// counter 0, unsigned.
    fn default() -> Self {
        Self {
            quantization: Quantization::F32,
            compat_prior: true,
            compat_alpha: 1.0,
            tracking_step_m: 0.0,
            security_counter: 0,
            signing_key: None,
        }
    }
}

/// Why [`write_image`] refused its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriteError {
    /// A parameter has the wrong number of values.
    Shape {
        /// Its name in `docs/NETWORKS.md` (`"l2"` for a policy layer).
        param: &'static str,
        /// Values it needs.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// The number of policies differs from the scenario's L.
    PolicyCount {
        /// L.
        expected: usize,
        /// Policies given.
        found: usize,
    },
    /// A weight is NaN or infinite.
    NonFinite {
        /// The parameter's name.
        param: &'static str,
    },
    /// A header number (`"compat_alpha"`, `"tracking_step_m"`) is NaN, infinite or
    /// negative.
    OutOfRange {
        /// The option's name.
        param: &'static str,
    },
    /// K, L or the weights do not fit the format's integer fields.
    TooLarge,
}

impl core::fmt::Display for WriteError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            WriteError::Shape { param, expected, found } => {
                write!(f, "parameter {param}: {found} values, expected {expected}")
            }
            WriteError::PolicyCount { expected, found } => {
                write!(f, "{found} low-level policies, the scenario has {expected} segments")
            }
            WriteError::NonFinite { param } => write!(f, "parameter {param} is not finite"),
            WriteError::OutOfRange { param } => {
                write!(f, "{param} must be a finite number ≥ 0")
            }
            WriteError::TooLarge => write!(f, "scenario or weights too large for the image format"),
        }
    }
}

impl core::error::Error for WriteError {}

/// Appends one parameter in the image's encoding; f32 values are checked finite and
/// int8 rows get the scale max|w| / 127 with q = round(w / scale).
fn emit_param(
    out: &mut Vec<u8>,
    name: &'static str,
    param: Param,
    values: &Values<'_>,
    quantization: Quantization,
) -> Result<(), WriteError> {
    let check = |v: &[f32], expected: usize| {
        if v.len() != expected {
            Err(WriteError::Shape { param: name, expected, found: v.len() })
        } else if v.iter().any(|x| !x.is_finite()) {
            Err(WriteError::NonFinite { param: name })
        } else {
            Ok(())
        }
    };
    let put = |out: &mut Vec<u8>, v: &[f32]| out.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    match (param, values) {
        (Param::Vector { len }, Values::Vector(v)) => {
            check(v, len)?;
            put(out, v);
        }
        (Param::Dense { inputs, outputs }, Values::Dense(d)) => {
            check(&d.weight, inputs * outputs)?;
            check(&d.bias, outputs)?;
            match quantization {
                Quantization::F32 => put(out, &d.weight),
                Quantization::Int8 => {
                    let rows = || d.weight.chunks_exact(inputs.max(1));
                    let scales: Vec<f32> = rows()
                        .map(|r| r.iter().fold(0.0f32, |m, w| m.max(w.abs())) / 127.0)
                        .collect();
                    put(out, &scales);
                    for (row, &s) in rows().zip(&scales) {
                        out.extend(row.iter().map(|&w| quantize(w, s)));
                    }
                }
            }
            put(out, &d.bias);
        }
        _ => return Err(WriteError::Shape { param: name, expected: param.scalars(), found: 0 }),
    }
    Ok(())
}

/// round(w / scale) clamped to [−127, 127], as a two's-complement byte.
fn quantize(w: f32, scale: f32) -> u8 {
    let q = if scale > 0.0 { (w / scale).round().clamp(-127.0, 127.0) } else { 0.0 };
    (q as i8) as u8
}

/// Writes the image of `weights` trained for `scenario` (format v4, README byte
/// table): prefix, postcard header, weights, SHA-256 digest, optional signature.
pub fn write_image(
    scenario: &Scenario,
    weights: &NetworkWeights,
    options: &ImageOptions<'_>,
) -> Result<Vec<u8>, WriteError> {
    let segments = scenario.segment_count();
    if weights.policies.len() != segments {
        return Err(WriteError::PolicyCount { expected: segments, found: weights.policies.len() });
    }
    if !(options.compat_alpha.is_finite() && options.compat_alpha >= 0.0) {
        return Err(WriteError::OutOfRange { param: "compat_alpha" });
    }
    if !(options.tracking_step_m.is_finite() && options.tracking_step_m >= 0.0) {
        return Err(WriteError::OutOfRange { param: "tracking_step_m" });
    }
    let header = header_for(scenario, options).ok_or(WriteError::TooLarge)?;
    let mut header_buf = [0u8; MAX_HEADER_LEN];
    let header_len =
        postcard::to_slice(&header, &mut header_buf).map_err(|_| WriteError::TooLarge)?.len();
    let weights_len = header.weights_len();
    let signature_len = if options.signing_key.is_some() { SIGNATURE_LEN } else { 0 };
    let mut out =
        Vec::with_capacity(PREFIX_LEN + header_len + weights_len + DIGEST_LEN + signature_len);
    out.resize(PREFIX_LEN, 0);
    emit_prefix(&mut out, header_len, weights_len, signature_len).ok_or(WriteError::TooLarge)?;
    out.extend_from_slice(header_buf.get(..header_len).unwrap_or_default());
    let q = options.quantization;
    for ((name, param), values) in nets::ALLOCATOR_PARAMS.iter().zip(weights.allocator.values()) {
        emit_param(&mut out, name, *param, &values, q)?;
    }
    for policy in &weights.policies {
        for ((name, param), values) in nets::POLICY_PARAMS.iter().zip(policy.values()) {
            emit_param(&mut out, name, *param, &values, q)?;
        }
    }
    let digest: [u8; DIGEST_LEN] = Sha256::digest(&out).into();
    out.extend_from_slice(&digest);
    if let Some(key) = options.signing_key {
        out.extend_from_slice(&key.sign(&digest).to_bytes());
    }
    Ok(out)
}

/// The header a scenario's image carries (network widths from [`nets`]).
pub(crate) fn header_for(
    scenario: &Scenario,
    options: &ImageOptions<'_>,
) -> Option<super::ImageHeader> {
    Some(super::ImageHeader {
        fingerprint: scenario.fingerprint().0,
        users: u8::try_from(scenario.user_count()).ok()?,
        segments: u8::try_from(scenario.segment_count()).ok()?,
        allocation_period_ticks: scenario.control.allocation_period_ticks,
        max_focal_step_m: scenario.control.max_focal_step_m,
        tracking_step_m: options.tracking_step_m,
        compat_prior: options.compat_prior,
        compat_alpha: options.compat_alpha,
        quantization: options.quantization,
        model_dim: nets::MODEL_DIM as u16,
        heads: nets::HEADS as u8,
        pair_hidden: nets::PAIR_HIDDEN as u16,
        policy_hidden: nets::POLICY_HIDDEN as u16,
        security_counter: options.security_counter,
        loc_sigma_m: scenario.localization.sigma_m,
        mobility_step_m: scenario.mobility.step_m,
        mobility_every_ticks: scenario.mobility.every_ticks,
    })
}

/// Writes the fixed prefix for the given section lengths into `out[..PREFIX_LEN]`.
pub(crate) fn emit_prefix(
    out: &mut [u8],
    header_len: usize,
    weights_len: usize,
    signature_len: usize,
) -> Option<()> {
    out.get_mut(super::field::MAGIC)?.copy_from_slice(&MAGIC);
    out.get_mut(super::field::VERSION)?.copy_from_slice(&VERSION.to_le_bytes());
    out.get_mut(super::field::HEADER_LEN)?
        .copy_from_slice(&u16::try_from(header_len).ok()?.to_le_bytes());
    out.get_mut(super::field::WEIGHTS_LEN)?
        .copy_from_slice(&u32::try_from(weights_len).ok()?.to_le_bytes());
    out.get_mut(super::field::SIGNATURE_LEN)?
        .copy_from_slice(&u16::try_from(signature_len).ok()?.to_le_bytes());
    Some(())
}
