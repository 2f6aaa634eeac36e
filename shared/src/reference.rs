//! The device networks' forward passes in plain f64, written from `docs/NETWORKS.md`
//! alone (feature `std`): the one reference the controller's kernels, the trainer's burn
//! networks and the parity tests are checked against. Weights come as the
//! [`NetworkWeights`](crate::image::NetworkWeights) parts, read back from an image with
//! `from_view` where the test holds an image (int8 weights dequantized).

use std::vec;
use std::vec::Vec;

use crate::image::{AllocatorWeights, DenseWeights, PolicyWeights};
use crate::nets::HEADS;

/// Layer norm's ε (`docs/NETWORKS.md`).
const LAYER_NORM_EPS: f64 = 1e-5;

/// `W x + b` with `W` row-major `[outputs][inputs]`, `outputs = b.len()`.
///
/// # Panics
/// When `W` is not `outputs × x.len()` (a test's shape bug).
pub fn dense(w: &DenseWeights, x: &[f64]) -> Vec<f64> {
    let inputs = x.len();
    assert_eq!(w.weight.len(), inputs * w.bias.len(), "dense weight shape");
    (0..w.bias.len())
        .map(|r| {
            let row = &w.weight[r * inputs..(r + 1) * inputs];
            f64::from(w.bias[r]) + row.iter().zip(x).map(|(&a, &b)| f64::from(a) * b).sum::<f64>()
        })
        .collect()
}

/// `x` widened to f64.
pub fn widen(x: &[f32]) -> Vec<f64> {
    x.iter().map(|&v| f64::from(v)).collect()
}

fn relu(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(|v| v.max(0.0)).collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The four projections of one attention layer.
#[derive(Clone, Copy, Debug)]
pub struct AttentionWeights<'w> {
    /// Queries.
    pub q: &'w DenseWeights,
    /// Keys.
    pub k: &'w DenseWeights,
    /// Values.
    pub v: &'w DenseWeights,
    /// Output projection.
    pub o: &'w DenseWeights,
}

/// Multi-head self-attention with the residual, keys and values materialized:
/// `e_i + O(concat_h softmax(q_i k_j / √d_h) v_j)` for every row `e_i`.
pub fn attention(w: &AttentionWeights<'_>, e: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let q: Vec<Vec<f64>> = e.iter().map(|x| dense(w.q, x)).collect();
    let k: Vec<Vec<f64>> = e.iter().map(|x| dense(w.k, x)).collect();
    let v: Vec<Vec<f64>> = e.iter().map(|x| dense(w.v, x)).collect();
    let d = w.q.bias.len();
    let hw = d / HEADS;
    e.iter()
        .enumerate()
        .map(|(i, ei)| {
            let mut o = vec![0.0; d];
            for h in 0..HEADS {
                let cols = h * hw..(h + 1) * hw;
                let scores: Vec<f64> = k
                    .iter()
                    .map(|kj| dot(&q[i][cols.clone()], &kj[cols.clone()]) / (hw as f64).sqrt())
                    .collect();
                let max = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let exp: Vec<f64> = scores.iter().map(|s| (s - max).exp()).collect();
                let total: f64 = exp.iter().sum();
                for (a, vj) in exp.iter().zip(&v) {
                    for c in cols.clone() {
                        o[c] += a / total * vj[c];
                    }
                }
            }
            ei.iter().zip(dense(w.o, &o)).map(|(a, b)| a + b).collect()
        })
        .collect()
}

/// Layer norm of one row with gain `gamma` and offset `beta`.
pub fn layer_norm(z: &[f64], gamma: &[f32], beta: &[f32]) -> Vec<f64> {
    let d = z.len() as f64;
    let mean = z.iter().sum::<f64>() / d;
    let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d;
    z.iter()
        .zip(gamma.iter().zip(beta))
        .map(|(x, (&g, &b))| {
            (x - mean) / (var + LAYER_NORM_EPS).sqrt() * f64::from(g) + f64::from(b)
        })
        .collect()
}

/// `l3(ReLU(l2(ReLU(l1 x))))`: the low-level policy's mean μ.
pub fn mlp(w: &PolicyWeights, x: &[f32]) -> Vec<f64> {
    dense(&w.l3, &relu(dense(&w.l2, &relu(dense(&w.l1, &widen(x))))))
}

/// Encoder steps 1–3: `h_i` for every entity row.
pub fn encoder(w: &AllocatorWeights, rows: &[&[f32]]) -> Vec<Vec<f64>> {
    let e: Vec<Vec<f64>> = rows.iter().map(|r| relu(dense(&w.embed, &widen(r)))).collect();
    let layer = AttentionWeights { q: &w.q, k: &w.k, v: &w.v, o: &w.o };
    attention(&layer, &e).iter().map(|z| layer_norm(z, &w.ln_gamma, &w.ln_beta)).collect()
}

/// The allocator's heads for one state.
#[derive(Clone, Debug, PartialEq)]
pub struct AllocatorOut {
    /// `logit_lk`.
    pub logits: Vec<Vec<f64>>,
    /// `s_lk`.
    pub pair: Vec<Vec<f64>>,
    /// `v`.
    pub value: f64,
}

impl AllocatorOut {
    /// `Q_H(s, b) = v + (1/L) Σ_l s_{l,b_l} + Σ_k t[n_k(b)]`.
    pub fn q(&self, w: &AllocatorWeights, b: &[usize]) -> f64 {
        let users = self.pair.first().map_or(0, Vec::len);
        let pair: f64 =
            b.iter().enumerate().map(|(l, &k)| self.pair[l][k]).sum::<f64>() / b.len() as f64;
        let count: f64 = (0..users)
            .map(|k| f64::from(w.count_table[b.iter().filter(|&&x| x == k).count()]))
            .sum();
        self.value + pair + count
    }
}

/// Allocator steps 1–5 for one state of `rows` (the `users` user rows first).
pub fn allocator(w: &AllocatorWeights, rows: &[&[f32]], users: usize) -> AllocatorOut {
    let h = encoder(w, rows);
    let d = w.embed.bias.len();
    let (hu, hs) = h.split_at(users.min(h.len()));
    let logits = hs
        .iter()
        .map(|s| {
            let ps = dense(&w.ps, s);
            hu.iter().map(|u| dot(&ps, &dense(&w.pu, u)) / (d as f64).sqrt()).collect()
        })
        .collect();
    let pair = hs
        .iter()
        .map(|s| {
            let qs = dense(&w.qs, s);
            hu.iter()
                .map(|u| {
                    let hidden: Vec<f64> =
                        qs.iter().zip(dense(&w.qu, u)).map(|(a, b)| (a + b).max(0.0)).collect();
                    dense(&w.pair, &hidden)[0]
                })
                .collect()
        })
        .collect();
    let n = h.len().max(1) as f64;
    let mean: Vec<f64> = (0..d).map(|c| h.iter().map(|r| r[c]).sum::<f64>() / n).collect();
    AllocatorOut { logits, pair, value: dense(&w.v0, &mean)[0] }
}
