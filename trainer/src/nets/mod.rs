//! The trainer's networks, written with burn so that each computes exactly the function
//! `docs/NETWORKS.md` defines for the device.
//!
//! - [`mlp`]: the two-hidden-layer ReLU perceptron that the actor and the small critics share.
//! - [`actor`]: the per-segment focal-point policy, a tanh-squashed Gaussian.
//! - [`encoder`]: entity embedding + multi-head self-attention + layer norm over the global
//!   state, shared by the allocator and the centralized critic.
//! - [`critic`]: the centralized critic (per-agent values from the global state).
//! - [`allocator`]: the high-level allocator (proposal head and Q head).
//! - [`cost`]: the multiply-adds of a forward and backward pass, from the layer shapes.
//! - [`fused`]: the centralized critic's training step in plain f32 (no tensor per op).
//!
//! Weight export: every network the device runs hands its parameters out in the image
//! writer's own types (`tessera_shared::image::{PolicyWeights, AllocatorWeights}`: one
//! `Vec<f32>` per layer, `Dense` weights row-major `[out][in]` then bias), so an export
//! goes into `tessera_shared::image::write_image` as it is. Sizes come from
//! `tessera_shared::nets`, the single definition of the shapes.

pub mod actor;
pub mod allocator;
pub mod cost;
pub mod critic;
pub mod encoder;
pub mod fused;
pub mod mlp;

use burn::nn::{Initializer, Linear};
use burn::prelude::*;
use tessera_shared::image::DenseWeights;

/// Reads a burn [`Linear`] (which stores `W` as `[in][out]`) into the image layout:
/// `W` row-major `[out][in]`, then `b[out]`.
///
/// # Panics
/// If the layer has no bias: every `Dense` of the contract has one.
pub(crate) fn dense_weights(layer: &Linear) -> DenseWeights {
    DenseWeights {
        weight: tensor_to_vec(layer.weight.val().transpose()),
        bias: tensor_to_vec(layer.bias.as_ref().expect("every Dense has a bias").val()),
    }
}

/// `layer` applied to the last axis of `x`, with the leading axes folded into one so that
/// burn runs one 2-D matmul (its batched path is ~4× slower here, mostly in backward).
pub(crate) fn dense_forward<const D: usize>(layer: &Linear, x: Tensor<D>) -> Tensor<D> {
    let mut dims = x.dims();
    let rows = dims[..D - 1].iter().product();
    let y = layer.forward(x.reshape([rows, dims[D - 1]]));
    dims[D - 1] = y.dims()[1];
    y.reshape(dims)
}

/// The multiply-adds per sample of `layer` ([`cost::Macs::dense`]).
pub(crate) fn dense_macs(layer: &Linear, input_needs_grad: bool) -> cost::Macs {
    let [inputs, outputs] = layer.weight.dims();
    cost::Macs::dense(inputs, outputs, input_needs_grad)
}

/// Reads any float tensor into a flat `Vec<f32>` in row-major order.
pub fn tensor_to_vec<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor.into_data().try_to_vec::<f32>().expect("float tensor reads as f32")
}

/// How a `Dense` layer starts before training.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// burn's default (Kaiming-uniform weight and bias, `U(-1/√i, 1/√i)`).
    Default,
    /// Orthogonal weight with this gain and a zero bias: the usual PPO initialisation
    /// (gain √2 for hidden layers, 0.01 for a policy mean, 1 for a value head).
    Orthogonal(f64),
}

/// A biased `Dense(inputs→outputs)` in the layout [`dense_weights`] reads.
fn dense(inputs: usize, outputs: usize, init: Init, device: &Device) -> Linear {
    match init {
        Init::Default => burn::nn::LinearConfig::new(inputs, outputs).init(device),
        Init::Orthogonal(gain) => Linear {
            weight: Initializer::Orthogonal { gain }.init([inputs, outputs], device),
            bias: Some(Initializer::Zeros.init([outputs], device)),
        },
    }
}

/// Serializes the tests that draw from burn's backend RNG. It is one process-wide
/// generator (`Backend::seed`), so tests running in parallel would interleave their draws
/// and a seeded network or rollout would depend on the other tests' timing.
#[cfg(test)]
pub(crate) fn burn_rng_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
