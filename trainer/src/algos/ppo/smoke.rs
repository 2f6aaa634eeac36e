//! A tiny Pendulum run shared by the smoke tests of PPO and of checkpoints.

use super::*;
use crate::envs::pendulum::PendulumVec;
use crate::nets::actor::ActorConfig;
use crate::nets::critic::{MlpCritic, MlpCriticConfig};

/// Two envs × 64 steps × 2 iterations, 2 epochs of 2 minibatches.
pub fn args() -> PpoArgs {
    PpoArgs {
        total_timesteps: 256,
        num_envs: 2,
        num_steps: 64,
        num_minibatches: 2,
        update_epochs: 2,
        learning_rate: 1e-3,
        gamma: 0.9,
        ..PpoArgs::default()
    }
}

/// A fresh pendulum learner with 32-wide networks.
pub fn learner(device: &Device, seed: u64) -> Learner<MlpCritic> {
    device.seed(seed);
    let actor = ActorConfig {
        obs_dim: 3,
        hidden: 32,
        action_dim: 1,
        action_scale: 2.0,
        init_log_std: 0.0,
        output_gain: 0.01,
    };
    let critic = MlpCriticConfig { state_dim: 3, hidden: 32, agents: 1 };
    Learner::new(vec![actor.init(device)], critic.init(device))
}

/// Trains `learner` with [`args`], returning it and the logged rows.
pub fn run(learner: Learner<MlpCritic>, device: &Device) -> (Learner<MlpCritic>, Vec<Metrics>) {
    let mut rows = Vec::new();
    let learner = train(&args(), &mut PendulumVec::new(2), learner, device, |m, _| rows.push(*m));
    (learner, rows)
}
