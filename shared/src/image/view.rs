//! Zero-copy views of the weights inside an image: little-endian f32 vectors, dense
//! layers (f32 or int8 with per-row scales), and the two networks as named layers.
//! Every view is built with checked lengths, so reading one never panics.

use crate::nets::{self, Param};

/// A little-endian f32 vector read in place from bytes (no alignment needed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct LeF32s<'a> {
    chunks: &'a [[u8; 4]],
}

impl<'a> LeF32s<'a> {
    /// A view of `bytes`, or `None` when its length is not a multiple of 4.
    pub fn new(bytes: &'a [u8]) -> Option<Self> {
        let (chunks, rest) = bytes.as_chunks::<4>();
        rest.is_empty().then_some(Self { chunks })
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.chunks.len()
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.chunks.is_empty()
    }

    /// Value `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f32> {
        self.chunks.get(i).map(|c| f32::from_le_bytes(*c))
    }

    /// The values in order.
    pub fn iter(&self) -> impl Iterator<Item = f32> + 'a {
        self.chunks.iter().map(|c| f32::from_le_bytes(*c))
    }

    /// The values as raw little-endian 4-byte groups (for kernels that stream them).
    pub fn chunks(&self) -> &'a [[u8; 4]] {
        self.chunks
    }

    /// The bytes this view reads.
    pub fn as_bytes(&self) -> &'a [u8] {
        self.chunks.as_flattened()
    }

    /// Values `start..start + len` as a sub-view (empty when out of range).
    pub fn slice(&self, start: usize, len: usize) -> LeF32s<'a> {
        let end = start.saturating_add(len);
        LeF32s { chunks: self.chunks.get(start..end).unwrap_or_default() }
    }
}

/// How weight matrices are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Quantization {
    /// f32 little-endian, row-major `[outputs][inputs]`.
    F32,
    /// Per-row f32 scales `[outputs]`, then int8 values row-major `[outputs][inputs]`,
    /// weight = scale · q with q ∈ [−127, 127]. Biases and vectors stay f32.
    Int8,
}

impl Quantization {
    /// Bytes one stored parameter takes.
    pub const fn param_bytes(self, param: Param) -> usize {
        match (self, param) {
            (Quantization::Int8, Param::Dense { inputs, outputs }) => {
                outputs * 4 + inputs * outputs + outputs * 4
            }
            (_, p) => p.scalars() * 4,
        }
    }

    /// Bytes of the allocator's parameters.
    pub const fn allocator_bytes(self) -> usize {
        let mut sum = 0;
        let mut i = 0;
        while i < nets::ALLOCATOR_PARAMS.len() {
            sum += self.param_bytes(nets::ALLOCATOR_PARAMS[i].1);
            i += 1;
        }
        sum
    }

    /// Bytes of one low-level policy's parameters.
    pub const fn policy_bytes(self) -> usize {
        let mut sum = 0;
        let mut i = 0;
        while i < nets::POLICY_PARAMS.len() {
            sum += self.param_bytes(nets::POLICY_PARAMS[i].1);
            i += 1;
        }
        sum
    }

    /// Bytes of the whole weights section for `segments` low-level policies.
    pub const fn weights_bytes(self, segments: usize) -> usize {
        self.allocator_bytes() + segments * self.policy_bytes()
    }
}

/// The weight matrix of a dense layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Matrix<'a> {
    /// f32 values, row-major `[outputs][inputs]`.
    F32(LeF32s<'a>),
    /// Per-row scales `[outputs]` and int8 values row-major `[outputs][inputs]`.
    Int8 {
        /// Scale of each row.
        scales: LeF32s<'a>,
        /// The quantized values, one byte each (two's complement).
        values: &'a [u8],
    },
}

/// A dense layer `y = W x + b` read in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DenseView<'a> {
    inputs: usize,
    outputs: usize,
    weight: Matrix<'a>,
    bias: LeF32s<'a>,
}

impl<'a> DenseView<'a> {
    /// A layer over f32 weights (`outputs · inputs · 4` bytes) and bias
    /// (`outputs · 4` bytes), or `None` when a length does not match.
    pub fn f32(inputs: usize, outputs: usize, weight: &'a [u8], bias: &'a [u8]) -> Option<Self> {
        let w = LeF32s::new(weight)?;
        let b = LeF32s::new(bias)?;
        (w.len() == inputs.checked_mul(outputs)? && b.len() == outputs).then_some(Self {
            inputs,
            outputs,
            weight: Matrix::F32(w),
            bias: b,
        })
    }

    /// A layer over int8 weights with per-row scales, or `None` when a length does not
    /// match.
    pub fn int8(
        inputs: usize,
        outputs: usize,
        scales: &'a [u8],
        values: &'a [u8],
        bias: &'a [u8],
    ) -> Option<Self> {
        let s = LeF32s::new(scales)?;
        let b = LeF32s::new(bias)?;
        (values.len() == inputs.checked_mul(outputs)? && s.len() == outputs && b.len() == outputs)
            .then_some(Self {
                inputs,
                outputs,
                weight: Matrix::Int8 { scales: s, values },
                bias: b,
            })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// The weight matrix.
    pub fn weight(&self) -> Matrix<'a> {
        self.weight
    }

    /// The bias `[outputs]`.
    pub fn bias(&self) -> LeF32s<'a> {
        self.bias
    }

    /// Weight `(row, column)` (dequantized for int8), or `None` out of range.
    pub fn weight_at(&self, row: usize, column: usize) -> Option<f32> {
        if row >= self.outputs || column >= self.inputs {
            return None;
        }
        let i = row * self.inputs + column;
        match self.weight {
            Matrix::F32(w) => w.get(i),
            Matrix::Int8 { scales, values } => {
                Some(scales.get(row)? * f32::from(values.get(i).copied()? as i8))
            }
        }
    }
}

/// One stored parameter, viewed in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamView<'a> {
    /// A dense layer.
    Dense(DenseView<'a>),
    /// A plain f32 vector.
    Vector(LeF32s<'a>),
}

impl<'a> ParamView<'a> {
    /// Parses `param` stored as `quantization` from the front of `bytes`; returns the
    /// view and the rest, or `None` when `bytes` is too short.
    pub(crate) fn split(
        bytes: &'a [u8],
        param: Param,
        quantization: Quantization,
    ) -> Option<(Self, &'a [u8])> {
        let (this, rest) = bytes.split_at_checked(quantization.param_bytes(param))?;
        let view = match (param, quantization) {
            (Param::Vector { .. }, _) => ParamView::Vector(LeF32s::new(this)?),
            (Param::Dense { inputs, outputs }, Quantization::F32) => {
                let (w, b) = this.split_at_checked(inputs * outputs * 4)?;
                ParamView::Dense(DenseView::f32(inputs, outputs, w, b)?)
            }
            (Param::Dense { inputs, outputs }, Quantization::Int8) => {
                let (s, rest) = this.split_at_checked(outputs * 4)?;
                let (v, b) = rest.split_at_checked(inputs * outputs)?;
                ParamView::Dense(DenseView::int8(inputs, outputs, s, v, b)?)
            }
        };
        Some((view, rest))
    }

    /// The f32 values of this parameter (scales, weights when f32, biases, vectors).
    pub(crate) fn floats(&self) -> [LeF32s<'a>; 3] {
        match *self {
            ParamView::Vector(v) => [v, LeF32s::default(), LeF32s::default()],
            ParamView::Dense(d) => match d.weight {
                Matrix::F32(w) => [w, d.bias, LeF32s::default()],
                Matrix::Int8 { scales, .. } => [scales, d.bias, LeF32s::default()],
            },
        }
    }

    /// The int8 values of this parameter (empty unless an int8 dense layer).
    pub(crate) fn int8_values(&self) -> &'a [u8] {
        match *self {
            ParamView::Dense(DenseView { weight: Matrix::Int8 { values, .. }, .. }) => values,
            _ => &[],
        }
    }

    fn dense(self) -> DenseView<'a> {
        match self {
            ParamView::Dense(d) => d,
            ParamView::Vector(_) => DenseView::EMPTY,
        }
    }

    fn vector(self) -> LeF32s<'a> {
        match self {
            ParamView::Vector(v) => v,
            ParamView::Dense(_) => LeF32s::default(),
        }
    }
}

impl DenseView<'_> {
    /// A 0 × 0 layer: what a getter returns for a parameter of the wrong kind, which a
    /// checked image never has.
    const EMPTY: Self = Self {
        inputs: 0,
        outputs: 0,
        weight: Matrix::F32(LeF32s { chunks: &[] }),
        bias: LeF32s { chunks: &[] },
    };
}

/// The allocator's layers (`docs/NETWORKS.md`, "High-level allocator").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // Field names are the parameter names of `docs/NETWORKS.md`.
pub struct AllocatorView<'a> {
    pub embed: DenseView<'a>,
    pub q: DenseView<'a>,
    pub k: DenseView<'a>,
    pub v: DenseView<'a>,
    pub o: DenseView<'a>,
    pub ln_gamma: LeF32s<'a>,
    pub ln_beta: LeF32s<'a>,
    pub ps: DenseView<'a>,
    pub pu: DenseView<'a>,
    pub qs: DenseView<'a>,
    pub qu: DenseView<'a>,
    pub pair: DenseView<'a>,
    pub v0: DenseView<'a>,
    pub count_table: LeF32s<'a>,
}

impl<'a> AllocatorView<'a> {
    /// Builds the view from the parameters in [`nets::ALLOCATOR_PARAMS`] order.
    pub(crate) fn from_params(p: &[ParamView<'a>; nets::ALLOCATOR_PARAMS.len()]) -> Self {
        use nets::allocator as a;
        Self {
            embed: p[a::EMBED].dense(),
            q: p[a::Q].dense(),
            k: p[a::K].dense(),
            v: p[a::V].dense(),
            o: p[a::O].dense(),
            ln_gamma: p[a::LN_GAMMA].vector(),
            ln_beta: p[a::LN_BETA].vector(),
            ps: p[a::PS].dense(),
            pu: p[a::PU].dense(),
            qs: p[a::QS].dense(),
            qu: p[a::QU].dense(),
            pair: p[a::PAIR].dense(),
            v0: p[a::V0].dense(),
            count_table: p[a::COUNT_TABLE].vector(),
        }
    }
}

/// One low-level policy's layers (`docs/NETWORKS.md`, "Low-level focal-point policy").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PolicyView<'a> {
    /// `Dense(9→256)`, followed by ReLU.
    pub l1: DenseView<'a>,
    /// `Dense(256→256)`, followed by ReLU.
    pub l2: DenseView<'a>,
    /// `Dense(256→3)`: the mean μ.
    pub l3: DenseView<'a>,
}

impl<'a> PolicyView<'a> {
    pub(crate) fn from_params(p: &[ParamView<'a>; nets::POLICY_PARAMS.len()]) -> Self {
        use nets::policy as l;
        Self { l1: p[l::L1].dense(), l2: p[l::L2].dense(), l3: p[l::L3].dense() }
    }
}

/// Splits `N` parameters described by `params` off the front of `bytes`.
pub(crate) fn split_params<'a, const N: usize>(
    bytes: &'a [u8],
    params: &[(&str, Param); N],
    quantization: Quantization,
) -> Option<([ParamView<'a>; N], &'a [u8])> {
    let mut out = [ParamView::Vector(LeF32s::default()); N];
    let mut rest = bytes;
    for (slot, (_, p)) in out.iter_mut().zip(params) {
        let (view, r) = ParamView::split(rest, *p, quantization)?;
        (*slot, rest) = (view, r);
    }
    Some((out, rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn le_f32s_reads_in_place_and_rejects_ragged_lengths() {
        let bytes = [0, 0, 0x80, 0x3f, 0, 0, 0, 0xc0, 1];
        assert!(LeF32s::new(&bytes).is_none());
        let v = LeF32s::new(&bytes[..8]).unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(v.iter().collect::<heapless::Vec<f32, 2>>().as_slice(), &[1.0, -2.0]);
        assert_eq!(v.get(2), None);
        assert!(v.slice(1, 5).is_empty());
        assert_eq!(v.slice(1, 1).get(0), Some(-2.0));
    }

    #[test]
    fn dense_views_check_lengths_and_dequantize() {
        let w = [0u8; 2 * 3 * 4];
        let b = [0u8; 3 * 4];
        assert!(DenseView::f32(2, 3, &w, &b).is_some());
        assert!(DenseView::f32(3, 3, &w, &b).is_none());
        assert!(DenseView::f32(usize::MAX, 3, &w, &b).is_none());
        let scales = [0.5f32.to_le_bytes(), 2.0f32.to_le_bytes()].concat();
        let values = [1u8, 0xff, 0x81, 127];
        let bias = [0u8; 8];
        let d = DenseView::int8(2, 2, &scales, &values, &bias).unwrap();
        assert_eq!(d.weight_at(0, 1), Some(-0.5));
        assert_eq!(d.weight_at(1, 0), Some(-254.0));
        assert_eq!(d.weight_at(1, 1), Some(254.0));
        assert_eq!(d.weight_at(2, 0), None);
        assert!(DenseView::int8(2, 2, &scales, &values[..3], &bias).is_none());
    }

    #[test]
    fn documented_sizes() {
        // Allocator: 42 507 scalars; int8 saves 3 bytes per matrix entry.
        assert_eq!(Quantization::F32.allocator_bytes(), 42_507 * 4);
        assert_eq!(Quantization::F32.policy_bytes(), 69_123 * 4);
        let dense_entries = 9 * 256 + 256 * 256 + 256 * 3;
        let rows = 256 + 256 + 3;
        assert_eq!(Quantization::Int8.policy_bytes(), 69_123 * 4 - dense_entries * 3 + rows * 4);
    }
}
