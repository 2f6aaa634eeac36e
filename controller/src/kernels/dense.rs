//! Dense layers `y = W x + b` over weights read in place (f32 or int8 + per-row
//! scales), and the transposed product the attention kernel needs.
//!
//! Shapes: `W` is `[outputs][inputs]` ([`DenseView`]), `x` is `[inputs]`, `y` is
//! `[outputs]` (or the selected rows). int8 rows compute `s_r · Σ_c q_rc x_c`, i.e. the
//! exact product with the dequantized weights.

use core::ops::Range;

use tessera_shared::image::{DenseView, Matrix};

use super::contract::{present, span, span_mut};

/// Interleaved partial sums per dot product (a fixed order, so results are
/// reproducible, and wide enough for the compiler to use SIMD lanes).
const LANES: usize = 8;

fn sum_lanes(acc: [f32; LANES], tail: f32) -> f32 {
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    (((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))) + tail
}

/// Σ w_i x_i over little-endian f32 weights; stops at the shorter input.
fn dot_f32(w: &[[u8; 4]], x: &[f32]) -> f32 {
    let n = w.len().min(x.len());
    let (w, x) = (w.get(..n).unwrap_or_default(), x.get(..n).unwrap_or_default());
    let ((wc, wt), (xc, xt)) = (w.as_chunks::<LANES>(), x.as_chunks::<LANES>());
    let mut acc = [0.0f32; LANES];
    for (wl, xl) in wc.iter().zip(xc) {
        for ((a, wb), xv) in acc.iter_mut().zip(wl).zip(xl) {
            *a += f32::from_le_bytes(*wb) * xv;
        }
    }
    let tail = wt.iter().zip(xt).map(|(wb, xv)| f32::from_le_bytes(*wb) * xv).sum();
    sum_lanes(acc, tail)
}

/// Σ a_i b_i over two f32 slices, stopping at the shorter one, in the kernels' fixed
/// summation order.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or_default(), b.get(..n).unwrap_or_default());
    let ((ac, at), (bc, bt)) = (a.as_chunks::<LANES>(), b.as_chunks::<LANES>());
    let mut acc = [0.0f32; LANES];
    for (al, bl) in ac.iter().zip(bc) {
        for ((s, x), y) in acc.iter_mut().zip(al).zip(bl) {
            *s += x * y;
        }
    }
    sum_lanes(acc, at.iter().zip(bt).map(|(x, y)| x * y).sum())
}

/// Σ q_i x_i over two's-complement int8 values; stops at the shorter input.
fn dot_i8(q: &[u8], x: &[f32]) -> f32 {
    let n = q.len().min(x.len());
    let (q, x) = (q.get(..n).unwrap_or_default(), x.get(..n).unwrap_or_default());
    let ((qc, qt), (xc, xt)) = (q.as_chunks::<LANES>(), x.as_chunks::<LANES>());
    let mut acc = [0.0f32; LANES];
    for (ql, xl) in qc.iter().zip(xc) {
        for ((a, qb), xv) in acc.iter_mut().zip(ql).zip(xl) {
            *a += f32::from(*qb as i8) * xv;
        }
    }
    let tail = qt.iter().zip(xt).map(|(qb, xv)| f32::from(*qb as i8) * xv).sum();
    sum_lanes(acc, tail)
}

/// Rows `rows` of `W x + b` into `y[0..rows.len()]` (rows past `outputs` are skipped).
/// Contract: `x` has at least `inputs` entries, `y` at least `rows.len()`.
pub fn dense_rows(layer: &DenseView<'_>, rows: Range<usize>, x: &[f32], y: &mut [f32]) {
    let n = layer.inputs();
    let rows = rows.start..rows.end.min(layer.outputs());
    let (x, y) = (span(x, 0..n), span_mut(y, 0..rows.len()));
    let bias = layer.bias();
    for (r, out) in rows.zip(y.iter_mut()) {
        let b = present(bias.get(r));
        let row = r * n..r * n + n;
        *out = b + match layer.weight() {
            Matrix::F32(w) => dot_f32(span(w.chunks(), row), x),
            Matrix::Int8 { scales, values } => {
                present(scales.get(r)) * dot_i8(span(values, row), x)
            }
        };
    }
}

/// `y = W x + b`, `y[..outputs]`.
pub fn dense(layer: &DenseView<'_>, x: &[f32], y: &mut [f32]) {
    dense_rows(layer, 0..layer.outputs(), x, y);
}

/// The first output of `W x + b` (for the `P→1` and `D→1` heads).
pub fn dense_scalar(layer: &DenseView<'_>, x: &[f32]) -> f32 {
    let mut y = [0.0];
    dense_rows(layer, 0..1, x, &mut y);
    y[0]
}

/// `y[c] = Σ_{r ∈ rows} W[r][c] · x[r − rows.start]` for `c < inputs`: the product with
/// the transpose of the selected rows (no bias). `y` is overwritten. Contract: `x` has at
/// least `rows.len()` entries, `y` at least `inputs`.
pub fn dense_transposed_rows(layer: &DenseView<'_>, rows: Range<usize>, x: &[f32], y: &mut [f32]) {
    let n = layer.inputs();
    let rows = rows.start..rows.end.min(layer.outputs());
    let (x, y) = (span(x, 0..rows.len()), span_mut(y, 0..n));
    y.fill(0.0);
    for (r, &xr) in rows.zip(x) {
        let row = r * n..r * n + n;
        match layer.weight() {
            Matrix::F32(w) => {
                for (yc, wb) in y.iter_mut().zip(span(w.chunks(), row)) {
                    *yc += f32::from_le_bytes(*wb) * xr;
                }
            }
            Matrix::Int8 { scales, values } => {
                let sx = present(scales.get(r)) * xr;
                for (yc, qb) in y.iter_mut().zip(span(values, row)) {
                    *yc += f32::from(*qb as i8) * sx;
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::vec::Vec;

    use tessera_shared::image::DenseWeights;
    use tessera_shared::reference::widen;
    use tessera_shared::rng::SplitMix64;

    use super::*;

    /// `n` values uniform in [−scale, scale) from the shared seeded generator.
    pub(crate) fn random_vec(r: &mut SplitMix64, n: usize, scale: f32) -> Vec<f32> {
        (0..n).map(|_| r.next_signed_f32() * scale).collect()
    }

    pub(crate) fn le_bytes(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    /// Owned bytes of one dense layer in either encoding, plus its f32 weights.
    pub(crate) struct Layer {
        pub inputs: usize,
        pub outputs: usize,
        pub weight: Vec<f32>,
        pub bias: Vec<f32>,
        w_bytes: Vec<u8>,
        b_bytes: Vec<u8>,
        scales: Vec<u8>,
        q: Vec<u8>,
    }

    impl Layer {
        pub(crate) fn random(r: &mut SplitMix64, inputs: usize, outputs: usize) -> Self {
            let bound = 1.0 / (inputs as f32).sqrt();
            let weight = random_vec(r, inputs * outputs, bound);
            let bias = random_vec(r, outputs, bound);
            // Reference quantization: scale = max|w_r| / 127, q = round(w / scale).
            let mut scales = Vec::new();
            let mut q = Vec::new();
            for row in weight.chunks(inputs) {
                let s = row.iter().fold(0.0f32, |m, w| m.max(w.abs())) / 127.0;
                scales.push(s);
                q.extend(row.iter().map(|w| ((w / s).round() as i8) as u8));
            }
            Self {
                inputs,
                outputs,
                w_bytes: le_bytes(&weight),
                b_bytes: le_bytes(&bias),
                scales: le_bytes(&scales),
                q,
                weight,
                bias,
            }
        }

        pub(crate) fn f32(&self) -> DenseView<'_> {
            DenseView::f32(self.inputs, self.outputs, &self.w_bytes, &self.b_bytes).unwrap()
        }

        pub(crate) fn int8(&self) -> DenseView<'_> {
            DenseView::int8(self.inputs, self.outputs, &self.scales, &self.q, &self.b_bytes)
                .unwrap()
        }
    }

    /// W x + b in f64 with the weights `view` holds (dequantized for int8), by the one f64
    /// reference (`tessera_shared::reference::dense`).
    pub(crate) fn reference(view: &DenseView<'_>, x: &[f32]) -> Vec<f64> {
        tessera_shared::reference::dense(&DenseWeights::from_view(view), &widen(x))
    }

    #[test]
    fn f32_and_int8_match_the_f64_reference_of_their_weights() {
        let mut r = SplitMix64::new(1);
        for (inputs, outputs) in [(9, 256), (256, 256), (256, 3), (64, 64), (13, 5)] {
            let layer = Layer::random(&mut r, inputs, outputs);
            let x = random_vec(&mut r, inputs, 1.0);
            for view in [layer.f32(), layer.int8()] {
                let mut y = std::vec![0.0f32; outputs];
                dense(&view, &x, &mut y);
                for (got, want) in y.iter().zip(reference(&view, &x)) {
                    assert!((f64::from(*got) - want).abs() < 1e-5, "{got} vs {want}");
                }
            }
        }
    }

    /// The stated int8 bound: rounding moves each weight by at most half a step
    /// s_r / 2 (s_r = max_c |W_rc| / 127), so |y_int8 − y_f32|_r ≤ s_r / 2 · Σ_c |x_c|
    /// (plus f32 rounding, 1e-5).
    #[test]
    fn int8_error_is_within_the_stated_bound() {
        let mut r = SplitMix64::new(2);
        for (inputs, outputs) in [(9, 256), (256, 256), (64, 128)] {
            let layer = Layer::random(&mut r, inputs, outputs);
            let x = random_vec(&mut r, inputs, 1.0);
            let exact: Vec<f64> = (0..outputs)
                .map(|o| {
                    (0..inputs)
                        .map(|c| f64::from(layer.weight[o * inputs + c]) * f64::from(x[c]))
                        .sum::<f64>()
                        + f64::from(layer.bias[o])
                })
                .collect();
            let mut y = std::vec![0.0f32; outputs];
            dense(&layer.int8(), &x, &mut y);
            let l1: f64 = x.iter().map(|v| f64::from(v.abs())).sum();
            for o in 0..outputs {
                let row = &layer.weight[o * inputs..(o + 1) * inputs];
                let step = f64::from(row.iter().fold(0.0f32, |m, w| m.max(w.abs()))) / 127.0;
                let bound = 0.5 * step * l1;
                let err = (f64::from(y[o]) - exact[o]).abs();
                assert!(err <= bound + 1e-5, "row {o}: {err} > {bound}");
            }
        }
    }

    #[test]
    fn transposed_rows_match_the_reference() {
        let mut r = SplitMix64::new(3);
        let layer = Layer::random(&mut r, 64, 64);
        let x = random_vec(&mut r, 16, 1.0);
        for view in [layer.f32(), layer.int8()] {
            let mut y = [0.0f32; 64];
            dense_transposed_rows(&view, 16..32, &x, &mut y);
            for (c, got) in y.iter().enumerate() {
                let want: f64 = (0..16)
                    .map(|i| f64::from(view.weight_at(16 + i, c).unwrap()) * f64::from(x[i]))
                    .sum();
                assert!((f64::from(*got) - want).abs() < 1e-5);
            }
        }
    }

    /// Short slices break the contract: tests (debug builds) stop on them, release builds
    /// read what is there, missing inputs counting as 0, and never panic.
    #[test]
    #[cfg_attr(debug_assertions, should_panic(expected = "kernel contract"))]
    fn short_slices_stop_debug_builds_and_never_panic_in_release() {
        let mut r = SplitMix64::new(4);
        let layer = Layer::random(&mut r, 9, 4);
        let mut y = [7.0f32; 2];
        dense(&layer.f32(), &[1.0, 2.0], &mut y);
        let want = reference(&layer.f32(), &[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((f64::from(y[0]) - want[0]).abs() < 1e-6);
        dense_rows(&layer.f32(), 3..99, &[], &mut y);
        assert_eq!(y[0], layer.bias[3]);
        dense_transposed_rows(&layer.int8(), 0..99, &[1.0; 50], &mut [0.0; 3]);
        assert_eq!(dense_scalar(&layer.f32(), &[]), layer.bias[0]);
    }
}
