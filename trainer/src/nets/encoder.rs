//! The entity encoder of `docs/NETWORKS.md` (allocator steps 1–3): per-entity embedding,
//! multi-head self-attention over all entities with a residual connection, layer norm.
//! The allocator and the centralized critic each own one.

use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};
use tessera_shared::image::AllocatorWeights;
use tessera_shared::nets::{ENTITY_INPUT, HEADS, LAYER_NORM_EPS, MODEL_DIM};

use super::cost::Macs;
use super::{Init, dense, dense_forward, dense_macs, dense_weights, tensor_to_vec};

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
        Self { features: ENTITY_INPUT, width: MODEL_DIM, heads: HEADS }
    }

    /// Builds the encoder on `device` (burn's default initialisation, γ = 1, β = 0).
    ///
    /// # Panics
    /// If `heads` does not divide `width`.
    pub fn init(&self, device: &Device) -> EntityEncoder {
        assert!(
            self.heads > 0 && self.width.is_multiple_of(self.heads),
            "heads must divide the width"
        );
        let d = self.width;
        EntityEncoder {
            embed: dense(self.features, d, Init::Default, device),
            q: dense(d, d, Init::Default, device),
            k: dense(d, d, Init::Default, device),
            v: dense(d, d, Init::Default, device),
            o: dense(d, d, Init::Default, device),
            ln: LayerNormConfig::new(d).with_epsilon(LAYER_NORM_EPS.into()).init(device),
            heads: self.heads,
        }
    }
}

/// `h_i = LN(e_i + Dense_o(MHA(e)_i))`, `e_i = ReLU(Dense_embed(x_i))`.
#[derive(Module, Debug)]
pub struct EntityEncoder {
    pub(crate) embed: Linear,
    pub(crate) q: Linear,
    pub(crate) k: Linear,
    pub(crate) v: Linear,
    pub(crate) o: Linear,
    pub(crate) ln: LayerNorm,
    heads: usize,
}

impl EntityEncoder {
    /// `[batch, entities, features] → [batch, entities, D]`.
    pub fn forward(&self, entities: Tensor<3>) -> Tensor<3> {
        let [batch, n, _] = entities.dims();
        let e = relu(dense_forward(&self.embed, entities));
        let [.., d] = e.dims();
        let head_width = d / self.heads;
        let split = |x: Tensor<3>| x.reshape([batch, n, self.heads, head_width]).swap_dims(1, 2);
        let (q, k, v) = (
            split(dense_forward(&self.q, e.clone())),
            split(dense_forward(&self.k, e.clone())),
            split(dense_forward(&self.v, e.clone())),
        );
        let scores = q.matmul(k.swap_dims(2, 3)).div_scalar((head_width as f32).sqrt());
        let attended = softmax(scores, 3).matmul(v).swap_dims(1, 2).reshape([batch, n, d]);
        self.ln.forward(e + dense_forward(&self.o, attended))
    }

    /// The sizes this encoder was built with.
    pub fn config(&self) -> EncoderConfig {
        let [features, width] = self.embed.weight.dims();
        EncoderConfig { features, width, heads: self.heads }
    }

    /// Multiply-adds per sample of `entities` rows of data: the embedding and the four
    /// projections per row, and the two attention products (scores `Q Kᵀ` and the weighted
    /// sum of `V`, `entities² · D` each over all heads).
    pub fn macs(&self, entities: usize) -> Macs {
        let [_, d] = self.q.weight.dims();
        let rows = dense_macs(&self.embed, false)
            + [&self.q, &self.k, &self.v, &self.o].into_iter().map(|l| dense_macs(l, true)).sum();
        rows.times(entities)
            + Macs::product(entities, d, entities)
            + Macs::product(entities, entities, d)
    }

    /// Writes `embed, q, k, v, o, ln.gamma, ln.beta` of the image layout into `out`.
    pub fn export_into(&self, out: &mut AllocatorWeights) {
        out.embed = dense_weights(&self.embed);
        out.q = dense_weights(&self.q);
        out.k = dense_weights(&self.k);
        out.v = dense_weights(&self.v);
        out.o = dense_weights(&self.o);
        out.ln_gamma = tensor_to_vec(self.ln.gamma.val());
        out.ln_beta = tensor_to_vec(self.ln.beta.as_ref().expect("layer norm has β").val());
    }
}
