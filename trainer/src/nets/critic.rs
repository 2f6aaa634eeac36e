//! Critics: `V(s)` per agent from the global state. Training only — the paper discards the
//! centralized critic at execution, so critics are not part of the flash image.
//!
//! - [`EntityCritic`]: the centralized critic of MAPPO. The global state's K user rows and
//!   L segment rows go through an [`EntityEncoder`]; segment l's value is an MLP of its own
//!   encoded row and the mean over all rows, so one attention pass gives every agent's value.
//! - [`MlpCritic`]: an MLP on a flat state vector, for single-agent checks (Pendulum) and
//!   the centralized `no-allocator` baseline.

use burn::prelude::*;

use super::Init;
use super::cost::Macs;
use super::encoder::{EncoderConfig, EntityEncoder};
use super::fused::critic::FusedCritic;
use super::mlp::{Mlp, MlpConfig};

/// A value function over flat global states.
pub trait Critic: Module {
    /// `[batch, state_dim] → [batch, agents]`.
    fn values(&self, states: Tensor<2>) -> Tensor<2>;

    /// Multiply-adds per sample of [`values`](Self::values) and its backward pass.
    fn macs(&self) -> Macs;

    /// This critic's parameters as a [`FusedCritic`], for the fused f32 update; `None` for
    /// a kind of critic that has no fused path.
    fn to_fused(&self) -> Option<FusedCritic> {
        None
    }

    /// This critic with the parameters of `fused`, which [`to_fused`](Self::to_fused) made
    /// from it (a critic without a fused path is returned unchanged).
    fn with_fused(self, fused: &FusedCritic) -> Self
    where
        Self: Sized,
    {
        let _ = fused;
        self
    }
}

/// Sizes of an [`MlpCritic`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MlpCriticConfig {
    /// Flat state width.
    pub state_dim: usize,
    /// Width of both hidden layers.
    pub hidden: usize,
    /// Number of agents (one value each).
    pub agents: usize,
}

impl MlpCriticConfig {
    /// Builds the critic: orthogonal init, gain √2 hidden and 1 on the value head.
    pub fn init(&self, device: &Device) -> MlpCritic {
        MlpCritic {
            mlp: MlpConfig {
                inputs: self.state_dim,
                hidden: self.hidden,
                outputs: self.agents,
                hidden_init: Init::Orthogonal(core::f64::consts::SQRT_2),
                output_init: Init::Orthogonal(1.0),
            }
            .init(device),
        }
    }
}

/// `V(s) = Mlp(s)`.
#[derive(Module, Debug)]
pub struct MlpCritic {
    mlp: Mlp,
}

impl Critic for MlpCritic {
    fn values(&self, states: Tensor<2>) -> Tensor<2> {
        self.mlp.forward(states)
    }

    fn macs(&self) -> Macs {
        self.mlp.macs(false)
    }
}

/// Sizes of an [`EntityCritic`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EntityCriticConfig {
    /// The entity encoder.
    pub encoder: EncoderConfig,
    /// Number of user rows K (first in the state).
    pub users: usize,
    /// Number of segment rows L (after the users); also the number of agents.
    pub segments: usize,
    /// Hidden width of the value MLP.
    pub hidden: usize,
}

impl EntityCriticConfig {
    /// The allocator's encoder sizes, a 128-wide value MLP.
    pub const fn new(users: usize, segments: usize) -> Self {
        Self { encoder: EncoderConfig::device(), users, segments, hidden: 128 }
    }

    /// Width of the flat state this critic reads: `(K + L) · features`, the rows of
    /// `tessera_shared::obs::GlobalState::rows` concatenated.
    pub const fn state_dim(&self) -> usize {
        (self.users + self.segments) * self.encoder.features
    }

    /// Builds the critic on `device`.
    pub fn init(&self, device: &Device) -> EntityCritic {
        EntityCritic {
            encoder: self.encoder.init(device),
            value: MlpConfig {
                inputs: 2 * self.encoder.width,
                hidden: self.hidden,
                outputs: 1,
                hidden_init: Init::Orthogonal(core::f64::consts::SQRT_2),
                output_init: Init::Orthogonal(1.0),
            }
            .init(device),
            users: self.users,
            segments: self.segments,
            features: self.encoder.features,
        }
    }
}

/// `V_l(s) = Mlp([h_{K+l}, mean_i h_i])` with `h = EntityEncoder(s)`.
#[derive(Module, Debug)]
pub struct EntityCritic {
    pub(crate) encoder: EntityEncoder,
    pub(crate) value: Mlp,
    users: usize,
    segments: usize,
    features: usize,
}

impl EntityCritic {
    /// The sizes this critic was built with.
    pub fn config(&self) -> EntityCriticConfig {
        let [_, hidden] = self.value.layers()[0].weight.dims();
        EntityCriticConfig {
            encoder: self.encoder.config(),
            users: self.users,
            segments: self.segments,
            hidden,
        }
    }

    /// The entity encoder.
    pub(crate) fn encoder(&self) -> &EntityEncoder {
        &self.encoder
    }

    /// The value MLP's three layers, input first.
    pub(crate) fn value_layers(&self) -> [&burn::nn::Linear; 3] {
        self.value.layers()
    }
}

impl Critic for EntityCritic {
    fn values(&self, states: Tensor<2>) -> Tensor<2> {
        let [batch, _] = states.dims();
        let entities = self.users + self.segments;
        let h = self.encoder.forward(states.reshape([batch, entities, self.features]));
        let [.., d] = h.dims();
        let pooled = h.clone().mean_dim(1).expand([batch, self.segments, d]);
        let segments = h.narrow(1, self.users, self.segments);
        self.value.forward(Tensor::cat(vec![segments, pooled], 2)).reshape([batch, self.segments])
    }

    fn macs(&self) -> Macs {
        self.encoder.macs(self.users + self.segments) + self.value.macs(true).times(self.segments)
    }

    fn to_fused(&self) -> Option<FusedCritic> {
        Some(FusedCritic::from_burn(self))
    }

    fn with_fused(self, fused: &FusedCritic) -> Self {
        fused.apply_to(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::tensor_to_vec;

    #[test]
    fn entity_critic_gives_one_value_per_segment_and_sees_every_entity() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        d.seed(5);
        let cfg = EntityCriticConfig::new(2, 4);
        let critic = cfg.init(&d);
        assert_eq!(cfg.state_dim(), 48);
        let states = Tensor::<2>::random([3, 48], burn::tensor::Distribution::Default, &d);
        let v = critic.values(states.clone());
        assert_eq!(v.dims(), [3, 4]);
        // Moving one user changes every segment's value: the critic is centralized.
        let moved = states.clone().slice_assign([0..3, 2..5], Tensor::full([3, 3], 0.9, &d));
        let before = tensor_to_vec(v);
        let after = tensor_to_vec(critic.values(moved));
        assert!(before.iter().zip(&after).all(|(a, b)| (a - b).abs() > 1e-7));
    }

    #[test]
    fn entity_critic_cost_counts_every_entity_row_the_attention_and_every_segment_value() {
        let _rng = crate::nets::burn_rng_lock();
        let critic = EntityCriticConfig::new(2, 4).init(&Device::flex());
        // Per entity (6): embed 8·64 on data, q/k/v/o 64·64 with input gradients. The two
        // attention products 6·64·6 each. Per segment (4): 128 → 128 → 128 → 1 on encoder
        // outputs (input gradients everywhere).
        let rows = Macs { forward: 8 * 64 + 4 * 64 * 64, backward: 8 * 64 + 8 * 64 * 64 };
        let attention = Macs { forward: 2 * 6 * 64 * 6, backward: 4 * 6 * 64 * 6 };
        let value = 128 * 128 * 2 + 128;
        let value = Macs { forward: value, backward: 2 * value };
        let expected = rows.times(6) + attention + value.times(4);
        assert_eq!(critic.macs(), expected);
        assert_eq!(expected, Macs { forward: 237_568, backward: 472_064 });
    }

    #[test]
    fn mlp_critic_shape() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        let critic = MlpCriticConfig { state_dim: 3, hidden: 16, agents: 2 }.init(&d);
        assert_eq!(critic.values(Tensor::zeros([7, 3], &d)).dims(), [7, 2]);
    }
}
