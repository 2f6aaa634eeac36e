//! The element-wise passes and reductions the fused networks share, over plain slices.

use burn::module::Param;
use burn::prelude::*;

/// `param`'s value replaced by `values` (its shape, device, id and gradient setting kept).
pub(super) fn replace_param<const D: usize>(param: &mut Param<Tensor<D>>, values: &[f32]) {
    let old = param.val();
    let replaced =
        Tensor::<D>::from_data(TensorData::new(values.to_vec(), old.shape()), &old.device())
            .set_require_grad(old.is_require_grad());
    *param = param.clone().map(|_| replaced);
}

pub(super) fn resized(buf: &mut Vec<f32>, len: usize) -> &mut [f32] {
    buf.resize(len, 0.0);
    &mut buf[..len]
}

/// Every row of `out` (`[rows][bias.len()]`) set to `bias`.
pub(super) fn fill_rows(out: &mut [f32], bias: &[f32]) {
    for row in out.chunks_exact_mut(bias.len()) {
        row.copy_from_slice(bias);
    }
}

/// `out[j] += Σ_r x[r][j]` over the rows of `x` (`[rows][out.len()]`).
pub(super) fn add_column_sums(out: &mut [f32], x: &[f32]) {
    for row in x.chunks_exact(out.len()) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

pub(super) fn relu(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

/// `grad[i] = 0` where `activation[i] ≤ 0` (the ReLU's backward, from its output).
pub(super) fn relu_backward(grad: &mut [f32], activation: &[f32]) {
    for (g, &a) in grad.iter_mut().zip(activation) {
        if a <= 0.0 {
            *g = 0.0;
        }
    }
}

/// Lanes of [`dot`]'s partial sums (independent accumulators the compiler can vectorize; a
/// single running sum is a chain of dependent adds).
const LANES: usize = 8;

/// `Σ a_i`, summed in [`LANES`] interleaved partial sums.
pub(super) fn sum(a: &[f32]) -> f32 {
    let chunks = a.chunks_exact(LANES);
    let tail: f32 = chunks.remainder().iter().sum();
    let mut lanes = [0.0f32; LANES];
    for x in chunks {
        for (l, x) in lanes.iter_mut().zip(x) {
            *l += x;
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// `Σ a_i b_i`, summed in [`LANES`] interleaved partial sums.
pub(super) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let (a_chunks, b_chunks) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f32 = a_chunks.remainder().iter().zip(b_chunks.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in a_chunks.zip(b_chunks) {
        for ((l, x), y) in lanes.iter_mut().zip(x).zip(y) {
            *l += x * y;
        }
    }
    lanes.iter().sum::<f32>() + tail
}

pub(super) fn axpy(out: &mut [f32], alpha: f32, x: &[f32]) {
    for (o, v) in out.iter_mut().zip(x) {
        *o += alpha * v;
    }
}
