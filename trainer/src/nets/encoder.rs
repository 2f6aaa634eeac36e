//! The entity encoder of `docs/NETWORKS.md` (allocator steps 1–3): per-entity embedding,
//! multi-head self-attention over all entities with a residual connection, layer norm.
//! The allocator and the centralized critic each own one.

use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};
use tessera_shared::obs::ENTITY_FEATURES;

use super::{DenseWeights, Init, dense, tensor_to_vec};

/// Model width `D` of the device's allocator.
pub const MODEL_WIDTH: usize = 64;
/// Attention heads `H` of the device's allocator (each `D / H` = 16 wide).
pub const HEADS: usize = 4;
/// Layer-norm ε of the contract.
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// Sizes of an [`EntityEncoder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderConfig {
    /// Features per entity row.
    pub features: usize,
    /// Model width `D`.
    pub width: usize,
    /// Number of heads `H`; must divide `D`.
    pub heads: usize,
}

impl EncoderConfig {
    /// The device contract: 8 features, D = 64, H = 4.
    pub const fn device() -> Self {
        Self { features: ENTITY_FEATURES, width: MODEL_WIDTH, heads: HEADS }
    }

    /// Builds the encoder on `device` (burn's default initialisation, γ = 1, β = 0).
    ///
    /// # Panics
    /// If `heads` does not divide `width`.
    pub fn init(&self, device: &Device) -> EntityEncoder {
        assert!(self.heads > 0 && self.width.is_multiple_of(self.heads), "heads must divide the width");
        let d = self.width;
        EntityEncoder {
            embed: dense(self.features, d, Init::Default, device),
            q: dense(d, d, Init::Default, device),
            k: dense(d, d, Init::Default, device),
            v: dense(d, d, Init::Default, device),
            o: dense(d, d, Init::Default, device),
            ln: LayerNormConfig::new(d).with_epsilon(LAYER_NORM_EPS).init(device),
            heads: self.heads,
        }
    }
}

/// `h_i = LN(e_i + Dense_o(MHA(e)_i))`, `e_i = ReLU(Dense_embed(x_i))`.
#[derive(Module, Debug)]
pub struct EntityEncoder {
    embed: Linear,
    q: Linear,
    k: Linear,
    v: Linear,
    o: Linear,
    ln: LayerNorm,
    heads: usize,
}

/// The exported encoder, in storage order.
#[derive(Clone, Debug, PartialEq)]
pub struct EncoderWeights {
    /// `Dense_embed(F→D)`.
    pub embed: DenseWeights,
    /// `Dense_q(D→D)`.
    pub q: DenseWeights,
    /// `Dense_k(D→D)`.
    pub k: DenseWeights,
    /// `Dense_v(D→D)`.
    pub v: DenseWeights,
    /// `Dense_o(D→D)`.
    pub o: DenseWeights,
    /// Layer-norm γ `[D]`.
    pub ln_gamma: Vec<f32>,
    /// Layer-norm β `[D]`.
    pub ln_beta: Vec<f32>,
    /// Number of heads (a shape, not a weight).
    pub heads: usize,
}

impl EntityEncoder {
    /// `[batch, entities, features] → [batch, entities, D]`.
    pub fn forward(&self, entities: Tensor<3>) -> Tensor<3> {
        let [batch, n, _] = entities.dims();
        let e = relu(self.embed.forward(entities));
        let [.., d] = e.dims();
        let head_width = d / self.heads;
        let split = |x: Tensor<3>| x.reshape([batch, n, self.heads, head_width]).swap_dims(1, 2);
        let (q, k, v) = (
            split(self.q.forward(e.clone())),
            split(self.k.forward(e.clone())),
            split(self.v.forward(e.clone())),
        );
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((head_width as f32).sqrt());
        let attended = softmax(scores, 3).matmul(v).swap_dims(1, 2).reshape([batch, n, d]);
        self.ln.forward(e + self.o.forward(attended))
    }

    /// The weights in the image layout.
    pub fn export(&self) -> EncoderWeights {
        EncoderWeights {
            embed: DenseWeights::from_linear(&self.embed),
            q: DenseWeights::from_linear(&self.q),
            k: DenseWeights::from_linear(&self.k),
            v: DenseWeights::from_linear(&self.v),
            o: DenseWeights::from_linear(&self.o),
            ln_gamma: tensor_to_vec(self.ln.gamma.val()),
            ln_beta: tensor_to_vec(self.ln.beta.as_ref().expect("layer norm has β").val()),
            heads: self.heads,
        }
    }
}
