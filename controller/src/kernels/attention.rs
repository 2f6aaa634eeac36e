//! Multi-head self-attention with a residual connection, over at most
//! [`MAX_ENTITIES`] rows of width [`MODEL_DIM`].
//!
//! Keys and values are never stored. Because both are affine in the input,
//! `q^h · k_j^h = (W_k^h)ᵀ q^h · e_j + q^h · b_k^h` and
//! `Σ_j a_j v_j^h = W_v^h (Σ_j a_j e_j) + b_v^h` (the attention weights sum to 1), so
//! each row needs one transposed product per head instead of an `[n][D]` key and
//! value buffer: the kernel's working memory is four D-rows plus n scores.

use tessera_shared::image::DenseView;
use tessera_shared::limits::MAX_ENTITIES;
use tessera_shared::nets::{HEAD_DIM, HEADS, MODEL_DIM};

use super::contract::{present, span, span_mut};
use super::dense::{dense, dense_rows, dense_transposed_rows, dot};
use super::softmax::softmax;

/// One entity's row of activations.
pub type Row = [f32; MODEL_DIM];

/// The four projections of one attention layer, each `Dense(D→D)`.
#[derive(Clone, Copy, Debug)]
pub struct AttentionLayers<'a> {
    /// Query projection.
    pub q: DenseView<'a>,
    /// Key projection.
    pub k: DenseView<'a>,
    /// Value projection.
    pub v: DenseView<'a>,
    /// Output projection.
    pub o: DenseView<'a>,
}

/// Working memory of [`self_attention`] (also lent to the allocator's heads).
#[derive(Clone, Debug)]
pub struct AttentionScratch {
    /// Four D-rows: the query, the key-side query, the attention mix, the heads' output.
    pub rows: [Row; 4],
    /// Attention weights of one row and head.
    pub scores: [f32; MAX_ENTITIES],
}

impl AttentionScratch {
    /// Zeroed memory.
    pub const fn new() -> Self {
        Self { rows: [[0.0; MODEL_DIM]; 4], scores: [0.0; MAX_ENTITIES] }
    }
}

impl Default for AttentionScratch {
    fn default() -> Self {
        Self::new()
    }
}

/// `z_i = e_i + Dense_o(concat_h Σ_j a^h_ij v^h_j)` with
/// `a^h_ij = softmax_j(q^h_i · k^h_j / √HEAD_DIM)`, `q = Dense_q e`, `k = Dense_k e`,
/// `v = Dense_v e`, heads `h` on columns `16h..16h+16`. Shapes: `e` and `z` are `[n][D]`
/// with n = `e.len()` ≤ [`MAX_ENTITIES`] (extra rows are ignored); contract: `z` has at
/// least n rows (rows past n are left alone).
pub fn self_attention(
    layers: &AttentionLayers<'_>,
    e: &[Row],
    z: &mut [Row],
    scratch: &mut AttentionScratch,
) {
    let e = e.get(..e.len().min(MAX_ENTITIES)).unwrap_or_default();
    let z = span_mut(z, 0..e.len());
    let scale = 1.0 / libm::sqrtf(HEAD_DIM as f32);
    let key_bias = layers.k.bias();
    let [q, key_query, mix, heads_out] = &mut scratch.rows;
    for (e_i, z_i) in e.iter().zip(z.iter_mut()) {
        dense(&layers.q, e_i, q);
        for h in 0..HEADS {
            let cols = h * HEAD_DIM..(h + 1) * HEAD_DIM;
            let q_h = span(q, cols.clone());
            dense_transposed_rows(&layers.k, cols.clone(), q_h, key_query);
            let bias_term: f32 =
                q_h.iter().zip(cols.clone()).map(|(qv, r)| qv * present(key_bias.get(r))).sum();
            let scores = span_mut(&mut scratch.scores, 0..e.len());
            for (s, e_j) in scores.iter_mut().zip(e) {
                *s = (dot(key_query, e_j) + bias_term) * scale;
            }
            softmax(scores);
            mix.fill(0.0);
            for (a, e_j) in scores.iter().zip(e) {
                for (m, x) in mix.iter_mut().zip(e_j) {
                    *m += a * x;
                }
            }
            let out = span_mut(heads_out, cols.clone());
            dense_rows(&layers.v, cols, mix, out);
        }
        dense(&layers.o, heads_out, z_i);
        for (zv, ev) in z_i.iter_mut().zip(e_i) {
            *zv += ev;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::vec::Vec;

    use tessera_shared::image::DenseWeights;
    use tessera_shared::reference::{self, widen};
    use tessera_shared::rng::SplitMix64;

    use super::*;
    use crate::kernels::dense::tests::Layer;

    /// Textbook attention in f64 with materialized keys and values, with the residual
    /// (`tessera_shared::reference::attention` on the weights the views hold).
    fn attention_f64(l: &AttentionLayers<'_>, e: &[Row]) -> Vec<Vec<f64>> {
        let w = |d: &DenseView<'_>| DenseWeights::from_view(d);
        let (q, k, v, o) = (w(&l.q), w(&l.k), w(&l.v), w(&l.o));
        let rows: Vec<Vec<f64>> = e.iter().map(|r| widen(r)).collect();
        reference::attention(&reference::AttentionWeights { q: &q, k: &k, v: &v, o: &o }, &rows)
    }

    #[test]
    fn attention_matches_the_f64_reference() {
        let mut r = SplitMix64::new(11);
        let layers: Vec<Layer> =
            (0..4).map(|_| Layer::random(&mut r, MODEL_DIM, MODEL_DIM)).collect();
        for n in [1usize, 6, MAX_ENTITIES] {
            let e: Vec<Row> =
                (0..n).map(|_| core::array::from_fn(|_| r.next_signed_f32() * 2.0)).collect();
            for int8 in [false, true] {
                let v = |i: usize| if int8 { layers[i].int8() } else { layers[i].f32() };
                let l = AttentionLayers { q: v(0), k: v(1), v: v(2), o: v(3) };
                let mut z = std::vec![[0.0f32; MODEL_DIM]; n];
                self_attention(&l, &e, &mut z, &mut AttentionScratch::new());
                let want = attention_f64(&l, &e);
                for (zr, wr) in z.iter().zip(&want) {
                    for (got, w) in zr.iter().zip(wr) {
                        assert!((f64::from(*got) - w).abs() < 1e-5, "n={n} {got} vs {w}");
                    }
                }
            }
        }
    }
}
