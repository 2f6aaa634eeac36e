//! The pieces every policy-gradient algorithm here calls by name: GAE, advantage
//! normalisation, the clipped surrogate, the (clipped) value loss, explained variance and
//! global gradient-norm clipping. Each is a small pure function, tested against numbers
//! computed by hand.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;

/// Generalized advantage estimation over a time-major `[steps][columns]` buffer (a column
/// is one environment × agent).
///
/// `episode_ends[t][c]` says that the transition at step t ended its episode, so neither
/// the value of the next observation nor later advantages flow back across it. (A time
/// limit is an end too: fold `γ · V(final observation)` into that step's reward first.)
/// `last_values[c]` is `V` of the observation after the last step.
///
/// `δ_t = r_t + γ V_{t+1} (1 − end_t) − V_t`, `A_t = δ_t + γ λ (1 − end_t) A_{t+1}`.
/// Returns the advantages; the value targets are `A + V`.
///
/// # Panics
/// If the buffer lengths disagree.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    episode_ends: &[bool],
    last_values: &[f32],
    gamma: f32,
    gae_lambda: f32,
) -> Vec<f32> {
    let columns = last_values.len();
    assert!(columns > 0 && rewards.len().is_multiple_of(columns), "buffer is not [steps][columns]");
    assert!(values.len() == rewards.len() && episode_ends.len() == rewards.len());
    let steps = rewards.len() / columns;
    let mut advantages = vec![0.0; rewards.len()];
    let mut lastgaelam = vec![0.0f32; columns];
    for t in (0..steps).rev() {
        for c in 0..columns {
            let i = t * columns + c;
            let nextnonterminal = if episode_ends[i] { 0.0 } else { 1.0 };
            let nextvalues = if t + 1 == steps { last_values[c] } else { values[i + columns] };
            let delta = rewards[i] + gamma * nextvalues * nextnonterminal - values[i];
            lastgaelam[c] = delta + gamma * gae_lambda * nextnonterminal * lastgaelam[c];
            advantages[i] = lastgaelam[c];
        }
    }
    advantages
}

/// `(a − mean) / (std + 1e-8)` in place, with the sample (n − 1) standard deviation as in
/// CleanRL; a single value becomes 0.
pub fn normalize_advantages(advantages: &mut [f32]) {
    let n = advantages.len();
    if n == 0 {
        return;
    }
    let mean = advantages.iter().map(|&a| f64::from(a)).sum::<f64>() / n as f64;
    let var = if n > 1 {
        advantages.iter().map(|&a| (f64::from(a) - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    let std = var.sqrt();
    for a in advantages {
        *a = ((f64::from(*a) - mean) / (std + 1e-8)) as f32;
    }
}

/// The clipped surrogate and its diagnostics for one minibatch.
#[derive(Clone, Debug)]
pub struct PolicyLoss {
    /// `mean(max(−A·r, −A·clip(r, 1 − ε, 1 + ε)))`, shape `[1]` (to be minimised).
    pub loss: Tensor<1>,
    /// `mean((r − 1) − log r)`, the low-variance KL estimator.
    pub approx_kl: f32,
    /// Fraction of samples with `|r − 1| > ε`.
    pub clipfrac: f32,
}

/// PPO's clipped surrogate with `r = exp(new_log_prob − old_log_prob)`, all `[batch]`.
pub fn clipped_policy_loss(
    new_log_prob: Tensor<1>,
    old_log_prob: Tensor<1>,
    advantages: Tensor<1>,
    clip_coef: f32,
) -> PolicyLoss {
    let logratio = new_log_prob - old_log_prob;
    let ratio = logratio.clone().exp();
    let pg_loss1 = advantages.clone().neg() * ratio.clone();
    let pg_loss2 = advantages.neg() * ratio.clone().clamp(1.0 - clip_coef, 1.0 + clip_coef);
    let loss = pg_loss1.max_pair(pg_loss2).mean();
    let ratio_d = ratio.detach();
    let approx_kl = scalar((ratio_d.clone().sub_scalar(1.0) - logratio.detach()).mean());
    let clipfrac = scalar(ratio_d.sub_scalar(1.0).abs().greater_elem(clip_coef).float().mean());
    PolicyLoss { loss, approx_kl, clipfrac }
}

/// `½ mean((V − R)²)`, or with `clip_coef` the clipped form
/// `½ mean(max((V − R)², (V_old + clip(V − V_old, −ε, ε) − R)²))`; shape `[1]`.
pub fn value_loss(
    new_values: Tensor<1>,
    old_values: Tensor<1>,
    returns: Tensor<1>,
    clip_coef: Option<f32>,
) -> Tensor<1> {
    let unclipped = (new_values.clone() - returns.clone()).square();
    match clip_coef {
        None => unclipped.mean().mul_scalar(0.5),
        Some(c) => {
            let clipped = old_values.clone() + (new_values - old_values).clamp(-c, c);
            unclipped.max_pair((clipped - returns).square()).mean().mul_scalar(0.5)
        }
    }
}

/// `1 − Var(y − ŷ) / Var(y)`: 1 is a perfect value function, 0 no better than a constant;
/// NaN when the targets are constant.
pub fn explained_variance(predicted: &[f32], targets: &[f32]) -> f64 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / v.len() as f64
    };
    let var_y = var(&mut targets.iter().map(|&y| f64::from(y)));
    if var_y == 0.0 {
        return f64::NAN;
    }
    let var_err =
        var(&mut predicted.iter().zip(targets).map(|(&p, &y)| f64::from(y) - f64::from(p)));
    1.0 - var_err / var_y
}

/// Scales all of `module`'s gradients together so that their global L2 norm is at most
/// `max_norm` (PyTorch's `clip_grad_norm_`; burn's own clipping works per tensor).
/// Returns the norm before clipping.
pub fn clip_grad_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f32) -> f32 {
    struct SquaredNorm<'a> {
        grads: &'a GradientsParams,
        total: f64,
    }
    impl ModuleVisitor for SquaredNorm<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                self.total += f64::from(scalar(g.square().sum()));
            }
        }
    }
    struct Scale<'a> {
        grads: &'a mut GradientsParams,
        factor: f32,
    }
    impl ModuleVisitor for Scale<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.remove::<D>(param.id) {
                self.grads.register(param.id, g.mul_scalar(self.factor));
            }
        }
    }
    let mut norm = SquaredNorm { grads, total: 0.0 };
    module.visit(&mut norm);
    let total = norm.total.sqrt() as f32;
    if total > max_norm {
        module.visit(&mut Scale { grads, factor: max_norm / (total + 1e-6) });
    }
    total
}

/// The single value of a one-element tensor.
pub fn scalar(t: Tensor<1>) -> f32 {
    t.into_scalar::<f32>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::tensor_to_vec;

    fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn gae_by_hand_with_an_episode_end_and_two_columns() {
        let _rng = crate::nets::burn_rng_lock();
        // Column 0: r = 1, 2, 3; V = .5, 1, 1.5; the step-1 transition ends its episode;
        // V(next) = 2. γ = .9, λ = .8:
        //   A2 = 3 + .9·2 − 1.5 = 3.3;  A1 = 2 − 1 = 1 (no bootstrap);
        //   A0 = (1 + .9·1 − .5) + .72·1 = 2.12.
        // Column 1: r = 0, 0, 1; V = 0; no end; V(next) = 1:
        //   A2 = 1.9; A1 = .72·1.9 = 1.368; A0 = .72·1.368 = .98496.
        let rewards = [1.0, 0.0, 2.0, 0.0, 3.0, 1.0];
        let values = [0.5, 0.0, 1.0, 0.0, 1.5, 0.0];
        let ends = [false, false, true, false, false, false];
        let adv = gae(&rewards, &values, &ends, &[2.0, 1.0], 0.9, 0.8);
        assert!(close(&adv, &[2.12, 0.98496, 1.0, 1.368, 3.3, 1.9], 1e-5), "{adv:?}");
    }

    #[test]
    fn normalization_uses_the_sample_std() {
        let _rng = crate::nets::burn_rng_lock();
        let mut a = [1.0, 2.0, 3.0];
        normalize_advantages(&mut a);
        assert!(close(&a, &[-1.0, 0.0, 1.0], 1e-6), "{a:?}");
        let mut one = [5.0];
        normalize_advantages(&mut one);
        assert_eq!(one, [0.0]);
    }

    #[test]
    fn clipped_surrogate_by_hand_and_its_gradient() {
        let _rng = crate::nets::burn_rng_lock();
        // r = 1, 1.5, .5 with A = 1, 1, −1, ε = .2:
        //   −A·r = −1, −1.5, .5; −A·clip(r) = −1, −1.2, .8; max = −1, −1.2, .8 → mean −1.4/3.
        //   clipfrac 2/3; approx_kl = mean(0, .5 − ln 1.5, −.5 − ln .5).
        //   Only sample 0 is unclipped: ∂loss/∂log π = (−1/3, 0, 0).
        let d = Device::flex().autodiff();
        let new = Tensor::<1>::from_data([0.0f32, 1.5f32.ln(), 0.5f32.ln()], &d).require_grad();
        let out = clipped_policy_loss(
            new.clone(),
            Tensor::zeros([3], &d),
            Tensor::from_data([1.0f32, 1.0, -1.0], &d),
            0.2,
        );
        assert!((scalar(out.loss.clone()) + 1.4 / 3.0).abs() < 1e-6);
        assert!((out.clipfrac - 2.0 / 3.0).abs() < 1e-6);
        let kl = (0.5 - 1.5f32.ln() - 0.5 - 0.5f32.ln()) / 3.0;
        assert!((out.approx_kl - kl).abs() < 1e-6, "{} vs {kl}", out.approx_kl);
        let grads = out.loss.backward();
        let g = tensor_to_vec(new.grad(&grads).expect("gradient"));
        assert!(close(&g, &[-1.0 / 3.0, 0.0, 0.0], 1e-6), "{g:?}");
    }

    #[test]
    fn value_loss_clipped_and_unclipped_by_hand() {
        let _rng = crate::nets::burn_rng_lock();
        // V = 1, 2; V_old = .5, 2.5; R = 2, 2; ε = .2.
        //   unclipped: ½·mean(1, 0) = .25;
        //   clipped V = .7, 2.3 → (V_c − R)² = 1.69, .09 → ½·mean(max) = ½·mean(1.69, .09) = .445.
        let d = Device::flex();
        let t = |v: [f32; 2]| Tensor::<1>::from_data(v, &d);
        let plain = scalar(value_loss(t([1.0, 2.0]), t([0.5, 2.5]), t([2.0, 2.0]), None));
        let clipped = scalar(value_loss(t([1.0, 2.0]), t([0.5, 2.5]), t([2.0, 2.0]), Some(0.2)));
        assert!((plain - 0.25).abs() < 1e-6 && (clipped - 0.445).abs() < 1e-6, "{plain} {clipped}");
    }

    #[test]
    fn explained_variance_by_hand() {
        let _rng = crate::nets::burn_rng_lock();
        // y − ŷ = 0, 0, 0, 1: Var = .1875; Var(y) = 1.25 → 1 − .15 = .85.
        let ev = explained_variance(&[1.0, 2.0, 3.0, 3.0], &[1.0, 2.0, 3.0, 4.0]);
        assert!((ev - 0.85).abs() < 1e-12, "{ev}");
        assert!(explained_variance(&[1.0, 2.0], &[3.0, 3.0]).is_nan());
        assert!((explained_variance(&[3.0, 3.0], &[1.0, 5.0])).abs() < 1e-12);
    }

    #[test]
    fn gradient_norm_is_clipped_globally() {
        let _rng = crate::nets::burn_rng_lock();
        // y = W·x + b with x = (3, 4): ∂y/∂W = (3, 4), ∂y/∂b = 1 → global norm √26.
        let d = Device::flex().autodiff();
        let layer = burn::nn::LinearConfig::new(2, 1).init(&d);
        let y = layer.forward(Tensor::<2>::from_data([[3.0f32, 4.0]], &d)).sum();
        let mut grads = GradientsParams::from_grads(y.backward(), &layer);
        let norm = clip_grad_norm(&layer, &mut grads, 1.0);
        assert!((norm - 26f32.sqrt()).abs() < 1e-5, "{norm}");
        let gw = tensor_to_vec(grads.get::<2>(layer.weight.id).expect("weight grad"));
        let gb = tensor_to_vec(
            grads.get::<1>(layer.bias.as_ref().expect("bias").id).expect("bias grad"),
        );
        let s = 26f32.sqrt();
        assert!(
            close(&gw, &[3.0 / s, 4.0 / s], 1e-5) && close(&gb, &[1.0 / s], 1e-5),
            "{gw:?} {gb:?}"
        );
        // Under the limit nothing changes.
        let mut again = GradientsParams::from_grads(
            layer.forward(Tensor::<2>::from_data([[3.0f32, 4.0]], &d)).sum().backward(),
            &layer,
        );
        assert!((clip_grad_norm(&layer, &mut again, 10.0) - s).abs() < 1e-5);
        assert!(close(
            &tensor_to_vec(again.get::<2>(layer.weight.id).expect("grad")),
            &[3.0, 4.0],
            1e-6
        ));
    }
}
