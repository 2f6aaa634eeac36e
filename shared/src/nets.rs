//! Shapes of the networks the device runs, and the order their parameters are stored
//! in a flash image — the single definition the trainer's networks, the image writer,
//! the image parser and the controller's kernels share (`docs/NETWORKS.md` explains
//! each symbol).

use crate::limits::MAX_SEGMENTS;
use crate::obs::{ENTITY_FEATURES, LOW_LEVEL_OBS_LEN};

/// Features per input entity of the allocator (user or segment row of the global state).
pub const ENTITY_INPUT: usize = ENTITY_FEATURES;
/// D: the allocator's model width.
pub const MODEL_DIM: usize = 64;
/// H: attention heads.
pub const HEADS: usize = 4;
/// D / H: width of one attention head.
pub const HEAD_DIM: usize = MODEL_DIM / HEADS;
/// P: hidden width of the Q head's pair network.
pub const PAIR_HIDDEN: usize = 128;
/// Entries of the Q head's count table `t[0..=MAX_SEGMENTS]`.
pub const COUNT_TABLE_LEN: usize = MAX_SEGMENTS + 1;
/// ε of the allocator's layer norm (biased variance).
pub const LAYER_NORM_EPS: f32 = 1e-5;
/// Largest K^L for which the allocator scores every allocation; above it, only the
/// proposal's candidates are scored (`docs/NETWORKS.md`, "Decision").
pub const MAX_ENUMERATED_ALLOCATIONS: usize = 256;

/// Inputs of a low-level focal-point policy: the observation `[u_π(l), r_l, f_l]`.
pub const POLICY_INPUT: usize = LOW_LEVEL_OBS_LEN;
/// Hidden width of both hidden layers of a low-level policy.
pub const POLICY_HIDDEN: usize = 256;
/// Outputs of a low-level policy: the mean μ of Δf (x, y, z) before `tanh · δmax`.
pub const POLICY_OUTPUT: usize = 3;

/// One stored parameter tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// `Dense(inputs → outputs)`: weight row-major `[outputs][inputs]`, then bias `[outputs]`.
    Dense {
        /// Input width.
        inputs: usize,
        /// Output width.
        outputs: usize,
    },
    /// A plain f32 vector (layer-norm γ/β, count table).
    Vector {
        /// Number of values.
        len: usize,
    },
}

impl Param {
    /// Number of learned scalars (weights + biases, or vector entries).
    pub const fn scalars(self) -> usize {
        match self {
            Param::Dense { inputs, outputs } => inputs * outputs + outputs,
            Param::Vector { len } => len,
        }
    }
}

const fn dense(inputs: usize, outputs: usize) -> Param {
    Param::Dense { inputs, outputs }
}

/// Index of each allocator parameter in [`ALLOCATOR_PARAMS`].
pub mod allocator {
    /// `Dense_embed(8→D)`.
    pub const EMBED: usize = 0;
    /// `Dense_q(D→D)`.
    pub const Q: usize = 1;
    /// `Dense_k(D→D)`.
    pub const K: usize = 2;
    /// `Dense_v(D→D)`.
    pub const V: usize = 3;
    /// `Dense_o(D→D)`.
    pub const O: usize = 4;
    /// Layer-norm γ `[D]`.
    pub const LN_GAMMA: usize = 5;
    /// Layer-norm β `[D]`.
    pub const LN_BETA: usize = 6;
    /// `Dense_ps(D→D)`, proposal segment projection.
    pub const PS: usize = 7;
    /// `Dense_pu(D→D)`, proposal user projection.
    pub const PU: usize = 8;
    /// `Dense_qs(D→P)`, pair network segment projection.
    pub const QS: usize = 9;
    /// `Dense_qu(D→P)`, pair network user projection.
    pub const QU: usize = 10;
    /// `Dense_pair(P→1)`, pair score.
    pub const PAIR: usize = 11;
    /// `Dense_v0(D→1)`, state value.
    pub const V0: usize = 12;
    /// Count table `t[MAX_SEGMENTS + 1]`.
    pub const COUNT_TABLE: usize = 13;
}

/// Index of each low-level policy parameter in [`POLICY_PARAMS`].
pub mod policy {
    /// `Dense(9→256)`.
    pub const L1: usize = 0;
    /// `Dense(256→256)`.
    pub const L2: usize = 1;
    /// `Dense(256→3)`.
    pub const L3: usize = 2;
}

/// The allocator's parameters in storage order, with their names in `docs/NETWORKS.md`.
pub const ALLOCATOR_PARAMS: [(&str, Param); 14] = [
    ("embed", dense(ENTITY_INPUT, MODEL_DIM)),
    ("q", dense(MODEL_DIM, MODEL_DIM)),
    ("k", dense(MODEL_DIM, MODEL_DIM)),
    ("v", dense(MODEL_DIM, MODEL_DIM)),
    ("o", dense(MODEL_DIM, MODEL_DIM)),
    ("ln.gamma", Param::Vector { len: MODEL_DIM }),
    ("ln.beta", Param::Vector { len: MODEL_DIM }),
    ("ps", dense(MODEL_DIM, MODEL_DIM)),
    ("pu", dense(MODEL_DIM, MODEL_DIM)),
    ("qs", dense(MODEL_DIM, PAIR_HIDDEN)),
    ("qu", dense(MODEL_DIM, PAIR_HIDDEN)),
    ("pair", dense(PAIR_HIDDEN, 1)),
    ("v0", dense(MODEL_DIM, 1)),
    ("count_table", Param::Vector { len: COUNT_TABLE_LEN }),
];

/// One low-level policy's parameters in storage order (stored L times, segment order).
pub const POLICY_PARAMS: [(&str, Param); 3] = [
    ("l1", dense(POLICY_INPUT, POLICY_HIDDEN)),
    ("l2", dense(POLICY_HIDDEN, POLICY_HIDDEN)),
    ("l3", dense(POLICY_HIDDEN, POLICY_OUTPUT)),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_counts_match_the_documented_shapes() {
        let alloc: usize = ALLOCATOR_PARAMS.iter().map(|(_, p)| p.scalars()).sum();
        // embed 576, q/k/v/o 4·4160, ln 128, ps/pu 2·4160, qs/qu 2·8320, pair 129,
        // v0 65, count table 9.
        assert_eq!(alloc, 576 + 4 * 4160 + 128 + 2 * 4160 + 2 * 8320 + 129 + 65 + 9);
        let policy: usize = POLICY_PARAMS.iter().map(|(_, p)| p.scalars()).sum();
        assert_eq!(policy, 2560 + 65_792 + 771);
        assert_eq!(HEADS * HEAD_DIM, MODEL_DIM);
        assert_eq!(ALLOCATOR_PARAMS[allocator::COUNT_TABLE].0, "count_table");
        assert_eq!(ALLOCATOR_PARAMS[allocator::QS].1, dense(MODEL_DIM, PAIR_HIDDEN));
        assert_eq!(POLICY_PARAMS[policy::L3].1, dense(POLICY_HIDDEN, POLICY_OUTPUT));
    }
}
