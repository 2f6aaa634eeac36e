//! The trainer's networks, written with burn so that each computes exactly the function
//! `docs/NETWORKS.md` defines for the device.
//!
//! - [`mlp`]: the two-hidden-layer ReLU perceptron that the actor and the small critics share.
//! - [`actor`]: the per-segment focal-point policy, a tanh-squashed Gaussian.
//! - [`encoder`]: entity embedding + multi-head self-attention + layer norm over the global
//!   state, shared by the allocator and the centralized critic.
//! - [`critic`]: the centralized critic (per-agent values from the global state).
//! - [`allocator`]: the high-level allocator (proposal head and Q head).
//!
//! Weight export: every network the device runs hands its parameters out as
//! [`DenseWeights`] (row-major `[out][in]` then bias, the image's layout) in the order of
//! `docs/NETWORKS.md`.

pub mod actor;
pub mod allocator;
pub mod critic;
pub mod encoder;
pub mod mlp;
#[cfg(test)]
mod reference;

use burn::nn::{Initializer, Linear};
use burn::prelude::*;

/// One exported `Dense(i→o)` layer: `y = W x + b`.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseWeights {
    /// Input width `i`.
    pub inputs: usize,
    /// Output width `o`.
    pub outputs: usize,
    /// `W`, row-major `[o][i]` (`weight[r * inputs + c]` multiplies input `c` into output `r`).
    pub weight: Vec<f32>,
    /// `b[o]`.
    pub bias: Vec<f32>,
}

impl DenseWeights {
    /// Reads a burn [`Linear`] (which stores `W` as `[in][out]`) into the image layout.
    ///
    /// # Panics
    /// If the layer has no bias: every `Dense` of the contract has one.
    pub fn from_linear(layer: &Linear) -> Self {
        let [inputs, outputs] = layer.weight.dims();
        let weight = tensor_to_vec(layer.weight.val().transpose());
        let bias = tensor_to_vec(layer.bias.as_ref().expect("every Dense has a bias").val());
        Self { inputs, outputs, weight, bias }
    }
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

/// A biased `Dense(inputs→outputs)` in the layout [`DenseWeights::from_linear`] reads.
fn dense(inputs: usize, outputs: usize, init: Init, device: &Device) -> Linear {
    match init {
        Init::Default => burn::nn::LinearConfig::new(inputs, outputs).init(device),
        Init::Orthogonal(gain) => Linear {
            weight: Initializer::Orthogonal { gain }.init([inputs, outputs], device),
            bias: Some(Initializer::Zeros.init([outputs], device)),
        },
    }
}
