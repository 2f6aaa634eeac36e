//! Layer normalization, in place.

use tessera_shared::image::LeF32s;

use super::contract::present;

/// `x = (x − mean) / √(var + eps) · γ + β` over the whole slice, biased variance
/// (divide by n). Contract: `gamma` and `beta` have `x.len()` entries. Empty input is
/// left alone.
pub fn layer_norm(x: &mut [f32], gamma: LeF32s<'_>, beta: LeF32s<'_>, eps: f32) {
    if x.is_empty() {
        return;
    }
    let n = x.len() as f32;
    let mean = x.iter().sum::<f32>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
    let inv = 1.0 / libm::sqrtf(var + eps);
    for (i, v) in x.iter_mut().enumerate() {
        let (g, b) = (present(gamma.get(i)), present(beta.get(i)));
        *v = (*v - mean) * inv * g + b;
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::rng::SplitMix64;

    use super::*;
    use crate::kernels::dense::tests::le_bytes;

    #[test]
    fn layer_norm_matches_an_f64_reference() {
        let mut r = SplitMix64::new(5);
        for n in [1usize, 7, 64] {
            let x: std::vec::Vec<f32> = (0..n).map(|_| 3.0 * r.next_signed_f32() + 1.0).collect();
            let g: std::vec::Vec<f32> = (0..n).map(|_| 1.0 + 0.2 * r.next_signed_f32()).collect();
            let b: std::vec::Vec<f32> = (0..n).map(|_| 0.2 * r.next_signed_f32()).collect();
            let (gb, bb) = (le_bytes(&g), le_bytes(&b));
            let mut got = x.clone();
            layer_norm(&mut got, LeF32s::new(&gb).unwrap(), LeF32s::new(&bb).unwrap(), 1e-5);
            let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
            let var = x.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n as f64;
            for i in 0..n {
                let want = (f64::from(x[i]) - mean) / (var + 1e-5).sqrt() * f64::from(g[i])
                    + f64::from(b[i]);
                assert!((f64::from(got[i]) - want).abs() < 1e-5, "{} vs {want}", got[i]);
            }
        }
    }
}
