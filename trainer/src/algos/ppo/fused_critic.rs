//! [`critic_step`](super::critic_step) on a [`FusedCritic`]: the same gathered minibatch,
//! (clipped) value loss, global gradient clipping and Adam, in plain f32 over buffers kept
//! from step to step.

use super::{PpoArgs, Rollout, Sizes};
use crate::nets::fused::adam::{Adam, clip_grad_norm};
use crate::nets::fused::critic::{FusedCritic, Tape};

/// A [`FusedCritic`], its Adam and the buffers of its gradient steps.
#[derive(Clone, Debug)]
pub struct FusedCriticLearner {
    /// The critic.
    pub critic: FusedCritic,
    /// Its optimizer (ε = 1e-5, as [`super::Learner::new`]'s).
    pub adam: Adam,
    tape: Tape,
    grads: Vec<f32>,
    states: Vec<f32>,
    d_values: Vec<f32>,
}

impl FusedCriticLearner {
    /// Fresh Adam moments for `critic`.
    pub fn new(critic: FusedCritic) -> Self {
        let adam = Adam::new(critic.layout().len(), 1e-5);
        Self::with_adam(critic, adam)
    }

    /// `critic` with Adam state `adam` (e.g. from a checkpoint).
    ///
    /// # Panics
    /// If `adam` holds moments for a different number of parameters.
    pub fn with_adam(critic: FusedCritic, adam: Adam) -> Self {
        let len = critic.layout().len();
        assert_eq!(adam.moment_1.len(), len, "Adam state for a different critic");
        Self {
            critic,
            adam,
            tape: Tape::default(),
            grads: vec![0.0; len],
            states: Vec::new(),
            d_values: Vec::new(),
        }
    }

    /// One gradient step on the minibatch `mb_inds`; returns the value loss (before
    /// `vf_coef`), as [`critic_step`](super::critic_step) does.
    pub(crate) fn step(
        &mut self,
        args: &PpoArgs,
        rollout: &Rollout<'_>,
        mb_inds: &[usize],
        (agents, _, _, state_dim): Sizes,
        lr: f64,
    ) -> f32 {
        self.states.clear();
        for &i in mb_inds {
            self.states.extend_from_slice(&rollout.states[i * state_dim..(i + 1) * state_dim]);
        }
        let values = self.critic.forward(&self.states, &mut self.tape);
        self.d_values.resize(values.len(), 0.0);
        let loss = value_loss_and_grad(
            values,
            (rollout.values, rollout.returns, mb_inds, agents),
            args.clip_vloss.then_some(args.clip_coef),
            args.vf_coef,
            &mut self.d_values,
        );
        self.critic.backward(&mut self.tape, &self.d_values, &mut self.grads);
        clip_grad_norm(&mut self.grads, args.max_grad_norm);
        self.adam.step(lr, &mut self.critic.params, &self.grads);
        loss
    }
}

/// `algos::common::value_loss` of `values` (`[mb][agents]`) against the rollout's old values
/// and returns at the samples `mb_inds`, and into `d_values` its gradient times `scale`.
/// Where both branches of the clipped form are equal the unclipped one takes the gradient,
/// as burn's `max_pair` does.
fn value_loss_and_grad(
    values: &[f32],
    (old_values, returns, mb_inds, agents): (&[f32], &[f32], &[usize], usize),
    clip_coef: Option<f32>,
    scale: f32,
    d_values: &mut [f32],
) -> f32 {
    let n = values.len();
    let mut sum = 0.0f32;
    let columns = mb_inds.iter().flat_map(|&i| i * agents..(i + 1) * agents);
    for ((&v, d), col) in values.iter().zip(d_values.iter_mut()).zip(columns) {
        let (old, ret) = (old_values[col], returns[col]);
        let unclipped = (v - ret) * (v - ret);
        let (loss, grad) = match clip_coef {
            None => (unclipped, v - ret),
            Some(c) => {
                let step = v - old;
                let clipped_v = old + step.clamp(-c, c);
                let clipped = (clipped_v - ret) * (clipped_v - ret);
                if unclipped >= clipped {
                    (unclipped, v - ret)
                } else {
                    let inside = (-c..=c).contains(&step);
                    (clipped, if inside { clipped_v - ret } else { 0.0 })
                }
            }
        };
        sum += loss;
        *d = scale * grad / n as f32;
    }
    0.5 * sum / n as f32
}

#[cfg(test)]
mod tests {
    use burn::optim::AdamConfig;
    use burn::prelude::*;
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::nets::critic::EntityCriticConfig;

    #[test]
    fn three_steps_match_burns_critic_step() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        device.seed(3);
        let cfg = EntityCriticConfig::new(2, 4);
        let (samples, agents, state_dim) = (40, cfg.segments, cfg.state_dim());
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let mut draw = |len: usize, scale: f32| -> Vec<f32> {
            (0..len).map(|_| scale * (rng.random::<f32>() * 2.0 - 1.0)).collect()
        };
        let states = draw(samples * state_dim, 1.5);
        // Old values near the critic's own (so both branches of the clipped loss occur).
        let values = draw(samples * agents, 0.3);
        let returns = draw(samples * agents, 2.0);
        let rollout = Rollout::for_critic(&states, &values, &returns);
        let sizes = (agents, 0, 0, state_dim);
        let mut critic = cfg.init(&device);
        let mut optimizer = AdamConfig::new().with_epsilon(1e-5).init();
        let mut fused = FusedCriticLearner::new(FusedCritic::from_burn(&critic));
        // A small clip (both branches of the clipped loss) and a tight gradient norm (the
        // clipping active), then the defaults.
        let tight = PpoArgs { clip_coef: 0.05, max_grad_norm: 0.05, ..PpoArgs::default() };
        for (step, args) in [tight.clone(), tight, PpoArgs::default()].iter().enumerate() {
            let mb: Vec<usize> = (0..samples).filter(|i| (i + step) % 3 != 0).collect();
            let burn_loss = super::super::critic_step(
                args,
                &mut critic,
                &mut optimizer,
                &rollout,
                &mb,
                sizes,
                1e-3,
                &device,
            );
            let fused_loss = fused.step(args, &rollout, &mb, sizes, 1e-3);
            assert!(
                (burn_loss - fused_loss).abs() <= 1e-5 * burn_loss.abs(),
                "step {step}: loss {burn_loss} against {fused_loss}"
            );
            let expected = FusedCritic::from_burn(&critic).params;
            let worst = expected
                .iter()
                .zip(&fused.critic.params)
                .map(|(a, b)| (a - b).abs() / a.abs().max(1e-2))
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "step {step}: parameters differ by {worst:e}");
        }
    }
}
