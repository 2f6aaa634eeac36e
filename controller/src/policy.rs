//! The low-level focal-point policy's forward pass (`docs/NETWORKS.md`, "Low-level
//! focal-point policy"): `Dense(9→256)`, ReLU, `Dense(256→256)`, ReLU,
//! `Dense(256→3)` = μ; the device acts with `Δf = tanh(μ) · δmax`.

use tessera_shared::image::PolicyView;
use tessera_shared::nets::{POLICY_HIDDEN, POLICY_INPUT, POLICY_OUTPUT};

use crate::allocator::Scratch;
use crate::kernels::activation::{relu, tanh};
use crate::kernels::contract::span_mut;
use crate::kernels::dense::dense;

/// The mean μ of the policy for observation `obs` (normalized, see
/// `tessera_shared::obs::low_level_observation`). `scratch` is overwritten.
pub fn policy_mean(
    net: &PolicyView<'_>,
    obs: &[f32; POLICY_INPUT],
    scratch: &mut Scratch,
) -> [f32; POLICY_OUTPUT] {
    let (h1, rest) = scratch.a.as_flattened_mut().split_at_mut(POLICY_HIDDEN.min(MAX_LEN));
    let h2 = span_mut(rest, 0..POLICY_HIDDEN);
    dense(&net.l1, obs, h1);
    relu(h1);
    dense(&net.l2, h1, h2);
    relu(h2);
    let mut mu = [0.0; POLICY_OUTPUT];
    dense(&net.l3, h2, &mut mu);
    mu
}

const MAX_LEN: usize = tessera_shared::limits::MAX_ENTITIES * tessera_shared::nets::MODEL_DIM;

/// The deterministic action `Δf = tanh(μ) · δmax`, metres per axis (world frame).
pub fn policy_action(
    net: &PolicyView<'_>,
    obs: &[f32; POLICY_INPUT],
    max_focal_step_m: f32,
    scratch: &mut Scratch,
) -> [f32; POLICY_OUTPUT] {
    let mut a = policy_mean(net, obs, scratch);
    tanh(&mut a);
    a.map(|v| v * max_focal_step_m)
}
