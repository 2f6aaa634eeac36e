//! `Dense(i→h)`, ReLU, `Dense(h→h)`, ReLU, `Dense(h→o)`: the shape of the low-level policy
//! mean in `docs/NETWORKS.md` (i = 9, h = 256, o = 3) and of the small critics.

use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::activation::relu;

use tessera_shared::image::PolicyWeights;

use super::cost::Macs;
use super::{Init, dense, dense_forward, dense_macs, dense_weights};

/// Sizes and initialisation of an [`Mlp`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MlpConfig {
    /// Input width.
    pub inputs: usize,
    /// Width of both hidden layers.
    pub hidden: usize,
    /// Output width.
    pub outputs: usize,
    /// Initialisation of the two hidden layers.
    pub hidden_init: Init,
    /// Initialisation of the output layer.
    pub output_init: Init,
}

impl MlpConfig {
    /// Builds the network on `device`.
    pub fn init(&self, device: &Device) -> Mlp {
        Mlp {
            l1: dense(self.inputs, self.hidden, self.hidden_init, device),
            l2: dense(self.hidden, self.hidden, self.hidden_init, device),
            l3: dense(self.hidden, self.outputs, self.output_init, device),
        }
    }
}

/// Two ReLU hidden layers and a linear output.
#[derive(Module, Debug)]
pub struct Mlp {
    pub(crate) l1: Linear,
    pub(crate) l2: Linear,
    pub(crate) l3: Linear,
}

impl Mlp {
    /// `[..., inputs] → [..., outputs]`.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let x = relu(dense_forward(&self.l1, x));
        let x = relu(dense_forward(&self.l2, x));
        dense_forward(&self.l3, x)
    }

    /// Multiply-adds per sample; `input_needs_grad` when the input is an activation
    /// (not data) whose gradient the backward pass must produce.
    pub fn macs(&self, input_needs_grad: bool) -> Macs {
        dense_macs(&self.l1, input_needs_grad)
            + dense_macs(&self.l2, true)
            + dense_macs(&self.l3, true)
    }

    /// The three layers, input first.
    pub(crate) fn layers(&self) -> [&Linear; 3] {
        [&self.l1, &self.l2, &self.l3]
    }

    /// The layers `l1, l2, l3` in the image layout (that of a low-level policy).
    pub fn export(&self) -> PolicyWeights {
        PolicyWeights {
            l1: dense_weights(&self.l1),
            l2: dense_weights(&self.l2),
            l3: dense_weights(&self.l3),
        }
    }
}
