//! Adam over one flat parameter vector, step for step what burn's `Adam` does to each
//! tensor (β₁ = 0.9, β₂ = 0.999, no weight decay, the bias corrections folded into the
//! step and ε scaled by `√(1 − β₂ᵗ)`).

/// Adam's moments and step count for `len` parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// ε (the trainer's is 1e-5).
    pub epsilon: f32,
    beta_1: f32,
    beta_2: f32,
    /// First moments, one per parameter.
    pub moment_1: Vec<f32>,
    /// Second moments, one per parameter.
    pub moment_2: Vec<f32>,
    /// Steps taken.
    pub time: i32,
}

impl Adam {
    /// Fresh moments for `len` parameters.
    pub fn new(len: usize, epsilon: f32) -> Self {
        Self {
            epsilon,
            beta_1: 0.9,
            beta_2: 0.999,
            moment_1: vec![0.0; len],
            moment_2: vec![0.0; len],
            time: 0,
        }
    }

    /// `params -= lr · m̂ / (√v̂ + ε)` after folding `grads` into the moments.
    ///
    /// # Panics
    /// If `params`, `grads` and the moments differ in length.
    pub fn step(&mut self, lr: f64, params: &mut [f32], grads: &[f32]) {
        assert!(params.len() == grads.len() && grads.len() == self.moment_1.len());
        self.time += 1;
        let (b1, b2) = (self.beta_1, self.beta_2);
        let bias_correction_2 = (1.0 - b2.powi(self.time)).sqrt();
        let factor = bias_correction_2 / (1.0 - b1.powi(self.time));
        let epsilon = self.epsilon * bias_correction_2;
        let lr = lr as f32;
        for (((p, &g), m), v) in
            params.iter_mut().zip(grads).zip(&mut self.moment_1).zip(&mut self.moment_2)
        {
            *m = *m * b1 + g * (1.0 - b1);
            *v = *v * b2 + g * g * (1.0 - b2);
            *p -= (*m * factor) / (v.sqrt() + epsilon) * lr;
        }
    }
}

/// Scales `grads` so that their L2 norm is at most `max_norm` (by `max_norm / (norm +
/// 1e-6)`, as `algos::common::clip_grad_norm` does); returns the norm before.
pub fn clip_grad_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let total = grads.iter().map(|&g| f64::from(g) * f64::from(g)).sum::<f64>().sqrt() as f32;
    if total > max_norm {
        let factor = max_norm / (total + 1e-6);
        for g in grads {
            *g *= factor;
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::prelude::*;

    use super::*;
    use crate::nets::tensor_to_vec;

    #[derive(Module, Debug)]
    struct Weights {
        w: Param<Tensor<1>>,
    }

    #[test]
    fn three_steps_land_where_burns_adam_lands() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        let start = vec![0.5, -1.0, 2.0, 0.0, 3.0];
        let mut weights =
            Weights { w: Param::from_tensor(Tensor::from_floats(start.as_slice(), &device)) };
        let mut burn_adam = AdamConfig::new().with_epsilon(1e-5).init();
        let mut ours = Adam::new(start.len(), 1e-5);
        let mut flat = start.clone();
        // Gradients of Σ c_i w_i² with changing c, including a zero and a tiny one.
        for (step, c) in
            [[1.0, 2.0, -0.5, 1e-9, 0.0], [0.3, -2.0, 1.0, 4.0, 1.0], [2.0; 5]].iter().enumerate()
        {
            let coef = Tensor::<1>::from_floats(c.as_slice(), &device);
            let loss = (weights.w.val().square() * coef).sum();
            let mut grads = loss.backward();
            let g = GradientsParams::from_module(&mut grads, &weights);
            let flat_grads: Vec<f32> = flat.iter().zip(c).map(|(w, c)| 2.0 * c * w).collect();
            weights = burn_adam.step(1e-2, weights, g);
            ours.step(1e-2, &mut flat, &flat_grads);
            let burn = tensor_to_vec(weights.w.val());
            for (a, b) in flat.iter().zip(&burn) {
                assert!((a - b).abs() < 1e-6, "step {step}: {flat:?} against {burn:?}");
            }
        }
    }

    #[test]
    fn clipping_scales_only_a_norm_above_the_limit() {
        let mut g = [3.0, 4.0];
        assert_eq!(clip_grad_norm(&mut g, 10.0), 5.0);
        assert_eq!(g, [3.0, 4.0]);
        assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
        let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
        assert!((norm - 1.0).abs() < 1e-6 && (g[0] / g[1] - 0.75).abs() < 1e-6);
    }
}
