//! Softmax over a short vector, in place.

/// `x_i = exp(x_i − max x) / Σ_j exp(x_j − max x)`, in place. Empty input is left
/// alone; +∞ entries share the mass; all-NaN input stays NaN (callers compare with
/// `>` and so ignore NaN).
pub fn softmax(x: &mut [f32]) {
    let max = x.iter().fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
    let mut sum = 0.0;
    for v in x.iter_mut() {
        *v = if max == f32::INFINITY {
            if *v == f32::INFINITY { 1.0 } else { 0.0 }
        } else {
            libm::expf(*v - max)
        };
        sum += *v;
    }
    if sum > 0.0 {
        let inv = 1.0 / sum;
        for v in x {
            *v *= inv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn softmax_matches_an_f64_reference_and_is_stable() {
        let mut x = [1.0f32, 2.0, -3.0, 1000.0, 999.5];
        let reference: std::vec::Vec<f64> = {
            let v = [1.0f64, 2.0, -3.0, 1000.0, 999.5];
            let m = 1000.0;
            let s: f64 = v.iter().map(|x| (x - m).exp()).sum();
            v.iter().map(|x| (x - m).exp() / s).collect()
        };
        softmax(&mut x);
        for (got, want) in x.iter().zip(&reference) {
            assert!((f64::from(*got) - want).abs() < 1e-6);
        }
        let mut inf = [f32::INFINITY, 0.0, f32::INFINITY];
        softmax(&mut inf);
        assert_eq!(inf, [0.5, 0.0, 0.5]);
        softmax(&mut []);
    }
}
