//! Localization fixes: the true position plus Gaussian error, sometimes missing.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use tessera_shared::Vec3;

/// Turns true user positions into the fixes the controller sees.
#[derive(Clone, Copy, Debug)]
pub struct Localizer {
    error: Option<Normal<f32>>,
    dropout_probability: f32,
}

impl Localizer {
    /// Gaussian error of `sigma_m` metres per horizontal axis (the height is known),
    /// and each fix missing with probability `dropout_probability` (clamped to [0, 1]).
    /// A σ that is not a positive finite number means no error.
    pub fn new(sigma_m: f32, dropout_probability: f32) -> Self {
        let error = (sigma_m.is_finite() && sigma_m > 0.0)
            .then(|| Normal::new(0.0, sigma_m).ok())
            .flatten();
        let dropout_probability =
            if dropout_probability.is_nan() { 0.0 } else { dropout_probability.clamp(0.0, 1.0) };
        Self { error, dropout_probability }
    }

    /// The fix for a user at `truth`: `None` when it drops out.
    pub fn fix(&self, rng: &mut impl Rng, truth: &Vec3) -> Option<Vec3> {
        if self.dropout_probability > 0.0 && rng.random::<f32>() < self.dropout_probability {
            return None;
        }
        Some(match &self.error {
            Some(n) => Vec3::new(truth.x + n.sample(rng), truth.y + n.sample(rng), truth.z),
            None => *truth,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn error_has_the_requested_spread_and_dropouts_their_rate() {
        let mut rng = StdRng::seed_from_u64(3);
        let loc = Localizer::new(0.5, 0.2);
        let truth = Vec3::new(1.0, 2.0, 1.5);
        let (mut n, mut missing, mut sq) = (0, 0, 0.0f64);
        for _ in 0..20_000 {
            match loc.fix(&mut rng, &truth) {
                None => missing += 1,
                Some(f) => {
                    n += 1;
                    sq += f64::from((f.x - truth.x).powi(2));
                    assert_eq!(f.z, truth.z);
                }
            }
        }
        let sigma = (sq / n as f64).sqrt();
        assert!((sigma - 0.5).abs() < 0.02, "σ {sigma}");
        let rate = missing as f64 / 20_000.0;
        assert!((rate - 0.2).abs() < 0.015, "dropout {rate}");
    }

    #[test]
    fn no_error_is_exact() {
        let mut rng = StdRng::seed_from_u64(3);
        let t = Vec3::new(1.0, 2.0, 1.5);
        assert_eq!(Localizer::new(0.0, 0.0).fix(&mut rng, &t), Some(t));
        assert_eq!(Localizer::new(f32::NAN, f32::NAN).fix(&mut rng, &t), Some(t));
        assert_eq!(Localizer::new(1.0, 1.0).fix(&mut rng, &t), None);
    }
}
