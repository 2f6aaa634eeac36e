//! The per-segment focal-point policy (`docs/NETWORKS.md`, "Low-level focal-point policy").
//!
//! The mean `μ = Mlp(obs)` (9 → 256 → 256 → 3, ReLU) is what the device runs; training adds a
//! state-independent log-std `log σ` (3 values, not exported) and samples a tanh-squashed
//! Gaussian: `u ~ N(μ, σ)`, `a = δmax · tanh(u)`. The pre-squash `u` is what the rollout
//! stores, so the log-prob never needs `atanh` of a saturated action.

use core::f32::consts::{LN_2, PI};

use burn::module::Param;
use burn::prelude::*;
use burn::tensor::activation::softplus;
use tessera_shared::image::PolicyWeights;
use tessera_shared::nets::{POLICY_HIDDEN, POLICY_INPUT, POLICY_OUTPUT};

use super::cost::Macs;
use super::mlp::{Mlp, MlpConfig};
use super::{Init, tensor_to_vec};

/// Sizes, action bound and initial exploration of an [`Actor`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorConfig {
    /// Observation width.
    pub obs_dim: usize,
    /// Width of both hidden layers.
    pub hidden: usize,
    /// Action width.
    pub action_dim: usize,
    /// `δmax`: actions lie in `(-δmax, δmax)` per component (metres for the focal policy).
    pub action_scale: f32,
    /// Initial value of every log-std component.
    pub init_log_std: f32,
    /// Orthogonal gain of the mean head (small, so the first policy is centred).
    pub output_gain: f64,
}

impl ActorConfig {
    /// The device's focal-point policy: 9 → 256 → 256 → 3, actions in `(-δmax, δmax)³`.
    pub fn focal_point(delta_max_m: f32) -> Self {
        Self {
            obs_dim: POLICY_INPUT,
            hidden: POLICY_HIDDEN,
            action_dim: POLICY_OUTPUT,
            action_scale: delta_max_m,
            init_log_std: 0.0,
            output_gain: 0.01,
        }
    }

    /// Builds the actor on `device`: orthogonal hidden layers (gain √2), an orthogonal mean
    /// head with gain [`output_gain`](Self::output_gain), zero biases.
    pub fn init(&self, device: &Device) -> Actor {
        let mean = MlpConfig {
            inputs: self.obs_dim,
            hidden: self.hidden,
            outputs: self.action_dim,
            hidden_init: Init::Orthogonal(core::f64::consts::SQRT_2),
            output_init: Init::Orthogonal(self.output_gain),
        }
        .init(device);
        let log_std = Tensor::full([self.action_dim], self.init_log_std, device);
        Actor { mean, log_std: Param::from_tensor(log_std), action_scale: self.action_scale }
    }
}

/// The tanh-squashed Gaussian policy of one agent.
#[derive(Module, Debug)]
pub struct Actor {
    mean: Mlp,
    log_std: Param<Tensor<1>>,
    action_scale: f32,
}

/// One sampled action per batch row.
#[derive(Clone, Debug)]
pub struct PolicySample {
    /// `u`, the pre-squash Gaussian sample `[batch, action_dim]` (what PPO stores).
    pub pre_tanh: Tensor<2>,
    /// `a = δmax · tanh(u)` `[batch, action_dim]` (what the environment receives).
    pub action: Tensor<2>,
    /// `log π(a | obs)` `[batch]`, including the tanh Jacobian.
    pub log_prob: Tensor<1>,
}

impl Actor {
    /// `μ`: `[batch, obs_dim] → [batch, action_dim]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        self.mean.forward(obs)
    }

    /// What the device does: `δmax · tanh(μ)`.
    pub fn deterministic_action(&self, obs: Tensor<2>) -> Tensor<2> {
        self.mean(obs).tanh().mul_scalar(self.action_scale)
    }

    /// Samples `u = μ + σ · noise` from standard-normal `noise` `[batch, action_dim]`.
    pub fn sample(&self, obs: Tensor<2>, noise: Tensor<2>) -> PolicySample {
        let mean = self.mean(obs);
        let std = self.log_std.val().exp().unsqueeze_dim::<2>(0);
        let pre_tanh = mean.clone() + noise * std;
        let log_prob = squashed_gaussian_log_prob(
            mean,
            self.log_std.val(),
            pre_tanh.clone(),
            self.action_scale,
        );
        let action = pre_tanh.clone().tanh().mul_scalar(self.action_scale);
        PolicySample { pre_tanh, action, log_prob }
    }

    /// `log π(δmax · tanh(u) | obs)` `[batch]` for stored pre-squash samples `u`.
    pub fn log_prob(&self, obs: Tensor<2>, pre_tanh: Tensor<2>) -> Tensor<1> {
        squashed_gaussian_log_prob(self.mean(obs), self.log_std.val(), pre_tanh, self.action_scale)
    }

    /// Entropy of the Gaussian before squashing, `Σ_j (½ ln(2πe) + log σ_j)`, shape `[1]`.
    ///
    /// The squashed distribution has no closed-form entropy; the Gaussian's is the usual
    /// surrogate for the entropy bonus (it differs from it by `E[log |da/du|]`).
    pub fn entropy(&self) -> Tensor<1> {
        let [n] = self.log_std.dims();
        self.log_std.val().sum().add_scalar(0.5 * (2.0 * PI).ln() * n as f32 + 0.5 * n as f32)
    }

    /// The mean network's three layers, input first.
    pub(crate) fn mean_layers(&self) -> [&burn::nn::Linear; 3] {
        self.mean.layers()
    }

    /// The mean network and the log-std, to be replaced in place.
    pub(crate) fn params_mut(&mut self) -> (&mut Mlp, &mut Param<Tensor<1>>) {
        (&mut self.mean, &mut self.log_std)
    }

    /// The current log-std (training only; not part of the image).
    pub fn log_std(&self) -> Vec<f32> {
        tensor_to_vec(self.log_std.val())
    }

    /// Multiply-adds per sample of the mean network (its input is the observation).
    pub fn macs(&self) -> Macs {
        self.mean.macs(false)
    }

    /// `δmax`.
    pub fn action_scale(&self) -> f32 {
        self.action_scale
    }

    /// The mean network's weights in the image layout (`l1, l2, l3`), ready for
    /// `tessera_shared::image::write_image`.
    pub fn export(&self) -> PolicyWeights {
        self.mean.export()
    }
}

/// `log p(a)` of `a = scale · tanh(u)`, `u ~ N(mean, exp(log_std))`, summed over the last
/// axis: `Σ_j [log N(u_j; μ_j, σ_j) − log scale − log(1 − tanh² u_j)]`.
///
/// `log(1 − tanh² u) = 2 (ln 2 − u − softplus(−2u))` is used because it stays finite for any
/// `|u|`, where `1 − tanh² u` rounds to 0 in f32 beyond `|u| ≈ 9`.
pub fn squashed_gaussian_log_prob(
    mean: Tensor<2>,
    log_std: Tensor<1>,
    pre_tanh: Tensor<2>,
    scale: f32,
) -> Tensor<1> {
    let log_std = log_std.unsqueeze_dim::<2>(0);
    let z = (pre_tanh.clone() - mean) / log_std.clone().exp();
    let gaussian = z.square().mul_scalar(-0.5) - log_std - 0.5 * (2.0 * PI).ln();
    let log_det = (softplus(pre_tanh.clone().mul_scalar(-2.0), 1.0) + pre_tanh)
        .neg()
        .add_scalar(LN_2)
        .mul_scalar(2.0)
        .add_scalar(scale.ln());
    (gaussian - log_det).sum_dim(1).squeeze_dim::<1>(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::reference;

    fn device() -> Device {
        Device::flex()
    }

    /// Plain f64 `log p(a)` of the squashed Gaussian for one component, computed from the
    /// density change of variables with a *numeric* derivative of the inverse map
    /// `u(a) = atanh(a / scale)`.
    fn numeric_log_density(a: f64, mean: f64, log_std: f64, scale: f64) -> f64 {
        let u = |a: f64| (a / scale).atanh();
        let h = 1e-6;
        let du_da = (u(a + h) - u(a - h)) / (2.0 * h);
        let sigma = log_std.exp();
        let z = (u(a) - mean) / sigma;
        -0.5 * z * z - sigma.ln() - 0.5 * (2.0 * core::f64::consts::PI).ln() + du_da.ln()
    }

    #[test]
    fn log_prob_matches_change_of_variables_numerically() {
        let _rng = crate::nets::burn_rng_lock();
        let d = device();
        let mean = [0.3f32, -1.2];
        let log_std = [-0.4f32, 0.2];
        let scale = 0.3f32;
        let us = [[0.1f32, -2.0], [1.7, 0.4], [-0.9, -0.05]];
        let lp = squashed_gaussian_log_prob(
            Tensor::<2>::from_data([mean, mean, mean], &d),
            Tensor::<1>::from_data(log_std, &d),
            Tensor::<2>::from_data(us, &d),
            scale,
        );
        let lp = tensor_to_vec(lp);
        for (row, u) in us.iter().enumerate() {
            let expected: f64 = (0..2)
                .map(|j| {
                    let a = f64::from(scale) * f64::from(u[j]).tanh();
                    numeric_log_density(a, mean[j].into(), log_std[j].into(), scale.into())
                })
                .sum();
            assert!((f64::from(lp[row]) - expected).abs() < 1e-4, "{} vs {expected}", lp[row]);
        }
    }

    #[test]
    fn squashed_density_integrates_to_one() {
        let _rng = crate::nets::burn_rng_lock();
        // ∫ p(a) da over (-scale, scale) by the midpoint rule on a fine grid of a.
        let d = device();
        let (scale, n) = (2.0f64, 20_000usize);
        let pre: Vec<f32> = (0..n)
            .map(|i| {
                let a = -scale + (i as f64 + 0.5) * 2.0 * scale / n as f64;
                (a / scale).atanh() as f32
            })
            .collect();
        let lp = squashed_gaussian_log_prob(
            Tensor::<2>::full([n, 1], 0.5, &d),
            Tensor::<1>::from_data([-0.3f32], &d),
            Tensor::<2>::from_data(TensorData::new(pre, [n, 1]), &d),
            scale as f32,
        );
        let mass: f64 =
            tensor_to_vec(lp).iter().map(|&l| f64::from(l).exp() * 2.0 * scale / n as f64).sum();
        assert!((mass - 1.0).abs() < 1e-3, "mass {mass}");
    }

    #[test]
    fn log_prob_stays_finite_for_saturated_samples() {
        let _rng = crate::nets::burn_rng_lock();
        let d = device();
        let lp = squashed_gaussian_log_prob(
            Tensor::<2>::zeros([1, 2], &d),
            Tensor::<1>::zeros([2], &d),
            Tensor::<2>::from_data([[40.0f32, -40.0]], &d),
            0.3,
        );
        let lp = tensor_to_vec(lp)[0];
        // -2·(40²/2) - ln(2π) - 2 ln 0.3 - 2·log(1 - tanh² 40), the last = 2·2(ln 2 - 40).
        let expected = -1600.0 - (2.0 * PI).ln() - 2.0 * 0.3f32.ln() - 4.0 * (LN_2 - 40.0);
        assert!(lp.is_finite() && (lp - expected).abs() < 1e-2, "{lp} vs {expected}");
    }

    #[test]
    fn shapes_sample_bounds_and_entropy() {
        let _rng = crate::nets::burn_rng_lock();
        let d = device();
        d.seed(3);
        let actor = ActorConfig::focal_point(0.3).init(&d);
        let obs = Tensor::<2>::random([5, 9], burn::tensor::Distribution::Default, &d);
        assert_eq!(actor.mean(obs.clone()).dims(), [5, 3]);
        let noise = Tensor::<2>::random([5, 3], burn::tensor::Distribution::Normal(0.0, 3.0), &d);
        let s = actor.sample(obs.clone(), noise);
        assert_eq!((s.pre_tanh.dims(), s.action.dims(), s.log_prob.dims()), ([5, 3], [5, 3], [5]));
        assert!(tensor_to_vec(s.action).iter().all(|a| a.abs() < 0.3));
        // Re-evaluating the stored sample gives back the sampling log-prob.
        let again = tensor_to_vec(actor.log_prob(obs, s.pre_tanh));
        for (a, b) in again.iter().zip(tensor_to_vec(s.log_prob)) {
            assert!((a - b).abs() < 1e-5);
        }
        // log σ = 0 → entropy = 3 · ½ ln(2πe).
        let h = tensor_to_vec(actor.entropy())[0];
        assert!((h - 1.5 * (2.0 * PI * core::f32::consts::E).ln()).abs() < 1e-5);
    }

    #[test]
    fn exported_weights_reproduce_the_burn_forward_in_f64() {
        let _rng = crate::nets::burn_rng_lock();
        let d = device();
        d.seed(11);
        // Gain 1 on the mean head so that the outputs are O(1) and 1e-5 is a real test.
        let actor = ActorConfig { output_gain: 1.0, ..ActorConfig::focal_point(0.3) }.init(&d);
        let w = actor.export();
        // Sizes as the contract lists them (tessera_shared::nets::POLICY_PARAMS).
        let layers = [&w.l1, &w.l2, &w.l3];
        for ((name, param), layer) in tessera_shared::nets::POLICY_PARAMS.iter().zip(layers) {
            assert_eq!(layer.weight.len() + layer.bias.len(), param.scalars(), "{name}");
        }
        assert_eq!((w.l1.weight.len(), w.l1.bias.len(), w.l3.bias.len()), (9 * 256, 256, 3));
        let obs: Vec<f32> = (0..4 * 9).map(|i| ((i * 37 % 19) as f32 - 9.0) / 9.0).collect();
        let burn_out = tensor_to_vec(
            actor.deterministic_action(Tensor::from_data(TensorData::new(obs.clone(), [4, 9]), &d)),
        );
        let mut largest = 0.0f64;
        for (row, x) in obs.chunks(9).enumerate() {
            let mu = reference::mlp(&w, x);
            largest = mu.iter().fold(largest, |m, v| m.max(v.abs()));
            for j in 0..3 {
                let expected = 0.3 * mu[j].tanh();
                assert!((f64::from(burn_out[row * 3 + j]) - expected).abs() < 1e-5);
            }
        }
        assert!(largest > 0.1, "the check needs non-trivial outputs, got |μ| ≤ {largest}");
    }
}
