//! The high-level allocator's forward pass and decision (`docs/NETWORKS.md`,
//! "High-level allocator"). [`allocator_forward`] runs the one attention pass; the
//! returned [`AllocatorOutput`] then scores any allocation in O(L + K)
//! ([`AllocatorOutput::q_value`]), which is what lets one pass serve every candidate.

use tessera_shared::allocation::{BestCandidate, Candidates, proposal_mode};
use tessera_shared::compat::CompatMatrix;
use tessera_shared::image::AllocatorView;
use tessera_shared::limits::{MAX_ENTITIES, MAX_SEGMENTS, MAX_USERS};
use tessera_shared::nets::{COUNT_TABLE_LEN, LAYER_NORM_EPS, MODEL_DIM, PAIR_HIDDEN};
use tessera_shared::obs::GlobalState;

use crate::kernels::activation::relu;
use crate::kernels::attention::{AttentionLayers, AttentionScratch, Row, self_attention};
use crate::kernels::contract::{present, span, span_mut};
use crate::kernels::dense::{dense, dense_scalar, dot};
use crate::kernels::layer_norm::layer_norm;
use crate::kernels::softmax::softmax;

/// Working memory of the networks: two `[MAX_ENTITIES][D]` activation buffers and the
/// attention rows. The low-level policies borrow the first buffer. 9 280 bytes.
#[derive(Clone, Debug)]
pub struct Scratch {
    pub(crate) a: [Row; MAX_ENTITIES],
    pub(crate) b: [Row; MAX_ENTITIES],
    pub(crate) attention: AttentionScratch,
}

// The heads lend the attention rows as two P-wide buffers, and `qu` uses one activation
// buffer as `[MAX_USERS][P]`; the low-level policies use one as two 256-wide buffers.
const _: () = assert!(4 * MODEL_DIM >= 2 * PAIR_HIDDEN);
const _: () = assert!(MAX_ENTITIES * MODEL_DIM >= MAX_USERS * PAIR_HIDDEN);
const _: () = assert!(MAX_ENTITIES * MODEL_DIM >= 2 * tessera_shared::nets::POLICY_HIDDEN);

impl Scratch {
    /// Zeroed memory.
    pub const fn new() -> Self {
        Self {
            a: [[0.0; MODEL_DIM]; MAX_ENTITIES],
            b: [[0.0; MODEL_DIM]; MAX_ENTITIES],
            attention: AttentionScratch::new(),
        }
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

/// What one allocator pass yields for a global state with K users and L segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllocatorOutput {
    /// Proposal logits `logits[l][k]` (entries past L × K are 0).
    pub logits: [[f32; MAX_USERS]; MAX_SEGMENTS],
    /// Pair scores `s_lk` of the Q head (entries past L × K are 0).
    pub pair_scores: [[f32; MAX_USERS]; MAX_SEGMENTS],
    /// State value `v` of the Q head.
    pub value: f32,
    /// The count table `t[0..=MAX_SEGMENTS]`.
    pub count_table: [f32; COUNT_TABLE_LEN],
    /// K.
    pub users: usize,
    /// L.
    pub segments: usize,
}

impl AllocatorOutput {
    /// `Q_H(s, b) = v + (1/L) Σ_l s_{l,b_l} + Σ_k t[n_k(b)]`; `b[l]` is segment l's
    /// user. Users of `b` ≥ K score 0 pair terms and are not counted.
    pub fn q_value(&self, allocation: &[u8]) -> f32 {
        let mut counts = [0usize; MAX_USERS];
        let mut pairs = 0.0;
        for (l, &k) in allocation.iter().take(self.segments).enumerate() {
            let k = usize::from(k);
            if k < self.users {
                pairs += present(self.pair_scores.get(l).and_then(|row| row.get(k)).copied());
                if let Some(c) = counts.get_mut(k) {
                    *c += 1;
                }
            }
        }
        let count_term: f32 = counts
            .iter()
            .take(self.users)
            .map(|&n| present(self.count_table.get(n).copied()))
            .sum();
        self.value + pairs / self.segments.max(1) as f32 + count_term
    }

    /// `π_H(· | s)` for segment `l`: softmax of its logits over the K users.
    pub fn proposal(&self, l: usize) -> [f32; MAX_USERS] {
        let mut p = self.logits.get(l).copied().unwrap_or_default();
        softmax(span_mut(&mut p, 0..self.users));
        p
    }

    /// The proposal's mode: per segment the user with the largest logit (lowest index on
    /// ties or NaN, `tessera_shared::allocation::proposal_mode`).
    pub fn proposal_mode(&self) -> [u8; MAX_SEGMENTS] {
        let rows = self.logits.iter().take(self.segments);
        proposal_mode(rows.map(|row| span(row, 0..self.users)))
    }
}

/// Runs the allocator on `state` (K users then L segments). Work is bounded by
/// `MAX_ENTITIES`; `scratch` is overwritten.
pub fn allocator_forward(
    net: &AllocatorView<'_>,
    state: &GlobalState,
    scratch: &mut Scratch,
) -> AllocatorOutput {
    let (k_n, l_n) = (state.users.min(MAX_USERS), state.segments.min(MAX_SEGMENTS));
    let n = (k_n + l_n).min(MAX_ENTITIES);
    let Scratch { a, b, attention } = scratch;
    // 1. Embedding.
    for (row, x) in a.iter_mut().zip(state.entities.iter()).take(n) {
        dense(&net.embed, x, row);
        relu(row);
    }
    // 2. Attention with residual, 3. layer norm.
    let layers = AttentionLayers { q: net.q, k: net.k, v: net.v, o: net.o };
    let h = span_mut(b, 0..n);
    self_attention(&layers, span(a, 0..n), h, attention);
    for row in h.iter_mut() {
        layer_norm(row, net.ln_gamma, net.ln_beta, LAYER_NORM_EPS);
    }
    let h: &[Row] = h;
    let (users_h, segments_h) = h.split_at(k_n.min(h.len()));
    let mut out = AllocatorOutput {
        logits: [[0.0; MAX_USERS]; MAX_SEGMENTS],
        pair_scores: [[0.0; MAX_USERS]; MAX_SEGMENTS],
        value: 0.0,
        count_table: core::array::from_fn(|i| present(net.count_table.get(i))),
        users: k_n,
        segments: l_n,
    };
    // 4. Proposal head: logit_lk = ps(h_l) · pu(h_k) / √D. The embedding buffer is free.
    let pu = span_mut(a, 0..k_n);
    for (p, hk) in pu.iter_mut().zip(users_h) {
        dense(&net.pu, hk, p);
    }
    let [ps, ..] = &mut attention.rows;
    let inv_sqrt_d = 1.0 / libm::sqrtf(MODEL_DIM as f32);
    for (logits, hl) in out.logits.iter_mut().zip(segments_h) {
        dense(&net.ps, hl, ps);
        for (logit, p) in logits.iter_mut().zip(pu.iter()) {
            *logit = dot(ps, p) * inv_sqrt_d;
        }
    }
    // 5. Q head: s_lk = pair(ReLU(qs(h_l) + qu(h_k))), v = v0(mean h).
    let (qs, hidden) = attention.rows.as_flattened_mut().split_at_mut(PAIR_HIDDEN);
    let qu_all = a.as_flattened_mut();
    for (k, hk) in users_h.iter().enumerate() {
        let qu = span_mut(qu_all, k * PAIR_HIDDEN..(k + 1) * PAIR_HIDDEN);
        dense(&net.qu, hk, qu);
    }
    for (scores, hl) in out.pair_scores.iter_mut().zip(segments_h) {
        dense(&net.qs, hl, qs);
        for (k, s) in scores.iter_mut().enumerate().take(k_n) {
            let qu = span(qu_all, k * PAIR_HIDDEN..(k + 1) * PAIR_HIDDEN);
            for ((x, a), b) in hidden.iter_mut().zip(qs.iter()).zip(qu) {
                *x = a + b;
            }
            relu(hidden);
            *s = dense_scalar(&net.pair, hidden);
        }
    }
    let mean = span_mut(hidden, 0..MODEL_DIM);
    mean.fill(0.0);
    for row in h.iter() {
        for (m, x) in mean.iter_mut().zip(row) {
            *m += x;
        }
    }
    let inv_n = 1.0 / n.max(1) as f32;
    for m in mean.iter_mut() {
        *m *= inv_n;
    }
    out.value = dense_scalar(&net.v0, mean);
    out
}

/// The compatibility prior of the decision, when the image enables it: the term
/// `α · Σ_l C[b_l, l]` and the coverage rule (a candidate must serve as many users as the
/// compatibility-greedy allocation, with a segment that sees them and with any segment:
/// `CompatMatrix::coverage_floor`).
#[derive(Clone, Copy, Debug)]
pub struct CompatPrior<'c> {
    /// The compatibility matrix of the current users.
    pub matrix: &'c CompatMatrix,
    /// α.
    pub alpha: f32,
}

/// The decision (`docs/NETWORKS.md`, "Decision"): the argmax over
/// [`Candidates`](tessera_shared::allocation::Candidates) of `Q_H(s, b) + α Σ_l C[b_l, l]`:
/// all K^L allocations when K^L ≤ 256 (index `Σ_l b_l K^l`, increasing), else the
/// proposal's mode followed by every single-segment change of it (l ascending, then k
/// ascending). With the prior, only candidates that meet its coverage rule compete
/// (all of them when none does). Ties (and NaN scores) keep the earlier candidate.
pub fn decide(out: &AllocatorOutput, prior: Option<CompatPrior<'_>>) -> [u8; MAX_SEGMENTS] {
    let floor = prior.map(|p| p.matrix.coverage_floor());
    let mut best = BestCandidate::new();
    for b in Candidates::new(out.users, out.segments, out.proposal_mode()) {
        let (score, admitted) = match (prior, floor) {
            (Some(p), Some(floor)) => (
                out.q_value(&b) + p.alpha * p.matrix.allocation_score(&b),
                p.matrix.coverage(&b).meets(&floor),
            ),
            _ => (out.q_value(&b), true),
        };
        best.consider(b, score, admitted);
    }
    best.best().unwrap_or_else(|| out.proposal_mode())
}

#[cfg(test)]
mod tests;
