//! Element-wise activations, in place.

/// ReLU in place: `x = max(x, 0)`; NaN stays NaN.
pub fn relu(x: &mut [f32]) {
    for v in x {
        if *v < 0.0 {
            *v = 0.0;
        }
    }
}

/// tanh in place (libm, so identical on every target).
pub fn tanh(x: &mut [f32]) {
    for v in x {
        *v = libm::tanhf(*v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relu_and_tanh_match_their_definitions() {
        let mut x = [-2.0, -0.0, 0.5, 3.0];
        relu(&mut x);
        assert_eq!(x, [0.0, -0.0, 0.5, 3.0]);
        let mut t = [-30.0f32, -0.5, 0.0, 1.0];
        tanh(&mut t);
        for (got, x) in t.iter().zip([-30.0f64, -0.5, 0.0, 1.0]) {
            assert!((f64::from(*got) - x.tanh()).abs() < 1e-7);
        }
    }
}
