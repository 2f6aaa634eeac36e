//! A `Dense` layer `y = x · W + b` over a batch of rows (`W` `[inputs][outputs]` row-major,
//! burn's `Linear` layout) and the pieces of its backward pass, on [`matmul`].

use super::matmul::{Read, matmul};
use super::ops::{add_column_sums, fill_rows, resized};

/// `out = x · w + b` for `x` `[rows][inputs]` and `b` `[outputs]`; `out` is resized to
/// `[rows][outputs]`.
pub(super) fn forward<'a>(
    out: &'a mut Vec<f32>,
    x: &[f32],
    (w, b): (&[f32], &[f32]),
    rows: usize,
) -> &'a mut [f32] {
    let out = resized(out, rows * b.len());
    fill_rows(out, b);
    add_product(out, x, w, rows);
    out
}

/// `out += x · w` for `x` `[rows][inputs]` and `out` `[rows][outputs]`.
pub(super) fn add_product(out: &mut [f32], x: &[f32], w: &[f32], rows: usize) {
    let outputs = out.len() / rows.max(1);
    let inputs = w.len() / outputs.max(1);
    matmul(out, (x, Read::AsStored), (w, Read::AsStored), [rows, inputs, outputs], true);
}

/// `dw += xᵀ · dy` and `db += Σ_r dy[r]` for `x` `[rows][inputs]` and `dy` `[rows][outputs]`.
pub(super) fn add_param_grads(
    (dw, db): (&mut [f32], &mut [f32]),
    x: &[f32],
    dy: &[f32],
    rows: usize,
) {
    let outputs = db.len();
    let inputs = dw.len() / outputs.max(1);
    matmul(dw, (x, Read::Transposed), (dy, Read::AsStored), [inputs, rows, outputs], true);
    add_column_sums(db, dy);
}

/// `dx = dy · wᵀ` (`dx += dy · wᵀ` with `accumulate`) for `dy` `[rows][outputs]`, `dx`
/// `[rows][inputs]`.
pub(super) fn input_grad(dx: &mut [f32], dy: &[f32], w: &[f32], rows: usize, accumulate: bool) {
    let inputs = dx.len() / rows.max(1);
    let outputs = w.len() / inputs.max(1);
    matmul(dx, (dy, Read::AsStored), (w, Read::Transposed), [rows, outputs, inputs], accumulate);
}

/// The weight's and the bias's parts of `v`, for a layer whose bias follows its weight.
///
/// # Panics
/// If the bias does not start where the weight ends.
pub(super) fn split_mut<'a>(
    v: &'a mut [f32],
    (w, b): (&core::ops::Range<usize>, &core::ops::Range<usize>),
) -> (&'a mut [f32], &'a mut [f32]) {
    assert_eq!(w.end, b.start, "a layer's bias follows its weight");
    v[w.start..b.end].split_at_mut(w.len())
}
