//! Plain-Rust f64 forward passes over *exported* weights, written from `docs/NETWORKS.md`
//! alone: the check the device parity test does, run here against the burn networks.

use tessera_shared::image::{AllocatorWeights, DenseWeights, PolicyWeights};
use tessera_shared::nets::HEADS;

/// `W x + b` with `W` row-major `[outputs][inputs]`, `outputs = b.len()`.
fn dense(w: &DenseWeights, x: &[f64]) -> Vec<f64> {
    let inputs = x.len();
    assert_eq!(w.weight.len(), inputs * w.bias.len());
    (0..w.bias.len())
        .map(|r| {
            let row = &w.weight[r * inputs..(r + 1) * inputs];
            f64::from(w.bias[r]) + row.iter().zip(x).map(|(&a, &b)| f64::from(a) * b).sum::<f64>()
        })
        .collect()
}

fn relu(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(|v| v.max(0.0)).collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `l3(ReLU(l2(ReLU(l1 x))))`.
pub fn mlp(w: &PolicyWeights, x: &[f32]) -> Vec<f64> {
    let x: Vec<f64> = x.iter().map(|&v| v.into()).collect();
    dense(&w.l3, &relu(dense(&w.l2, &relu(dense(&w.l1, &x)))))
}

/// Encoder steps 1–3: `h_i` for every entity row.
pub fn encoder(w: &AllocatorWeights, rows: &[&[f32]]) -> Vec<Vec<f64>> {
    let e: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| relu(dense(&w.embed, &r.iter().map(|&v| v.into()).collect::<Vec<_>>())))
        .collect();
    let q: Vec<Vec<f64>> = e.iter().map(|x| dense(&w.q, x)).collect();
    let k: Vec<Vec<f64>> = e.iter().map(|x| dense(&w.k, x)).collect();
    let v: Vec<Vec<f64>> = e.iter().map(|x| dense(&w.v, x)).collect();
    let d = w.embed.bias.len();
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
                let max = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let exp: Vec<f64> = scores.iter().map(|s| (s - max).exp()).collect();
                let total: f64 = exp.iter().sum();
                for (a, vj) in exp.iter().zip(&v) {
                    for c in cols.clone() {
                        o[c] += a / total * vj[c];
                    }
                }
            }
            let z: Vec<f64> = ei.iter().zip(dense(&w.o, &o)).map(|(a, b)| a + b).collect();
            let mean = z.iter().sum::<f64>() / d as f64;
            let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d as f64;
            z.iter()
                .enumerate()
                .map(|(c, x)| {
                    (x - mean) / (var + 1e-5).sqrt() * f64::from(w.ln_gamma[c])
                        + f64::from(w.ln_beta[c])
                })
                .collect()
        })
        .collect()
}

/// The allocator's heads for one state.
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
        let users = self.pair[0].len();
        let pair: f64 =
            b.iter().enumerate().map(|(l, &k)| self.pair[l][k]).sum::<f64>() / b.len() as f64;
        let count: f64 = (0..users)
            .map(|k| f64::from(w.count_table[b.iter().filter(|&&x| x == k).count()]))
            .sum();
        self.value + pair + count
    }
}

/// Allocator steps 1–5 for one state of `rows` (users first).
pub fn allocator(w: &AllocatorWeights, rows: &[&[f32]], users: usize) -> AllocatorOut {
    let h = encoder(w, rows);
    let d = h[0].len();
    let (hu, hs) = h.split_at(users);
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
    let mean: Vec<f64> =
        (0..d).map(|c| h.iter().map(|r| r[c]).sum::<f64>() / h.len() as f64).collect();
    AllocatorOut { logits, pair, value: dense(&w.v0, &mean)[0] }
}
