//! [`actors_step`](super::actors_step) on [`FusedActor`]s: per agent the same gathered
//! minibatch, per-agent advantage normalisation, clipped surrogate on the tanh-squashed
//! Gaussian's log-probability, entropy bonus and imitation loss, then that actor's global
//! gradient clipping and Adam, in plain f32 over buffers kept from step to step.

use core::f32::consts::{LN_2, PI};

use super::{ActorStats, PpoArgs, Rollout, Sizes};
use crate::algos::common::normalize_advantages;
use crate::nets::fused::actor::{ActorTape, FusedActor};
use crate::nets::fused::adam::{Adam, clip_grad_norm};

/// The agents' [`FusedActor`]s, one Adam each, and the buffers of their gradient steps.
#[derive(Clone, Debug)]
pub struct FusedActorsLearner {
    /// One actor per agent.
    pub actors: Vec<FusedActor>,
    /// One optimizer per actor (ε = 1e-5, as [`super::Learner::new`]'s).
    pub adams: Vec<Adam>,
    tape: ActorTape,
    grads: Vec<f32>,
    obs: Vec<f32>,
    pre_tanh: Vec<f32>,
    advantages: Vec<f32>,
    old_log_probs: Vec<f32>,
    targets: Vec<f32>,
    d_mean: Vec<f32>,
}

/// Gathers agent `agent`'s `width` entries of the rows `rows` of a `[rows][agents][width]`
/// buffer into `out` (cleared first).
fn gather(
    out: &mut Vec<f32>,
    buf: &[f32],
    rows: &[usize],
    (agents, agent, width): (usize, usize, usize),
) {
    out.clear();
    for &r in rows {
        let start = (r * agents + agent) * width;
        out.extend_from_slice(&buf[start..start + width]);
    }
}

/// `softplus(x) = ln(1 + eˣ)`, finite for any x.
fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

impl FusedActorsLearner {
    /// Fresh Adam moments for every actor.
    pub fn new(actors: Vec<FusedActor>) -> Self {
        let adams = actors.iter().map(|a| Adam::new(a.len(), 1e-5)).collect();
        Self::with_adams(actors, adams)
    }

    /// `actors` with Adam states `adams` (e.g. from a checkpoint).
    ///
    /// # Panics
    /// If the counts differ or an Adam holds moments for a different number of parameters.
    pub fn with_adams(actors: Vec<FusedActor>, adams: Vec<Adam>) -> Self {
        assert_eq!(actors.len(), adams.len(), "one Adam per actor");
        for (actor, adam) in actors.iter().zip(&adams) {
            assert_eq!(actor.len(), adam.moment_1.len(), "Adam state for a different actor");
        }
        Self {
            actors,
            adams,
            tape: ActorTape::default(),
            grads: Vec::new(),
            obs: Vec::new(),
            pre_tanh: Vec::new(),
            advantages: Vec::new(),
            old_log_probs: Vec::new(),
            targets: Vec::new(),
            d_mean: Vec::new(),
        }
    }

    /// One gradient step of every actor on the minibatch `mb_inds`, with the imitation loss
    /// at weight `imitation`; returns what [`actors_step`](super::actors_step) returns.
    pub(crate) fn step(
        &mut self,
        args: &PpoArgs,
        rollout: &Rollout<'_>,
        mb_inds: &[usize],
        (agents, obs_dim, act_dim, _): Sizes,
        (lr, imitation): (f64, f32),
    ) -> ActorStats {
        let mb = mb_inds.len();
        let mut stats =
            ActorStats { policy_loss: 0.0, entropy: 0.0, approx_kl: 0.0, clipfracs: Vec::new() };
        let half_ln_2pi = 0.5 * (2.0 * PI).ln();
        for (a, (actor, adam)) in self.actors.iter_mut().zip(&mut self.adams).enumerate() {
            gather(&mut self.obs, rollout.obs, mb_inds, (agents, a, obs_dim));
            gather(&mut self.pre_tanh, rollout.pre_tanh, mb_inds, (agents, a, act_dim));
            gather(&mut self.advantages, rollout.advantages, mb_inds, (agents, a, 1));
            gather(&mut self.old_log_probs, rollout.logprobs, mb_inds, (agents, a, 1));
            if args.norm_adv {
                normalize_advantages(&mut self.advantages);
            }
            if imitation > 0.0 {
                gather(&mut self.targets, rollout.demo_u, mb_inds, (agents, a, act_dim));
            }
            let mean = actor.forward(&self.obs, &mut self.tape);
            self.d_mean.resize(mean.len(), 0.0);
            let log_std = actor.log_std();
            let sigma: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
            let log_det_scale = actor.action_scale.ln();
            let mut d_log_std = vec![0.0f32; act_dim];
            let (mut loss, mut kl, mut clipped) = (0.0f32, 0.0f32, 0usize);
            let imitation_scale = imitation * 2.0 / (mb * act_dim) as f32;
            for s in 0..mb {
                let (mu, u) = (
                    &mean[s * act_dim..(s + 1) * act_dim],
                    &self.pre_tanh[s * act_dim..(s + 1) * act_dim],
                );
                let mut log_prob = 0.0f32;
                for j in 0..act_dim {
                    let z = (u[j] - mu[j]) / sigma[j];
                    let gaussian = -0.5 * z * z - log_std[j] - half_ln_2pi;
                    let log_det = 2.0 * (LN_2 - u[j] - softplus(-2.0 * u[j])) + log_det_scale;
                    log_prob += gaussian - log_det;
                }
                let log_ratio = log_prob - self.old_log_probs[s];
                let ratio = log_ratio.exp();
                let adv = self.advantages[s];
                let (unclipped, clipped_loss) =
                    (-adv * ratio, -adv * ratio.clamp(1.0 - args.clip_coef, 1.0 + args.clip_coef));
                loss += unclipped.max(clipped_loss);
                kl += (ratio - 1.0) - log_ratio;
                clipped += usize::from((ratio - 1.0).abs() > args.clip_coef);
                // The clipped branch, where it is the larger, is flat in the parameters.
                let d_log_prob =
                    if unclipped >= clipped_loss { -adv * ratio / mb as f32 } else { 0.0 };
                let d_mu = &mut self.d_mean[s * act_dim..(s + 1) * act_dim];
                for j in 0..act_dim {
                    let z = (u[j] - mu[j]) / sigma[j];
                    d_mu[j] = d_log_prob * z / sigma[j];
                    d_log_std[j] += d_log_prob * (z * z - 1.0);
                    if imitation > 0.0 {
                        let t = mu[j].tanh();
                        d_mu[j] +=
                            imitation_scale * (t - self.targets[s * act_dim + j]) * (1.0 - t * t);
                    }
                }
            }
            let entropy = log_std.iter().sum::<f32>() + act_dim as f32 * (half_ln_2pi + 0.5);
            self.grads.clear();
            self.grads.resize(actor.len(), 0.0);
            for (g, d) in self.grads[actor.log_std_range()].iter_mut().zip(&d_log_std) {
                *g = d - args.ent_coef;
            }
            actor.backward(&mut self.tape, &self.d_mean, &mut self.grads);
            clip_grad_norm(&mut self.grads, args.max_grad_norm);
            adam.step(lr, &mut actor.params, &self.grads);
            stats.policy_loss += loss / mb as f32;
            stats.entropy += entropy;
            stats.approx_kl += kl / mb as f32;
            stats.clipfracs.push(clipped as f32 / mb as f32);
        }
        stats
    }
}

#[cfg(test)]
mod tests {
    use burn::optim::{AdamConfig, ModuleOptimizer};
    use burn::prelude::*;
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::nets::actor::{Actor, ActorConfig};

    #[test]
    fn three_steps_match_burns_actors_step_with_and_without_imitation() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        device.seed(21);
        let config = ActorConfig {
            hidden: 48,
            init_log_std: -0.5,
            output_gain: 0.5,
            ..ActorConfig::focal_point(0.3)
        };
        let (samples, agents, obs_dim, act_dim) = (50, 2, config.obs_dim, config.action_dim);
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let mut draw = |len: usize, scale: f32| -> Vec<f32> {
            (0..len).map(|_| scale * (rng.random::<f32>() * 2.0 - 1.0)).collect()
        };
        let obs = draw(samples * agents * obs_dim, 1.0);
        let pre_tanh = draw(samples * agents * act_dim, 1.5);
        let advantages = draw(samples * agents, 2.0);
        let demo_u = draw(samples * agents * act_dim, 0.9);
        let mut burn_actors: Vec<Actor> = (0..agents).map(|_| config.init(&device)).collect();
        // Old log-probabilities near the actors' own, so that ratios fall on both sides of
        // the clip range.
        let mut logprobs = vec![0.0f32; samples * agents];
        for (a, actor) in burn_actors.iter().enumerate() {
            let rows = |buf: &[f32], w: usize| -> Vec<f32> {
                (0..samples)
                    .flat_map(|s| buf[(s * agents + a) * w..(s * agents + a + 1) * w].to_vec())
                    .collect()
            };
            let lp = crate::nets::tensor_to_vec(actor.log_prob(
                Tensor::from_data(
                    TensorData::new(rows(&obs, obs_dim), [samples, obs_dim]),
                    &device,
                ),
                Tensor::from_data(
                    TensorData::new(rows(&pre_tanh, act_dim), [samples, act_dim]),
                    &device,
                ),
            ));
            for (s, lp) in lp.into_iter().enumerate() {
                logprobs[s * agents + a] = lp + 0.4 * (rng.random::<f32>() - 0.5);
            }
        }
        let rollout = Rollout {
            obs: &obs,
            states: &[],
            pre_tanh: &pre_tanh,
            logprobs: &logprobs,
            values: &[],
            advantages: &advantages,
            returns: &[],
            demo_u: &demo_u,
        };
        let sizes = (agents, obs_dim, act_dim, 0);
        let mut optimizers: Vec<ModuleOptimizer> =
            (0..agents).map(|_| AdamConfig::new().with_epsilon(1e-5).init()).collect();
        let mut fused =
            FusedActorsLearner::new(burn_actors.iter().map(FusedActor::from_burn).collect());
        let args =
            PpoArgs { clip_coef: 0.1, max_grad_norm: 0.2, ent_coef: 0.01, ..PpoArgs::default() };
        for (step, imitation) in [0.0, 2.0, 0.5].into_iter().enumerate() {
            let mb: Vec<usize> = (0..samples).filter(|i| (i + step) % 4 != 0).collect();
            let burn = super::super::actors_step(
                &args,
                (&mut burn_actors, &mut optimizers),
                &rollout,
                &mb,
                sizes,
                (1e-3, imitation),
                &device,
            );
            let ours = fused.step(&args, &rollout, &mb, sizes, (1e-3, imitation));
            let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs().max(1e-2);
            assert!(
                close(ours.policy_loss, burn.policy_loss),
                "step {step}: {ours:?} against {burn:?}"
            );
            assert!(close(ours.entropy, burn.entropy) && close(ours.approx_kl, burn.approx_kl));
            assert_eq!(ours.clipfracs, burn.clipfracs);
            assert!(burn.clipfracs.iter().all(|&f| f > 0.0 && f < 1.0), "both sides of the clip");
            for (a, actor) in burn_actors.iter().enumerate() {
                let expected = FusedActor::from_burn(actor).params;
                let worst = expected
                    .iter()
                    .zip(&fused.actors[a].params)
                    .map(|(x, y)| (x - y).abs() / x.abs().max(1e-2))
                    .fold(0.0f32, f32::max);
                assert!(worst < 1e-5, "step {step}, actor {a}: parameters differ by {worst:e}");
            }
        }
    }
}
